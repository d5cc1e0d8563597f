"""Task "command" (velocity commands, the commanded reference grid) and domain randomization."""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lorm.envs  # noqa: F401  (registers lorm/DarwinOP-v0)
from lorm.envs import ENV_ID, LormConfig
from lorm.envs.config import CommandConfig, RandomizationConfig, config_from_dict, config_to_dict
from lorm.envs.core import (
    COMMAND_MIRROR,
    OBS_DIM,
    STATE_DIM,
    LormBatch,
    observation_size,
    observation_structure,
)
from lorm.evaluation.metrics import body_velocities, compute_metrics
from lorm.evaluation.rollout import Rollout
from lorm.evaluation.runner import evaluation_config, run_episode, run_episodes
from lorm.reference.commanded import ENGINE_GRID, engine_command, load_reference_grid
from lorm.rewards import command_velocity_terms
from lorm.robot.constants import CONTROL_DT, HALF_PHASES, NUM_PHASES
from lorm.robot.state import STATE_LAYOUT, quat_to_euler
from lorm.symmetry import mirror_state
from lorm.terrain import TerrainConfig

YAW = STATE_LAYOUT["euler"].start + 2
MIXED = (
    TerrainConfig("plain"),
    TerrainConfig("slope-up", angle=0.1),
    TerrainConfig("uneven", seed=1),
)
RANDOM = RandomizationConfig(
    mass_scale=(0.85, 1.15), friction=(0.4, 1.6), kp_scale=(0.75, 1.25),
    damping_scale=(0.5, 2.0), frictionloss_scale=(0.5, 2.0), obs_noise=1.0, latency_max=1.0,
    terrains=MIXED,
)  # fmt: skip


def _cmd(**kw) -> LormConfig:
    return LormConfig(task="command", **kw)


# --- config ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"vx_range": (0.5, 0.1)}, "vx_range"),
        ({"vy_range": (-1.0, 0.1)}, "vy_range"),
        ({"zero_prob": 1.5}, "zero_prob"),
        ({"resample_min": 10, "resample_max": 5}, "resample"),
        ({"fixed": (0.1, 0.0)}, "fixed"),
        ({"fixed": (float("nan"), 0.0, 0.0)}, "fixed"),
        ({"schedule": ((1.0, 0.1, 0, 0),)}, "start at 0"),
        ({"schedule": ((0.0, 0.1, 0, 0), (0.0, 0.2, 0, 0))}, "increase"),
        ({"schedule": ((0.0, 0.1, 0),)}, "4 finite numbers"),
        ({"fixed": (0.1, 0, 0), "schedule": ((0.0, 0.1, 0, 0),)}, "both"),
        ({"reference": "magic"}, "command.reference"),
        ({"vy_sigma": 0.0}, "vy_sigma"),
        ({"observe_velocity": "yes"}, "command.observe_velocity must be true or false"),
    ],
)
def test_bad_command_config_names_the_field(changes, message):
    with pytest.raises(ValueError, match=message):
        CommandConfig(**changes)


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"mass_scale": (1.2, 0.8)}, "mass_scale"),
        ({"friction": (0.0, 1.0)}, "friction"),
        ({"obs_noise": -1.0}, "obs_noise"),
        ({"latency_max": 2.0}, "latency_max"),
        ({"terrains": ({"name": "lava"},)}, "unknown terrain"),
        ({"terrains": (TerrainConfig("uneven"), TerrainConfig("uneven", seed=2))}, "one uneven"),
    ],
)
def test_bad_randomization_config_names_the_field(changes, message):
    with pytest.raises(ValueError, match=message):
        RandomizationConfig(**changes)


def test_command_task_needs_the_exact_mirror():
    with pytest.raises(ValueError, match="mirror 'exact'"):
        _cmd(mirror="joints")
    with pytest.raises(ValueError, match="reference\\+state-action"):
        _cmd(symmetry="reference")


def test_config_round_trips_through_plain_data():
    cfg = _cmd(
        command=CommandConfig(schedule=((0.0, 0.1, 0.0, 0.0), (2.0, 0.3, 0.0, 0.2))),
        randomization=RANDOM,
    )
    data = json.loads(json.dumps(config_to_dict(cfg)))
    assert config_from_dict(data) == cfg


# --- the commanded reference ---------------------------------------------------------------------


def test_engine_command_is_clipped_to_the_grid():
    e = engine_command(np.array([[10.0, -10.0, 10.0], [0.0, 0.0, 0.0]]))
    assert e[0].tolist() == [ENGINE_GRID[k][i] for k, i in
                             (("x_move_m", -1), ("y_move_m", 0), ("a_move_rad", -1))]  # fmt: skip
    assert np.all(e[1] == 0.0)


