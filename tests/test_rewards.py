"""Tests of the LORM reward (paper Eq. 19-27) against hand-computed values."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lorm.envs import LormConfig, LormEnv, RewardWeights
from lorm.envs.core import OBSERVATION_STRUCTURE
from lorm.rewards import (
    compute_rewards,
    fast_velocity_reward,
    heading_penalty,
    imitation_terms,
    joint_weights,
    track_velocity_reward,
    velocity_reward_max,
)
from lorm.robot.constants import CONTROL_DT, CONTROLLED_JOINTS, DEG, JOINT_INDEX
from lorm.robot.state import STATE_DIM, STATE_LAYOUT

CFG = LormConfig()
W = CFG.rewards
JOINT0 = STATE_LAYOUT["joint_pos"].start
COM0 = STATE_LAYOUT["com_pos"].start
EULER0 = STATE_LAYOUT["euler"].start


def _base_state() -> np.ndarray:
    """A plausible (1, 35) state: nonzero everywhere so that "identical" means something."""
    return np.random.default_rng(7).uniform(-0.3, 0.3, size=(1, STATE_DIM))


def _imitation(state, ref):
    return imitation_terms(state, ref, W.shoulder_joint, W.leg_joint)


# --- weights ---------------------------------------------------------------------------------------


def test_paper_weights():
    assert (W.imitation, W.task) == (0.62, 0.38)  # Eq. 19, "Parameter selection"
    assert (W.joints, W.com, W.euler) == (0.6, 0.3, 0.1)  # Eq. 24
    assert (W.shoulder_joint, W.leg_joint) == (0.05, 0.09)  # Eq. 25


def test_joint_weights_sum_to_one():
    w = joint_weights(W.shoulder_joint, W.leg_joint)
    assert w.shape == (12,)
    # 2 shoulders × 0.05 + 10 leg joints × 0.09 = 0.1 + 0.9 = 1 (paper: "add up to 1").
    assert w.sum() == pytest.approx(1.0, abs=1e-12)
    for name, wi in zip(CONTROLLED_JOINTS, w, strict=True):
        assert wi == (0.05 if name.startswith("Shoulder") else 0.09)


# --- imitation terms (Eq. 24-27) -------------------------------------------------------------------


def test_identical_state_gives_one():
    s = _base_state()
    r_joints, r_com, r_euler = _imitation(s, s.copy())
    assert (r_joints[0], r_com[0], r_euler[0]) == (1.0, 1.0, 1.0)  # exp(0) = 1
    terms = compute_rewards(s, s.copy(), np.array([0.0]), CFG)
    assert terms.imitation[0] == pytest.approx(1.0)  # 0.6 + 0.3 + 0.1


@pytest.mark.parametrize(
    "joint, weight",
    [("LegUpperR", 0.09), ("AnkleL", 0.09), ("FootR", 0.09), ("PelvL", 0.09),
     ("ShoulderR", 0.05), ("ShoulderL", 0.05)],
)  # fmt: skip
def test_one_joint_error(joint, weight):
    s = _base_state()
    ref = s.copy()
    ref[0, JOINT0 + JOINT_INDEX[joint]] += 0.1
    r_joints, r_com, r_euler = _imitation(s, ref)
    # leg: exp(-0.09 × 0.1²) = exp(-0.0009) ≈ 0.99910; shoulder: exp(-0.05 × 0.01) ≈ 0.99950
    assert r_joints[0] == pytest.approx(math.exp(-weight * 0.01), rel=1e-12)
    assert (r_com[0], r_euler[0]) == (1.0, 1.0)
    terms = compute_rewards(s, ref, np.array([0.0]), CFG)
    # imitation = 0.6 r_joints + 0.3 + 0.1
    assert terms.imitation[0] == pytest.approx(0.6 * math.exp(-weight * 0.01) + 0.4, rel=1e-12)


@pytest.mark.parametrize("joint", ["ArmUpperR", "ArmLowerL", "PelvYR", "Neck", "Head"])
def test_uncontrolled_joints_do_not_count(joint):
    s = _base_state()
    ref = s.copy()
    ref[0, JOINT0 + JOINT_INDEX[joint]] += 0.5
    assert _imitation(s, ref)[0][0] == 1.0


def test_two_joint_errors_add_in_the_exponent():
    s = _base_state()
    ref = s.copy()
    ref[0, JOINT0 + JOINT_INDEX["LegLowerL"]] -= 0.2  # 0.09 × 0.04 = 0.0036
    ref[0, JOINT0 + JOINT_INDEX["ShoulderR"]] += 0.3  # 0.05 × 0.09 = 0.0045
    assert _imitation(s, ref)[0][0] == pytest.approx(math.exp(-0.0081), rel=1e-12)


def test_com_error():
    s = _base_state()
    ref = s.copy()
    ref[0, COM0 + 0] += 0.1  # 0.1 m in x: exp(-0.01) ≈ 0.99005
    r_joints, r_com, r_euler = _imitation(s, ref)
    assert r_com[0] == pytest.approx(math.exp(-0.01), rel=1e-12)
    assert (r_joints[0], r_euler[0]) == (1.0, 1.0)
    ref[0, COM0 + 2] -= 0.2  # plus 0.2 m in z: exp(-(0.01 + 0.04)) = exp(-0.05)
    assert _imitation(s, ref)[1][0] == pytest.approx(math.exp(-0.05), rel=1e-12)


def test_euler_error_and_wrap():
    s = _base_state()
    ref = s.copy()
    ref[0, EULER0 + 1] += 0.1  # pitch 0.1 rad: exp(-0.01)
    r_joints, r_com, r_euler = _imitation(s, ref)
    assert r_euler[0] == pytest.approx(math.exp(-0.01), rel=1e-12)
    assert (r_joints[0], r_com[0]) == (1.0, 1.0)
    # yaw pi - 0.05 vs -pi + 0.05 differ by 0.1 rad the short way round: exp(-0.01) again.
    s2, ref2 = s.copy(), s.copy()
    s2[0, EULER0 + 2], ref2[0, EULER0 + 2] = math.pi - 0.05, -math.pi + 0.05
    assert _imitation(s2, ref2)[2][0] == pytest.approx(math.exp(-0.01), rel=1e-9)


def test_imitation_is_batched():
    s = np.repeat(_base_state(), 3, axis=0)
    ref = s.copy()
    ref[1, COM0] += 0.1
    ref[2, JOINT0 + JOINT_INDEX["AnkleR"]] += 0.1
    r_joints, r_com, _ = _imitation(s, ref)
    np.testing.assert_allclose(r_joints, [1.0, 1.0, math.exp(-0.0009)], rtol=1e-12)
    np.testing.assert_allclose(r_com, [1.0, math.exp(-0.01), 1.0], rtol=1e-12)


# --- task terms (Eq. 20-23) ------------------------------------------------------------------------


def test_fast_velocity_reward():
    dx = np.array([0.01, 0.05, -0.01, 0.02, 0.0])
    # 50 × min(dx, 0.02): 0.5, 1.0 (capped), -0.5 (no floor), 1.0, 0
    np.testing.assert_allclose(fast_velocity_reward(dx, 0.02), [0.5, 1.0, -0.5, 1.0, 0.0])
    assert fast_velocity_reward(np.array([0.05]), 0.03)[0] == pytest.approx(1.5)


def test_track_velocity_reward():
    v_t = 0.313
    x_t = v_t * CONTROL_DT  # Eq. 21b: 0.313 m/s × 0.032 s = 0.010016 m
    assert x_t == pytest.approx(0.010016)
    r = track_velocity_reward(np.array([x_t, x_t + 0.001, x_t - 0.001, 0.0]), v_t)
    # exp(-1e5 × 0) = 1; exp(-1e5 × 1e-6) = exp(-0.1); exp(-1e5 × 0.010016²) ≈ exp(-10.03)
    np.testing.assert_allclose(
        r, [1.0, math.exp(-0.1), math.exp(-0.1), math.exp(-1e5 * x_t**2)], rtol=1e-9
    )


def test_heading_penalty():
    yaw = np.radians([0.0, 19.0, -19.0, 21.0, -21.0, 90.0])
    np.testing.assert_array_equal(heading_penalty(yaw, 20.0), [0, 0, 0, -1, -1, -1])
    np.testing.assert_array_equal(heading_penalty(yaw, 20.0, 2.5)[3:], [-2.5] * 3)


# --- the total (Eq. 19) ----------------------------------------------------------------------------


def test_total_fast():
    s = _base_state()
    s[0, EULER0 + 2] = 0.0
    terms = compute_rewards(s, s.copy(), np.array([0.01]), CFG)
    assert terms.r_velocity[0] == pytest.approx(0.5)
    assert terms.heading_penalty[0] == 0.0
    assert terms.task[0] == pytest.approx(0.5)
    # 0.62 × 1 + 0.38 × 0.5 = 0.81
    assert terms.total[0] == pytest.approx(0.81, rel=1e-12)


def test_total_with_heading_penalty():
    s = _base_state()
    s[0, EULER0 + 2] = 21.0 * DEG  # same yaw in the reference, so imitation stays 1
    terms = compute_rewards(s, s.copy(), np.array([0.01]), CFG)
    assert terms.heading_penalty[0] == -1.0
    assert terms.task[0] == pytest.approx(-0.5)  # 0.5 - 1
    assert terms.total[0] == pytest.approx(0.62 - 0.19, rel=1e-12)  # 0.62 × 1 + 0.38 × (-0.5)


def test_total_track_and_general_formula():
    cfg = dataclasses.replace(CFG, task="track", target_speed=0.25)
    rng = np.random.default_rng(3)
    s = rng.uniform(-0.4, 0.4, size=(8, STATE_DIM))
    ref = s + rng.normal(0, 0.05, size=s.shape)
    dx = rng.uniform(-0.01, 0.03, size=8)
    t = compute_rewards(s, ref, dx, cfg)
    np.testing.assert_allclose(t.r_velocity, np.exp(-1e5 * (dx - 0.25 * 0.032) ** 2))
    np.testing.assert_allclose(t.imitation, 0.6 * t.r_joints + 0.3 * t.r_com + 0.1 * t.r_euler)
    np.testing.assert_allclose(t.task, t.r_velocity + t.heading_penalty)
    np.testing.assert_allclose(t.total, 0.62 * t.imitation + 0.38 * t.task)
    assert set(t.as_dict()) == {
        "reward_r_joints", "reward_r_com", "reward_r_euler", "reward_imitation",
        "reward_r_velocity", "reward_heading_penalty", "reward_task", "reward_total",
    }  # fmt: skip


def test_custom_weights():
    w = RewardWeights(imitation=0.5, task=0.5)
    cfg = dataclasses.replace(CFG, rewards=w, l_max=0.03)
    s = _base_state()
    s[0, EULER0 + 2] = 0.0
    t = compute_rewards(s, s.copy(), np.array([0.04]), cfg)
    assert t.total[0] == pytest.approx(0.5 * 1.0 + 0.5 * 1.5)  # 50 × min(0.04, 0.03) = 1.5


# --- the env's reward is the sum of its terms ------------------------------------------------------


@pytest.mark.parametrize("task", ["fast", "track"])
def test_reward_sum(task):
    """Gymnasium-style: the terms in info add up to the reward env.step returns."""
    env = LormEnv(LormConfig(task=task, symmetry="none", init="rsi"))
    obs, _ = env.reset(seed=11)
    rng = np.random.default_rng(0)
    x_prev = float(env.sim.qpos[0, 0])
    es, rs = OBSERVATION_STRUCTURE["env_state"], OBSERVATION_STRUCTURE["reference_state"]
    checked = 0
    for _ in range(40):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-0.3, 0.3, 12))
        assert reward == info["reward_total"]
        assert reward == pytest.approx(
            0.62 * info["reward_imitation"] + 0.38 * info["reward_task"], rel=1e-12, abs=1e-12
        )
        assert info["reward_imitation"] == pytest.approx(
            0.6 * info["reward_r_joints"] + 0.3 * info["reward_r_com"]
            + 0.1 * info["reward_r_euler"], rel=1e-12
        )  # fmt: skip
        assert info["reward_task"] == pytest.approx(
            info["reward_r_velocity"] + info["reward_heading_penalty"], rel=1e-12, abs=1e-12
        )
        assert info["forward_step"] == pytest.approx(info["x_position"] - x_prev, abs=1e-15)
        if task == "fast":
            assert info["reward_r_velocity"] == pytest.approx(
                50 * min(info["forward_step"], 0.02), abs=1e-12
            )
        # The imitation terms recomputed from the observation (float32) agree.
        r_j, r_c, r_e = _imitation(obs[None, es].astype(float), obs[None, rs].astype(float))
        assert info["reward_r_joints"] == pytest.approx(r_j[0], abs=1e-5)
        assert info["reward_r_com"] == pytest.approx(r_c[0], abs=1e-5)
        assert info["reward_r_euler"] == pytest.approx(r_e[0], abs=1e-5)
        x_prev = info["x_position"]
        checked += 1
        if terminated or truncated:
            break
    assert checked >= 5


def test_velocity_reward_max_per_task():
    assert velocity_reward_max(dataclasses.replace(CFG, l_max=0.02)) == pytest.approx(1.0)
    assert velocity_reward_max(dataclasses.replace(CFG, task="track")) == 1.0
    cmd = LormConfig(task="command")
    c = cmd.command
    assert velocity_reward_max(cmd) == pytest.approx(c.vx_weight + c.vy_weight + c.wz_weight)
