"""Tests of the Gymnasium environment ``lorm/DarwinOP-v0`` (paper "General framework", "State space",
"Criterion for done" Eq. 28, "Methods of improvement")."""

from __future__ import annotations

import dataclasses
import math
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lorm.envs  # noqa: F401  (registers lorm/DarwinOP-v0)
from lorm.envs import ENV_ID, LormConfig, LormEnv, PushConfig, RewardWeights
from lorm.envs.core import OBSERVATION_STRUCTURE
from lorm.robot.constants import CONTROLLED_INDEX, DEG, HALF_PHASES, NUM_PHASES
from lorm.symmetry import mirror_action, mirror_state
from lorm.termination import TERMINATION_CAUSES
from lorm.terrain import TerrainConfig

ES = OBSERVATION_STRUCTURE["env_state"]
RS = OBSERVATION_STRUCTURE["reference_state"]
PH = OBSERVATION_STRUCTURE["phase"]
ZERO = np.zeros(12, dtype=np.float32)


def _env(**kw) -> LormEnv:
    return LormEnv(LormConfig(**kw))


def _reset_at_phase(env: LormEnv, want) -> int:
    """Reset with successive seeds until ``want(phase)``; returns the phase."""
    for seed in range(500):
        _, info = env.reset(seed=seed)
        if want(info["phase"]):
            return info["phase"]
    raise AssertionError("no seed gave the wanted phase")


def _quat_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([
        cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
    ])  # fmt: skip


# --- API -------------------------------------------------------------------------------------------


def test_check_env():
    env = gymnasium.make(ENV_ID)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*")  # unbounded Box is intended
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_spaces_and_make_overrides():
    env = gymnasium.make(ENV_ID, task="track", l_max=0.03)
    assert env.observation_space.shape == (71,) and env.observation_space.dtype == np.float32
    assert env.action_space.shape == (12,)
    np.testing.assert_array_equal(env.action_space.low, -1.0)
    np.testing.assert_array_equal(env.action_space.high, 1.0)
    cfg = env.unwrapped.config
    assert (cfg.task, cfg.l_max) == ("track", 0.03)
    obs, info = env.reset(seed=0)
    assert obs.shape == (71,) and obs.dtype == np.float32 and 0 <= info["phase"] < 18
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert isinstance(reward, float) and isinstance(terminated, bool)
    assert isinstance(truncated, bool) and info["termination"] in TERMINATION_CAUSES
    env.close()


def test_make_max_episode_steps_is_gymnasiums_time_limit():
    """gymnasium.make consumes ``max_episode_steps`` itself (a TimeLimit wrapper); the env's own
    limit is set through ``config``. Both truncate."""
    env = gymnasium.make(ENV_ID, max_episode_steps=3, init="fsi")
    assert env.unwrapped.config.max_episode_steps == 1000
    env.reset(seed=0)
    assert [env.step(ZERO)[3] for _ in range(3)] == [False, False, True]
    env = gymnasium.make(ENV_ID, config=LormConfig(max_episode_steps=3, init="fsi"))
    env.reset(seed=0)
    assert [env.step(ZERO)[3] for _ in range(3)] == [False, False, True]


def test_observation_structure_slices():
    assert LormEnv.observation_structure == OBSERVATION_STRUCTURE
    assert (ES, RS, PH) == (slice(0, 35), slice(35, 70), slice(70, 71))


# --- observation contents --------------------------------------------------------------------------


def test_observation_without_symmetry():
    env = _env(symmetry="none")
    for seed in range(6):
        obs, info = env.reset(seed=seed)
        for _ in range(12):
            phase = int(env.sim.phase[0])
            np.testing.assert_array_equal(obs[ES], env.sim.state[0].astype(np.float32))
            np.testing.assert_array_equal(
                obs[RS], env.sim.reference.states[phase].astype(np.float32)
            )
            assert obs[PH][0] == phase
            obs, _, terminated, truncated, info = env.step(ZERO)
            assert info["phase"] == int(env.sim.phase[0])
            if terminated or truncated:
                break
    assert env.sim.reference.metadata["symmetrized"] is False


