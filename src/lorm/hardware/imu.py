"""The CM-730's IMU registers against the torso axes (HARDWARE H3): the board-axis map between raw
counts in board channels X, Y, Z (as the registers hold them) and raw counts in torso axes (x
forward, y left, z up; what :mod:`lorm.sensors` and the controller take), and the torso's tilt
from an up vector.

A negated channel is mirrored about the centre count: ``1024 - raw`` (clipped to 0..1023).
"""

from __future__ import annotations

from collections import deque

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


def tilt_deg(up) -> float:
    """The tilt from upright [deg] of an "up" vector in torso axes (an estimate of the world's
    vertical, e.g. lorm.sensors.RobotObserver's, or a specific force [m/s²]): its angle to the
    torso's z axis."""
    a = np.asarray(up, dtype=np.float64)
    norm = float(np.linalg.norm(a))
    if norm == 0.0:
        return 0.0
    return float(np.degrees(np.arccos(np.clip(a[2] / norm, -1.0, 1.0))))


class TiltEstimate:
    """The torso's tilt [deg] for the safety stop, from each step's gyro and accelerometer counts
    (torso axes): the larger of two estimates of the world's up vector.

    | estimate | follows | weakness |
    |---|---|---|
    | the sensor model's complementary filter (``lorm.sensors.RobotObserver``: the gyro's rotation, pulled toward the accelerometer's direction each step) | the true tilt, without drift | a fall is an accelerated motion: the accelerometer then reads less tilt and holds the estimate back (a push over lags 3-4 steps) |
    | that filter's up vector of ``horizon`` steps ago, turned by the gyro alone since | a fall at once | drifts with the gyro's bias, at most ``horizon`` × bias × dt (8 × 0.1 rad/s × 32 ms = 1.5°) |
    """

    def __init__(self, dt: float, horizon: int = 8):
        from lorm.sensors import RobotObserver

        self.dt, self.horizon = dt, horizon
        self.filter = RobotObserver(1, dt)
        self.history: deque = deque(maxlen=horizon)  # (filter up before the step, gyro [rad/s])
        self.started = False

    def update(self, ticks, gyro_raw, accel_raw) -> float:
        """One step's readings -> the tilt [deg]."""
        from lorm.sensors import raw_to_gyro

        ticks, gyro, accel = (np.asarray(x)[None] for x in (ticks, gyro_raw, accel_raw))
        if not self.started:
            self.filter.reset([0], ticks, gyro, accel)
            self.started = True
        else:
            self.history.append((self.filter.up[0].copy(), raw_to_gyro(gyro[0])))
            self.filter.update(ticks, gyro, accel, np.zeros((1, 3)))
        tilt = tilt_deg(self.filter.up[0])
        if self.history:
            up = self.history[0][0]
            for _, w in self.history:
                up = up - self.dt * np.cross(w, up)
            tilt = max(tilt, tilt_deg(up))
        return tilt
