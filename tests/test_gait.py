"""Tests of the traditional gait engine and its leg IK (FACTS §4)."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from lorm.gait import GaitParams, WalkingEngine, foot_rotation, ik_to_servo, leg_fk, leg_ik
from lorm.gait.ik import rot_x, rot_y, rot_z, servo_to_ik
from lorm.robot.constants import (
    ANKLE_LENGTH,
    CONTROL_DT,
    DEG,
    FACTS_STANDING_POSE,
    JOINT_INDEX,
    JOINT_MIRROR_PERM,
    JOINT_MIRROR_SIGN,
    JOINT_NAMES,
    JOINT_RANGES,
    LEG_JOINTS_L,
    LEG_JOINTS_R,
    LEG_LENGTH,
    NUM_PHASES,
    WALKING_ARM_POSE_DEG,
)

LEG_INDEX = np.array([JOINT_INDEX[n] for n in LEG_JOINTS_R + LEG_JOINTS_L])
ARM_INDEX = np.array([JOINT_INDEX[n] for n in WALKING_ARM_POSE_DEG])
ARM_POSE = np.array([WALKING_ARM_POSE_DEG[n] * DEG for n in WALKING_ARM_POSE_DEG])


# --- IK / FK --------------------------------------------------------------------------------------


def _reachable_grid():
    xs, ys, zs = (-0.04, 0.0, 0.03), (-0.03, 0.0, 0.025), (0.01, 0.04, 0.08)
    orientations = ((0.0, 0.0, 0.0), (0.1, -0.15, 0.2), (-0.2, 0.25, -0.3))
    return [(*p, *o) for p in itertools.product(xs, ys, zs) for o in orientations]


@pytest.mark.parametrize("target", _reachable_grid())
def test_ik_round_trip(target):
    x, y, z, roll, pitch, yaw = target
    angles = leg_ik(*target)
    position, rotation = leg_fk(angles)
    np.testing.assert_allclose(position, [x, y, z - LEG_LENGTH], atol=1e-4)
    np.testing.assert_allclose(rotation, foot_rotation(roll, pitch, yaw), atol=1e-6)
    assert angles[3] >= 0.0  # knee flexion positive


def test_ik_standing_numbers_match_facts():
    """FACTS §4b: target (−10, ∓2.5, 20) mm -> hip pitch −23.15°, knee 53.19°, ankle −30.04°."""
    for side, sign in (("R", -1.0), ("L", 1.0)):
        deg = np.degrees(leg_ik(-0.010, sign * 0.0025, 0.020, 0.0, 0.0, 0.0))
        np.testing.assert_allclose(deg[2:5], [-23.15, 53.19, -30.04], atol=0.01)
        assert deg[1] == pytest.approx(sign * 0.86, abs=0.01), side  # hip roll ±0.86°
        assert deg[5] == pytest.approx(-sign * 0.86, abs=0.01), side  # ankle roll keeps foot flat
        assert deg[0] == pytest.approx(0.0, abs=1e-9)


def test_fk_geometry_matches_facts():
    """Zero pose: knee 93 mm, ankle 186 mm, sole 219.5 mm straight below the hip point (FACTS §0)."""
    position, rotation = leg_fk(np.zeros(6))
    np.testing.assert_allclose(position, [0.0, 0.0, -0.2195], atol=1e-12)
    np.testing.assert_allclose(rotation, np.eye(3), atol=1e-12)
    # Pitch axes parallel: a pure hip-pitch rotation swings the whole straight leg in the x-z plane.
    position, _ = leg_fk(np.array([0.0, 0.0, -0.3, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(position, 0.2195 * np.array([math.sin(0.3), 0, -math.cos(0.3)]))
    # Hip axes intersect: yaw/roll/pitch of the hip leave the hip point fixed, so the sole stays
    # at leg length from it.
    position, _ = leg_fk(np.array([0.4, 0.2, -0.3, 0.0, 0.0, 0.0]))
    assert np.linalg.norm(position) == pytest.approx(0.2195)


# Servo axes of the right and left legs from FACTS §1a (hip yaw .. ankle roll), and link offsets.
_SERVO_AXES = {
    "R": [(0, 0, -1), (-1, 0, 0), (0, 1, 0), (0, 1, 0), (0, -1, 0), (1, 0, 0)],
    "L": [(0, 0, -1), (-1, 0, 0), (0, -1, 0), (0, -1, 0), (0, 1, 0), (1, 0, 0)],
}
_OFFSETS = [(0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, -0.093), (0, 0, -0.093), (0, 0, 0)]


def _axis_angle(axis, angle):
    axis = np.asarray(axis, dtype=float)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _servo_fk(servo, side):
    """FK from servo angles with the Webots axes of FACTS §1a: checks the dir signs of §4b."""
    rotation, position = np.eye(3), np.zeros(3)
    for axis, offset, angle in zip(_SERVO_AXES[side], _OFFSETS, servo, strict=True):
        position = position + rotation @ np.asarray(offset, dtype=float)
        rotation = rotation @ _axis_angle(axis, angle)
    return position + rotation @ np.array([0, 0, -0.0335]), rotation


@pytest.mark.parametrize("side", ["R", "L"])
def test_servo_dirs_match_webots_axes(side):
    target = (0.02, -0.01, 0.05, 0.1, -0.2, 0.15)
    servo = ik_to_servo(leg_ik(*target), side)
    position, rotation = _servo_fk(servo, side)
    np.testing.assert_allclose(position, [0.02, -0.01, 0.05 - LEG_LENGTH], atol=1e-9)
    np.testing.assert_allclose(rotation, foot_rotation(*target[3:]), atol=1e-9)
    np.testing.assert_allclose(servo_to_ik(servo, side), leg_ik(*target))


@pytest.mark.parametrize(
    "target",
    [
        (0.0, 0.0, -0.01, 0, 0, 0),  # below full stretch
        (0.15, 0.0, 0.02, 0, 0, 0),  # too far forward
        (0.0, 0.2, 0.02, 0.3, 0, 0),  # too far sideways
        (0.0, 0.0, LEG_LENGTH - ANKLE_LENGTH, 0, 0, 0),  # ankle point at the hip point
    ],
)
def test_ik_unreachable_raises(target):
    with pytest.raises(ValueError, match="unreachable") as info:
        leg_ik(*target)
    assert "reach" in str(info.value) and "nan" not in str(info.value).lower()


def test_ik_full_stretch_is_finite():
    angles = leg_ik(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert np.all(np.isfinite(angles))
    np.testing.assert_allclose(angles, 0.0, atol=1e-6)


def test_rotation_helpers_are_right_handed():
    np.testing.assert_allclose(rot_z(math.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(rot_x(math.pi / 2) @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(rot_y(math.pi / 2) @ [0, 0, 1], [1, 0, 0], atol=1e-12)


# --- Engine ---------------------------------------------------------------------------------------


def test_default_params():
    p = GaitParams()
    assert p.period_s == pytest.approx(NUM_PHASES * CONTROL_DT)
    assert p.x_move_m == 0.020 and p.balance_enable
    assert (p.balance_knee_gain, p.balance_ankle_pitch_gain) == (0.075, 0.225)  # 0.25x Webots
    assert (p.balance_hip_roll_gain, p.balance_ankle_roll_gain) == (0.0, 0.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.period_s = 0.6  # type: ignore[misc]


def test_standing_pose_matches_facts():
    pose = WalkingEngine().standing_pose()
    for name, value in FACTS_STANDING_POSE.items():
        assert pose[JOINT_INDEX[name]] == pytest.approx(value, abs=0.002), name
    np.testing.assert_allclose(pose[ARM_INDEX], ARM_POSE)
    assert pose[JOINT_INDEX["Neck"]] == 0.0 and pose[JOINT_INDEX["Head"]] == 0.0


def test_standing_pose_foot_target():
    right, left = WalkingEngine(GaitParams(x_move_m=0.0)).foot_targets(0.0)
    np.testing.assert_allclose(right, [-0.010, -0.0025, 0.020, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(left, [-0.010, 0.0025, 0.020, 0, 0, 0], atol=1e-12)


def _mirror(q):
    return JOINT_MIRROR_SIGN * q[JOINT_MIRROR_PERM]


def test_half_period_mirror_symmetry():
    """q(t + T/2) = mirror(q(t)) for y_move = a_move = 0, no gyro.

    The fixed ROBOTIS arm pose is not mirror-symmetric (ShoulderR −48.345° vs ShoulderL 41.313°,
    etc.), so the six arm joints are compared after removing that pose; all other joints exactly.
    """
    engine = WalkingEngine()
    half = engine.params.period_s / 2
    for k in range(9):
        t = k * 0.032
        q, q_half = engine.joint_targets(t), engine.joint_targets(t + half)
        q[ARM_INDEX] -= ARM_POSE
        q_half[ARM_INDEX] -= ARM_POSE
        np.testing.assert_allclose(q_half, _mirror(q), atol=1e-9, err_msg=f"t={t}")


def test_left_swing_foot_trajectory():
    p = GaitParams()
    engine = WalkingEngine(p)
    period, ssp = p.period_s, 1 - p.dsp_ratio
    start, end = (1 - ssp) / 4 * period, (1 + ssp) / 4 * period
    mid = (start + end) / 2
    # Mid window: swing foot is foot_height above the stance foot, both at x = 0 of their sweep.
    right, left = engine.foot_targets(mid)
    assert left[2] - right[2] == pytest.approx(p.foot_height_m)
    assert left[0] == pytest.approx(right[0]) == pytest.approx(p.x_offset_m + 0.0)
    # The lift peaks at mid window.
    lifts = [np.subtract(*engine.foot_targets(t))[2] for t in np.linspace(start, end, 21)]
    assert -min(lifts) == pytest.approx(p.foot_height_m) and int(np.argmin(lifts)) == 10
    # Window edges and double support: both feet at the same height.
    for t in (0.0, start, end, period / 2):
        right, left = engine.foot_targets(t)
        assert left[2] == pytest.approx(right[2])
    # The swing foot sweeps from −X to +X relative to the stance foot's +X to −X.
    body_x = lambda t: engine.foot_targets(t)[0][0] + engine.foot_targets(t)[1][0]  # noqa: E731
    for t, sign in ((start, -1.0), (end, 1.0)):
        right, left = engine.foot_targets(t)
        assert left[0] - right[0] == pytest.approx(sign * 2 * p.x_move_m)
        assert body_x(t) / 2 == pytest.approx(right[0] + sign * p.x_move_m)


def test_sole_lift_through_ik():
    """FK of the engine's IK angles: the swing sole rises foot_height above the stance sole."""
    engine = WalkingEngine()
    t_mid = engine.params.period_s / 4
    right, left = engine.foot_targets(t_mid)
    z_right = leg_fk(leg_ik(*right))[0][2]
    z_left = leg_fk(leg_ik(*left))[0][2]
    assert z_left - z_right == pytest.approx(engine.params.foot_height_m, abs=1e-9)


