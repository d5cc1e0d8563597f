"""Tests of the SB3 vector env LormVecEnv: the same as N single LormEnv's, with SB3's auto-reset."""

from __future__ import annotations

import numpy as np
import pytest

from lorm.envs import LormConfig, LormEnv, PushConfig
from lorm.vec import LormVecEnv

N = 4
SEED = 100
STEPS = 60
# Short episodes, noise and pushes, so that 60 steps see time-outs, falls and every rng in use.
CFG = LormConfig(
    max_episode_steps=20, action_noise_std=0.01,
    pushes=PushConfig(force_x=4.0, force_y=2.0, interval=7, duration=2, start=3),
)  # fmt: skip


def _actions() -> np.ndarray:
    return np.random.default_rng(2024).uniform(-1, 1, size=(STEPS, N, 12)).astype(np.float32)


def _run_vec(nthread: int):
    vec = LormVecEnv(CFG, num_envs=N, nthread=nthread)
    assert vec.seed(SEED) == [SEED + i for i in range(N)]  # SB3: env i gets seed + i
    out = {"reset": vec.reset(), "obs": [], "rew": [], "done": [], "infos": []}
    for a in _actions():
        obs, rew, done, infos = vec.step(a)
        out["obs"].append(obs)
        out["rew"].append(rew)
        out["done"].append(done)
        out["infos"].append(infos)
    vec.close()
    return out


def _run_single(i: int):
    """Env i as a single Gymnasium env, reset the way SB3's DummyVecEnv would."""
    env = LormEnv(CFG)
    obs0, _ = env.reset(seed=SEED + i)
    out = {"reset": obs0, "obs": [], "rew": [], "done": [], "infos": []}
    for a in _actions()[:, i]:
        obs, rew, terminated, truncated, info = env.step(a)
        done = terminated or truncated
        if done:
            info["terminal_observation"] = obs
            info["TimeLimit.truncated"] = truncated and not terminated
            obs, _ = env.reset()
        out["obs"].append(obs)
        out["rew"].append(rew)
        out["done"].append(done)
        out["infos"].append(info)
    return out


@pytest.fixture(scope="module")
def vec_run():
    return _run_vec(nthread=1)


@pytest.fixture(scope="module")
def single_runs():
    return [_run_single(i) for i in range(N)]


def test_reset_and_step_shapes():
    vec = LormVecEnv(CFG, num_envs=N, nthread=1)
    vec.seed(0)
    obs = vec.reset()
    assert obs.shape == (N, 71) and obs.dtype == np.float32
    assert vec.observation_space.shape == (71,) and vec.action_space.shape == (12,)
    assert vec.num_envs == N
    obs, rew, done, infos = vec.step(np.zeros((N, 12), dtype=np.float32))
    assert obs.shape == (N, 71) and obs.dtype == np.float32
    assert rew.shape == (N,) and rew.dtype == np.float32
    assert done.shape == (N,) and done.dtype == bool
    assert isinstance(infos, list) and len(infos) == N
    for info in infos:
        assert {"reward_total", "phase", "termination", "diverged", "push_force"} <= set(info)
        assert isinstance(info["phase"], int)
    assert vec.get_attr("config") == [CFG] * N
    assert vec.env_is_wrapped(object) == [False] * N
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((N - 1, 12)))


def test_vec_equals_single_envs(vec_run, single_runs):
    np.testing.assert_array_equal(vec_run["reset"], np.stack([s["reset"] for s in single_runs]))
    for t in range(STEPS):
        for i, single in enumerate(single_runs):
            where = f"step {t}, env {i}"
            np.testing.assert_array_equal(vec_run["obs"][t][i], single["obs"][t], err_msg=where)
            assert vec_run["rew"][t][i] == np.float32(single["rew"][t]), where
            assert vec_run["done"][t][i] == single["done"][t], where
            vi, si = vec_run["infos"][t][i], single["infos"][t]
            assert set(vi) == set(si), where
            for key in si:
                np.testing.assert_array_equal(vi[key], si[key], err_msg=f"{where}: {key}")


def test_auto_resets_happen(vec_run):
    """The run covers both kinds of episode end, so the comparison above tests auto-resets."""
    dones = np.array(vec_run["done"])
    assert dones.sum() >= N
    infos = [vec_run["infos"][t][i] for t, i in zip(*np.nonzero(dones), strict=True)]
    truncs = [info["TimeLimit.truncated"] for info in infos]
    assert any(truncs) and not all(truncs)
    # Every non-done step has no terminal observation.
    for t in range(STEPS):
        for i in range(N):
            assert ("terminal_observation" in vec_run["infos"][t][i]) == dones[t, i]