@pytest.mark.parametrize("mirror", ["joints", "exact"])
def test_observation_with_state_action_symmetry(mirror):
    env = _env(symmetry="reference+state-action", mirror=mirror)
    assert env.sim.reference.metadata["symmetrized"] is True
    seen = set()
    for seed in range(8):
        obs, _ = env.reset(seed=seed)
        for _ in range(10):
            phase = int(env.sim.phase[0])
            seen.add(phase >= HALF_PHASES)
            state, ref = env.sim.state[0], env.sim.reference.states[phase]
            if phase >= HALF_PHASES:  # Fig. 6: both states mirrored, phase folded to 0-8
                state, ref = mirror_state(state, mirror), mirror_state(ref, mirror)
            np.testing.assert_array_equal(obs[ES], state.astype(np.float32))
            np.testing.assert_array_equal(obs[RS], ref.astype(np.float32))
            assert obs[PH][0] == phase % HALF_PHASES
            obs, _, terminated, truncated, _ = env.step(ZERO)
            if terminated or truncated:
                break
    assert seen == {False, True}


@pytest.mark.parametrize("symmetry", ["none", "reference"])
def test_rsi_state_matches_reference(symmetry):
    """At reset the robot is put in the recorded pose, so its state is the reference state.

    Exception: in the symmetrized half of the cycle the centre of mass of the mirrored pose is not
    quite the mirror of the recorded one (34 um in y), because the Neck and Head centres of mass lie
    1.4 mm and 0.1 mm off the centre line (FACTS §2): the robot itself is not exactly symmetric.
    """
    env = _env(symmetry=symmetry)
    for seed in range(30):
        obs, info = env.reset(seed=seed)
        diff = np.abs(env.sim.state[0] - env.sim.reference.states[info["phase"]])
        com = slice(12, 15)
        assert np.delete(diff, np.r_[com]).max() < 1e-9
        assert diff[com].max() < (1e-9 if symmetry == "none" else 1e-4)


# --- initialisation --------------------------------------------------------------------------------


def test_rsi_covers_all_phases():
    env = _env(init="rsi")
    phases = [env.reset(seed=s)[1]["phase"] for s in range(200)]
    assert set(phases) == set(range(NUM_PHASES))
    counts = np.bincount(phases, minlength=NUM_PHASES)
    assert counts.min() >= 3  # roughly uniform: 200 / 18 ≈ 11 per phase


def test_fsi_always_phase_zero():
    env = _env(init="fsi", symmetry="none")
    for s in range(20):
        obs, info = env.reset(seed=s)
        assert info["phase"] == 0 and obs[PH][0] == 0.0
        np.testing.assert_array_equal(env.sim.qpos[0], env.sim.reference.qpos[0])
        np.testing.assert_array_equal(env.sim.qvel[0], env.sim.reference.qvel[0])


def test_phase_advances_by_one():
    env = _env(init="rsi", symmetry="none")
    _, info = env.reset(seed=3)
    phase = info["phase"]
    for k in range(1, 25):
        obs, _, terminated, truncated, info = env.step(ZERO)
        assert info["phase"] == (phase + k) % NUM_PHASES
        assert obs[PH][0] == info["phase"]
        if terminated or truncated:
            break
    assert k >= 19  # the reference gait, unbiased, walks past one full cycle


# --- episode end (Eq. 28) --------------------------------------------------------------------------


def test_tilt_terminates():
    env = _env(init="fsi")
    env.reset(seed=0)
    env.sim.qpos[0, 3:7] = _quat_rpy(60 * DEG, 0.0, 0.0)
    _, _, terminated, truncated, info = env.step(ZERO)
    assert terminated and not truncated
    assert info["termination"] in ("tilt", "com_height")


