"""Tests of the left/right mirror maps (paper "Symmetrization of actions and states"; FACTS §1c)."""

from __future__ import annotations

import numpy as np
import pytest

from lorm.robot.constants import (
    CONTROLLED_INDEX,
    CONTROLLED_JOINTS,
    JOINT_INDEX,
    LEFT_RIGHT_PAIRS,
    NUM_CONTROLLED,
    NUM_JOINTS,
)
from lorm.robot.state import STATE_DIM, STATE_LAYOUT
from lorm.symmetry import (
    MIRROR_MODES,
    mirror_action,
    mirror_free_joint,
    mirror_joints,
    mirror_state,
)

RNG = np.random.default_rng(1234)
J = JOINT_INDEX


def test_sizes():
    assert NUM_JOINTS == 20 and NUM_CONTROLLED == 12 and STATE_DIM == 35
    assert STATE_LAYOUT["joint_pos"] == slice(15, 35)


# --- involutions: mirror(mirror(x)) == x -----------------------------------------------------------


def test_mirror_joints_is_involution():
    q = RNG.normal(size=(7, NUM_JOINTS))
    np.testing.assert_array_equal(mirror_joints(mirror_joints(q)), q)
    assert not np.array_equal(mirror_joints(q), q)


def test_mirror_action_is_involution():
    a = RNG.uniform(-1, 1, size=(5, NUM_CONTROLLED))
    np.testing.assert_array_equal(mirror_action(mirror_action(a)), a)
    assert not np.array_equal(mirror_action(a), a)


@pytest.mark.parametrize("mode", MIRROR_MODES)
def test_mirror_state_is_involution(mode):
    s = RNG.normal(size=(6, STATE_DIM))
    np.testing.assert_array_equal(mirror_state(mirror_state(s, mode), mode), s)
    assert mirror_state(s, mode).shape == s.shape


def test_mirror_free_joint_is_involution():
    p, v = RNG.normal(size=(4, 7)), RNG.normal(size=(4, 6))
    p2, v2 = mirror_free_joint(*mirror_free_joint(p, v))
    np.testing.assert_array_equal(p2, p)
    np.testing.assert_array_equal(v2, v)


# --- specific values -------------------------------------------------------------------------------


def test_mirror_joints_values():
    q = np.arange(1.0, NUM_JOINTS + 1)  # q_i = i + 1, all distinct
    m = mirror_joints(q)
    # ShoulderR (1) and ShoulderL (2) swap with negation: m_R = -q_L, m_L = -q_R.
    assert m[J["ShoulderR"]] == -2.0
    assert m[J["ShoulderL"]] == -1.0
    for right, left in LEFT_RIGHT_PAIRS:
        assert m[J[right]] == -q[J[left]]
        assert m[J[left]] == -q[J[right]]
    assert m[J["Neck"]] == -q[J["Neck"]]  # yaw of the head flips
    assert m[J["Head"]] == q[J["Head"]]  # pitch of the head is kept


def test_mirrored_symmetric_pose_is_itself():
    """A pose with q_L = -q_R (FACTS §1c: mirror-image pose), Neck 0, is its own mirror."""
    q = np.zeros(NUM_JOINTS)
    for k, (right, left) in enumerate(LEFT_RIGHT_PAIRS):
        q[J[right]], q[J[left]] = 0.1 * (k + 1), -0.1 * (k + 1)
    q[J["Head"]] = 0.3
    np.testing.assert_array_equal(mirror_joints(q), q)


def test_mirror_action_matches_mirror_joints_on_controlled():
    """mirror_action(q[CONTROLLED_INDEX]) == mirror_joints(q)[CONTROLLED_INDEX]."""
    q = RNG.normal(size=(9, NUM_JOINTS))
    np.testing.assert_array_equal(
        mirror_action(q[:, CONTROLLED_INDEX]), mirror_joints(q)[:, CONTROLLED_INDEX]
    )
    a = np.arange(1.0, NUM_CONTROLLED + 1)
    m = mirror_action(a)
    idx = {n: i for i, n in enumerate(CONTROLLED_JOINTS)}
    assert m[idx["ShoulderR"]] == -a[idx["ShoulderL"]]
    assert m[idx["FootL"]] == -a[idx["FootR"]]


def test_mirror_state_joints_mode_only_touches_joints():
    s = RNG.normal(size=STATE_DIM)
    m = mirror_state(s, "joints")
    np.testing.assert_array_equal(m[:15], s[:15])  # "other dimensions remained unchanged"
    np.testing.assert_array_equal(m[15:], mirror_joints(s[15:]))


def test_mirror_state_exact_values():
    s = np.arange(1.0, STATE_DIM + 1)
    m = mirror_state(s, "exact")
    # base y, roll, yaw, v_y, omega_x, omega_z, com y are negated; the rest kept.
    negated = {1, 3, 5, 7, 9, 11, 13}
    for i in range(15):
        assert m[i] == (-s[i] if i in negated else s[i]), i
    np.testing.assert_array_equal(m[15:], mirror_joints(s[15:]))


def test_mirror_free_joint_values():
    p = np.array([1.0, 2.0, 3.0, 0.5, 0.1, 0.2, 0.3])
    v = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    mp, mv = mirror_free_joint(p, v)
    np.testing.assert_array_equal(mp, [1.0, -2.0, 3.0, 0.5, -0.1, 0.2, -0.3])
    np.testing.assert_array_equal(mv, [1.0, -2.0, 3.0, -4.0, 5.0, -6.0])


def test_unknown_mode_lists_choices():
    with pytest.raises(ValueError, match="joints, exact") as exc:
        mirror_state(np.zeros(STATE_DIM), "bogus")
    assert "bogus" in str(exc.value)
