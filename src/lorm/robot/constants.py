"""Every name and physical constant of the simulated Darwin-OP, in one place.

Sources are ``docs/FACTS.md`` (cited by section, e.g. "FACTS §1a") and ``docs/PAPER.md``, the paper
(cited by table or equation). Sizes of observations and actions elsewhere are derived from these
tuples, never typed in.

Conventions: torso frame T is x forward, y left, z up (FACTS §0). Joint angles are servo angles in
radians with the real robot's zero and positive direction (FACTS §0, §1a).
"""

from __future__ import annotations

import math

import numpy as np

# --- Joints (FACTS §1a), in the canonical order of the servo IDs 1..20 -----------------------------
JOINT_NAMES: tuple[str, ...] = (
    "ShoulderR", "ShoulderL", "ArmUpperR", "ArmUpperL", "ArmLowerR", "ArmLowerL",
    "PelvYR", "PelvYL", "PelvR", "PelvL", "LegUpperR", "LegUpperL",
    "LegLowerR", "LegLowerL", "AnkleR", "AnkleL", "FootR", "FootL",
    "Neck", "Head",
)  # fmt: skip
NUM_JOINTS = len(JOINT_NAMES)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}

# Right/left pairs, each (right name, left name). Neck and Head are on the centre line.
LEFT_RIGHT_PAIRS: tuple[tuple[str, str], ...] = tuple(
    (JOINT_NAMES[i], JOINT_NAMES[i + 1]) for i in range(0, 18, 2)
)
CENTRE_JOINTS: tuple[str, ...] = ("Neck", "Head")

# Joints the policy biases (paper Table 3; its "Root" joints are the ankle-roll servos FootR/L).
CONTROLLED_JOINTS: tuple[str, ...] = (
    "ShoulderR", "ShoulderL", "PelvR", "PelvL", "LegUpperR", "LegUpperL",
    "LegLowerR", "LegLowerL", "AnkleR", "AnkleL", "FootR", "FootL",
)  # fmt: skip
CONTROLLED_INDEX = np.array([JOINT_INDEX[n] for n in CONTROLLED_JOINTS], dtype=np.int64)
NUM_CONTROLLED = len(CONTROLLED_JOINTS)

# Joint ranges (rad): the Webots motor limits of FACTS §1b (its recommendation for the MJCF range).
JOINT_RANGES: dict[str, tuple[float, float]] = {
    "ShoulderR": (-3.14, 3.14), "ShoulderL": (-3.14, 2.85),
    "ArmUpperR": (-0.68, 2.30), "ArmUpperL": (-2.25, 0.77),
    "ArmLowerR": (-1.65, 1.16), "ArmLowerL": (-1.18, 1.63),
    "PelvYR": (-2.42, 0.66), "PelvYL": (-0.69, 2.50),
    "PelvR": (-1.01, 1.01), "PelvL": (-1.00, 0.93),
    "LegUpperR": (-1.77, 0.45), "LegUpperL": (-0.50, 1.68),
    "LegLowerR": (-0.02, 2.25), "LegLowerL": (-2.25, 0.03),
    "AnkleR": (-1.24, 1.38), "AnkleL": (-1.39, 1.22),
    "FootR": (-0.68, 1.04), "FootL": (-1.02, 0.60),
    "Neck": (-1.81, 1.81), "Head": (-0.36, 0.94),
}  # fmt: skip


def _joint_mirror() -> tuple[np.ndarray, np.ndarray]:
    """Left/right mirror of a 20-vector of joint angles (FACTS §1c).

    mirrored = sign * q[perm]: each pair swaps and negates (q_L' = -q_R, q_R' = -q_L),
    Neck is negated and Head is kept.
    """
    perm = np.arange(NUM_JOINTS)
    sign = -np.ones(NUM_JOINTS)
    for right, left in LEFT_RIGHT_PAIRS:
        perm[JOINT_INDEX[right]], perm[JOINT_INDEX[left]] = JOINT_INDEX[left], JOINT_INDEX[right]
    sign[JOINT_INDEX["Head"]] = 1.0
    return perm, sign


