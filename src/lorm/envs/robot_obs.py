"""The robot observation of task ``command`` (``LormConfig.observation = "robot"``): the simulated
Darwin-OP's encoders and CM-730 IMU, read as the robot reads them, and the asymmetric
actor/critic observation built from them.

Per control step and simulation, after the physics step (:meth:`RobotSensing.after_step`):

1. the true values: the 20 joint angles (qpos) at the end of the step, and the torso's angular
   velocity and specific force (acceleration minus gravity) in torso axes, each as its mean over
   the 32 ms step: the rotation between the torso's orientations at the step's start and end over
   32 ms, and the change of the torso's linear velocity over 32 ms plus g, in the end's torso
   axes. (A single physics substep's value would alias: the simulated contacts chatter from one
   4 ms substep to the next — the model's accelerometer reads about 1.6 g up on average at every
   eighth substep of a robot walking in place, 1 g over all — where a real, low-pass filtered
   IMU reports the mean. A deviation from a point sensor at the IMU site, declared here.);
2. calibration, drawn per episode: each encoder reads its joint plus an offset U(-o, o)
   (``randomization.joint_offset``; the servo then also holds its goal minus that offset, as a
   miscalibrated servo does), the IMU is tilted by a rotation of U(imu_tilt) about a random
   horizontal axis, and the gyro and accelerometer carry a per-episode bias (lorm.sensors
   GYRO_BIAS_MAX, ACCEL_BIAS_MAX, × ``obs_noise``);
3. observation latency, drawn per episode as a fraction f of a control step
   (``randomization.obs_latency``): the reading is the value of f·32 ms ago, taken as
   f × the previous step's reading + (1 - f) × this step's (exact at 0 and at 32 ms; between,
   the linear interpolation of the two samples — a deviation from a true delay, declared here);
4. white noise (× ``obs_noise``), then quantization to encoder ticks and 10-bit IMU counts
   (:mod:`lorm.sensors`);
5. :class:`lorm.sensors.RobotObserver` — the same code :mod:`lorm.controller` runs on the robot —
   turns the raw counts into the 61 sensor numbers of the actor (with the leg odometry,
   :mod:`lorm.leg_odometry`).

The observation is ``[actor (100) | critic (77)]``: the actor part is
:func:`lorm.sensors.actor_observation` (sensors, the reference state and phase of the current
phase, the command); the critic part is the paper's 74-D observation without noise (Table 2's
state: torso height, velocity, centre of mass, true yaw) and the true cycle-mean velocity
(v̄_x, v̄_y, ω̄_z). The policy (:mod:`lorm.training.asymmetric`) feeds the actor part to the
action network and the whole observation to the value network; an export keeps the actor alone.
"""

from __future__ import annotations

import numpy as np

from lorm.robot.constants import CONTROL_DT, NUM_JOINTS
from lorm.sensors import (
    ACCEL_BIAS_MAX,
    ACCEL_NOISE_STD,
    GRAVITY,
    GYRO_BIAS_MAX,
    GYRO_NOISE_STD,
    RobotObserver,
    accel_to_raw,
    angle_to_ticks,
    gyro_to_raw,
    sensor_dim,
)

CRITIC_DIM = 74 + 3  # the paper's observation with the command, the true cycle-mean velocity
READING_DIM = NUM_JOINTS + 6  # joint angles, gyro, accelerometer (physical units)


def robot_structure(paper_obs_dim: int, history: int = 0) -> dict[str, slice]:
    """Name -> slice of the robot observation (actor parts, then the critic's), with ``history``
    past steps of the sensors (LormConfig.sensor_history) after this step's."""
    s = sensor_dim(history)
    actor = s + 36 + 3  # sensors, reference state and phase, command
    return {
        "sensors": slice(0, s),
        "reference_state": slice(s, s + 35),
        "phase": slice(s + 35, s + 36),
        "command": slice(s + 36, s + 39),
        "actor": slice(0, actor),
        "critic": slice(actor, actor + paper_obs_dim + 3),
    }


ACTOR_DIM = robot_structure(0)["actor"].stop  # 100: the actor's input without a history


