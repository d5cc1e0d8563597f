"""What a Darwin-OP measures, and the actor observation built from it: one implementation, run by
the simulation (:mod:`lorm.envs.robot_obs`) and by the robot (:mod:`lorm.controller`).

The robot has 20 MX-28 encoders and the CM-730's 3-axis gyro and 3-axis accelerometer, nothing
more (docs/HARDWARE.md). This module holds their scales, the raw counts they report, and
:class:`RobotObserver`, which turns a stream of raw readings into the actor's observation. It needs
numpy only (no MuJoCo, no torch), so a robot computer runs it unchanged.

Sensor model (all in torso axes: x forward, y left, z up; the CM-730's own board axes are mapped to
these by the hardware layer, :mod:`lorm.hardware.constants`):

=============  ===========================================  =================================
sensor         raw reading                                  scale (docs/HARDWARE.md)
=============  ===========================================  =================================
encoder        0..4095 ticks, centre 2048 = 0 rad           2π/4096 rad per tick (0.088°)
gyro           0..1023, centre 512                          1600/512 °/s per count (±1600 °/s)
accelerometer  0..1023, centre 512                          4 g/512 per count (±4 g)
=============  ===========================================  =================================

The accelerometer measures specific force (acceleration minus gravity): +9.81 m/s² along z for
a robot standing still, upright.

The actor observation (:data:`ROBOT_OBS_PARTS`, in order; 61 numbers from the sensors, then the
reference, the phase and the command appended by :func:`actor_observation`):

==============  ===  ==============================================================  =======
part            dim  meaning                                                         unit
==============  ===  ==============================================================  =======
joint_pos       20   encoder angles, canonical joint order                           rad
joint_vel       20   difference of successive encoder angles / 32 ms                 rad/s
gyro            3    gyro reading                                                    rad/s
gravity         3    unit "up" vector in torso axes: a complementary filter of the   1
                     accelerometer's direction and the gyro's rotation
heading         1    integrated yaw rate (gyro about the gravity estimate) minus the  rad
                     integrated commanded turn rate; drifts with the gyro's bias
velocity        2    leg odometry (:mod:`lorm.leg_odometry`): the cycle-mean v_x, v_y    m/s
                     of the torso in its level frame, from the encoders, the gyro and
                     the gravity estimate
prev_action     12   the previous step's residual bias / action_scale (body frame)   1
==============  ===  ==============================================================  =======
"""

from __future__ import annotations

import math

import numpy as np

from lorm.robot.constants import (
    CONTROL_DT,
    JOINT_MIRROR_PERM,
    JOINT_MIRROR_SIGN,
    NUM_CONTROLLED,
    NUM_JOINTS,
)
from lorm.robot.state import _layout, wrap_angle  # the one layout builder and angle wrap
from lorm.validate import is_integer

# --- Scales (docs/HARDWARE.md "IMU scaling", "MX-28") ----------------------------------------
TICKS_PER_REV = 4096  # MX-28 in 4096-tick mode: 0..4095 = 360°
ENCODER_CENTRE = 2048  # tick of 0 rad (the framework's Angle2Value: deg * 11.378 + 2048)
RAD_PER_TICK = 2.0 * math.pi / TICKS_PER_REV
IMU_CENTRE = 512  # 10-bit readings of the CM-730
IMU_MAX = 1023
GYRO_RAD_S_PER_COUNT = math.radians(1600.0 / 512.0)  # 3.125 °/s per count
GRAVITY = 9.81  # [m/s²]
ACCEL_M_S2_PER_COUNT = 4.0 * GRAVITY / 512.0  # 0.0766 m/s² per count

# --- Noise of the simulated sensors at RandomizationConfig.obs_noise = 1 -----------------------
GYRO_NOISE_STD = 0.05  # [rad/s] white noise per reading (about one count)
GYRO_BIAS_MAX = 0.01  # [rad/s] per-episode bias, U(-this, this) per axis: what remains of the
# framework's start-up zeroing, the mean of 100 readings whose SD is < 2 counts (docs/HARDWARE.md):
# its standard error is < 0.2 count, 0.011 rad/s. (0.1 rad/s, two counts, turned a walk that holds
# its gyro's heading by up to 5.7 °/s: 60° off in 10 s.)
ACCEL_NOISE_STD = 0.2  # [m/s²] white noise per reading (about 2.6 counts)
ACCEL_BIAS_MAX = 0.3  # [m/s²] per-episode bias, U(-this, this) per axis (about 4 counts)

