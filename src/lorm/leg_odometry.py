"""Leg odometry: the torso's horizontal velocity from the encoders, the gyro and the gravity estimate.

What a Darwin-OP can know of its own speed. The foot on the ground does not move; seen from the
torso it moves backward as fast as the torso moves forward. So, each 32 ms control step:

1. forward kinematics of both legs from the 20 encoder angles (the chain PelvY, Pelv, LegUpper,
   LegLower, Ankle, Foot of :data:`lorm.robot.model.LEFT_LINKS`, the right leg its mirror image:
   FACTS §1a offsets and axes; each body frame is axis-aligned with the torso at the zero pose,
   so a joint turns its body about its axis and the next joint point sits at the link's offset)
   gives each sole point (:data:`SOLE_POINT` below the ankle) in torso axes;
2. the stance foot is the lower of the two in the level frame (z along the gravity estimate "up"
   of :class:`lorm.sensors.RobotObserver`, x the torso's x made horizontal);
3. a foot fixed on the ground, at p in torso axes, gives the torso's velocity in torso axes
   v = -dp/dt - ω × p (ω the gyro, torso axes), dp taken between this step and the last for
   that same foot; v is then expressed in the level frame and its horizontal part kept. The
   rotation comes from the gyro, not from differences of the gravity estimate (which is noisy
   from step to step: on a walk's raw readings that form read 30-40 % larger errors). At a step
   where the lower foot changes the new stance foot was still landing (moving) during the step,
   so that step repeats the last step's v (with the shipped paper-state walk at 0.3 m/s these
   one-in-nine steps read the foot moving at 0.42 m/s on average, and biased the estimate by
   -0.05 m/s);
4. the estimate is the mean of the last :data:`NUM_PHASES` steps' v (one reference cycle,
   0.576 s; fewer at an episode's start), the same window as the true cycle-mean velocity the
   critic and the rewards read (:mod:`lorm.envs.core`).

Its errors are those of a real robot's: a sliding or rolling stance foot, the lag of the gravity
estimate, encoder quantization and offsets, the latency of the readings. The evaluation reports
them against the true velocity (``bench/evaluate_walk.py``). Numpy only, like :mod:`lorm.sensors`
(the link table is read from :mod:`lorm.robot.model`, which also builds the MJCF).
"""

from __future__ import annotations

import functools

import numpy as np

from lorm.robot.constants import ANKLE_LENGTH, JOINT_INDEX, NUM_PHASES

LEG_CHAIN = ("PelvY", "Pelv", "LegUpper", "LegLower", "Ankle", "Foot")  # torso -> foot
SOLE_POINT = np.array([0.0, 0.0, -ANKLE_LENGTH])  # [m] in the foot's frame, below the ankle


@functools.cache  # the link table is read once, on the first call
def _chains() -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """side -> (joint indices (6,), offsets (6, 3), unit axes (6, 3)) of that leg."""
    from lorm.robot.model import LEFT_LINKS

    links = {lk.name: lk for lk in LEFT_LINKS}
    out = {}
    for side, flip in (("L", 1.0), ("R", -1.0)):  # the right leg: y -> -y (model._mirror_link)
        mirror = np.array([1.0, flip, 1.0])
        idx = np.array([JOINT_INDEX[n + side] for n in LEG_CHAIN])
        offsets = np.array([links[n + "L"].offset for n in LEG_CHAIN], dtype=float) * mirror
        axes = np.array([links[n + "L"].axis for n in LEG_CHAIN], dtype=float) * mirror
        out[side] = (idx, offsets, axes / np.linalg.norm(axes, axis=1, keepdims=True))
    return out