def test_pitch_tilt_terminates():
    env = _env(init="fsi")
    env.reset(seed=0)
    env.sim.qpos[0, 3:7] = _quat_rpy(0.0, -60 * DEG, 0.0)
    _, _, terminated, _, info = env.step(ZERO)
    assert terminated and info["termination"] in ("tilt", "com_height")


def test_large_actions_fall():
    env = _env(init="fsi")
    env.reset(seed=0)
    for _ in range(200):
        _, _, terminated, truncated, info = env.step(np.ones(12))
        if terminated:
            break
    assert terminated and not truncated
    assert info["termination"] in ("tilt", "com_height", "heading")


def test_heading_terminates():
    env = _env(init="fsi")
    env.reset(seed=0)
    env.sim.qpos[0, 3:7] = _quat_rpy(0.0, 0.0, 70 * DEG)
    _, reward, terminated, truncated, info = env.step(ZERO)
    assert terminated and not truncated
    assert info["termination"] == "heading"
    assert info["reward_heading_penalty"] == -1.0  # |yaw| > 20 deg


def test_heading_within_limit_is_penalised_not_terminated():
    env = _env(init="fsi")
    env.reset(seed=0)
    env.sim.qpos[0, 3:7] = _quat_rpy(0.0, 0.0, 30 * DEG)
    _, _, terminated, _, info = env.step(ZERO)
    assert not terminated and info["termination"] == "none"
    assert info["reward_heading_penalty"] == -1.0


def test_truncation_at_max_episode_steps():
    env = _env(init="rsi", max_episode_steps=5)
    for seed in range(5):
        env.reset(seed=seed)
        for k in range(1, 6):
            _, _, terminated, truncated, info = env.step(ZERO)
            if terminated:
                break
            assert truncated == (k == 5), (seed, k)
        if not terminated:
            assert truncated and info["termination"] == "none"