GRAVITY_FILTER_GAIN = 0.1  # weight of the accelerometer's direction per step in the filter


def angle_to_ticks(angle_rad) -> np.ndarray:
    """Joint angles [rad] -> encoder ticks (int64), rounded and clamped to 0..4095."""
    ticks = np.rint(np.asarray(angle_rad, dtype=np.float64) / RAD_PER_TICK) + ENCODER_CENTRE
    return np.clip(ticks, 0, TICKS_PER_REV - 1).astype(np.int64)


def ticks_to_angle(ticks) -> np.ndarray:
    """Encoder ticks -> joint angles [rad]."""
    return (np.asarray(ticks, dtype=np.float64) - ENCODER_CENTRE) * RAD_PER_TICK


def _to_counts(value, per_count: float) -> np.ndarray:
    counts = np.rint(np.asarray(value, dtype=np.float64) / per_count) + IMU_CENTRE
    return np.clip(counts, 0, IMU_MAX).astype(np.int64)


def gyro_to_raw(rate_rad_s) -> np.ndarray:
    """Angular rates [rad/s] (torso axes) -> 10-bit gyro counts, saturating at ±1600 °/s."""
    return _to_counts(rate_rad_s, GYRO_RAD_S_PER_COUNT)


def raw_to_gyro(raw) -> np.ndarray:
    """10-bit gyro counts -> angular rates [rad/s]."""
    return (np.asarray(raw, dtype=np.float64) - IMU_CENTRE) * GYRO_RAD_S_PER_COUNT


def accel_to_raw(accel_m_s2) -> np.ndarray:
    """Specific force [m/s²] (torso axes) -> 10-bit accelerometer counts, saturating at ±4 g."""
    return _to_counts(accel_m_s2, ACCEL_M_S2_PER_COUNT)


def raw_to_accel(raw) -> np.ndarray:
    """10-bit accelerometer counts -> specific force [m/s²]."""
    return (np.asarray(raw, dtype=np.float64) - IMU_CENTRE) * ACCEL_M_S2_PER_COUNT


# --- The actor observation -------------------------------------------------------------------
ROBOT_OBS_PARTS: tuple[tuple[str, int], ...] = (
    ("joint_pos", NUM_JOINTS),
    ("joint_vel", NUM_JOINTS),
    ("gyro", 3),
    ("gravity", 3),
    ("heading", 1),
    ("velocity", 2),
    ("prev_action", NUM_CONTROLLED),
)


ROBOT_OBS_LAYOUT: dict[str, slice] = _layout(ROBOT_OBS_PARTS)
ROBOT_OBS_DIM = sum(d for _, d in ROBOT_OBS_PARTS)  # 61
MAX_SENSOR_HISTORY = 8  # [control steps] the most past steps the actor may also see


def check_history(value, name: str = "history") -> int:
    """``value`` as a sensor history length, or ``ValueError`` naming ``name``: an integer in
    0..MAX_SENSOR_HISTORY control steps (LormConfig.sensor_history, RobotObserver)."""
    if not (is_integer(value) and 0 <= value <= MAX_SENSOR_HISTORY):
        raise ValueError(
            f"{name} must be an integer in 0..{MAX_SENSOR_HISTORY} control steps; got {value!r}"
        )
    return int(value)