def test_grid_lookup_at_a_grid_point_is_the_recorded_cycle():
    grid = load_reference_grid()
    ix, iy, ia = ENGINE_GRID["x_move_m"].index(0.02), 1, 2  # x 20 mm, no side step or turn
    cmd = np.array([[ENGINE_GRID["x_move_m"][ix] / engine_command(np.array([1.0, 0, 0]))[0], 0, 0]])
    ref = grid.lookup(cmd, symmetrized=False)
    np.testing.assert_allclose(ref["actions"][0], grid.actions[ix, iy, ia], atol=1e-12)
    states = grid.states[ix, iy, ia].copy()
    states[:, YAW] = 0.0
    np.testing.assert_allclose(ref["states"][0], states, atol=1e-12)


def test_a_backward_command_gets_the_engines_backward_steps():
    """v_x < 0 maps to the engine's backward steps (x_move -10 and -20 mm), and every cycle
    recorded there, with each side step and turn, walked backward (its measured v_x < 0)."""
    grid = load_reference_grid()
    assert engine_command(np.array([[-1.0, 0, 0]]))[0, 0] == ENGINE_GRID["x_move_m"][0] == -0.02
    assert engine_command(np.array([[-0.02, 0, 0]]))[0, 0] < 0
    backward = {
        k: v for k, v in grid.metadata["engine_velocity"].items() if float(k.split(",")[0]) < 0
    }
    assert len(backward) == 2 * len(ENGINE_GRID["y_move_m"]) * len(ENGINE_GRID["a_move_rad"])
    assert all(v[0] < 0 for v in backward.values()), backward


def test_symmetrized_lookup_mirrors_the_mirrored_command():
    grid = load_reference_grid()
    cmd = np.array([[0.05, 0.01, 0.2]])
    sym = grid.lookup(cmd, symmetrized=True)
    mirrored = grid.lookup(cmd * COMMAND_MIRROR, symmetrized=False)
    h = HALF_PHASES
    np.testing.assert_allclose(sym["states"][0, h:], mirror_state(mirrored["states"][0, :h]))
    raw = grid.lookup(cmd, symmetrized=False)
    np.testing.assert_allclose(sym["actions"][0, :h], raw["actions"][0, :h])
    quat = sym["qpos"][0, :, 3:7]
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0)


# --- the env --------------------------------------------------------------------------------------


def test_check_env_and_observation_size():
    env = gymnasium.make(ENV_ID, task="command")
    assert env.observation_space.shape == (OBS_DIM + 3,)
    assert observation_size(_cmd()) == 74 and observation_size(LormConfig()) == 71
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*")
        check_env(env.unwrapped, skip_render_check=True)


def test_command_in_the_observation_is_mirrored_with_the_state():
    cmd = (0.3, 0.05, -0.2)
    sim = LormBatch(_cmd(seed=0, command=CommandConfig(fixed=cmd)), num_envs=NUM_PHASES)
    sim.seed(np.arange(NUM_PHASES), list(range(NUM_PHASES)))
    obs = sim.reset()
    for i, phase in enumerate(sim.phase):
        want = np.array(cmd) * (COMMAND_MIRROR if phase >= HALF_PHASES else 1.0)
        np.testing.assert_allclose(obs[i, OBS_DIM:], want, atol=1e-6)
        assert obs[i, OBS_DIM - 1] == phase % HALF_PHASES


def test_observed_velocity_is_the_cycle_mean_mirrored_with_the_state():
    cmd = (0.3, 0.05, -0.2)
    cfg = _cmd(seed=0, command=CommandConfig(fixed=cmd, observe_velocity=True))
    assert observation_size(cfg) == 77
    assert observation_structure(cfg)["velocity"] == slice(74, 77)
    env = gymnasium.make(ENV_ID, config=cfg)
    assert env.observation_space.shape == (77,)
    sim = LormBatch(cfg, num_envs=NUM_PHASES)
    sim.seed(np.arange(NUM_PHASES), list(range(NUM_PHASES)))
    obs = sim.reset()
    np.testing.assert_array_equal(obs[:, 74:], 0.0)  # no cycle measured yet
    seen = set()
    for _ in range(25):
        obs, *_ = sim.step(np.zeros((NUM_PHASES, 12)))
        for i, phase in enumerate(sim.phase):
            sign = COMMAND_MIRROR if phase >= HALF_PHASES else 1.0
            want = np.array([sim.cycle_vx[i], sim.body_vel[i, 1], sim.body_vel[i, 2]]) * sign
            np.testing.assert_allclose(obs[i, 74:], want, atol=1e-6)
            np.testing.assert_allclose(obs[i, 71:74], np.array(cmd) * sign, atol=1e-6)
            seen.add(phase >= HALF_PHASES)
    assert seen == {True, False} and np.abs(obs[:, 74:]).max() > 1e-3
    # with observation noise the velocity is noisy; the simulation is the same
    noisy = dataclasses.replace(cfg, randomization=RandomizationConfig(obs_noise=1.0))
    a, b = LormBatch(cfg, num_envs=1), LormBatch(noisy, num_envs=1)
    a.reset(), b.reset()
    for _ in range(3):
        oa, *_ = a.step(np.zeros((1, 12)))
        ob, *_ = b.step(np.zeros((1, 12)))
    assert not np.array_equal(oa[0, 74:], ob[0, 74:])
    np.testing.assert_array_equal(a.qpos, b.qpos)


