"""Left/right mirror maps (paper "Symmetrization of actions and states", Fig. 6; FACTS §1c).

Every map is ``mirrored = x[..., perm] * sign``, derived from the joint names in
:mod:`lorm.robot.constants`, and is its own inverse (mirror(mirror(x)) == x).

The 35-D state of paper Table 2 (see :data:`lorm.robot.state.STATE_LAYOUT`) has two mirrors:

``joints``
    The paper's: only the 20 joint angles are mirrored, "other dimensions remained unchanged".
``exact``
    The physical reflection y -> -y: the joint angles, and also the lateral components (base y,
    velocity y, centre-of-mass y), roll and yaw, and the angular velocities about x and z.
"""

from __future__ import annotations

import numpy as np

from lorm.robot.constants import (
    CONTROLLED_JOINTS,
    HALF_PHASES,
    JOINT_INDEX,
    JOINT_MIRROR_PERM,
    JOINT_MIRROR_SIGN,
    JOINT_NAMES,
    NUM_PHASES,
)
from lorm.robot.state import STATE_DIM, STATE_LAYOUT

MIRROR_MODES = ("joints", "exact")


def _controlled_mirror() -> tuple[np.ndarray, np.ndarray]:
    """Mirror of the 12-D action: the controlled joints are closed under left/right swaps."""
    names = list(CONTROLLED_JOINTS)
    perm = np.empty(len(names), dtype=np.int64)
    sign = np.empty(len(names))
    for i, name in enumerate(names):
        j = JOINT_INDEX[name]
        partner = JOINT_MIRROR_PERM[j]
        perm[i] = names.index(JOINT_NAMES[partner])
        sign[i] = JOINT_MIRROR_SIGN[j]
    return perm, sign


ACTION_MIRROR_PERM, ACTION_MIRROR_SIGN = _controlled_mirror()


def _state_mirror(mode: str) -> tuple[np.ndarray, np.ndarray]:
    perm = np.arange(STATE_DIM)
    sign = np.ones(STATE_DIM)
    joints = STATE_LAYOUT["joint_pos"]
    perm[joints] = joints.start + JOINT_MIRROR_PERM
    sign[joints] = JOINT_MIRROR_SIGN
    if mode == "exact":
        lay = STATE_LAYOUT
        for idx in (
            lay["base_pos"].start + 1,  # y
            lay["euler"].start + 0,  # roll
            lay["euler"].start + 2,  # yaw
            lay["lin_vel"].start + 1,  # v_y
            lay["ang_vel"].start + 0,  # omega_x
            lay["ang_vel"].start + 2,  # omega_z
            lay["com_pos"].start + 1,  # com y
        ):
            sign[idx] = -1.0
    elif mode != "joints":
        raise ValueError(f"unknown mirror mode {mode!r}; valid choices: {', '.join(MIRROR_MODES)}")
    return perm, sign


STATE_MIRRORS: dict[str, tuple[np.ndarray, np.ndarray]] = {
    m: _state_mirror(m) for m in MIRROR_MODES
}


def mirror_joints(q: np.ndarray) -> np.ndarray:
    """Mirror 20-D joint vectors (last axis), FACTS §1c."""
    return q[..., JOINT_MIRROR_PERM] * JOINT_MIRROR_SIGN


def mirror_action(a: np.ndarray) -> np.ndarray:
    """Mirror 12-D actions over the controlled joints (paper Table 3)."""
    return a[..., ACTION_MIRROR_PERM] * ACTION_MIRROR_SIGN


def mirror_state(s: np.ndarray, mode: str = "exact") -> np.ndarray:
    """Mirror 35-D states (last axis); ``mode`` is ``joints`` (the paper's) or ``exact``."""
    if mode not in STATE_MIRRORS:
        raise ValueError(f"unknown mirror mode {mode!r}; valid choices: {', '.join(MIRROR_MODES)}")
    perm, sign = STATE_MIRRORS[mode]
    return s[..., perm] * sign


# Mirror of the velocity command (v_x, v_y, ω_z) of task "command": y -> -y, so v_y and ω_z flip.
COMMAND_MIRROR_SIGN = np.array([1.0, -1.0, -1.0])


def mirror_command(c: np.ndarray) -> np.ndarray:
    """Mirror (..., 3) velocity commands (v_x [m/s], v_y [m/s], ω_z [rad/s])."""
    return c * COMMAND_MIRROR_SIGN


def mirror_free_joint(qpos7: np.ndarray, qvel6: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reflect a free joint's pose and velocity in the plane y = 0.

    Position (x, y, z) -> (x, -y, z); quaternion (w, x, y, z) -> (w, -x, y, -z); world linear
    velocity v_y -> -v_y; body angular velocity (wx, wy, wz) -> (-wx, wy, -wz).
    """
    p = qpos7 * np.array([1, -1, 1, 1, -1, 1, -1])
    v = qvel6 * np.array([1, -1, 1, -1, 1, -1])
    return p, v


def reference_observation_table(states: np.ndarray, symmetric: bool, mirror: str) -> np.ndarray:
    """(..., 18, 35) reference states -> (..., 18, 36) reference-state-and-phase part of the
    observation at each phase; with state-action symmetry, phases 9-17 are mirrored and fed as
    phase - 9 (Fig. 6)."""
    table = np.array(states, dtype=np.float64)
    phase_obs = np.broadcast_to(np.arange(NUM_PHASES, dtype=np.float64), table.shape[:-1]).copy()
    if symmetric:
        table[..., HALF_PHASES:, :] = mirror_state(table[..., HALF_PHASES:, :], mirror)
        phase_obs[..., HALF_PHASES:] -= HALF_PHASES
    return np.concatenate([table, phase_obs[..., None]], axis=-1)