@pytest.mark.parametrize("after", [0, 3])
@pytest.mark.parametrize("how", ["nan_qpos", "huge_qvel"])
def test_divergence_terminates(how, after, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to ./MUJOCO_LOG.TXT
    env = _env(init="fsi")
    env.reset(seed=0)
    for _ in range(after):
        env.step(ZERO)
    if how == "nan_qpos":
        env.sim.qpos[0, 10] = np.nan
    else:
        env.sim.qvel[0, :] = 1e9
    obs, reward, terminated, truncated, info = env.step(ZERO)
    assert terminated and not truncated
    assert info["diverged"] is True and info["termination"] == "diverged"
    assert reward == 0.0
    assert np.all(np.isfinite(obs))
    # The env recovers with a reset.
    obs, _ = env.reset(seed=1)
    assert np.all(np.isfinite(obs))
    _, _, terminated, _, info = env.step(ZERO)
    assert not terminated and info["diverged"] is False


def test_no_false_divergence():
    env = _env(init="rsi")
    for seed in range(4):
        env.reset(seed=seed)
        for _ in range(30):
            _, _, terminated, truncated, info = env.step(ZERO)
            assert info["diverged"] is False
            if terminated or truncated:
                break


# --- actions ---------------------------------------------------------------------------------------


def test_action_noise():
    targets = {}
    for std in (0.0, 0.05):
        env = _env(init="fsi", action_noise_std=std)
        for seed in (0, 1, 0):
            env.reset(seed=seed)
            env.step(ZERO)
            targets[std, seed] = targets.get((std, seed), []) + [env.sim.ctrl[0].copy()]
    ref0 = _env(init="fsi").sim.reference.actions[0]
    # Noise-free: the reference action, whatever the seed.
    np.testing.assert_array_equal(targets[0.0, 0][0], ref0)
    np.testing.assert_array_equal(targets[0.0, 1][0], ref0)
    # Noisy: differs between seeds, repeats with a seed, and only on the 12 controlled joints.
    a, b = targets[0.05, 0][0], targets[0.05, 1][0]
    assert np.all(a[CONTROLLED_INDEX] != b[CONTROLLED_INDEX])
    np.testing.assert_array_equal(targets[0.05, 0][0], targets[0.05, 0][1])
    others = np.setdiff1d(np.arange(20), CONTROLLED_INDEX)
    np.testing.assert_array_equal(a[others], ref0[others])
    assert 0.005 < np.std(a[CONTROLLED_INDEX] - ref0[CONTROLLED_INDEX]) < 0.2


def _expected_ctrl(env: LormEnv, phase: int, action: np.ndarray, mirrored: bool) -> np.ndarray:
    delta = np.clip(action, -1, 1) * env.config.action_scale
    if mirrored:
        delta = mirror_action(delta)
    target = env.sim.reference.actions[phase].copy()
    target[CONTROLLED_INDEX] += delta
    return np.clip(target, env.sim.ctrl_low, env.sim.ctrl_high)


ASYM_ACTION = np.array([0.9, -0.2, 0.5, 0.1, -0.7, 0.3, 0.4, -0.6, 0.05, 0.8, -0.3, 1.7])


def test_actions_bias_the_reference_without_symmetry():
    env = _env(symmetry="none")
    for want in (lambda p: p < HALF_PHASES, lambda p: p >= HALF_PHASES):
        phase = _reset_at_phase(env, want)
        env.step(ASYM_ACTION)
        np.testing.assert_array_equal(
            env.sim.ctrl[0], _expected_ctrl(env, phase, ASYM_ACTION, False)
        )


def test_state_action_symmetry_mirrors_applied_action():
    env = _env(symmetry="reference+state-action")
    phase = _reset_at_phase(env, lambda p: p >= HALF_PHASES)
    env.step(ASYM_ACTION)
    expected = _expected_ctrl(env, phase, ASYM_ACTION, True)
    np.testing.assert_array_equal(env.sim.ctrl[0], expected)
    assert not np.allclose(expected, _expected_ctrl(env, phase, ASYM_ACTION, False))
    # In the first half the policy output goes to the adder unchanged.
    phase = _reset_at_phase(env, lambda p: p < HALF_PHASES)
    env.step(ASYM_ACTION)
    np.testing.assert_array_equal(env.sim.ctrl[0], _expected_ctrl(env, phase, ASYM_ACTION, False))


def test_bad_actions_are_refused():
    env = _env()
    env.reset(seed=0)
    bad = ZERO.copy()
    bad[4] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        env.step(bad)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(11))


# --- pushes ----------------------------------------------------------------------------------------


def test_pushes_schedule():
    pushes = PushConfig(force_x=5.0, force_y=0.0, random=False, interval=10, duration=3, start=2)
    env = _env(init="fsi", pushes=pushes)
    env.reset(seed=0)
    torso = env.sim.index.torso
    steps = 0
    for k in range(25):  # k: the step counter before the step; the push acts during step k
        _, _, terminated, truncated, info = env.step(ZERO)
        on = k >= 2 and (k - 2) % 10 < 3  # steps 2, 3, 4, 12, 13, 14, 22, 23, 24
        expected = np.array([5.0, 0.0, 0.0]) if on else np.zeros(3)
        np.testing.assert_array_equal(info["push_force"], expected, err_msg=f"step {k}")
        np.testing.assert_array_equal(env.sim.xfrc[0, torso], np.r_[expected, 0.0, 0.0, 0.0])
        others = np.delete(np.arange(env.model.nbody), torso)
        np.testing.assert_array_equal(env.sim.xfrc[0, others], 0.0)
        steps += 1
        if terminated or truncated:
            break
    assert steps >= 15
    # A reset clears the push.
    env.reset(seed=0)
    np.testing.assert_array_equal(env.sim.xfrc[0], 0.0)