def test_commanded_heading_integrates_the_turn_rate_and_yaw_is_measured_from_it():
    sim = LormBatch(_cmd(seed=1, command=CommandConfig(fixed=(0.0, 0.0, 0.4))), num_envs=1)
    sim.reset()
    for _ in range(10):
        sim.step(np.zeros((1, 12)))
    assert sim.heading_cmd[0] == pytest.approx(10 * 0.4 * CONTROL_DT)
    yaw = quat_to_euler(sim.qpos[0, 3:7])[2]
    assert sim.state[0, YAW] == pytest.approx(yaw - sim.heading_cmd[0], abs=1e-12)


def test_schedule_is_followed():
    rows = ((0.0, 0.0, 0.0, 0.0), (0.32, 0.2, 0.0, 0.0), (0.64, 0.3, 0.0, 0.1))
    sim = LormBatch(_cmd(seed=0, command=CommandConfig(schedule=rows)), num_envs=1)
    sim.reset()
    seen = []
    for _ in range(25):
        seen.append(sim.command[0].copy())
        sim.step(np.zeros((1, 12)))
    assert np.all(seen[0] == 0) and np.all(seen[9] == 0)  # steps 0-9 start before 0.32 s
    assert seen[10].tolist() == [0.2, 0.0, 0.0] and seen[20].tolist() == [0.3, 0.0, 0.1]


def test_random_commands_are_redrawn_within_their_ranges():
    c = CommandConfig(resample_min=5, resample_max=5, zero_prob=0.0, lateral_prob=1.0,
                      turn_prob=1.0)  # fmt: skip
    sim = LormBatch(_cmd(seed=0, command=c), num_envs=4)
    sim.reset()
    first = sim.command.copy()
    for _ in range(5):
        sim.step(np.zeros((4, 12)))
    assert not np.array_equal(first, sim.command)
    for cmd in (first, sim.command):
        assert np.all((cmd[:, 0] >= 0) & (cmd[:, 0] <= 0.6))
        assert np.all(np.abs(cmd[:, 1]) <= 0.1) and np.all(np.abs(cmd[:, 2]) <= 0.5)


def test_command_rewards_peak_at_the_command():
    c = CommandConfig()
    cmd = np.array([[0.3, 0.05, -0.2]] * 3)
    dx = np.array([0.3 * CONTROL_DT, 0.0, 0.3 * CONTROL_DT])
    r_vx, r_vy, r_wz = command_velocity_terms(dx, np.array([0.05, 0, 0.05]),
                                              np.array([-0.2, 0, 0.3]), cmd, c)  # fmt: skip
    assert r_vx[0] == r_vy[0] == r_wz[0] == 1.0
    assert r_vx[1] < 1 and r_vy[1] < 1 and r_wz[2] < r_wz[1] < 1


def test_tent_kernel_has_a_constant_slope_up_to_the_command():
    c = CommandConfig(vx_kernel="tent", vx_tent_min=0.15)
    v = np.array([0.0, 0.15, 0.3, 0.45, 0.6, 0.9])
    cmd = np.tile([0.6, 0.0, 0.0], (len(v), 1))
    r_vx, _, _ = command_velocity_terms(v * CONTROL_DT, 0 * v, 0 * v, cmd, c)
    np.testing.assert_allclose(r_vx, [0.0, 0.25, 0.5, 0.75, 1.0, 0.5], atol=1e-12)
    small = command_velocity_terms(np.array([0.0]), np.zeros(1), np.zeros(1),
                                   np.array([[0.05, 0, 0]]), c)[0]  # fmt: skip
    assert small[0] == pytest.approx(1 - 0.05 / 0.15)  # half-width at least vx_tent_min
    gauss = CommandConfig(vx_kernel="gauss")
    g = command_velocity_terms(v * CONTROL_DT, 0 * v, 0 * v, cmd, gauss)[0]
    assert g[4] == 1.0 and g[0] < 1e-10  # Eq. 21's form: no slope far from the command