def test_time_limit_truncated_flag(vec_run):
    """True exactly on time-outs (20 steps since the reset, no fall), False on falls."""
    since_reset = np.zeros(N, dtype=int)
    for t in range(STEPS):
        since_reset += 1
        for i in range(N):
            info = vec_run["infos"][t][i]
            if not vec_run["done"][t][i]:
                assert since_reset[i] < 20
                continue
            if info["TimeLimit.truncated"]:
                assert since_reset[i] == 20 and info["termination"] == "none"
            else:
                assert info["termination"] != "none"
            term = info["terminal_observation"]
            assert term.shape == (71,) and term.dtype == np.float32
            # The returned observation is the new episode's first: not the terminal one.
            assert not np.array_equal(term, vec_run["obs"][t][i])
            since_reset[i] = 0


def test_threads_are_bit_identical(vec_run):
    two = _run_vec(nthread=2)
    np.testing.assert_array_equal(two["reset"], vec_run["reset"])
    np.testing.assert_array_equal(np.array(two["obs"]), np.array(vec_run["obs"]))
    np.testing.assert_array_equal(np.array(two["rew"]), np.array(vec_run["rew"]))
    np.testing.assert_array_equal(np.array(two["done"]), np.array(vec_run["done"]))
    for t in range(STEPS):
        for i in range(N):
            a, b = two["infos"][t][i], vec_run["infos"][t][i]
            assert set(a) == set(b)
            for key in a:
                np.testing.assert_array_equal(a[key], b[key])


def test_diverged_env_is_reset_without_touching_others(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to ./MUJOCO_LOG.TXT
    vec = LormVecEnv(LormConfig(init="fsi"), num_envs=3, nthread=1)
    vec.seed(0)
    vec.reset()
    vec.sim.qpos[1, 10] = np.nan
    obs, rew, done, infos = vec.step(np.zeros((3, 12)))
    assert done.tolist() == [False, True, False]
    assert infos[1]["diverged"] and infos[1]["termination"] == "diverged"
    assert infos[1]["TimeLimit.truncated"] is False
    assert np.all(np.isfinite(obs)) and rew[1] == 0.0
    assert infos[0]["reward_total"] == infos[2]["reward_total"]  # same seed-free FSI start


def test_unseeded_resets_differ_and_stagger():
    vec = LormVecEnv(LormConfig(), num_envs=8, nthread=1, stagger=True)
    vec.seed(3)
    vec.reset()
    assert len(set(vec.sim.phase.tolist())) > 1
    assert len(set(vec.sim.steps.tolist())) > 1
    assert np.all((vec.sim.steps >= 0) & (vec.sim.steps < 1000))


def test_get_state_set_state_continues_bit_identically(tmp_path):
    """A fresh env given a running env's state (through an .npz file, as a checkpoint holds it)
    takes the same next steps: simulation state, randomized model, commands, pushes, latency,
    observation noise and every generator."""
    from pathlib import Path

    from lorm.cli import read_config_file
    from lorm.envs.config import config_from_dict

    # examples/walk.toml merged over its base, as lorm train reads it
    walk = read_config_file(Path(__file__).parents[1] / "examples/walk.toml")["env"]
    walk.update(max_episode_steps=25)
    walk["randomization"]["ramp_steps"] = 100
    walk["command"].update(resample_min=5, resample_max=10)
    walk["pushes"].update(interval=7, duration=2, start=3)
    actions = np.random.default_rng(7).uniform(-1, 1, size=(40, N, 12))
    states = []
    for cfg in (CFG, config_from_dict(walk)):
        envs = [LormVecEnv(cfg, num_envs=N, nthread=1, stagger=True) for _ in range(2)]
        envs[0].seed(SEED)
        envs[0].reset()
        for k, a in enumerate(actions[:20]):
            envs[0].set_curriculum_steps(k * N)
            envs[0].step(a)
        states.append(envs[0].get_state())
        np.savez(tmp_path / "state.npz", **states[-1])
        envs[1].seed(SEED + 1)  # dropped by set_state
        with np.load(tmp_path / "state.npz") as z:
            envs[1].set_state(dict(z))
        resets = 0
        for a in actions[20:]:
            (o0, r0, d0, i0), (o1, r1, d1, i1) = (env.step(a) for env in envs)
            np.testing.assert_array_equal(o0, o1)
            np.testing.assert_array_equal(r0, r1)
            np.testing.assert_array_equal(d0, d1)
            assert [i["termination"] for i in i0] == [i["termination"] for i in i1]
            resets += int(d0.sum())
        assert resets > 0  # the restored generators drew new episodes too
    with pytest.raises(ValueError, match="env state: mj_state has shape"):
        LormVecEnv(CFG, num_envs=N + 1, nthread=1).set_state(states[0])
    with pytest.raises(ValueError, match="randomized field model.actuator_biasprm is not"):
        LormVecEnv(CFG, num_envs=N, nthread=1).set_state(states[1])
