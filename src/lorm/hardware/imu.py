"""The CM-730's IMU registers against the torso axes (HARDWARE H3): the board-axis map between raw
counts in board channels X, Y, Z (as the registers hold them) and raw counts in torso axes (x
forward, y left, z up; what :mod:`lorm.sensors` and the controller take), and the torso's tilt
from the accelerometer.

A negated channel is mirrored about the centre count: ``1024 - raw`` (clipped to 0..1023).
"""

from __future__ import annotations

import numpy as np

from lorm.hardware.constants import ACCEL_BOARD_AXES, GYRO_BOARD_AXES, IMU_CENTRE, IMU_MAX

SENSORS = {"gyro": GYRO_BOARD_AXES, "accel": ACCEL_BOARD_AXES}


def _axes(sensor: str):
    try:
        return SENSORS[sensor]
    except KeyError:
        raise ValueError(f"sensor must be one of {', '.join(SENSORS)}; got {sensor!r}") from None


def board_from_torso(sensor: str, raw_torso) -> np.ndarray:
    """(3,) counts in torso axes -> (3,) counts of board channels X, Y, Z."""
    raw = np.asarray(raw_torso, dtype=np.int64)
    out = np.empty(3, dtype=np.int64)
    for i, (axis, sign) in enumerate(_axes(sensor)):
        out[i] = raw[axis] if sign > 0 else 2 * IMU_CENTRE - raw[axis]
    return np.clip(out, 0, IMU_MAX)


def torso_from_board(sensor: str, raw_board) -> np.ndarray:
    """(3,) counts of board channels X, Y, Z -> (3,) counts in torso axes."""
    raw = np.asarray(raw_board, dtype=np.int64)
    out = np.empty(3, dtype=np.int64)
    for i, (axis, sign) in enumerate(_axes(sensor)):
        out[axis] = raw[i] if sign > 0 else 2 * IMU_CENTRE - raw[i]
    return np.clip(out, 0, IMU_MAX)


def tilt_deg(accel_torso_raw) -> float:
    """The torso's tilt from upright [deg]: the angle between the measured specific force (which
    points up, along +z of an upright torso at rest) and the torso's z axis."""
    a = np.asarray(accel_torso_raw, dtype=np.float64) - IMU_CENTRE
    norm = float(np.linalg.norm(a))
    if norm == 0.0:
        return 0.0
    return float(np.degrees(np.arccos(np.clip(a[2] / norm, -1.0, 1.0))))