def test_tent_width_fraction_and_floor():
    c = CommandConfig(vx_kernel="tent", vx_tent_frac=0.5, vx_tent_min=0.1, vx_tent_floor=-1.0)
    v = np.array([0.6, 0.45, 0.3, 0.0, 1.2])
    cmd = np.tile([0.6, 0.0, 0.0], (len(v), 1))
    r_vx = command_velocity_terms(v * CONTROL_DT, 0 * v, 0 * v, cmd, c)[0]
    # half-width 0.3 m/s: the slope goes on below zero down to the floor
    np.testing.assert_allclose(r_vx, [1.0, 0.5, 0.0, -1.0, -1.0], atol=1e-12)
    small = command_velocity_terms(np.array([0.2 * CONTROL_DT]), np.zeros(1), np.zeros(1),
                                   np.array([[0.1, 0, 0]]), c)[0]  # fmt: skip
    assert small[0] == pytest.approx(0.0)  # half-width at least vx_tent_min = 0.1


@pytest.mark.parametrize(
    "changes",
    [
        {"vx_window": "mean"},
        {"vx_tent_floor": -2.0},
        {"vx_tent_floor": "low"},
        {"vx_tent_frac": 0.0},
    ],  # fmt: skip
)
def test_bad_vx_options_are_refused(changes):
    with pytest.raises(ValueError, match=next(iter(changes))):
        CommandConfig(**changes)


def test_cycle_window_rewards_the_cycle_mean_forward_speed():
    """vx_window="cycle": r_vx is the tent of the forward speed over the last cycle, measured the
    same way as the evaluation's (torso displacement over 18 steps in the heading frame)."""
    cmd = CommandConfig(fixed=(0.2, 0.0, 0.0), vx_window="cycle", vx_tent_floor=-1.0)
    sim = LormBatch(_cmd(seed=0, command=cmd), num_envs=1)
    sim.reset()
    xy = [sim.qpos[0, 0:2].copy()]
    for _ in range(2 * NUM_PHASES):
        _, _, term, _, info = sim.step(np.zeros((1, 12)))
        xy.append(sim.qpos[0, 0:2].copy())
    assert not term[0]
    d = xy[-1] - xy[-1 - NUM_PHASES]
    yaw = sim.state[0, STATE_LAYOUT["euler"].start + 2] + sim.heading_cmd[0]
    v = (np.cos(yaw) * d[0] + np.sin(yaw) * d[1]) / (NUM_PHASES * CONTROL_DT)
    expected = max(-1.0, 1 - abs(v - 0.2) / 0.2)
    assert info["reward_r_vx"][0] == pytest.approx(expected, abs=1e-9)


def _run(cfg: LormConfig, n: int, steps: int = 60):
    sim = LormBatch(cfg, num_envs=n, nthread=2)
    sim.seed(np.arange(n), [10 + i for i in range(n)])
    sim.reset()
    rng = np.random.default_rng(0)
    out = []
    for _ in range(steps):
        a = rng.uniform(-0.2, 0.2, (n, 12))
        obs, r, term, trunc, _ = sim.step(a)
        out.append((obs.copy(), r.copy()))
        done = np.flatnonzero(term | trunc)
        if len(done):
            sim.reset(done)
    return sim, out


def test_randomized_batch_equals_single_envs():
    cfg = _cmd(seed=0, randomization=RANDOM, action_noise_std=0.01)
    n = 3
    _, batch = _run(cfg, n)
    for i in range(n):
        # a single env seeded like simulation i of the batch sees the same robot and ground
        sim = LormBatch(cfg, num_envs=1)
        sim.seed(np.array([0]), [10 + i])
        sim.reset()
        rng = np.random.default_rng(0)
        for obs, r in batch:
            a = rng.uniform(-0.2, 0.2, (n, 12))[i : i + 1]
            o1, r1, term, trunc, _ = sim.step(a)
            np.testing.assert_array_equal(o1[0], obs[i])
            assert r1[0] == r[i]
            if term[0] or trunc[0]:
                sim.reset(np.array([0]))


def test_randomization_writes_per_simulation_model_fields():
    sim = LormBatch(_cmd(seed=0, randomization=RANDOM), num_envs=4)
    sim.reset()
    base = sim.model
    mass = sim.batch.expanded("body_mass")
    ratio = mass[:, 1:] / base.body_mass[1:]
    assert np.all((ratio >= 0.85) & (ratio <= 1.15)) and not np.allclose(ratio, 1.0)
    friction = sim.batch.expanded("geom_friction")[:, :, 0]
    assert np.all((friction >= 0.4) & (friction <= 1.6))
    assert len(set(friction[:, 0].tolist())) == 4  # one value per simulation
    kp = sim.batch.expanded("actuator_gainprm")[:, :, 0] / base.actuator_gainprm[:, 0]
    bias = sim.batch.expanded("actuator_biasprm")[:, :, 1] / base.actuator_biasprm[:, 1]
    np.testing.assert_allclose(kp, bias)
    assert np.all((kp >= 0.75) & (kp <= 1.25))
    assert np.all((sim.latency >= 0) & (sim.latency <= sim.config.substeps))
    contype = sim.batch.expanded("geom_contype")
    for i, k in enumerate(sim.terrain_id):  # only the simulation's own terrain collides
        for j, geoms in enumerate(sim.randomizer.terrain_geoms):
            assert np.all((contype[i, geoms] != 0) == (j == k))