def _rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations by ``angle`` (N,) about the unit ``axis`` (3,) (Rodrigues)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def foot_frames(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 20) joint angles [rad] -> the feet's (N, 2, 3) positions (their ankle points) and
    (N, 2, 3, 3) orientations in torso axes, (right, left)."""
    chains = _chains()
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    n = len(q)
    out, rots = np.empty((n, 2, 3)), np.empty((n, 2, 3, 3))
    for k, side in enumerate(("R", "L")):
        idx, offsets, axes = chains[side]
        rot = np.tile(np.eye(3), (n, 1, 1))
        pos = np.zeros((n, 3))
        for j in range(len(idx)):
            pos = pos + rot @ offsets[j]
            rot = rot @ _rotation(axes[j], q[:, idx[j]])
        out[:, k], rots[:, k] = pos, rot
    return out, rots


def sole_points(q: np.ndarray) -> np.ndarray:
    """(N, 20) joint angles [rad] -> (N, 2, 3) sole points [m] in torso axes, (right, left)."""
    pos, rot = foot_frames(q)
    return pos + rot @ SOLE_POINT


def level_frame(up: np.ndarray) -> np.ndarray:
    """(N, 3) unit "up" in torso axes -> (N, 3, 3) rows x_l, y_l, z_l: the level frame's axes in
    torso axes (z_l = up, x_l the torso's x made horizontal), so ``frame @ p`` is p in it."""
    up = np.asarray(up, dtype=np.float64)
    x = np.array([1.0, 0.0, 0.0]) - up[:, :1] * up
    x = x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-9)
    return np.stack([x, np.cross(up, x), up], axis=1)


class LegOdometry:
    """The cycle-mean horizontal velocity (v_x, v_y) [m/s] of N robots in their level frames."""

    STATE = ("feet", "stance", "last", "history", "count")  # feet: sole points, torso axes

    def __init__(self, num: int, dt: float):
        self.dt = dt
        self.feet = np.zeros((num, 2, 3))  # last step's sole points in torso axes
        self.stance = np.zeros(num)  # last step's lower sole (0 right, 1 left)
        self.last = np.zeros((num, 2))  # last step's velocity
        self.history = np.zeros((num, NUM_PHASES, 2))  # per-step velocities, ring buffer
        self.count = np.zeros(num)  # steps since the episode started

    def reset(self, ids, q: np.ndarray, up: np.ndarray) -> None:
        self.feet[ids] = sole_points(q)
        self.stance[ids] = self._lower(self.feet[ids], level_frame(up))
        self.last[ids] = 0.0
        self.history[ids] = 0.0
        self.count[ids] = 0.0

    @staticmethod
    def _lower(feet: np.ndarray, frame: np.ndarray) -> np.ndarray:
        """(N,) index of the lower sole (0 right, 1 left) in the level ``frame``."""
        return np.argmin(np.einsum("nj,nkj->nk", frame[:, 2], feet), axis=1)

    def update(self, q: np.ndarray, up: np.ndarray, gyro: np.ndarray) -> None:
        """One control step of all N robots: (N, 20) encoder angles [rad], (N, 3) gravity
        estimate (unit, torso axes), (N, 3) gyro [rad/s] (torso axes)."""
        feet = sole_points(q)
        frame = level_frame(up)
        rows = np.arange(len(feet))
        stance = self._lower(feet, frame)
        p, p_prev = feet[rows, stance], self.feet[rows, stance]
        v_torso = -(p - p_prev) / self.dt - np.cross(gyro, p)
        v = np.einsum("nij,nj->ni", frame, v_torso)[:, :2]
        v = np.where((stance != self.stance)[:, None], self.last, v)
        self.stance, self.last = stance.astype(np.float64), v
        slot = (self.count % NUM_PHASES).astype(np.int64)
        self.history[rows, slot] = v
        self.count = self.count + 1.0
        self.feet = feet

    def velocity(self, ids=slice(None)) -> np.ndarray:
        """(n, 2) mean of the last min(steps, NUM_PHASES) per-step velocities (0 before any)."""
        n = np.clip(self.count[ids], 1.0, NUM_PHASES)[:, None]
        return self.history[ids].sum(axis=1) / n
