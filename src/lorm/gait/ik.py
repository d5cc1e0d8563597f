"""Closed-form leg inverse kinematics of the Darwin-OP walking engine (FACTS §4c), pure numpy.

Frames and units (FACTS §0, §4b, §4c):

- Positions are in metres, relative to the leg's *hip point* (where the hip yaw, roll and pitch axes
  intersect), in torso axes T: x forward, y left, z up. Angles are in radians.
- The engine's foot target is ``(x, y, z, roll, pitch, yaw)`` where ``z`` is a *leg-shortening*
  coordinate: the sole point sits at ``(x, y, z - LEG_LENGTH)`` from the hip point, so ``z = 0`` is
  the fully stretched leg and ``z = 0.020`` raises the foot 20 mm toward the hip.
- The foot (sole) frame orientation is ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``; the ankle point is
  ``ANKLE_LENGTH`` above the sole point along the foot's own z axis.
- IK angles, in the order (hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll), are
  right-handed rotations about T's +z, +x, +y, +y, +y, +x (at the zero pose), so knee flexion is
  positive and a flat foot under a bent leg has hip pitch + knee + ankle pitch = 0.
- Servo angle = dir × IK angle with the per-side signs of FACTS §4b (``ik_to_servo``).
"""

from __future__ import annotations

import math

import numpy as np

from lorm.robot.constants import (
    ANKLE_LENGTH,
    CALF_LENGTH,
    LEG_LENGTH,
    LEG_SERVO_DIR_L,
    LEG_SERVO_DIR_R,
    THIGH_LENGTH,
)

_REACH_TOLERANCE = 1e-9  # m; a target this far beyond full stretch is treated as full stretch