def test_each_simulation_stands_on_its_own_terrain():
    cfg = _cmd(seed=0, randomization=RandomizationConfig(terrains=MIXED))
    sim = LormBatch(cfg, num_envs=8)
    sim.reset()
    x, y = np.full(8, 5.0), np.zeros(8)
    h = sim.ground_height(x, y, slice(None))
    for i, k in enumerate(sim.terrain_id):
        assert h[i] == pytest.approx(float(sim.terrains[k].height(x[:1], y[:1])[0]))
    assert len(set(sim.terrain_id.tolist())) > 1


def test_terrain_weights_set_the_odds_of_each_ground():
    weighted = RandomizationConfig(terrains=MIXED, terrain_weights=(0.0, 3.0, 1.0))
    sim = LormBatch(_cmd(seed=0, randomization=weighted), num_envs=16)
    sim.reset()
    assert 0 not in sim.terrain_id.tolist()  # weight 0: never drawn
    draws = [sim.randomizer._terrain(np.random.default_rng(s)) for s in range(4000)]
    counts = np.bincount(draws, minlength=3)
    assert counts[0] == 0 and 2.7 < counts[1] / counts[2] < 3.3
    equal = LormBatch(_cmd(seed=0, randomization=RandomizationConfig(terrains=MIXED)), num_envs=1)
    rng_a, rng_b = np.random.default_rng(7), np.random.default_rng(7)
    assert equal.randomizer._terrain(rng_a) == int(rng_b.integers(3))  # no weights: as before


def test_full_latency_applies_the_previous_targets_for_the_whole_step():
    cfg = _cmd(seed=0, command=CommandConfig(fixed=(0.2, 0, 0)))
    late, now = LormBatch(cfg, num_envs=1), LormBatch(cfg, num_envs=1)
    for sim in (late, now):
        sim.reset()
    late.latency[:] = cfg.substeps
    a1, a2 = np.full((1, 12), 0.3), np.full((1, 12), -0.3)
    late.step(a1)
    now.step(np.zeros((1, 12)))  # the reset targets are late's previous targets
    np.testing.assert_array_equal(late.qpos, now.qpos)
    first = late.prev_targets.copy()  # the targets the policy asked for in step 1
    late.step(a2)
    np.testing.assert_array_equal(late.ctrl, first)  # ... acted during step 2


def test_action_latency_alone_is_drawn_on_the_nominal_robot():
    """Action latency with no other randomization (an evaluation row on one ground, the nominal
    model): every episode's latency is the configured one, 1 step = all 8 substeps, and the first
    step acts with the reset's targets. (Once, no randomizer was built without a model term or a
    second ground, and the latency was silently 0.)"""
    rz = RandomizationConfig(latency_min=1.0, latency_max=1.0)
    cfg = _cmd(seed=0, command=CommandConfig(fixed=(0.2, 0, 0)), randomization=rz)
    late, now = LormBatch(cfg, num_envs=2), LormBatch(cfg, num_envs=2)
    late.reset()
    now.reset()
    assert late.latency.tolist() == [8, 8]
    now.latency[:] = 0
    late.step(np.full((2, 12), 0.3))
    now.step(np.zeros((2, 12)))  # the reset's targets, at once
    np.testing.assert_array_equal(late.qpos, now.qpos)  # the new targets did not act yet


def test_observation_noise_only_changes_the_observation():
    quiet = _cmd(seed=0, command=CommandConfig(fixed=(0.2, 0, 0)))
    noisy = dataclasses.replace(quiet, randomization=RandomizationConfig(obs_noise=1.0))
    a, b = LormBatch(quiet, num_envs=1), LormBatch(noisy, num_envs=1)
    oa, ob = a.reset(), b.reset()
    assert not np.array_equal(oa[0, :STATE_DIM], ob[0, :STATE_DIM])
    np.testing.assert_array_equal(oa[0, STATE_DIM:], ob[0, STATE_DIM:])
    np.testing.assert_array_equal(a.qpos, b.qpos)


# --- evaluation -----------------------------------------------------------------------------------


