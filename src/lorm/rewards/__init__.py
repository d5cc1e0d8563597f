"""Reward of LORM (paper Eq. 19-27), as named terms and their weighted sum, vectorised over a batch.

    R   = w_I R_I + w_T R_T                                         Eq. 19a (w_I + w_T = 1, Eq. 19b)
    R_I = w_t r_joints + w_c r_com + w_o r_euler                    Eq. 24 (0.6, 0.3, 0.1)
    r_joints = exp(-sum_i w_i (q^_i - q_i)^2)                       Eq. 25, 12 controlled joints [rad]
    r_com    = exp(-sum_j (c^_j - c_j)^2)                           Eq. 26, centre of mass [m]
    r_euler  = exp(-sum_k (o^_k - o_k)^2)                           Eq. 27, roll/pitch/yaw [rad]
    R_T = r_velocity + heading_penalty                              Eq. 23
    r_velocity = 50 min(dx, L_max)              task "fast"         Eq. 20, dx [m] per control step
    r_velocity = exp(-1e5 (dx - v_t dt)^2)      task "track"        Eq. 21
    heading_penalty = -1 if |yaw| > 20 deg else 0                   Eq. 22 (the paper's y-up "pitch")
    r_velocity = w_x r_vx                                        task "command" (ours, Eq. 21's form
                 r_vx = exp(-vx_scale (dx - v_x dt)^2) ("gauss")  or, with a constant slope like
                 r_vx = max(b, 1 - |dx - v_x dt| / (max(f |v_x|, m) dt)) ("tent", Eq. 20's slope;
                 dx optionally the cycle-mean forward speed × dt)
                 + w_y exp(-((vy - v_y) / s_y)^2)                per axis; dx the forward step in the
                 + w_z exp(-((wz - w_z) / s_z)^2)                heading frame, vy and wz averaged
                                                                 over the last gait cycle); yaw of
                                                                 Eq. 22 from the commanded heading

The state vectors compared are the 35-D states of lorm.robot.state (positions relative to the robot),
at the same phase of the reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lorm.robot.constants import CONTROL_DT, CONTROLLED_INDEX, CONTROLLED_JOINTS
from lorm.robot.state import STATE_LAYOUT, wrap_angle

_JOINTS = STATE_LAYOUT["joint_pos"]
_COM = STATE_LAYOUT["com_pos"]
_EULER = STATE_LAYOUT["euler"]


_IS_SHOULDER = np.array([name.startswith("Shoulder") for name in CONTROLLED_JOINTS])


def joint_weights(shoulder: float, leg: float) -> np.ndarray:
    """w_it of Eq. 25 over the controlled joints: shoulders ``shoulder``, the other ten ``leg``."""
    return np.where(_IS_SHOULDER, float(shoulder), float(leg))


def _row_sum(x: np.ndarray) -> np.ndarray:
    """Sum over axis 1 in a fixed order. np.sum's SIMD pairwise sum depends on the memory
    alignment of the array, so a batch row and a single env could differ in the last bit."""
    out = x[:, 0].copy()
    for j in range(1, x.shape[1]):
        out += x[:, j]
    return out


def imitation_terms(state: np.ndarray, ref_state: np.ndarray, shoulder_w: float, leg_w: float):
    """(r_joints, r_com, r_euler) of Eq. 25-27 for (N, 35) states against (N, 35) references."""
    q = state[:, _JOINTS][:, CONTROLLED_INDEX]
    q_ref = ref_state[:, _JOINTS][:, CONTROLLED_INDEX]
    r_joints = np.exp(-_row_sum(joint_weights(shoulder_w, leg_w) * (q_ref - q) ** 2))
    r_com = np.exp(-_row_sum((ref_state[:, _COM] - state[:, _COM]) ** 2))
    d_euler = ref_state[:, _EULER] - state[:, _EULER]
    d_euler = wrap_angle(d_euler)  # angles differ by the short way round
    r_euler = np.exp(-_row_sum(d_euler**2))
    return r_joints, r_com, r_euler


def fast_velocity_reward(forward_step: np.ndarray, l_max: float) -> np.ndarray:
    """Eq. 20: 50 min(dx, L_max)."""
    return 50.0 * np.minimum(forward_step, l_max)


def track_velocity_reward(forward_step: np.ndarray, target_speed: float) -> np.ndarray:
    """Eq. 21: exp(-1e5 (dx - x_t)^2) with x_t = v_t × 32 ms (Eq. 21b)."""
    return np.exp(-1e5 * (forward_step - target_speed * CONTROL_DT) ** 2)


def heading_penalty(yaw: np.ndarray, band_deg: float, magnitude: float = 1.0) -> np.ndarray:
    """Eq. 22: -1 when the heading leaves +-band_deg, else 0."""
    return np.where(np.abs(yaw) > np.radians(band_deg), -magnitude, 0.0)


def command_velocity_terms(
    forward_step: np.ndarray, vy: np.ndarray, wz: np.ndarray, command: np.ndarray, cfg
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Task "command": (r_vx, r_vy, r_wz) for the forward step dx [m] in the heading frame (or, with
    ``vx_window="cycle"``, the cycle-mean forward speed × dt), the cycle-averaged sideways speed vy
    [m/s] and turn rate wz [rad/s], against (N, 3) commands."""
    if cfg.vx_kernel == "tent":  # Eq. 20's constant slope, peaked at the command
        width = np.maximum(cfg.vx_tent_frac * np.abs(command[:, 0]), cfg.vx_tent_min) * CONTROL_DT
        r_vx = np.maximum(
            cfg.vx_tent_floor, 1.0 - np.abs(forward_step - command[:, 0] * CONTROL_DT) / width
        )
    else:  # Eq. 21's form
        r_vx = np.exp(-cfg.vx_scale * (forward_step - command[:, 0] * CONTROL_DT) ** 2)
    r_vy = np.exp(-(((vy - command[:, 1]) / cfg.vy_sigma) ** 2))
    r_wz = np.exp(-(((wz - command[:, 2]) / cfg.wz_sigma) ** 2))
    return r_vx, r_vy, r_wz