def _robot_obs_mirror() -> tuple[np.ndarray, np.ndarray]:
    """Left/right reflection (y -> -y) of the sensor part: joints swap sides (FACTS §1c), the
    gyro's x and z flip (an axial vector), gravity's y flips, the heading flips, the sideways
    velocity flips, and the previous action is mirrored as an action is (:data:`lorm.symmetry.ACTION_MIRROR_PERM`)."""
    from lorm.symmetry import ACTION_MIRROR_PERM, ACTION_MIRROR_SIGN

    perm = np.arange(ROBOT_OBS_DIM)
    sign = np.ones(ROBOT_OBS_DIM)
    lay = ROBOT_OBS_LAYOUT
    for part in ("joint_pos", "joint_vel"):
        perm[lay[part]] = lay[part].start + JOINT_MIRROR_PERM
        sign[lay[part]] = JOINT_MIRROR_SIGN
    sign[lay["gyro"]] = (-1.0, 1.0, -1.0)
    sign[lay["gravity"]] = (1.0, -1.0, 1.0)
    sign[lay["heading"]] = -1.0
    sign[lay["velocity"]] = (1.0, -1.0)
    perm[lay["prev_action"]] = lay["prev_action"].start + ACTION_MIRROR_PERM
    sign[lay["prev_action"]] = ACTION_MIRROR_SIGN
    return perm, sign


ROBOT_OBS_MIRROR_PERM, ROBOT_OBS_MIRROR_SIGN = _robot_obs_mirror()


def sensor_dim(history: int = 0) -> int:
    """Length of the sensor part with ``history`` past steps: 61 × (1 + history)."""
    return ROBOT_OBS_DIM * (1 + history)


def mirror_robot_obs(x: np.ndarray) -> np.ndarray:
    """Mirror (..., 61 × k) sensor parts (last axis: the current step, then any history, each
    block of 61 mirrored alike); its own inverse."""
    blocks = x.reshape(*x.shape[:-1], -1, ROBOT_OBS_DIM)
    return (blocks[..., ROBOT_OBS_MIRROR_PERM] * ROBOT_OBS_MIRROR_SIGN).reshape(x.shape)