def test_run_episodes_equals_run_episode_per_seed():
    cfg = _cmd(command=CommandConfig(fixed=(0.2, 0.0, 0.1)))
    zero = lambda obs: np.zeros((len(obs), 12))  # noqa: E731
    batch = run_episodes(zero, cfg, steps=80, seeds=[3, 4])
    for seed, (rollout, summary) in zip([3, 4], batch, strict=True):
        single, s1 = run_episode(zero, cfg, steps=80, seed=seed)
        np.testing.assert_array_equal(single.qpos, rollout.qpos)
        np.testing.assert_array_equal(single.command, rollout.command)
        assert summary["termination"] == s1["termination"]


def test_a_trained_policys_episode_does_not_depend_on_the_other_seeds():
    """The shipped ``walk`` among seeds 0-2 runs seed 0's single episode bit for bit: called on
    all rows at once its network rounded row 0 differently (by one float32 ulp) and the episodes
    parted by 0.19 rad within 20 steps."""
    from lorm.policies import load_policy

    walk = load_policy("walk")
    cfg = evaluation_config(walk.env_config)
    together = run_episodes(walk, cfg, steps=25, seeds=[0, 1, 2])
    alone, _ = run_episode(walk, cfg, steps=25, seed=0)
    np.testing.assert_array_equal(together[0][0].qpos, alone.qpos)
    np.testing.assert_array_equal(together[0][0].qpos, together[2][0].qpos)  # phase 15 twice


def test_a_seed_picks_only_the_start_phase_and_start_phases_overrides_it():
    """A seed's episode of a deterministic policy differs from another's through RSI's start phase
    and the pushes alone (seeds 0 and 2 both draw phase 15: the same episode without pushes, the
    flaw docs/RESULTS.md describes); ``start_phases`` sets the phase and leaves every other draw
    the seed's own: here the pushes (10 N at step 20, drawn after the phase)."""
    from lorm.envs.config import PushConfig
    from lorm.policies import load_policy

    walk = load_policy("walk")
    pushes = PushConfig(force_x=10.0, force_y=6.0, interval=30, duration=8, start=20)
    cfg = evaluation_config(walk.env_config, pushes=pushes)  # fixed command (0.3, 0, 0)
    own = run_episodes(walk, cfg, steps=60, seeds=[0, 2])
    assert [info["start_phase"] for _, info in own] == [15, 15]
    np.testing.assert_array_equal(own[0][0].qpos[:20], own[1][0].qpos[:20])  # before any push
    assert not np.array_equal(own[0][0].push_force, own[1][0].push_force)  # their pushes differ
    moved = run_episodes(walk, cfg, steps=60, seeds=[0, 0], start_phases=[15, 4])
    assert [info["start_phase"] for _, info in moved] == [15, 4]
    np.testing.assert_array_equal(moved[0][0].qpos, own[0][0].qpos)  # its own phase: the same
    assert not np.array_equal(moved[1][0].qpos[1], own[0][0].qpos[1])  # another start
    np.testing.assert_array_equal(moved[1][0].push_force, own[0][0].push_force)  # same pushes
    with pytest.raises(ValueError, match=r"start phases must be 2 integers in \[0, 17\]"):
        run_episodes(walk, cfg, steps=5, seeds=[0, 1], start_phases=[0, 18])
    with pytest.raises(ValueError, match="1 start phases for 2 seeds"):
        run_episodes(walk, cfg, steps=5, seeds=[0, 1], start_phases=[0])


def test_every_start_runs_each_seed_from_each_phase():
    from lorm.evaluation.runner import every_start

    seeds, phases = every_start([7, 3])
    assert seeds == (7,) * 18 + (3,) * 18
    assert phases == tuple(range(18)) * 2
    assert every_start([]) == ((), ())


def test_body_velocities_of_a_circle():
    n, dt, v, w = 400, CONTROL_DT, 0.2, 0.5
    t = np.arange(n + 1) * dt
    yaw = w * t
    x, y = v / w * np.sin(yaw), v / w * (1 - np.cos(yaw))
    zeros = np.zeros((n + 1, 3))
    rollout = Rollout(
        base_pos=np.stack([x, y, np.full_like(x, 0.3)], 1), euler=np.stack([0 * t, 0 * t, yaw], 1),
        base_lin_vel=zeros, base_ang_vel=zeros, joint_pos=np.zeros((n + 1, 20)),
        qpos=np.zeros((n + 1, 7)), push_force=zeros, control_dt=dt, terrain="plain", seed=0,
        target_speed_mps=v, fall_step=None, steps=n, command=np.tile([v, 0.0, w], (n + 1, 1)),
    )  # fmt: skip
    _, vel = body_velocities(rollout)
    np.testing.assert_allclose(vel[:, 0], v, rtol=1e-3)
    np.testing.assert_allclose(vel[:, 1], 0, atol=1e-4)
    np.testing.assert_allclose(vel[:, 2], w, rtol=1e-9)
    m = compute_metrics(rollout)
    assert m["command"] == [v, 0.0, w]
    assert m["tracking_accuracy"] == pytest.approx(1.0, abs=1e-3)
    assert m["mean_yaw_rate_radps"] == pytest.approx(w)


