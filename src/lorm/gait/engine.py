"""The traditional gait: the ROBOTIS Darwin-OP "Walking" module, re-implemented from FACTS §4.

A clock-driven, open-loop pattern generator (FACTS §4b). At phase u = (t mod T) / T it builds, for
each leg, a foot target (x, y, z, roll, pitch, yaw) relative to that leg's hip point (engine
coordinates, z = leg shortening; see ``lorm.gait.ik``), turns it into six IK angles and then into
servo angles (servo = dir × IK), and adds the hip-pitch offset, the hip-roll pelvis pulses, the arm
swing and optional gyro balance. Units are SI throughout (m, s, rad).

Left foot swings in the window u ∈ [(1−S)/4, (1+S)/4], the right foot in [(3−S)/4, (3+S)/4],
S = 1 − dsp_ratio (FACTS §4b); τ ∈ [0, 1] is the normalised time inside a window (0 before, 1 after).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from lorm.gait.ik import leg_ik
from lorm.robot.constants import (
    CONTROL_DT,
    DEG,
    GYRO_BALANCE_SECONDS,
    JOINT_INDEX,
    LEG_JOINTS_L,
    LEG_JOINTS_R,
    LEG_SERVO_DIR_L,
    LEG_SERVO_DIR_R,
    NUM_JOINTS,
    NUM_PHASES,
    SHOULDER_SERVO_DIR_L,
    SHOULDER_SERVO_DIR_R,
    WALKING_ARM_POSE_DEG,
    WALKING_PELVIS_SWING_RATIO,
    WALKING_Y_SWAY_PER_Y_MOVE,
)

_LEG_INDEX_R = np.array([JOINT_INDEX[n] for n in LEG_JOINTS_R])
_LEG_INDEX_L = np.array([JOINT_INDEX[n] for n in LEG_JOINTS_L])
_HIP_ROLL, _HIP_PITCH, _KNEE, _ANKLE_PITCH, _ANKLE_ROLL = 1, 2, 3, 4, 5  # positions in a leg's 6


@dataclass(frozen=True)
class GaitParams:
    """Walking engine parameters ([Walking Config], FACTS §4a) in SI units.

    Defaults are the ROBOTIS / Webots walk config.ini values except ``period_s`` (0.576 s, not
    0.600 s: the LORM paper's reference cycle is exactly 18 control steps of 32 ms, FACTS §5, so the
    gait phase and the policy's 18 phase indices line up) and ``x_move_m`` (0.020 m, the Webots walk
    demo's full-forward command x = 1). Balance is on with the Webots gains (knee 0.3, ankle pitch
    0.9, roll gains 0.0, "set 0 in simulation"; the firmware defaults are 0.5 / 1.0, FACTS §4a, §6.6).
    """

    # Stance offsets
    x_offset_m: float = -0.010  # m, fore-aft foot offset from the hip (negative = feet behind)
    y_offset_m: float = 0.005  # m, extra stance width; each foot moves outward by half
    z_offset_m: float = 0.020  # m, leg shortening (foot raised toward the hip from full stretch)
    roll_offset_rad: float = 0.0  # rad, constant foot roll, ± half per foot
    pitch_offset_rad: float = 0.0  # rad, constant foot pitch
    yaw_offset_rad: float = 0.0  # rad, constant foot yaw, ± half per foot
    hip_pitch_offset_rad: float = 13.0 * DEG  # rad (13°), extra hip flexion: torso leans forward
    # Timing
    period_s: float = round(NUM_PHASES * CONTROL_DT, 9)  # s, one cycle = two steps (ROBOTIS 0.600)
    dsp_ratio: float = 0.1  # fraction of the cycle in double support (two slices)
    # Body and foot motion
    step_forward_back_ratio: float = 0.28  # body fore-aft sway amplitude / x_move (dimensionless)
    foot_height_m: float = 0.040  # m, swing-foot lift above the stance foot (Z_MOVE_AMPLITUDE)
    swing_right_left_m: float = 0.020  # m, lateral body sway amplitude (Y_SWAP_AMPLITUDE)
    swing_top_down_m: float = 0.005  # m, vertical body bob amplitude (Z_SWAP_AMPLITUDE)
    pelvis_offset_rad: float = 3.0 * DEG  # rad (3°), stance-side hip-roll pulse; swing side 0.35×
    arm_swing_gain_rad_per_m: float = 1.5 * DEG / 0.001  # rad per m of x_move (1.5° per mm)
    # Gyro balance (dimensionless ROBOTIS gains; servo += gain × 0.1126 s × rate, FACTS §4b).
    # The Webots config uses knee 0.3 / ankle pitch 0.9. On our MuJoCo robot with the Webots-like
    # servo those gains rock the robot backward and it fell after 3.6 s on plain ground; a quarter
    # of them (measured over 0.2-0.5x, docs/RESULTS.md "Reference gait") walks 1440 steps.
    balance_enable: bool = True
    balance_knee_gain: float = 0.075  # pitch rate -> knee (Webots config: 0.3)
    balance_ankle_pitch_gain: float = 0.225  # pitch rate -> ankle pitch (Webots config: 0.9)
    balance_hip_roll_gain: float = 0.0  # roll rate -> hip roll (firmware default 0.5)
    balance_ankle_roll_gain: float = 0.0  # roll rate -> ankle roll (firmware default 1.0)
    # Step commands (X/Y/A_MOVE_AMPLITUDE)
    x_move_m: float = 0.020  # m, step length amplitude X: each foot sweeps −X..+X per step
    y_move_m: float = 0.0  # m, lateral step command (positive = left)
    a_move_rad: float = 0.0  # rad, turn command (positive = counter-clockwise about +z)

    def __post_init__(self) -> None:
        if self.period_s <= 0.0:
            raise ValueError(f"period_s must be positive, got {self.period_s}")
        if not 0.0 <= self.dsp_ratio < 1.0:
            raise ValueError(f"dsp_ratio must be in [0, 1), got {self.dsp_ratio}")


class StepCommand(NamedTuple):
    """Step amplitudes the engine is walking with (FACTS §4a "Commands"), SI units."""

    x_move_m: float
    y_move_m: float
    a_move_rad: float


def _bump(tau: float) -> float:
    """Raised-cosine bump (1 − cos 2πτ) / 2: 0 at τ = 0 and 1, peak 1 at τ = 0.5."""
    return 0.5 * (1.0 - math.cos(2.0 * math.pi * tau))


class WalkingEngine:
    """Open-loop gait generator: servo targets of all 20 joints as a function of time (FACTS §4b).

    Commands are latched the ROBOTIS way: ``set_command`` / ``set_turn`` store a pending command
    that ``joint_targets`` applies the first time its ``t`` reaches a mid-single-support instant
    (t mod T = T/4 or 3T/4), where both feet are at x = 0 and an X change is continuous. Period and
    stop handling of ROBOTIS (applied at t = 0, T/2) are not modelled: the period is fixed per
    engine and ``t`` is the time since walking started.
    """

    def __init__(self, params: GaitParams | None = None) -> None:
        self._params = params if params is not None else GaitParams()
        self._arm_pose = {name: deg * DEG for name, deg in WALKING_ARM_POSE_DEG.items()}
        self.reset()

    @property
    def params(self) -> GaitParams:
        return self._params

    @property
    def command(self) -> StepCommand:
        """The step command in use now."""
        return self._command

    def reset(self) -> None:
        """Restore the parameter commands and forget any pending command and latch history."""
        p = self._params
        self._command = StepCommand(p.x_move_m, p.y_move_m, p.a_move_rad)
        self._pending: StepCommand | None = None
        self._latch_count: int | None = None

    def set_command(
        self,
        x_move_m: float | None = None,
        y_move_m: float | None = None,
        a_move_rad: float | None = None,
    ) -> None:
        """Queue new step amplitudes (None keeps a value); applied at the next mid single support."""
        base = self._pending if self._pending is not None else self._command
        self._pending = StepCommand(
            base.x_move_m if x_move_m is None else float(x_move_m),
            base.y_move_m if y_move_m is None else float(y_move_m),
            base.a_move_rad if a_move_rad is None else float(a_move_rad),
        )

    def set_turn(self, a_move_rad: float) -> None:
        """Queue a turn command (rad, positive = left/counter-clockwise), e.g. heading feedback."""
        self.set_command(a_move_rad=a_move_rad)

    def phase_of(self, t: float) -> float:
        """Gait phase u = (t mod T) / T in [0, 1) for t seconds since walking started."""
        u = (t / self._params.period_s) % 1.0
        return 0.0 if min(u, 1.0 - u) < 1e-9 else u  # float noise at whole cycles -> 0

    def foot_targets(
        self, t: float, command: StepCommand | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Engine foot targets (right, left) at time t, each (x, y, z, roll, pitch, yaw) (FACTS §4b).

        Positions in m relative to the hip point, z = leg shortening (sole at z − LEG_LENGTH):
        target = body term + foot term + offset, with the body terms shared by both feet:
        x = ratio·X·sin(4πu − π), y = Ys′·sin(2πu) with Ys′ = swing_right_left + 0.02·|Y|,
        z = Zs·(1 + cos 4πu); and per foot: x sweep ±X·σ, one-sided y and yaw sweeps
        |Y|/2 + (Y/2)·σ and |A|/2 + (A/2)·σ (right foot: negated), lift H·bump(τ) − H/4 in its own
        window (FACTS: swing z = (H/2)(1 − cos 2πτ) − H/4, stance −H/4). σ ∈ [−1, 1] is the left
        foot's sweep: −cos(πτ_L) up to the end of its window, then +cos(πτ_R).
        """
        cmd = self._command if command is None else command
        return self._foot_targets(self.phase_of(t), cmd)

    def joint_targets(self, t: float, gyro: np.ndarray | None = None) -> np.ndarray:
        """Servo targets (rad) of all 20 joints in JOINT_NAMES order at t seconds (FACTS §4b).

        Args:
            t: time since walking started (s); the phase is t mod period.
            gyro: torso angular velocity (ω_x, ω_y, ω_z) in rad/s, torso axes (x fwd, y left,
                z up); used only when ``params.balance_enable``. See ``_add_balance`` for signs.
        """
        self._latch(t)
        return self._joint_targets(self.phase_of(t), self._command, gyro)

    def standing_pose(self) -> np.ndarray:
        """Servo targets at t = 0 with zero step commands and no gyro (FACTS §4b standing pose)."""
        return self._joint_targets(0.0, StepCommand(0.0, 0.0, 0.0), None)

    # --- internals -----------------------------------------------------------------------------

    def _latch(self, t: float) -> None:
        """Apply a pending command when t has passed a new instant t mod T ∈ {T/4, 3T/4}."""
        count = math.floor(2.0 * t / self._params.period_s + 0.5)  # latch instants in [0, t]
        changed = self._latch_count is not None and count != self._latch_count
        if changed and self._pending is not None:
            self._command, self._pending = self._pending, None
        self._latch_count = count

    def _window_taus(self, u: float) -> tuple[float, float]:
        """Normalised times (τ_L, τ_R) in the left and right single-support windows, clipped."""
        ssp = 1.0 - self._params.dsp_ratio
        half = ssp / 2.0
        tau_left = (u - (1.0 - ssp) / 4.0) / half
        tau_right = (u - (3.0 - ssp) / 4.0) / half
        return min(1.0, max(0.0, tau_left)), min(1.0, max(0.0, tau_right))

    def _foot_targets(self, u: float, cmd: StepCommand) -> tuple[np.ndarray, np.ndarray]:
        p = self._params
        tau_left, tau_right = self._window_taus(u)
        end_left = (2.0 - p.dsp_ratio) / 4.0  # (1 + S) / 4
        sigma = -math.cos(math.pi * tau_left) if u <= end_left else math.cos(math.pi * tau_right)

        sway = p.swing_right_left_m + WALKING_Y_SWAY_PER_Y_MOVE * abs(cmd.y_move_m)
        body_x = p.step_forward_back_ratio * cmd.x_move_m * math.sin(4.0 * math.pi * u - math.pi)
        body_y = sway * math.sin(2.0 * math.pi * u)
        body_z = p.swing_top_down_m * (1.0 + math.cos(4.0 * math.pi * u))

        left_x = cmd.x_move_m * sigma
        left_y = 0.5 * abs(cmd.y_move_m) + 0.5 * cmd.y_move_m * sigma
        left_yaw = 0.5 * abs(cmd.a_move_rad) + 0.5 * cmd.a_move_rad * sigma
        height = p.foot_height_m
        left_z = height * _bump(tau_left) - height / 4.0
        right_z = height * _bump(tau_right) - height / 4.0

        x = body_x + p.x_offset_m
        z = body_z + p.z_offset_m
        right = np.array([
            x - left_x, body_y - left_y - p.y_offset_m / 2.0, z + right_z,
            -p.roll_offset_rad / 2.0, p.pitch_offset_rad, -left_yaw - p.yaw_offset_rad / 2.0,
        ])  # fmt: skip
        left = np.array([
            x + left_x, body_y + left_y + p.y_offset_m / 2.0, z + left_z,
            p.roll_offset_rad / 2.0, p.pitch_offset_rad, left_yaw + p.yaw_offset_rad / 2.0,
        ])  # fmt: skip
        return right, left

    def _pelvis_pulses(self, u: float) -> tuple[float, float]:
        """Hip-roll servo additions (right, left), rad: raised-cosine pulses, both abducting.

        Stance side up to pelvis_offset, swing side 0.35× that (FACTS §4a, §4b); abduction is a
        positive PelvR and a negative PelvL servo angle.
        """
        tau_left, tau_right = self._window_taus(u)
        stance = self._params.pelvis_offset_rad
        swing = WALKING_PELVIS_SWING_RATIO * stance
        right = stance * _bump(tau_left) + swing * _bump(tau_right)
        left = -(swing * _bump(tau_left) + stance * _bump(tau_right))
        return right, left

    def _joint_targets(self, u: float, cmd: StepCommand, gyro: np.ndarray | None) -> np.ndarray:
        p = self._params
        right_target, left_target = self._foot_targets(u, cmd)
        right = LEG_SERVO_DIR_R * leg_ik(*right_target)
        left = LEG_SERVO_DIR_L * leg_ik(*left_target)
        right[_HIP_PITCH] -= LEG_SERVO_DIR_R[_HIP_PITCH] * p.hip_pitch_offset_rad
        left[_HIP_PITCH] -= LEG_SERVO_DIR_L[_HIP_PITCH] * p.hip_pitch_offset_rad
        pelvis_right, pelvis_left = self._pelvis_pulses(u)
        right[_HIP_ROLL] += pelvis_right
        left[_HIP_ROLL] += pelvis_left
        if p.balance_enable and gyro is not None:
            self._add_balance(right, LEG_SERVO_DIR_R, gyro)
            self._add_balance(left, LEG_SERVO_DIR_L, gyro)

        q = np.zeros(NUM_JOINTS)
        q[_LEG_INDEX_R] = right
        q[_LEG_INDEX_L] = left
        for name, angle in self._arm_pose.items():
            q[JOINT_INDEX[name]] = angle
        # Arm swing: ROBOTIS arm angle right −X·g·cos(2πu), left +X·g·cos(2πu); servo += dir × it.
        swing = cmd.x_move_m * p.arm_swing_gain_rad_per_m * math.cos(2.0 * math.pi * u)
        q[JOINT_INDEX["ShoulderR"]] += SHOULDER_SERVO_DIR_R * -swing
        q[JOINT_INDEX["ShoulderL"]] += SHOULDER_SERVO_DIR_L * swing
        return q  # Neck and Head stay 0

    def _add_balance(self, leg: np.ndarray, direction: np.ndarray, gyro: np.ndarray) -> None:
        """Gyro feedback on one leg's servo angles, in place (FACTS §4b, ROBOTIS structure).

        With gain k and τ = 0.1126 s: hip roll += dir·k·τ·rl, knee −= dir·k·τ·fb,
        ankle pitch −= dir·k·τ·fb, ankle roll −= dir·k·τ·rl, where the raw gyro inputs are
        fb = −ω_y and rl = −ω_x (torso frame). The pitch sign was measured in simulation (the
        opposite sign falls within half a second); in IK terms it adds k·τ·ω_y to knee and ankle
        pitch, plantarflexing when the torso pitches forward. The roll sign follows the same
        convention and is the stabilising one (ankle roll IK += k·τ·ω_x); it is unexercised with
        the default roll gains of 0.
        """
        p = self._params
        fb = -float(gyro[1]) * GYRO_BALANCE_SECONDS
        rl = -float(gyro[0]) * GYRO_BALANCE_SECONDS
        leg[_HIP_ROLL] += direction[_HIP_ROLL] * p.balance_hip_roll_gain * rl
        leg[_KNEE] -= direction[_KNEE] * p.balance_knee_gain * fb
        leg[_ANKLE_PITCH] -= direction[_ANKLE_PITCH] * p.balance_ankle_pitch_gain * fb
        leg[_ANKLE_ROLL] -= direction[_ANKLE_ROLL] * p.balance_ankle_roll_gain * rl