def test_body_bob_and_sway():
    p = GaitParams(x_move_m=0.0)
    engine = WalkingEngine(p)
    right_0, _ = engine.foot_targets(0.0)
    right_q, left_q = engine.foot_targets(p.period_s / 4)
    # Body highest (legs shortest) at double support, lowest (relative) at mid single support.
    assert right_0[2] - right_q[2] == pytest.approx(2 * p.swing_top_down_m)
    # At t = T/4 (right stance) the feet are shifted left: the body sways right toward the stance.
    assert right_q[1] == pytest.approx(-p.y_offset_m / 2 + p.swing_right_left_m)


def test_joint_targets_within_ranges():
    engine = WalkingEngine()
    for k in range(int(round(engine.params.period_s / 0.008))):
        q = engine.joint_targets(k * 0.008)
        assert q.shape == (20,) and np.all(np.isfinite(q))
        for i, name in enumerate(JOINT_NAMES):
            low, high = JOINT_RANGES[name]
            assert low <= q[i] <= high, (name, k, q[i])


def test_phase_of_wraps():
    engine = WalkingEngine()
    assert engine.phase_of(0.0) == 0.0
    assert engine.phase_of(NUM_PHASES * CONTROL_DT) == 0.0
    assert engine.phase_of(9 * CONTROL_DT) == pytest.approx(0.5)
    assert 0.0 <= engine.phase_of(123.456) < 1.0