def test_rollout_command_round_trips(tmp_path):
    cfg = _cmd(command=CommandConfig(fixed=(0.2, 0.0, 0.0)))
    rollout, _ = run_episode(lambda o: np.zeros((1, 12)), cfg, steps=20, seed=0)
    path = rollout.save(tmp_path / "r.npz")
    back = Rollout.load(path)
    np.testing.assert_array_equal(back.command, rollout.command)
    assert back.target_speed_mps == 0.2


def test_shipped_grid_is_what_build_grid_records(tmp_path, capsys, assert_same_recording):
    from lorm.cli import main

    assert main(["reference", "build-grid", "--out", str(tmp_path / "g.npz")]) == 0
    new, shipped = load_reference_grid(tmp_path / "g.npz"), load_reference_grid()
    assert_same_recording(new, shipped, ("states", "actions", "qpos", "qvel"))
    assert new.metadata["robot_checksum"] == shipped.metadata["robot_checksum"]


def test_grid_of_another_robot_is_refused(tmp_path):
    with pytest.raises(ValueError, match="rebuild it with `lorm reference build-grid`"):
        load_reference_grid(expected_checksum="0000")
    (tmp_path / "bad.npz").write_bytes(b"nope")
    with pytest.raises(ValueError, match="corrupt"):
        load_reference_grid(tmp_path / "bad.npz")


def test_curriculum_grows_the_randomization_with_training_samples():
    from lorm.envs.config import PushConfig

    rz = dataclasses.replace(RANDOM, ramp_steps=1000)
    pushes = PushConfig(force_x=10.0, force_y=6.0, interval=5, duration=2, start=0)
    cfg = _cmd(seed=0, randomization=rz, pushes=pushes)
    sim = LormBatch(cfg, num_envs=6)
    assert sim.strength == 1.0  # outside training: full strength
    sim.curriculum_steps = 0
    sim.reset()
    mass = sim.batch.expanded("body_mass")
    np.testing.assert_allclose(mass, np.broadcast_to(sim.model.body_mass, mass.shape))
    assert np.all(sim.terrain_id == 0) and np.all(sim.latency == 0)
    sim.step(np.zeros((6, 12)))
    assert np.all(sim.push == 0.0)  # pushes of zero force at strength 0
    sim.curriculum_steps = 500  # half way: factors within half the range
    sim.reset()
    ratio = sim.batch.expanded("body_mass")[:, 1:] / sim.model.body_mass[1:]
    assert np.all((ratio >= 0.925 - 1e-12) & (ratio <= 1.075 + 1e-12))
    assert not np.allclose(ratio, 1.0)
    sim.step(np.zeros((6, 12)))
    assert np.all(np.abs(sim.push[:, 0]) <= 5.0) and np.abs(sim.push).max() > 0


def test_pushes_follow_their_own_curriculum_where_they_have_one():
    """PushConfig.ramp_steps: the pushes grow over their own ramp, the other terms over the
    randomization's; without it the pushes follow the randomization's ramp (the same draws)."""
    from lorm.envs.config import PushConfig

    rz = dataclasses.replace(RANDOM, ramp_steps=1000)
    pushes = PushConfig(force_x=10.0, force_y=6.0, interval=5, duration=2, start=0)
    sims = {}
    for ramp in (0, 250):
        cfg = _cmd(seed=0, randomization=rz, pushes=dataclasses.replace(pushes, ramp_steps=ramp))
        sim = LormBatch(cfg, num_envs=6)
        sim.curriculum_steps = 500  # the randomization at half strength, ramp 250 at full
        sim.reset()
        sim.step(np.zeros((6, 12)))
        sims[ramp] = sim
    assert sims[0].push_strength == sims[0].strength == 0.5
    assert sims[250].push_strength == 1.0 and sims[250].strength == 0.5
    np.testing.assert_array_equal(sims[250].push, 2 * sims[0].push)  # the same draws, full size
    assert np.abs(sims[250].push[:, 0]).max() > 5.0
    ratio = sims[250].batch.expanded("body_mass")[:, 1:] / sims[250].model.body_mass[1:]
    assert np.all((ratio >= 0.925 - 1e-12) & (ratio <= 1.075 + 1e-12))  # masses: half the range
    sims[250].curriculum_steps = None  # outside training: full size
    assert sims[250].push_strength == 1.0
    with pytest.raises(ValueError, match="pushes.ramp_steps must be an integer >= 0; got -1"):
        PushConfig(ramp_steps=-1)