JOINT_MIRROR_PERM, JOINT_MIRROR_SIGN = _joint_mirror()

# --- Leg geometry for the gait engine's inverse kinematics (FACTS §4c), metres --------------------
THIGH_LENGTH = 0.093
CALF_LENGTH = 0.093
ANKLE_LENGTH = 0.0335  # ankle point to sole
LEG_LENGTH = THIGH_LENGTH + CALF_LENGTH + ANKLE_LENGTH  # 0.2195
LEG_SIDE_OFFSET = 0.037  # half the hip spacing
HIP_POINT = np.array([-0.005, 0.037, -0.1222])  # left hip point in T (FACTS §0); right: y negated
SOLE_DEPTH = 0.3417  # sole plane below the torso origin at the zero pose (FACTS §0)

# Leg servos in the order of the IK angles (hip yaw, hip roll, hip pitch, knee, ankle pitch,
# ankle roll), and servo angle = dir × IK angle (FACTS §4b; dir equals the Webots axis sign, §1a).
LEG_JOINTS_R: tuple[str, ...] = ("PelvYR", "PelvR", "LegUpperR", "LegLowerR", "AnkleR", "FootR")
LEG_JOINTS_L: tuple[str, ...] = ("PelvYL", "PelvL", "LegUpperL", "LegLowerL", "AnkleL", "FootL")
LEG_SERVO_DIR_R = np.array([-1.0, -1.0, 1.0, 1.0, -1.0, 1.0])
LEG_SERVO_DIR_L = np.array([-1.0, -1.0, -1.0, -1.0, 1.0, 1.0])
SHOULDER_SERVO_DIR_R, SHOULDER_SERVO_DIR_L = 1.0, -1.0  # arm swing (FACTS §4b)
# Gyro balance: servo += gain × 4 × gyro_raw ≈ gain × 0.1126 s × angular rate (FACTS §4b, derived).
GYRO_BALANCE_SECONDS = 0.1126

# --- Servo (Dynamixel MX-28, FACTS §3) -----------------------------------------------------------
TORQUE_LIMIT_NM = 2.5  # stall torque at 12 V
WEBOTS_MAX_VELOCITY = 12.26  # rad/s, Webots motor model
MX28_MAX_VELOCITY = 5.76  # rad/s, physical no-load speed at 12 V

# --- Timing (paper; FACTS §5) --------------------------------------------------------------------
CONTROL_DT = 0.032  # one RL step: 0.01 m per step = 0.313 m/s (paper "Tracking", FACTS §5)
NUM_PHASES = 18  # phases of one reference cycle (paper "State space")
HALF_PHASES = NUM_PHASES // 2

# --- Reported robot height (paper Tables 6-9), used to normalise speeds --------------------------
PAPER_HEIGHT_M = 0.454

# --- Walking engine fixed arm pose (FACTS §4a "Fixed internals"), servo degrees -----------------
WALKING_ARM_POSE_DEG: dict[str, float] = {
    "ShoulderR": -48.345, "ShoulderL": 41.313,
    "ArmUpperR": -17.873, "ArmUpperL": 17.580,
    "ArmLowerR": 29.300, "ArmLowerL": -29.593,
}  # fmt: skip
WALKING_PELVIS_SWING_RATIO = 0.35  # swing-side hip-roll pulse / stance-side pulse (FACTS §4a)
WALKING_Y_SWAY_PER_Y_MOVE = 0.02  # lateral sway grows by 0.02 × |y_move| (FACTS §4b)

# The engine's standing pose derived in FACTS §4b (rad); used by tests to check the engine.
FACTS_STANDING_POSE: dict[str, float] = {
    "LegUpperR": -0.631, "LegUpperL": 0.631, "LegLowerR": 0.928, "LegLowerL": -0.928,
    "AnkleR": 0.524, "AnkleL": -0.524, "PelvR": 0.015, "PelvL": -0.015,
    "FootR": 0.015, "FootL": -0.015, "PelvYR": 0.0, "PelvYL": 0.0,
}  # fmt: skip

DEG = math.pi / 180.0
