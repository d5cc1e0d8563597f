"""Leg odometry (lorm.leg_odometry): the kinematics, the level frame and the velocity it reads,
each against numbers worked out by hand here (FACTS §0, §1a, §4c), not by the code under test."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lorm import sensors
from lorm.leg_odometry import LegOdometry, level_frame, sole_points
from lorm.robot.constants import JOINT_INDEX

DT = 0.032


def _q(**angles) -> np.ndarray:
    q = np.zeros((1, 20))
    for name, a in angles.items():
        q[0, JOINT_INDEX[name]] = a
    return q


def test_zero_pose_soles_by_hand():
    # Hip points (-0.005, ±0.037, -0.1222), then thigh 0.093, calf 0.093 and ankle-to-sole 0.0335
    # straight down: the soles at z = -0.1222 - 0.2195 = -0.3417 (FACTS §0's sole depth).
    p = sole_points(_q())[0]
    assert p[0] == pytest.approx([-0.005, -0.037, -0.3417], abs=1e-12)  # right
    assert p[1] == pytest.approx([-0.005, 0.037, -0.3417], abs=1e-12)  # left


def test_hip_pitch_swings_the_leg_forward_by_hand():
    # LegUpperL turns about -y (FACTS §1a): +0.3 rad swings the left leg forward by 0.3 rad about
    # the hip point, the whole leg of 0.2195 m: sole at x = -0.005 + 0.2195 sin 0.3 = 0.059868,
    # z = -0.1222 - 0.2195 cos 0.3 = -0.331901. The right leg's servo turns the other way (q_L = -q_R
    # for the same motion): LegUpperR = -0.3 does the same on the right.
    p = sole_points(_q(LegUpperL=0.3, LegUpperR=-0.3))[0]
    x, z = -0.005 + 0.2195 * math.sin(0.3), -0.1222 - 0.2195 * math.cos(0.3)
    assert p[1] == pytest.approx([x, 0.037, z], abs=1e-12)
    assert p[0] == pytest.approx([x, -0.037, z], abs=1e-12)


def test_knee_bend_by_hand():
    # LegLowerL about -y by +0.5 at the knee (0.093 below the hip): the calf and ankle, 0.1265 m,
    # swing forward: sole x = -0.005 + 0.1265 sin 0.5 = 0.055647, z = -0.1222 - 0.093 - 0.1265 cos
    # 0.5 = -0.326212.
    p = sole_points(_q(LegLowerL=0.5))[0, 1]
    assert p == pytest.approx([-0.005 + 0.1265 * math.sin(0.5), 0.037,
                               -0.2152 - 0.1265 * math.cos(0.5)], abs=1e-12)  # fmt: skip


def test_level_frame_by_hand():
    # Upright: the torso's own axes. Pitched nose-down by 0.1 rad, up in torso axes is
    # (-sin 0.1, 0, cos 0.1); the level x is (cos 0.1, 0, sin 0.1): a point straight below the
    # torso, (0, 0, -1) in torso axes, lies 0.0998 m behind and 0.995 m below in the level frame.
    assert level_frame(np.array([[0.0, 0.0, 1.0]]))[0] == pytest.approx(np.eye(3))
    f = level_frame(np.array([[-math.sin(0.1), 0.0, math.cos(0.1)]]))[0]
    assert f @ np.array([0.0, 0.0, -1.0]) == pytest.approx([-math.sin(0.1), 0, -math.cos(0.1)])


def test_a_pitching_torso_over_a_fixed_foot_by_hand():
    # The torso pitches nose-up (a rotation about -y: the gyro reads ω = (0, -0.5, 0) rad/s) about
    # the stance sole, which holds still in torso axes (dp = 0) at p = (-0.005, 0.037, -0.3417):
    # ω × p = (ω_y p_z - ω_z p_y, ω_z p_x - ω_x p_z, ω_x p_y - ω_y p_x)
    #       = (-0.5 * -0.3417, 0, 0.5 * -0.005) = (0.17085, 0, -0.0025),
    # v = -dp/dt - ω × p = (-0.17085, 0, 0.0025): the torso's origin, 0.34 m above the foot, moves
    # backward as the torso turns nose-up over it. Upright, the level frame is the torso's.
    odo = LegOdometry(1, DT)
    up = np.array([[0.0, 0.0, 1.0]])
    q0 = _q(LegLowerR=-0.05)
    odo.reset([0], q0, up)
    odo.update(q0, up, np.array([[0.0, -0.5, 0.0]]))
    assert odo.velocity()[0] == pytest.approx([-0.17085, 0.0], abs=1e-9)


def test_velocity_from_the_stance_foot_by_hand():
    # Both soles at z -0.3417; the left one 1 mm lower (stance). It moves 6.4 mm backward in one
    # 32 ms step: the torso goes forward at 0.0064 / 0.032 = 0.2 m/s; the mean over one step is
    # that step.
    odo = LegOdometry(1, DT)
    up = np.array([[0.0, 0.0, 1.0]])
    q0 = _q(LegLowerR=-0.05)  # right knee bent a little: right sole higher (cos 0.05 < 1)
    odo.reset([0], q0, up)
    # Move the left sole 6.4 mm back: hip pitch by asin(-0.0064 / 0.2195) with both knees kept.
    a = math.asin(-0.0064 / 0.2195)
    q1 = _q(LegLowerR=-0.05, LegUpperL=a)
    odo.update(q1, up, np.zeros((1, 3)))
    p0, p1 = sole_points(q0)[0, 1], sole_points(q1)[0, 1]
    assert p1[0] - p0[0] == pytest.approx(-0.0064, abs=1e-12)
    assert odo.velocity()[0] == pytest.approx([0.2, 0.0], abs=1e-9)
    # A second step with no motion: the mean over two steps is 0.1 m/s.
    odo.update(q1, up, np.zeros((1, 3)))
    assert odo.velocity()[0] == pytest.approx([0.1, 0.0], abs=1e-9)


def test_turning_about_the_stance_foot_by_hand():
    # The torso turns at ω = 0.5 rad/s about the vertical through the stance (left) sole, which
    # lies under the left hip yaw axis at p = (-0.005, 0.037, -0.3417): the hip yaw (PelvYL, about
    # -z) turns by +ω dt, the sole stays where it is in torso axes (dp = 0), and the torso's origin
    # orbits the foot: v = -ω × p = -(0, 0, ω) × p = ω (p_y, -p_x, 0) = 0.5 (0.037, 0.005) =
    # (0.0185, 0.0025) m/s.
    odo = LegOdometry(1, DT)
    up = np.array([[0.0, 0.0, 1.0]])
    q0 = _q(LegLowerR=-0.05)
    odo.reset([0], q0, up)
    w = 0.5
    q1 = _q(LegLowerR=-0.05, PelvYL=w * DT)
    odo.update(q1, up, np.array([[0.0, 0.0, w]]))
    assert odo.velocity()[0] == pytest.approx([0.5 * 0.037, 0.5 * 0.005], abs=1e-9)


def test_step_where_the_stance_foot_changes_repeats_the_last():
    odo = LegOdometry(1, DT)
    up = np.array([[0.0, 0.0, 1.0]])
    odo.reset([0], _q(LegLowerR=-0.05), up)
    a = math.asin(-0.0064 / 0.2195)
    odo.update(_q(LegLowerR=-0.05, LegUpperL=a), up, np.zeros((1, 3)))  # 0.2 m/s on the left foot
    # Now the left knee bends by 0.2 (left sole at -0.2152 - 0.1265 cos 0.2 = -0.339223) and the
    # right leg straightens (-0.3417, lower): the lower foot changes, and that step repeats
    # 0.2 m/s, whatever the feet did (the right sole moved 0.1265 sin 0.05 = 6.3 mm back).
    odo.update(_q(LegLowerL=0.2), up, np.zeros((1, 3)))
    assert odo.velocity()[0] == pytest.approx([0.2, 0.0], abs=1e-9)


def test_observer_carries_the_odometry_and_mirrors_it():
    lay = sensors.ROBOT_OBS_LAYOUT
    assert lay["velocity"].stop - lay["velocity"].start == 2
    x = np.arange(sensors.ROBOT_OBS_DIM, dtype=np.float64) + 1.0
    m = sensors.mirror_robot_obs(x)
    v = x[lay["velocity"]]
    assert m[lay["velocity"]].tolist() == [v[0], -v[1]]  # forward kept, sideways flips
    obs = sensors.RobotObserver(1)
    up = np.array([[512, 512, 640]])
    still = np.array([[512, 512, 512]])
    ticks0 = sensors.angle_to_ticks(_q(LegLowerR=-0.05))
    obs.reset([0], ticks0, still, up)
    # 4 ticks of left hip pitch (-4 * 0.0015339808 rad): the left sole moves back by 0.2195 *
    # sin(0.0061359) = 0.0013468 m in one step, 0.042088 m/s forward.
    q1 = _q(LegLowerR=-0.05)
    q1[0, JOINT_INDEX["LegUpperL"]] = -4 * 2 * math.pi / 4096
    obs.update(sensors.angle_to_ticks(q1), still, up, np.zeros((1, 3)))
    got = obs.observation()[0, lay["velocity"]]
    assert got[0] == pytest.approx(0.2195 * math.sin(4 * 2 * math.pi / 4096) / DT, rel=2e-3)
    assert got[1] == pytest.approx(0.0, abs=1e-9)


def test_the_error_summary_by_hand():
    from lorm.evaluation.walk_conditions import odometry_error_summary, odometry_table

    # Errors (v_x, v_y): (0.1, -0.2), (-0.1, 0.0): bias (0, -0.1); mean |e| (0.1, 0.1); the 95th
    # percentile of |e| by linear interpolation between the two sorted values: v_x 0.1, v_y
    # 0 + 0.95 * 0.2 = 0.19.
    e = odometry_error_summary(np.array([[0.1, -0.2], [-0.1, 0.0]]))
    assert e == {"bias": [0.0, -0.1], "mean_abs": [0.1, 0.1], "p95_abs": [0.1, 0.19]}
    table = odometry_table([{"condition": "plain", "odometry_error_mps": e}, {"condition": "x"}])
    assert table.splitlines()[-1] == "| plain | +0.000 | -0.100 | 0.100 | 0.100 | 0.100 | 0.190 |"
    assert odometry_table([{"condition": "x"}]) == ""  # a paper-state walk: no table


def test_an_episode_on_robot_observations_records_the_odometrys_error():
    from lorm.envs.config import LormConfig
    from lorm.evaluation.runner import run_episodes, zero_policy

    cfg = LormConfig(task="command", observation="robot", command={"fixed": (0.1, 0.0, 0.0)})
    ((rollout, info),) = run_episodes(zero_policy, cfg, steps=30, seeds=[0])
    # From step 18 (a whole cycle) to the last recorded step, one (v_x, v_y) error per step.
    assert info["odometry_error"].shape == (rollout.steps - 17, 2)
    assert np.all(np.abs(info["odometry_error"]) < 1.0)  # m/s: an estimate, not noise
    paper = LormConfig(task="command", command={"fixed": (0.1, 0.0, 0.0)})
    assert "odometry_error" not in run_episodes(zero_policy, paper, steps=5, seeds=[0])[0][1]