def rot_x(angle: float) -> np.ndarray:
    """Right-handed rotation matrix about +x by ``angle`` (rad)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> np.ndarray:
    """Right-handed rotation matrix about +y by ``angle`` (rad)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> np.ndarray:
    """Right-handed rotation matrix about +z by ``angle`` (rad)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def foot_rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Foot frame orientation in T: ``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (ROBOTIS convention)."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def leg_ik(x: float, y: float, z: float, roll: float, pitch: float, yaw: float) -> np.ndarray:
    """IK angles (rad) that put the sole at an engine foot target (FACTS §4c).

    Args:
        x, y: sole point offset from the hip point (m), torso axes (x forward, y left).
        z: leg shortening (m): the sole point is at ``(x, y, z - LEG_LENGTH)`` from the hip point,
            LEG_LENGTH = 0.2195 m (FACTS §4b, §4c); z = 0 is the fully stretched leg.
        roll, pitch, yaw: foot frame orientation, ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (rad).

    Returns:
        ``np.ndarray(6)``: hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll (rad),
        right-handed about T's +z, +x, +y, +y, +y, +x; knee >= 0 (flexion positive).

    Steps (FACTS §4c): ankle point = sole + ANKLE_LENGTH along the foot z axis; the hip–ankle
    distance d gives the knee by the law of cosines, ``cos(knee) = (d² − L1² − L2²) / (2 L1 L2)``;
    the hip point seen from the foot frame gives the ankle roll; removing it leaves
    ``Rz(yaw) Rx(roll) Ry(total pitch)``, from which hip yaw and hip roll are read; hip pitch solves
    the planar two-link problem and ankle pitch = total pitch − hip pitch − knee.

    Raises:
        ValueError: if the ankle point is farther from the hip point than THIGH_LENGTH + CALF_LENGTH
            (0.186 m), or coincides with it. ROBOTIS keeps the previous angles instead.
    """
    rotation = foot_rotation(roll, pitch, yaw)
    sole = np.array([x, y, z - LEG_LENGTH])
    ankle = sole + ANKLE_LENGTH * rotation[:, 2]
    knee = _knee_angle(ankle, (x, y, z, roll, pitch, yaw))

    # Ankle roll: the hip seen from the foot frame lies in the foot's roll plane (y-z) at angle
    # ankle_roll from the foot's z axis (hip above the ankle).
    hip_in_foot = rotation.T @ (-ankle)
    ankle_roll = math.atan2(hip_in_foot[1], hip_in_foot[2])

    # Orientation of the ankle-pitch frame: Rz(hip yaw) Rx(hip roll) Ry(hip pitch + knee + ankle).
    leg = rotation @ rot_x(-ankle_roll)
    hip_yaw = math.atan2(-leg[0, 1], leg[1, 1])
    hip_roll = math.atan2(leg[2, 1], -math.sin(hip_yaw) * leg[0, 1] + math.cos(hip_yaw) * leg[1, 1])
    hip_frame = rot_z(hip_yaw) @ rot_x(hip_roll)
    pitch_only = hip_frame.T @ leg
    total_pitch = math.atan2(pitch_only[0, 2], pitch_only[0, 0])

    # Hip pitch: the ankle, seen from the hip's pitch plane, is at angle phi from straight down;
    # the thigh leads it by the two-link interior angle alpha.
    ankle_in_hip = hip_frame.T @ ankle
    phi = math.atan2(-ankle_in_hip[0], -ankle_in_hip[2])
    alpha = math.atan2(CALF_LENGTH * math.sin(knee), THIGH_LENGTH + CALF_LENGTH * math.cos(knee))
    hip_pitch = phi - alpha
    ankle_pitch = total_pitch - hip_pitch - knee
    angles = [hip_yaw, hip_roll, _wrap(hip_pitch), knee, _wrap(ankle_pitch), ankle_roll]
    return np.array(angles) + 0.0  # + 0.0 turns −0.0 into 0.0


def _knee_angle(ankle: np.ndarray, target: tuple[float, ...]) -> float:
    """Knee flexion (rad) from the hip–ankle distance, or ValueError when out of reach."""
    reach = THIGH_LENGTH + CALF_LENGTH
    distance = float(np.linalg.norm(ankle))
    if distance > reach + _REACH_TOLERANCE or distance < 1e-6:
        shown = ", ".join(f"{v:.4f}" for v in target)
        raise ValueError(
            f"leg_ik: foot target (x, y, z, roll, pitch, yaw) = ({shown}) is unreachable: the ankle "
            f"point is {distance:.4f} m from the hip point, the reach is (0, {reach:.3f}] m"
        )
    cos_knee = (distance**2 - THIGH_LENGTH**2 - CALF_LENGTH**2) / (2 * THIGH_LENGTH * CALF_LENGTH)
    return math.acos(min(1.0, max(-1.0, cos_knee)))


def _wrap(angle: float) -> float:
    """Angle wrapped to (−π, π]."""
    return math.atan2(math.sin(angle), math.cos(angle))


def leg_fk(angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics of the leg chain used by ``leg_ik`` (FACTS §0, §1a, §4c).

    Chain from the hip point: hip yaw (+z), hip roll (+x), hip pitch (+y) all at the hip point;
    knee (+y) THIGH_LENGTH (0.093 m) below; ankle pitch (+y) and ankle roll (+x) at the ankle point
    CALF_LENGTH (0.093 m) further; sole point ANKLE_LENGTH (0.0335 m) below the ankle point.

    Args:
        angles: IK angles (hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll), rad.

    Returns:
        ``(sole_position, rotation)``: the sole point relative to the hip point in metres, torso
        axes (true Cartesian coordinates, so a ``leg_ik(x, y, z, ...)`` solution gives
        ``(x, y, z - LEG_LENGTH)``), and the foot frame's 3×3 rotation matrix in T.
    """
    hip_yaw, hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll = (float(a) for a in angles)
    down = np.array([0.0, 0.0, -1.0])
    hip_frame = rot_z(hip_yaw) @ rot_x(hip_roll)
    thigh = hip_frame @ rot_y(hip_pitch)
    shank = thigh @ rot_y(knee)
    foot = shank @ rot_y(ankle_pitch) @ rot_x(ankle_roll)
    sole = (
        THIGH_LENGTH * (thigh @ down) + CALF_LENGTH * (shank @ down) + ANKLE_LENGTH * (foot @ down)
    )
    return sole, foot


def _servo_dir(side: str) -> np.ndarray:
    if side == "R":
        return LEG_SERVO_DIR_R
    if side == "L":
        return LEG_SERVO_DIR_L
    raise ValueError(f"side must be 'R' or 'L', got {side!r}")


def ik_to_servo(ik_angles: np.ndarray, side: str) -> np.ndarray:
    """Servo angles (rad) of one leg from its IK angles: servo = dir × IK (FACTS §4b).

    dir (R / L): hip yaw −1/−1, hip roll −1/−1, hip pitch +1/−1, knee +1/−1, ankle pitch −1/+1,
    ankle roll +1/+1. Output order: LEG_JOINTS_R or LEG_JOINTS_L (PelvY, Pelv, LegUpper, LegLower,
    Ankle, Foot). No offsets are added here (the engine adds the hip-pitch offset and pelvis pulses).
    """
    return _servo_dir(side) * np.asarray(ik_angles, dtype=float)


def servo_to_ik(servo_angles: np.ndarray, side: str) -> np.ndarray:
    """Inverse of ``ik_to_servo`` (dir is ±1, so IK = dir × servo)."""
    return _servo_dir(side) * np.asarray(servo_angles, dtype=float)
