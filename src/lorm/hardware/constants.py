"""The Darwin-OP's hardware as `lorm robot` talks to it: devices, control-table addresses, scales
and the IMU's board axes, in one table. Sources: docs/HARDWARE.md (cited "HARDWARE Hn").

| name | value | unit | source |
|---|---|---|---|
| ``BAUD_RATE`` | 1,000,000 | baud | HARDWARE H1 |
| ``PROTOCOL`` | 1.0 | | HARDWARE H1 |
| ``CM730_ID`` / ``BROADCAST_ID`` | 200 / 254 | | HARDWARE H1 |
| ``SERVO_IDS`` | 1..20, in ``JOINT_NAMES`` order | | HARDWARE H1 |
| ``MX28_MODEL_NUMBER`` / ``CM730_MODEL_NUMBER`` | 29 / 0x7300 | | HARDWARE H2, H4 |
| ``MX28_*`` addresses | torque 24, D 26, I 27, P 28, goal 30, present 36, voltage 42, temperature 43 | | HARDWARE H4 |
| ``CM730_*`` addresses | power 24, gyro 38 (Z, Y, X), accel 44 (X, Y, Z), voltage 50 | | HARDWARE H2 |
| ``TICKS_PER_REV`` / ``ENCODER_CENTRE`` | 4096 / 2048 | ticks | HARDWARE H4 (from :mod:`lorm.sensors`) |
| ``IMU_CENTRE`` / ``IMU_MAX`` | 512 / 1023 | counts | HARDWARE H3 (from :mod:`lorm.sensors`) |
| ``GYRO_RAD_S_PER_COUNT`` | 1600/512 °/s = 0.05454 | rad/s | HARDWARE H3 (from :mod:`lorm.sensors`) |
| ``ACCEL_M_S2_PER_COUNT`` | 4 g / 512 = 0.07661 | m/s² | HARDWARE H3 (from :mod:`lorm.sensors`) |
| ``VOLTAGE_UNIT`` | 0.1 | V | HARDWARE H2, H4 |
| ``GYRO_BOARD_AXES`` / ``ACCEL_BOARD_AXES`` | board X, Y, Z = (−x, −y, +z) / (−y, +x, +z) of the torso | | HARDWARE H3 (INFERENCE) |
| ``STALL_TORQUE_NM`` / ``PWM_FULL_SCALE`` | 2.5 / 1023 | N·m / counts | FACTS §3, HARDWARE H4 (INFERENCE) |
| ``POWER_ON_WAIT_S`` | 0.3 | s | HARDWARE H1 |
| ``BYTE_TIME_S`` | 10 bits / baud = 10 µs | s | HARDWARE H5 |

Board axes: a board axis map is (torso axis index, sign) per board channel X, Y, Z, so that
``board[i] = sign_i * torso[axis_i]`` (torso axes x forward, y left, z up).
"""

from __future__ import annotations

from lorm.robot.constants import JOINT_NAMES, TORQUE_LIMIT_NM
from lorm.sensors import (  # noqa: F401  (the scales, re-exported for the hardware layer)
    ACCEL_M_S2_PER_COUNT,
    ENCODER_CENTRE,
    GRAVITY,
    GYRO_RAD_S_PER_COUNT,
    IMU_CENTRE,
    IMU_MAX,
    RAD_PER_TICK,
    TICKS_PER_REV,
)  # fmt: skip

# --- Bus and devices (HARDWARE H1) -----------------------------------------------------------------
BAUD_RATE = 1_000_000
PROTOCOL = 1.0
CM730_ID = 200
BROADCAST_ID = 254
SERVO_IDS: tuple[int, ...] = tuple(range(1, len(JOINT_NAMES) + 1))  # ID k drives JOINT_NAMES[k-1]
DEVICE_IDS: tuple[int, ...] = (*SERVO_IDS, CM730_ID)
POWER_ON_WAIT_S = 0.3  # the framework's wait after switching the servos' power on


def joint_of(dxl_id: int) -> str:
    """The joint name of servo ``dxl_id`` (1..20), or "CM-730" for 200."""
    if dxl_id == CM730_ID:
        return "CM-730"
    return JOINT_NAMES[dxl_id - 1]


def device_name(dxl_id: int) -> str:
    """How a device is named in messages: "servo 5 (ArmLowerR)" or "CM-730 (ID 200)"."""
    if dxl_id == CM730_ID:
        return f"CM-730 (ID {CM730_ID})"
    return f"servo {dxl_id} ({joint_of(dxl_id)})"