def _quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (w, x, y, z) -> (N, 3, 3) rotation matrices (body -> world)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def _mean_rate(q0: np.ndarray, q1: np.ndarray, dt: float) -> np.ndarray:
    """(N, 3) mean angular velocity [rad/s] in body axes that turns orientation q0 into q1 in
    ``dt``: the rotation vector of conj(q0) ⊗ q1 over dt (its axis is the same in both frames)."""
    w0, v0 = q0[:, :1], -q0[:, 1:]  # conj(q0)
    w1, v1 = q1[:, :1], q1[:, 1:]
    w = w0 * w1 - np.sum(v0 * v1, axis=1, keepdims=True)
    v = w0 * v1 + w1 * v0 + np.cross(v0, v1)
    sign = np.where(w < 0, -1.0, 1.0)  # the shorter way round
    w, v = w * sign, v * sign
    norm = np.linalg.norm(v, axis=1, keepdims=True)
    angle = 2.0 * np.arctan2(norm, w)
    scale = np.where(norm > 1e-12, angle / np.maximum(norm, 1e-12), 2.0)
    return v * scale / dt


def tilt_matrix(axis_angle: float, tilt: float) -> np.ndarray:
    """Rotation by ``tilt`` [rad] about the horizontal axis at ``axis_angle`` [rad] from x."""
    k = np.array([np.cos(axis_angle), np.sin(axis_angle), 0.0])
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(tilt) * kx + (1 - np.cos(tilt)) * kx @ kx