class RobotObserver:
    """Raw readings of N robots -> their (N, 61) sensor observations, step by step.

    Keeps what the controller computes over time: the previous encoder angles (for the joint
    rates), the gravity estimate, the heading estimate, the leg odometry
    (:class:`lorm.leg_odometry.LegOdometry`) and the previous action. Call
    :meth:`reset` with the first readings of an episode, then :meth:`update` once per control step
    with that step's readings and command (the command held during the step that just ended), and
    :meth:`set_action` with the residual bias sent to the servos.

    With ``history`` = k > 0 (``LormConfig.sensor_history``) the observation also holds the 61
    numbers of each of the last k steps, newest first: the block of step t - j as it stood at the
    end of that step, once its action was set (so its ``prev_action`` is the action of step
    t - j itself). A new episode fills the history with its first observation.
    """

    def __init__(self, num: int = 1, dt: float = CONTROL_DT, history: int = 0):
        history = check_history(history)
        self.num, self.dt, self.history = num, dt, history
        self.past = np.zeros((num, history, ROBOT_OBS_DIM))  # newest first
        self.prev_q = np.zeros((num, NUM_JOINTS))
        self.q = np.zeros((num, NUM_JOINTS))
        self.qdot = np.zeros((num, NUM_JOINTS))
        self.gyro = np.zeros((num, 3))
        self.up = np.tile([0.0, 0.0, 1.0], (num, 1))
        self.heading = np.zeros(num)
        self.prev_action = np.zeros((num, NUM_CONTROLLED))
        from lorm.leg_odometry import LegOdometry

        self.odometry = LegOdometry(num, dt)

    STATE = ("prev_q", "q", "qdot", "gyro", "up", "heading", "prev_action", "past")

    def get_state(self) -> dict[str, np.ndarray]:
        out = {f"observer.{k}": getattr(self, k).copy() for k in self.STATE}
        out.update({f"odometry.{k}": getattr(self.odometry, k).copy() for k in self.odometry.STATE})
        return out

    def set_state(self, state: dict) -> None:
        for k in self.STATE:
            setattr(self, k, np.array(state[f"observer.{k}"], dtype=np.float64))
        for k in self.odometry.STATE:
            setattr(self.odometry, k, np.array(state[f"odometry.{k}"], dtype=np.float64))

    @staticmethod
    def _unit(v: np.ndarray) -> np.ndarray:
        n = np.linalg.norm(v, axis=-1, keepdims=True)
        return np.where(n > 1e-6, v / np.maximum(n, 1e-6), np.array([0.0, 0.0, 1.0]))

    def reset(self, ids, ticks, gyro_raw, accel_raw) -> None:
        """Start episodes ``ids`` from their first readings: no joint motion, no heading error,
        gravity along the measured specific force, no previous action."""
        ids = np.asarray(ids, dtype=np.int64)
        q = ticks_to_angle(ticks)
        self.q[ids] = q
        self.prev_q[ids] = q
        self.qdot[ids] = 0.0
        self.gyro[ids] = raw_to_gyro(gyro_raw)
        self.up[ids] = self._unit(raw_to_accel(accel_raw))
        self.heading[ids] = 0.0
        self.prev_action[ids] = 0.0
        self.odometry.reset(ids, q, self.up[ids])
        if self.history:
            self.past[ids] = self._current(ids)[:, None, :]

    def update(self, ticks, gyro_raw, accel_raw, command) -> None:
        """One control step of all N robots: (N, 20) ticks, (N, 3) gyro and accelerometer counts,
        (N, 3) command (v_x, v_y, ω_z) held during the step."""
        dt = self.dt
        if self.history:  # the step that just ended, as it stood, becomes the newest past block
            self.past = np.concatenate([self._current()[:, None, :], self.past[:, :-1]], axis=1)
        q = ticks_to_angle(ticks)
        self.prev_q, self.q = self.q, q
        self.qdot = (q - self.prev_q) / dt
        w = raw_to_gyro(gyro_raw)
        self.gyro = w
        # Complementary filter: the up vector turns with the body (du/dt = -ω × u in body axes),
        # pulled a little toward the accelerometer's direction each step.
        predicted = self.up - dt * np.cross(w, self.up)
        measured = self._unit(raw_to_accel(accel_raw))
        self.up = self._unit(
            (1.0 - GRAVITY_FILTER_GAIN) * predicted + GRAVITY_FILTER_GAIN * measured
        )
        yaw_rate = np.sum(w * self.up, axis=-1)  # the rate about the world's vertical
        command = np.asarray(command, dtype=np.float64)
        self.heading = wrap_angle(self.heading + (yaw_rate - command[:, 2]) * dt)
        self.odometry.update(q, self.up, w)

    def set_action(self, ids, action_body) -> None:
        """The residual bias sent this step, over action_scale, in the body frame (not mirrored)."""
        self.prev_action[np.asarray(ids)] = action_body

    def observation(self, ids=slice(None)) -> np.ndarray:
        """(n, 61 × (1 + history)) sensor observations: this step's in :data:`ROBOT_OBS_PARTS`
        order (body frame), then the history's blocks, newest first."""
        now = self._current(ids)
        if not self.history:
            return now
        return np.concatenate([now, self.past[ids].reshape(len(now), -1)], axis=1)

    def _current(self, ids=slice(None)) -> np.ndarray:
        """(n, 61) this step's sensor numbers in :data:`ROBOT_OBS_PARTS` order."""
        parts = {
            "joint_pos": self.q[ids], "joint_vel": self.qdot[ids], "gyro": self.gyro[ids],
            "gravity": self.up[ids], "heading": self.heading[ids, None],
            "velocity": self.odometry.velocity(ids), "prev_action": self.prev_action[ids],
        }  # fmt: skip
        n = len(parts["heading"])
        out = np.empty((n, ROBOT_OBS_DIM))
        for name, part in parts.items():
            out[:, ROBOT_OBS_LAYOUT[name]] = part
        return out


def actor_observation(
    sensors: np.ndarray,
    reference: np.ndarray,
    command: np.ndarray,
    mirrored: np.ndarray,
    command_mirror: np.ndarray,
) -> np.ndarray:
    """The actor's input: (n, 61 × (1 + history)) sensor parts, (n, 36) reference state and
    phase of the current phase (already mirrored by the reference table under state-action
    symmetry), (n, 3) command; rows with ``mirrored`` (phases 9-17 under state-action symmetry,
    Fig. 6) see the sensors and the command reflected. Returns (n, 100 + 61 × history) float32."""
    sensors = np.where(mirrored[:, None], mirror_robot_obs(sensors), sensors)
    command = np.where(mirrored[:, None], command * command_mirror, command)
    return np.concatenate([sensors, reference, command], axis=1).astype(np.float32)