def test_random_pushes_are_bounded_and_constant_during_a_push():
    pushes = PushConfig(force_x=10.0, force_y=6.0, random=True, interval=5, duration=2, start=0)
    env = _env(init="fsi", pushes=pushes)
    env.reset(seed=4)
    forces = []
    for _ in range(20):
        _, _, terminated, truncated, info = env.step(ZERO)
        forces.append(info["push_force"])
        if terminated or truncated:
            break
    forces = np.array(forces)
    assert len(forces) >= 10
    assert np.all(np.abs(forces[:, 0]) <= 10) and np.all(np.abs(forces[:, 1]) <= 6)
    np.testing.assert_array_equal(forces[:, 2], 0.0)
    for start in range(0, len(forces) - 1, 5):
        np.testing.assert_array_equal(forces[start], forces[start + 1])  # held for 2 steps
        assert np.any(forces[start] != 0)
        if start + 2 < len(forces):
            np.testing.assert_array_equal(forces[start + 2 : start + 5], 0.0)
    assert not np.array_equal(forces[0], forces[5])  # a new draw for each push


def _push_draws(
    axes: str,
    fx: float = 10.0,
    fy: float = 6.0,
    pushes: int = 40,
    min_scale: float = 0.0,
    fore_aft_prob: float = 0.5,
) -> np.ndarray:
    """The force of each of ``pushes`` random pushes (one step each, every step)."""
    cfg = PushConfig(
        force_x=fx, force_y=fy, random=True, axes=axes, interval=1, duration=1, start=0,
        min_scale=min_scale, fore_aft_prob=fore_aft_prob,
    )  # fmt: skip
    env = _env(init="fsi", pushes=cfg)
    env.reset(seed=7)
    forces = []
    while len(forces) < pushes:
        _, _, terminated, truncated, info = env.step(ZERO)
        forces.append(info["push_force"])
        if terminated or truncated:
            env.reset()
    return np.array(forces)


def test_random_pushes_along_one_axis_at_a_time():
    """The paper's pushes: up to 10 N fore-aft *or* up to 6 N sideways, never both at once."""
    forces = _push_draws("one")
    fore_aft, sideways = forces[:, 0] != 0, forces[:, 1] != 0
    assert not np.any(fore_aft & sideways)
    assert np.all(fore_aft | sideways)
    assert 10 <= fore_aft.sum() <= 30  # even odds of the two axes over 40 pushes
    assert np.all(np.abs(forces[:, 0]) <= 10) and np.all(np.abs(forces[:, 1]) <= 6)
    # with one force zero every push is along the other axis
    only_x = _push_draws("one", fy=0.0, pushes=10)
    assert np.all(only_x[:, 0] != 0) and np.all(only_x[:, 1] == 0)


def test_random_pushes_fore_aft_odds():
    """PushConfig.fore_aft_prob: the odds of a fore-aft push with axes "one"; 0 and 1 leave one
    axis, and any odds keep one axis at a time and the sizes in range."""
    for odds, low, high in ((0.0, 0, 0), (1.0, 120, 120), (0.8, 84, 108), (0.2, 12, 36)):
        forces = _push_draws("one", pushes=120, fore_aft_prob=odds)
        fore_aft, sideways = forces[:, 0] != 0, forces[:, 1] != 0
        assert not np.any(fore_aft & sideways) and np.all(fore_aft | sideways), odds
        assert low <= fore_aft.sum() <= high, (odds, fore_aft.sum())
        assert np.all(np.abs(forces[:, 0]) <= 10) and np.all(np.abs(forces[:, 1]) <= 6)
    # the paper's even odds draw the axis as before the option existed: this sequence of axes
    # (x fore-aft, y sideways) was recorded with the code before it, seed 7
    even = _push_draws("one", pushes=40, fore_aft_prob=0.5)
    axes = "".join("x" if force[0] != 0 else "y" for force in even)
    assert axes == "yyxyyxyyyyyyyxxxxyxyxxxxyyyxxyyyxyxxyxyx"
    for bad in (-0.1, 1.5, "most"):
        with pytest.raises(ValueError, match=r"pushes.fore_aft_prob must be in \[0, 1\]"):
            PushConfig(force_x=1.0, fore_aft_prob=bad)