def test_experiment_conditions_evaluate_a_commanded_policy_on_their_own_ground():
    """The robustness conditions (experiments, bench/evaluate_policies.py) start from the one
    evaluation rule: a held command, no randomization, the condition's terrain and pushes."""
    from lorm.envs.config import PushConfig
    from lorm.experiments.jobs import condition_config
    from lorm.experiments.registry import ROBUSTNESS_CONDITIONS
    from lorm.terrain import TerrainConfig as Terrain

    trained = _cmd(
        randomization=RandomizationConfig(
            friction=(0.5, 1.5), terrains=(Terrain("plain"), Terrain("uneven"))
        ),
        pushes=PushConfig(force_x=10.0, force_y=6.0),
    )
    for condition in ROBUSTNESS_CONDITIONS:
        cfg = condition_config(trained, condition)
        assert cfg.command.fixed == (0.3, 0.0, 0.0) and cfg.randomization == RandomizationConfig()
        assert cfg.terrain == condition.env["terrain"] and cfg.pushes == condition.env["pushes"]
        assert cfg.action_noise_std == 0.0


def test_walk_score_counts_rows_before_accuracy():
    from lorm.evaluation.walk_conditions import walk_score

    def row(passed, acc=(0.97, 0.97), fell=(False, False)):
        return {"passed": passed, "tracking_accuracy": list(acc), "fell": list(fell)}

    ok = {"passed": True}
    all_met = walk_score([row(True)] * 21, ok)
    assert all_met == pytest.approx(1.0 + 0.01 * 0.97)
    # one row fewer met loses 1/22, more than any accuracy can give back
    one_missed = walk_score([row(False, (1.5, 1.0))] + [row(True, (1.0, 1.0))] * 20, ok)
    assert one_missed < walk_score([row(True, (0.0, 0.0))] * 21, ok) < all_met
    assert walk_score([row(True)] * 21, {"passed": False}) == pytest.approx(all_met - 1 / 22)
    # a fallen episode counts 0 in the tie-break
    fell = walk_score([row(False, (0.97, 0.97), (True, False))] + [row(True)] * 20, ok)
    assert fell == pytest.approx(21 / 22 + 0.01 * (0.97 * 41) / 42)


def test_examples_schedule_is_the_evaluated_one():
    from lorm.cli import read_command_schedule
    from lorm.evaluation.walk_conditions import WALK_SCHEDULE

    path = Path(__file__).resolve().parent.parent / "examples" / "walk-schedule.txt"
    assert read_command_schedule(str(path)) == WALK_SCHEDULE


def test_the_sensor_curriculum_is_off_before_its_start_and_full_at_its_end():
    """sensor_ramp (start, end) = (100, 300): strength 0 until 100 training samples, 0.5 at 200,
    1 from 300; the grounds' and model's curriculum (ramp_steps) does not move it, and outside
    training (curriculum_steps None) everything is at full size."""
    rz = RandomizationConfig(
        latency_min=1.0,
        latency_max=1.0,
        joint_offset=0.05,
        obs_latency=(1.0, 1.0),
        ramp_steps=1000,
        sensor_ramp=(100, 300),
        mass_scale=(0.9, 1.1),
    )
    sim = LormBatch(_cmd(seed=0, observation="robot", randomization=rz), num_envs=2)
    for steps, want in ((None, 1.0), (0, 0.0), (100, 0.0), (200, 0.5), (300, 1.0), (900, 1.0)):
        sim.curriculum_steps = steps
        assert sim.sensor_strength == want
    sim.curriculum_steps = 200
    assert sim.strength == 0.2  # 200 of ramp_steps 1000
    sim.reset()
    assert sim.sensing.obs_delay.tolist() == [0.5, 0.5]  # U(1, 1) × 0.5
    assert sim.latency.tolist() == [4, 4]  # half of the 8 substeps of a step
    assert np.all(np.abs(sim.sensing.joint_offset) <= 0.025)
    sim.curriculum_steps = 50
    sim.reset()
    assert not sim.sensing.obs_delay.any() and not sim.latency.any()
    assert not sim.sensing.joint_offset.any()


@pytest.mark.parametrize("ramp", [(5, 5), (10, 3), (-1, 4), (0.5, 2), (1,)])
def test_a_bad_sensor_curriculum_is_refused_with_its_name(ramp):
    with pytest.raises(ValueError, match="randomization.sensor_ramp"):
        RandomizationConfig(sensor_ramp=ramp)