# --- Model numbers (HARDWARE H2, H4) ---------------------------------------------------------------
MX28_MODEL_NUMBER = 29
CM730_MODEL_NUMBER = 0x7300  # registers 0/1 = 0x00/0x73 ("model number H = 115")
ADDR_MODEL_NUMBER = 0  # 2 bytes, both devices
ADDR_ID = 3
ADDR_BAUD = 4
ADDR_RETURN_DELAY = 5  # 2 µs per unit
RETURN_DELAY_UNIT_S = 2e-6

# --- MX-28 control table (HARDWARE H4) -------------------------------------------------------------
MX28_TORQUE_ENABLE = 24  # 1 byte
MX28_D_GAIN = 26  # 1 byte each: D, I, P, reserved, then the goal word
MX28_I_GAIN = 27
MX28_P_GAIN = 28
MX28_GOAL_POSITION = 30  # 2 bytes
MX28_PRESENT_POSITION = 36  # 2 bytes
MX28_PRESENT_VOLTAGE = 42  # 1 byte, 0.1 V
MX28_PRESENT_TEMPERATURE = 43  # 1 byte, °C
MX28_TABLE_SIZE = 74
MX28_FACTORY_P_GAIN = 32
MX28_GAIN_MAX = 254
# One step's sync write: D, I, P, reserved, goal low, goal high from address 26 (HARDWARE H4).
SYNC_WRITE_START = MX28_D_GAIN
SYNC_WRITE_LENGTH = 6
# One step's bulk read of a servo: its present position.
SERVO_READ_START, SERVO_READ_LENGTH = MX28_PRESENT_POSITION, 2

# --- CM-730 control table (HARDWARE H2) ------------------------------------------------------------
CM730_POWER = 24  # 1 byte: 1 = servos powered
CM730_GYRO_Z = 38  # words: gyro Z, Y, X at 38, 40, 42
CM730_GYRO_Y = 40
CM730_GYRO_X = 42
CM730_ACCEL_X = 44  # words: accel X, Y, Z at 44, 46, 48
CM730_ACCEL_Y = 46
CM730_ACCEL_Z = 48
CM730_VOLTAGE = 50  # 1 byte, 0.1 V
CM730_TABLE_SIZE = 90
# One step's bulk read of the CM-730: gyro, accelerometer and voltage, 38..50.
CM730_READ_START, CM730_READ_LENGTH = CM730_GYRO_Z, CM730_VOLTAGE - CM730_GYRO_Z + 1

# --- Scales (HARDWARE H3, H4): the sensor model's, lorm.sensors -----------------------------------
TICK_MAX = TICKS_PER_REV - 1
VOLTAGE_UNIT = 0.1  # [V] per count, CM-730 address 50 and MX-28 address 42

# --- IMU board axes (HARDWARE H3, INFERENCE from the Webots mounting) ------------------------------
# (torso axis, sign) of board channels X, Y, Z: board[i] = sign * torso[axis].
GYRO_BOARD_AXES: tuple[tuple[int, int], ...] = ((0, -1), (1, -1), (2, +1))
ACCEL_BOARD_AXES: tuple[tuple[int, int], ...] = ((1, -1), (0, +1), (2, +1))
# Register address of board channels X, Y, Z.
GYRO_ADDRESSES = (CM730_GYRO_X, CM730_GYRO_Y, CM730_GYRO_Z)
ACCEL_ADDRESSES = (CM730_ACCEL_X, CM730_ACCEL_Y, CM730_ACCEL_Z)

# --- P gain <-> position gain (HARDWARE H4, INFERENCE) ---------------------------------------------
STALL_TORQUE_NM = TORQUE_LIMIT_NM  # 2.5 N·m at 12 V (FACTS §3)
PWM_FULL_SCALE = 1023  # firmware output counts at the stall torque (assumed)

# --- Wire timing (HARDWARE H5) ---------------------------------------------------------------------
BITS_PER_BYTE = 10  # start bit, 8 data bits, stop bit
BYTE_TIME_S = BITS_PER_BYTE / BAUD_RATE


def p_gain_for_kp(kp: float) -> int:
    """The MX-28 P register (0..254) for a position gain ``kp`` [N·m/rad] (HARDWARE H4):
    Kp = P/8 firmware counts per tick of error, PWM_FULL_SCALE counts = STALL_TORQUE_NM."""
    if not kp > 0:
        raise ValueError(f"position gain kp must be > 0 N·m/rad; got {kp}")
    p = round(8.0 * kp * RAD_PER_TICK * PWM_FULL_SCALE / STALL_TORQUE_NM)
    return int(min(max(p, 1), MX28_GAIN_MAX))


def kp_for_p_gain(p: int) -> float:
    """The position gain [N·m/rad] of an MX-28 P register value (the inverse of p_gain_for_kp)."""
    return p / 8.0 * STALL_TORQUE_NM / PWM_FULL_SCALE / RAD_PER_TICK