def test_random_pushes_on_both_axes_together():
    forces = _push_draws("both")
    assert np.all((forces[:, 0] != 0) & (forces[:, 1] != 0))


def test_random_pushes_min_scale_keeps_them_large():
    """PushConfig.min_scale: every size in [min_scale, 1] x force, both signs drawn; the same
    generator draws as without it, so each push keeps its sign and only its size grows."""
    paper = _push_draws("both", pushes=60)
    large = _push_draws("both", pushes=60, min_scale=0.6)
    for axis, force in ((0, 10.0), (1, 6.0)):
        size = np.abs(large[:, axis])
        assert np.all(size >= 0.6 * force - 1e-9) and np.all(size <= force + 1e-9)
        assert np.any(large[:, axis] > 0) and np.any(large[:, axis] < 0)
        np.testing.assert_array_equal(np.sign(large[:, axis]), np.sign(paper[:, axis]))
        np.testing.assert_allclose(size, 0.6 * force + 0.4 * np.abs(paper[:, axis]))
    assert np.mean(np.abs(paper[:, 0]) < 6.0) > 0.3  # the paper's draw is often small


def test_bad_push_min_scale():
    for bad in (-0.1, 1.5, "big"):
        with pytest.raises(ValueError, match=r"pushes.min_scale must be in \[0, 1\]"):
            PushConfig(force_x=1.0, min_scale=bad)


def test_no_pushes_by_default():
    env = _env(init="fsi")
    env.reset(seed=0)
    for _ in range(5):
        _, _, _, _, info = env.step(ZERO)
        np.testing.assert_array_equal(info["push_force"], 0.0)
    np.testing.assert_array_equal(env.sim.xfrc[0], 0.0)


# --- determinism -----------------------------------------------------------------------------------


def _trajectory(seed: int, steps: int = 50, **kw) -> np.ndarray:
    cfg = LormConfig(
        init="rsi", action_noise_std=0.01,
        pushes=PushConfig(force_x=3.0, force_y=2.0, interval=10, duration=3, start=5), **kw,
    )  # fmt: skip
    env = LormEnv(cfg)
    rng = np.random.default_rng(99)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 12))
        out.append(np.r_[obs, reward])
        if terminated or truncated:
            obs, _ = env.reset()
            out.append(obs)
    return np.concatenate(out)


def test_same_seed_same_trajectory():
    a, b = _trajectory(5), _trajectory(5)
    np.testing.assert_array_equal(a, b)


def test_different_seed_different_trajectory():
    a, b = _trajectory(5), _trajectory(6)
    assert a.shape != b.shape or not np.array_equal(a, b)


def test_config_seed_seeds_the_env():
    cfg = LormConfig(seed=17)
    phases = [LormEnv(cfg).reset()[1]["phase"] for _ in range(2)]
    assert phases[0] == phases[1] == LormEnv().reset(seed=17)[1]["phase"]


# --- configuration ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "field, value",
    [
        ("task", "walk"), ("symmetry", "x"), ("init", "random"), ("mirror", "y"),
        ("servo", "nope"), ("l_max", -1), ("target_speed", 0.0), ("action_scale", 0),
        ("action_noise_std", -0.1), ("max_episode_steps", 0), ("max_episode_steps", 2.5),
        ("substeps", 0), ("tilt_limit_deg", 200.0), ("heading_limit_deg", 0.0),
    ],
)  # fmt: skip
def test_bad_config_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        LormConfig(**{field: value})
    if field != "max_episode_steps":  # that keyword belongs to gymnasium.make itself
        with pytest.raises(ValueError, match=field):
            gymnasium.make(ENV_ID, **{field: value})