@dataclass
class RewardTerms:
    """Every term of one step, (N,) arrays; ``total`` is their weighted sum (Eq. 19)."""

    r_joints: np.ndarray
    r_com: np.ndarray
    r_euler: np.ndarray
    imitation: np.ndarray
    r_velocity: np.ndarray
    heading_penalty: np.ndarray
    task: np.ndarray
    total: np.ndarray

    def as_dict(self) -> dict[str, np.ndarray]:
        return {f"reward_{k}": v for k, v in self.__dict__.items()}


def velocity_reward_max(config) -> float:
    """The largest velocity reward one step can earn: Eq. 20's 50 L_max (``fast``), Eq. 21's 1
    (``track``), the sum of the command's three term weights (``command``)."""
    if config.task == "fast":
        return 50.0 * config.l_max
    if config.task == "track":
        return 1.0
    c = config.command
    return c.vx_weight + c.vy_weight + c.wz_weight


def compute_rewards(
    state, ref_state, forward_step, config, velocity=None, recovering=None
) -> RewardTerms:
    """All reward terms for (N, 35) states reached after a step, their references at the new phase,
    and the forward displacement dx (N,) [m] of the step. Task "command" passes ``velocity``, the
    weighted sum of :func:`command_velocity_terms` (its yaw in ``state`` is from the commanded
    heading). Where the (N,) bool ``recovering`` is set (a push's recovery window,
    ``PushConfig.recovery_steps``) the total counts R_I as 1 and, with ``recovery="all"``, the
    velocity reward as :func:`velocity_reward_max`; the terms returned stay the measured ones."""
    w = config.rewards
    r_joints, r_com, r_euler = imitation_terms(state, ref_state, w.shoulder_joint, w.leg_joint)
    imitation = w.joints * r_joints + w.com * r_com + w.euler * r_euler
    if config.task == "fast":
        r_velocity = fast_velocity_reward(forward_step, config.l_max)
    elif config.task == "track":
        r_velocity = track_velocity_reward(forward_step, config.target_speed)
    else:
        r_velocity = velocity
    penalty = heading_penalty(
        state[:, _EULER.start + 2], config.heading_penalty_deg, w.heading_penalty
    )
    task = r_velocity + penalty
    if recovering is None:
        total = w.imitation * imitation + w.task * task
    else:
        paid_imitation = np.where(recovering, 1.0, imitation)
        paid_task = task
        if config.pushes.recovery == "all":
            paid_task = np.where(recovering, velocity_reward_max(config) + penalty, task)
        total = w.imitation * paid_imitation + w.task * paid_task
    return RewardTerms(r_joints, r_com, r_euler, imitation, r_velocity, penalty, task, total)
