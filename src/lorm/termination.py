"""When an episode ends (paper Eq. 28): the one rule of the env and of the reference recorder.

An episode terminates when the centre of mass comes within ``com_height_limit`` of the ground
(H_limit), when roll or pitch exceeds ``tilt_limit_deg``, when the heading leaves
±``heading_limit_deg`` (the env only; the open-loop reference has no heading to keep), or when the
simulation diverged. Where several hold, the cause reported is the last of heading, tilt,
com_height, diverged.
"""

from __future__ import annotations

import numpy as np

TERMINATION_CAUSES = ("none", "com_height", "tilt", "heading", "diverged")
COM_HEIGHT_LIMIT = 0.12  # [m] H_limit of Eq. 28, centre of mass above the ground
TILT_LIMIT_DEG = 45.0  # [deg] Eq. 28 roll and pitch limit


def termination_causes(
    com_height: np.ndarray,
    euler: np.ndarray,
    diverged: np.ndarray,
    com_height_limit: float = COM_HEIGHT_LIMIT,
    tilt_limit_deg: float = TILT_LIMIT_DEG,
    heading_limit_deg: float | None = None,
) -> np.ndarray:
    """Index into :data:`TERMINATION_CAUSES` per simulation (0: going on), for the centre of
    mass height above the ground (N,) [m], roll/pitch/yaw (N, 3) [rad] and a diverged flag (N,)."""
    cause = np.zeros(len(com_height), dtype=np.int64)
    if heading_limit_deg is not None:
        cause[np.abs(euler[:, 2]) > np.radians(heading_limit_deg)] = TERMINATION_CAUSES.index(
            "heading"
        )
    tilt = np.abs(euler[:, :2]).max(axis=1) > np.radians(tilt_limit_deg)
    cause[tilt] = TERMINATION_CAUSES.index("tilt")
    cause[com_height < com_height_limit] = TERMINATION_CAUSES.index("com_height")
    cause[diverged] = TERMINATION_CAUSES.index("diverged")
    return cause
