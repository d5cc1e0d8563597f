"""The residual action of paper Eq. 18: joint targets a = â + δa, numpy only.

The policy's 12 outputs in [-1, 1] bias the reference action â (20 joint targets [rad], one row
per phase) on the controlled joints (:data:`lorm.robot.constants.CONTROLLED_JOINTS`); the other 8
joints follow the reference. With state-action symmetry the policy acts in the mirrored frame at
phases 9-17, so its bias is mirrored back there. The targets are clipped to the servos' control
range. One rule, used by the environment (:meth:`lorm.envs.core.LormBatch.joint_targets`) and the
robot controller (:mod:`lorm.controller`).
"""

from __future__ import annotations

import numpy as np

from lorm.robot.constants import CONTROLLED_INDEX, HALF_PHASES
from lorm.symmetry import mirror_action


def residual_delta(
    actions: np.ndarray, phase: np.ndarray, action_scale: float, symmetric: bool
) -> np.ndarray:
    """(N, 12) policy outputs at (N,) phases -> (N, 12) biases δa [rad] of the controlled joints:
    clipped to [-1, 1], times ``action_scale`` [rad], mirrored at phases 9-17 if ``symmetric``."""
    delta = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0) * action_scale
    if symmetric:
        second = np.asarray(phase) >= HALF_PHASES
        delta = np.where(second[:, None], mirror_action(delta), delta)
    return delta


def apply_residual(
    reference_actions: np.ndarray, delta: np.ndarray, ctrl_low: np.ndarray, ctrl_high: np.ndarray
) -> np.ndarray:
    """(N, 20) reference actions [rad] plus (N, 12) biases on the controlled joints, clipped to
    the (20,) control range -> (N, 20) joint targets [rad], in the order of ``JOINT_NAMES``."""
    targets = np.array(reference_actions, dtype=np.float64)
    targets[:, CONTROLLED_INDEX] += delta
    return np.clip(targets, ctrl_low, ctrl_high)