@pytest.mark.parametrize("recovery", ["imitation", "all"])
def test_push_recovery_window_pays_in_full(recovery):
    """PushConfig.recovery_steps: from each push's start, for that many steps, the total counts
    R_I = 1 (and with recovery="all" the velocity reward at its maximum, 50 L_max for ``fast``);
    outside the window it is Eq. 19 with the measured terms. The physics is untouched."""
    pushes = PushConfig(force_x=5.0, random=False, interval=10, duration=3, start=2)
    freed = dataclasses.replace(pushes, recovery_steps=6, recovery=recovery)
    plain, free = _env(init="fsi", pushes=pushes), _env(init="fsi", pushes=freed)
    plain.reset(seed=0)
    free.reset(seed=0)
    rng = np.random.default_rng(1)
    below_max = 0  # window steps where paying the velocity maximum is a change
    for k in range(20):
        action = rng.uniform(-0.5, 0.5, 12)
        obs_a, reward_a, *_, info_a = plain.step(action)
        obs_b, reward_b, *_, info_b = free.step(action)
        np.testing.assert_array_equal(obs_a, obs_b)  # same physics, same observation
        assert info_a["reward_imitation"] == info_b["reward_imitation"]
        in_window = k >= 2 and (k - 2) % 10 < 6  # steps 2-7 and 12-17
        if in_window:
            assert info_b["reward_imitation"] < 1.0  # so paying 1 is a change
            task = info_b["reward_task"]
            if recovery == "all":
                below_max += info_b["reward_r_velocity"] < 50.0 * free.config.l_max
                task = 50.0 * free.config.l_max + info_b["reward_heading_penalty"]
            assert reward_b == pytest.approx(0.62 + 0.38 * task, rel=1e-12)
        else:
            assert reward_b == reward_a, f"step {k}"
    assert recovery == "imitation" or below_max >= 3


def test_bad_push_recovery_steps():
    with pytest.raises(ValueError, match=r"pushes.recovery_steps must be in \[0, interval=10\]"):
        PushConfig(force_x=1.0, interval=10, recovery_steps=11)
    with pytest.raises(ValueError, match="pushes.recovery_steps must be an integer"):
        PushConfig(force_x=1.0, recovery_steps=2.5)
    with pytest.raises(ValueError, match="pushes.recovery must be one of imitation, all; got 'x'"):
        PushConfig(force_x=1.0, recovery="x")


def test_bad_reward_weights():
    with pytest.raises(ValueError, match="rewards.imitation"):
        LormConfig(rewards=RewardWeights(imitation=0.7, task=0.38))
    with pytest.raises(ValueError, match="rewards.com"):
        LormConfig(rewards=RewardWeights(com=-0.3))


def test_bad_terrain_and_pushes():
    with pytest.raises(ValueError, match="terrain"):
        LormConfig(terrain=TerrainConfig(name="moon"))
    with pytest.raises(ValueError, match="terrain"):
        LormConfig(terrain="plain")
    with pytest.raises(ValueError, match="interval"):
        LormConfig(pushes=PushConfig(force_x=1.0, interval=0))
    with pytest.raises(ValueError, match="duration"):
        LormConfig(pushes=PushConfig(force_x=1.0, interval=5, duration=6))
    with pytest.raises(ValueError, match="pushes.axes must be one of one, both"):
        LormConfig(pushes=PushConfig(force_x=1.0, axes="diagonal"))


def test_config_variants_are_replaced_not_mutated():
    cfg = LormConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.task = "track"  # type: ignore[misc]
    assert dataclasses.replace(cfg, task="track").task == "track" and cfg.task == "fast"


def test_render_mode_is_checked():
    with pytest.raises(ValueError, match="render_mode"):
        LormEnv(render_mode="human")