def test_gyro_balance_signs():
    engine = WalkingEngine(GaitParams(balance_knee_gain=0.3, balance_ankle_pitch_gain=0.9))
    q0 = engine.joint_targets(0.1)
    q = engine.joint_targets(0.1, gyro=np.array([0.0, 1.0, 0.0]))  # pitching forward, 1 rad/s
    delta = q - q0
    # IK knee and ankle pitch += gain × 0.1126 s × ω_y; servo = dir × IK (R: +1, −1; L: −1, +1).
    assert delta[JOINT_INDEX["LegLowerR"]] == pytest.approx(0.3 * 0.1126)
    assert delta[JOINT_INDEX["LegLowerL"]] == pytest.approx(-0.3 * 0.1126)
    assert delta[JOINT_INDEX["AnkleR"]] == pytest.approx(-0.9 * 0.1126)
    assert delta[JOINT_INDEX["AnkleL"]] == pytest.approx(0.9 * 0.1126)
    assert np.count_nonzero(np.abs(delta) > 1e-12) == 4  # roll gains are 0 by default
    off = WalkingEngine(GaitParams(balance_enable=False))
    np.testing.assert_allclose(off.joint_targets(0.1, gyro=np.array([1.0, 1.0, 1.0])), q0)


def test_turn_command_latches_at_mid_single_support():
    engine = WalkingEngine()
    quarter = engine.params.period_s / 4
    engine.joint_targets(0.0)
    engine.set_turn(0.2)
    engine.joint_targets(quarter - 0.01)
    assert engine.command.a_move_rad == 0.0
    engine.joint_targets(quarter + 0.01)
    assert engine.command.a_move_rad == 0.2
    engine.reset()
    assert engine.command.a_move_rad == 0.0


def test_turn_command_yaws_feet_apart():
    engine = WalkingEngine(GaitParams(a_move_rad=0.2))
    right, left = engine.foot_targets(engine.params.period_s / 2)  # after the left swing
    assert left[5] == pytest.approx(0.2) and right[5] == pytest.approx(-0.2)
    right, left = engine.foot_targets(0.0)
    assert left[5] == pytest.approx(0.0) and right[5] == pytest.approx(0.0)