class RobotSensing:
    """Per-simulation sensor calibration, latency, noise and the observer of a :class:`LormBatch`."""

    STATE = ("joint_offset", "imu_rot", "gyro_bias", "accel_bias", "obs_delay", "prev_reading")

    def __init__(self, batch):
        self.batch = batch
        n = batch.num_envs
        self.joint_offset = np.zeros((n, NUM_JOINTS))  # [rad] encoder reading minus joint angle
        self.imu_rot = np.tile(np.eye(3), (n, 1, 1))  # board axes <- torso axes
        self.gyro_bias = np.zeros((n, 3))
        self.accel_bias = np.zeros((n, 3))
        self.obs_delay = np.zeros(n)  # [control steps] in [0, 1]
        self.prev_reading = np.zeros((n, READING_DIM))
        self.observer = RobotObserver(n, history=batch.config.sensor_history)
        # The raw readings the observer got last (what a robot's bus would have delivered).
        self.last_ticks = np.zeros((n, NUM_JOINTS), dtype=np.int64)
        self.last_gyro = np.zeros((n, 3), dtype=np.int64)
        self.last_accel = np.zeros((n, 3), dtype=np.int64)
        self.start_quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        self.start_vel = np.zeros((n, 3))

    def get_state(self) -> dict[str, np.ndarray]:
        out = {f"sensing.{k}": getattr(self, k).copy() for k in self.STATE}
        out.update(self.observer.get_state())
        return out

    def set_state(self, state: dict) -> None:
        for k in self.STATE:
            setattr(self, k, np.array(state[f"sensing.{k}"], dtype=np.float64))
        self.observer.set_state(state)

    # --- per episode -------------------------------------------------------------------------
    def draw(self, ids: np.ndarray, strength: float) -> None:
        """Calibration, bias and latency of new episodes (each drawn only when it is on, from the
        simulation's own generator, after the model randomization's draws)."""
        rz = self.batch.config.randomization
        noise = rz.obs_noise * strength
        for i in ids:
            rng = self.batch.rngs[i]
            lo, hi = rz.obs_latency
            self.obs_delay[i] = rng.uniform(lo, hi) * strength if hi > 0 else 0.0
            if rz.joint_offset > 0:
                self.joint_offset[i] = rng.uniform(-1, 1, NUM_JOINTS) * rz.joint_offset * strength
            else:
                self.joint_offset[i] = 0.0
            lo, hi = rz.imu_tilt
            if hi > 0:
                self.imu_rot[i] = tilt_matrix(
                    rng.uniform(-np.pi, np.pi), rng.uniform(lo, hi) * strength
                ).T
            else:
                self.imu_rot[i] = np.eye(3)
            if noise > 0:
                self.gyro_bias[i] = rng.uniform(-1, 1, 3) * GYRO_BIAS_MAX * noise
                self.accel_bias[i] = rng.uniform(-1, 1, 3) * ACCEL_BIAS_MAX * noise
            else:
                self.gyro_bias[i] = self.accel_bias[i] = 0.0

    # --- readings ----------------------------------------------------------------------------
    def before_step(self) -> None:
        """The torso's orientation and linear velocity at the start of a control step."""
        self.start_quat = self.batch.qpos[:, 3:7].copy()
        self.start_vel = self.batch.qvel[:, 0:3].copy()

    def _reading(self, ids, at_rest: bool = False) -> np.ndarray:
        """(n, 26) what the sensors of simulations ``ids`` read at the end of a control step,
        before latency, noise and quantization: encoder angles (with the offsets), then gyro and
        accelerometer (tilted, biased), each the mean over the step (module docstring).
        ``at_rest`` (a reset): the body's angular velocity now, the accelerometer from gravity."""
        b = self.batch
        qpos = b.qpos[ids]
        q = qpos[:, b.index.joint_qpos] + self.joint_offset[ids]
        rot = _quat_to_matrix(qpos[:, 3:7])  # body -> world
        if at_rest:
            gyro = b.qvel[ids, 3:6]
            accel = rot[:, 2, :] * GRAVITY  # R^T (0, 0, g): the world's up in body axes × g
        else:
            dt = CONTROL_DT
            gyro = _mean_rate(self.start_quat[ids], qpos[:, 3:7], dt)
            force = (b.qvel[ids, 0:3] - self.start_vel[ids]) / dt + np.array([0.0, 0.0, GRAVITY])
            accel = np.einsum("nji,nj->ni", rot, force)  # R^T f
        r = self.imu_rot[ids]
        gyro = np.einsum("nij,nj->ni", r, gyro) + self.gyro_bias[ids]
        accel = np.einsum("nij,nj->ni", r, accel) + self.accel_bias[ids]
        return np.concatenate([q, gyro, accel], axis=1)

    def _raw(self, ids, reading: np.ndarray):
        """Noise and quantization: (ticks (n, 20), gyro counts (n, 3), accel counts (n, 3))."""
        rz = self.batch.config.randomization
        noise = rz.obs_noise * self.batch.sensor_strength
        gyro, accel = reading[:, NUM_JOINTS : NUM_JOINTS + 3], reading[:, NUM_JOINTS + 3 :]
        if noise > 0:
            white = np.empty((len(reading), 6))
            for j, i in enumerate(np.arange(self.batch.num_envs)[ids]):
                self.batch.rngs[i].standard_normal(out=white[j])
            gyro = gyro + white[:, :3] * (GYRO_NOISE_STD * noise)
            accel = accel + white[:, 3:] * (ACCEL_NOISE_STD * noise)
        return angle_to_ticks(reading[:, :NUM_JOINTS]), gyro_to_raw(gyro), accel_to_raw(accel)

    def reset(self, ids: np.ndarray) -> None:
        now = self._reading(ids, at_rest=True)
        self.prev_reading[ids] = now
        raw = self._raw(ids, now)
        self.last_ticks[ids], self.last_gyro[ids], self.last_accel[ids] = raw
        self.observer.reset(ids, *raw)

    def after_step(self, command: np.ndarray) -> None:
        """Read every simulation after a control step; ``command``: the one held during it."""
        now = self._reading(slice(None))
        f = self.obs_delay[:, None]
        delayed = f * self.prev_reading + (1.0 - f) * now
        self.prev_reading = now
        raw = self._raw(slice(None), delayed)
        self.last_ticks, self.last_gyro, self.last_accel = raw
        self.observer.update(*raw, command)

    def set_action(self, delta_body: np.ndarray, action_scale: float) -> None:
        self.observer.set_action(np.arange(self.batch.num_envs), delta_body / action_scale)
