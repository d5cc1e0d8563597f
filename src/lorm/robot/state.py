"""The 35-D robot state of paper Table 2, computed from simulation arrays (vectorised over a batch).

========  ====  ============================================================================  ======
part      dim   meaning                                                                       unit
========  ====  ============================================================================  ======
base_pos  3     torso origin minus the midpoint of the two ankle points, x/y in the heading   m
                frame (x along the torso's yaw), z = torso height above the ground under it
euler     3     torso roll, pitch, yaw (z-y-x); yaw relative to the walking direction +x      rad
lin_vel   3     torso linear velocity in the heading frame (x forward, y left, z up)          m/s
ang_vel   3     torso angular velocity in torso axes (what the gyro measures)                 rad/s
com_pos   3     whole-body centre of mass minus the torso origin, in the heading frame        m
joint_pos 20    servo angles in the canonical joint order                                     rad
========  ====  ============================================================================  ======

Positions are relative to the robot itself, so that they mean the same in every gait cycle and in
the reference and the environment alike, however far the robot has walked.

The parts and their order come from one table, :data:`STATE_PARTS` (part, dim), from which
:data:`STATE_LAYOUT` (part -> slice) and :data:`STATE_DIM` are built; :func:`robot_state` fills the
parts through it, and a test checks that the table above agrees with it.
"""

from __future__ import annotations

import numpy as np

from lorm.robot.constants import NUM_JOINTS

# The 35-D state of paper Table 2, in order: (part, dim). The table in the module docstring.
STATE_PARTS: tuple[tuple[str, int], ...] = (
    ("base_pos", 3),
    ("euler", 3),
    ("lin_vel", 3),
    ("ang_vel", 3),
    ("com_pos", 3),
    ("joint_pos", NUM_JOINTS),
)


def _layout(parts: tuple[tuple[str, int], ...]) -> dict[str, slice]:
    layout, start = {}, 0
    for name, dim in parts:
        layout[name] = slice(start, start + dim)
        start += dim
    return layout


# Layout of the 35-D state: part -> slice.
STATE_LAYOUT: dict[str, slice] = _layout(STATE_PARTS)
STATE_DIM = sum(dim for _, dim in STATE_PARTS)


def quat_to_euler(quat: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (w, x, y, z) -> (..., 3) roll, pitch, yaw in rad (z-y-x convention)."""
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def wrap_angle(angle_rad: np.ndarray | float) -> np.ndarray:
    """Wrap angles (rad) to [-pi, pi)."""
    return (np.asarray(angle_rad, dtype=np.float64) + np.pi) % (2.0 * np.pi) - np.pi


def to_heading_frame(vec: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Rotate world (..., 3) vectors by -yaw about z, given c = cos(yaw) and s = sin(yaw)."""
    out = np.empty_like(vec)
    out[..., 0] = c * vec[..., 0] + s * vec[..., 1]
    out[..., 1] = -s * vec[..., 0] + c * vec[..., 1]
    out[..., 2] = vec[..., 2]
    return out


def robot_state(
    qpos: np.ndarray,
    qvel: np.ndarray,
    joint_qpos: np.ndarray,
    ankle_pos: np.ndarray,
    com: np.ndarray,
    ground_height: np.ndarray,
) -> np.ndarray:
    """Build (N, 35) states.

    Args:
        qpos, qvel: (N, nq), (N, nv) MuJoCo state; the free joint comes first.
        joint_qpos: (20,) qpos addresses of the joints in canonical order.
        ankle_pos: (N, 2, 3) world positions of the two ankle points (foot body origins).
        com: (N, 3) world whole-body centre of mass.
        ground_height: (N,) terrain height under the torso [m].
    """
    base = qpos[:, 0:3]
    euler = quat_to_euler(qpos[:, 3:7])
    # The three vectors expressed in the heading frame, rotated together: (N, 3 vectors, 3).
    world = np.stack([base - ankle_pos.mean(axis=1), qvel[:, 0:3], com - base], axis=1)
    c, s = np.cos(euler[:, 2])[:, None], np.sin(euler[:, 2])[:, None]
    heading = to_heading_frame(world, c, s)
    heading[:, 0, 2] = base[:, 2] - ground_height
    parts = {
        "base_pos": heading[:, 0],
        "euler": euler,
        "lin_vel": heading[:, 1],
        "ang_vel": qvel[:, 3:6],  # free-joint angular velocity is expressed in the body frame
        "com_pos": heading[:, 2],
        "joint_pos": qpos[:, joint_qpos],
    }
    out = np.empty((qpos.shape[0], STATE_DIM), dtype=np.result_type(*parts.values()))
    for name, part in parts.items():
        out[:, STATE_LAYOUT[name]] = part
    return out
