"""ONNX export and the robot controller: the graph is the torch policy, the controller's joint
targets are the env's, `lorm eval` of an export is `lorm eval` of its zip (see the horizon note in
test_eval_of_the_export_matches_the_zip), and the controller needs neither torch nor MuJoCo."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ort = pytest.importorskip(
    "onnxruntime", reason="onnxruntime is not installed (pip install 'lorm[export]')"
)

from lorm.cli import main  # noqa: E402
from lorm.controller import Controller  # noqa: E402
from lorm.envs.config import config_from_dict  # noqa: E402
from lorm.envs.core import LormBatch  # noqa: E402
from lorm.policies import ControllerPolicy, load_policy  # noqa: E402
from lorm.robot.constants import CONTROLLED_JOINTS, JOINT_NAMES  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
BENCH = ROOT / "bench"

# The controller's joint targets against the env's, step for step: the network runs in float32
# in onnxruntime / numpy and in torch, so the actions differ by a few float32 rounding steps, and
# the targets by that times the action scale (0.5 rad). Measured 2026-12-23 (AMD EPYC family 25)
# with fast-plain over 120 steps at seeds 0-4: at most 2.98e-7 rad with onnxruntime (actions
# 5.96e-7 apart), 1.79e-7 rad with numpy. The bound, stated in the README: 4e-7 rad, a third
# above the measured (about two more rounding steps of an action near 1, 1.2e-7 each, x 0.5 rad).
PARITY_RAD = 4e-7

# Eq. 18 written out, independent of lorm.residual: the 12 controlled joints (their columns in the
# 20 targets, JOINT_NAMES order) and Table 3's action mirror: each right/left pair swapped and its
# sign flipped (the Darwin-OP's left and right servos turn opposite ways for a mirrored motion).
CONTROLLED_BY_HAND = ("ShoulderR", "ShoulderL", "PelvR", "PelvL", "LegUpperR", "LegUpperL",
                      "LegLowerR", "LegLowerL", "AnkleR", "AnkleL", "FootR", "FootL")  # fmt: skip


def mirrored_by_hand(bias: list[float]) -> list[float]:
    """(12,) biases of the right/left pairs (R, L, R, L, ...) mirrored: (-L, -R, -L, -R, ...)."""
    out = []
    for k in range(0, 12, 2):
        out += [-bias[k + 1], -bias[k]]
    return out


def targets_by_hand(reference_row, action, phase: int, scale: float, low, high) -> np.ndarray:
    """Eq. 18 for one step: the (20,) reference action [rad] of ``phase`` plus ``scale`` [rad]
    times the (12,) action clipped to [-1, 1] on the controlled joints, mirrored at phases 9-17
    (state-action symmetry), then clipped to the servos' (20,) control range [rad]."""
    bias = [scale * min(max(float(a), -1.0), 1.0) for a in action]
    if phase >= 9:
        bias = mirrored_by_hand(bias)
    out = [float(r) for r in reference_row]
    for name, b in zip(CONTROLLED_BY_HAND, bias, strict=True):
        out[JOINT_NAMES.index(name)] += b
    return np.array([min(max(v, lo), hi) for v, lo, hi in zip(out, low, high, strict=True)])


def sim_targets_by_hand(sim: LormBatch, action: np.ndarray) -> np.ndarray:
    """targets_by_hand for the first simulation of ``sim`` at its phase: its reference row (the
    recorded cycle, or the commanded grid's cycle of its command) and the MuJoCo model's range."""
    phase = int(sim.phase[0])
    row = sim.ref_actions[0, phase] if sim.commanded else sim.reference.actions[phase]
    low, high = sim.model.actuator_ctrlrange.T
    return targets_by_hand(row, action[0], phase, sim.config.action_scale, low, high)


def test_eq18_by_hand_is_table_3s_mirror():
    """The hand-written rule itself: a bias on AnkleR alone moves AnkleR before phase 9 and,
    mirrored, AnkleL the other way from phase 9; a huge action is clipped to the scale."""
    ref, low, high = np.zeros(20), np.full(20, -3.0), np.full(20, 3.0)
    action = np.zeros(12)
    action[CONTROLLED_BY_HAND.index("AnkleR")] = 0.4
    ankle_r, ankle_l = JOINT_NAMES.index("AnkleR"), JOINT_NAMES.index("AnkleL")
    early = targets_by_hand(ref, action, 3, 0.5, low, high)
    late = targets_by_hand(ref, action, 12, 0.5, low, high)
    assert early[ankle_r] == 0.2 and np.count_nonzero(early) == 1
    assert late[ankle_l] == -0.2 and np.count_nonzero(late) == 1
    action[CONTROLLED_BY_HAND.index("AnkleR")] = 1e6
    assert targets_by_hand(ref, action, 0, 0.5, low, high)[ankle_r] == 0.5
    assert targets_by_hand(ref, action, 0, 0.5, low, np.full(20, 0.3))[ankle_r] == 0.3


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """fast-plain exported with the CLI (default check: 10,000 rollout observations)."""
    out = tmp_path_factory.mktemp("onnx") / "fast-plain.onnx"
    assert main(["export", "fast-plain", "--onnx", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def fast_plain():
    return load_policy("fast-plain")


def test_export_writes_the_graph_its_weights_and_the_robot_metadata(exported, fast_plain):
    meta = json.loads(exported.with_suffix(".json").read_text())
    for key, path in (("onnx", exported), ("weights", exported.with_suffix(".npz"))):
        assert meta[key]["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    check = meta["export_check"]
    assert check["observations"] >= 10_000
    assert 0 < check["max_abs_diff_onnxruntime"] <= 1e-5
    assert check["max_abs_diff_numpy"] <= 1e-5
    assert meta["source_policy"]["name"] == "fast-plain"
    assert meta["joint_names"] == list(JOINT_NAMES)
    assert meta["controlled_joints"] == list(CONTROLLED_JOINTS)
    assert meta["observation"]["size"] == 71 and meta["control_dt_s"] == 0.032
    assert meta["action_scale_rad"] == fast_plain.env_config.action_scale
    assert (meta["symmetry"], meta["mirror"]) == ("reference+state-action", "exact")
    sim = LormBatch(fast_plain.env_config)
    np.testing.assert_array_equal(meta["reference"]["actions"], sim.reference.actions)
    np.testing.assert_array_equal(meta["reference"]["observation"], sim._ref_obs)
    assert config_from_dict(meta["env_config"]) == fast_plain.env_config
    # one graph, dynamic batch, normalisation inside: raw observations in, the policy's actions out
    session = ort.InferenceSession(str(exported), providers=["CPUExecutionProvider"])
    obs = sim.reset()
    for n in (1, 5):
        batch = np.repeat(obs, n, axis=0)
        got = session.run(["action"], {"obs": batch})[0]
        np.testing.assert_allclose(got, fast_plain(batch), atol=1e-5, rtol=0)
    far = np.full((2, 71), 1e3, dtype=np.float32)  # normalisation clip and action clip
    got = session.run(["action"], {"obs": far})[0]
    assert np.all(np.abs(got) <= 1.0)
    np.testing.assert_allclose(got, fast_plain(far), atol=1e-5, rtol=0)


def test_export_refuses_a_graph_that_differs_from_the_policy(tmp_path, fast_plain, monkeypatch):
    import lorm.export_onnx as export

    monkeypatch.setattr(export, "TOLERANCE", 0.0)
    obs = np.random.default_rng(0).normal(size=(64, 71)).astype(np.float32)
    with pytest.raises(ValueError, match="differs from the torch policy"):
        export.export_onnx(fast_plain, tmp_path / "p.onnx", check_obs=obs)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match=r"must end in \.onnx"):
        export.export_onnx(fast_plain, tmp_path / "p.zip", check_obs=obs)


@pytest.mark.parametrize("backend", ["onnxruntime", "numpy"])
def test_controller_gives_the_env_joint_targets_step_for_step(exported, fast_plain, backend):
    ctrl = Controller(exported, backend=backend)
    assert ctrl.backend == backend
    cfg = dataclasses.replace(fast_plain.env_config, action_noise_std=0.0, seed=3)
    sim = LormBatch(cfg)
    obs = sim.reset()
    ctrl.reset(int(sim.phase[0]))
    phases, worst = set(), 0.0
    for _ in range(120):
        action = fast_plain(obs)
        expected = sim_targets_by_hand(sim, action)  # Eq. 18 by hand, not lorm.residual
        phases.add(ctrl.phase)
        # Eq. 18 is the env's and the hand's to float64 rounding; the network is the policy's to
        # float32 rounding (PARITY_RAD)
        np.testing.assert_allclose(sim.joint_targets(action, noise=False)[0], expected, atol=1e-12)
        np.testing.assert_allclose(ctrl.targets(obs[0], action=action[0]), expected, atol=1e-12)
        worst = max(worst, float(np.abs(ctrl.step(obs[0]) - expected).max()))
        obs, _, terminated, _, _ = sim.step(action)
        assert ctrl.phase == sim.phase[0]
        assert not terminated[0]
    assert phases == set(range(18))
    assert worst <= PARITY_RAD, f"{backend}: targets {worst:.3g} rad from the env's"


def test_the_readme_states_the_parity_the_test_checks():
    import re

    """Wherever README.md or docs/ state the controller's parity ("targets are the env's to
    within X rad"), X is the bound checked here; and it is stated somewhere."""
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    stated = {
        page.relative_to(ROOT).as_posix(): float(value)
        for page in pages
        for value in re.findall(
            r"targets are the env's to (?:within )?([0-9.]+e-[0-9]+) rad", page.read_text()
        )  # fmt: skip
    }
    assert stated, "neither README.md nor docs/ state the controller's parity (tests/test_onnx.py)"
    assert all(value == PARITY_RAD for value in stated.values()), stated


def test_controller_checks_the_phase_and_its_files(exported, tmp_path):
    ctrl = Controller(exported, backend="numpy")
    cfg = load_policy(exported).env_config
    obs = LormBatch(dataclasses.replace(cfg, init="fsi")).reset()[0]
    ctrl.reset(4)
    with pytest.raises(ValueError, match="phase entry"):
        ctrl.step(obs)
    ctrl.reset(0)
    assert ctrl.step(obs).shape == (20,) and ctrl.phase == 1
    with pytest.raises(ValueError, match="backend"):
        Controller(exported, backend="tpu")
    with pytest.raises(ValueError, match="phase must be"):
        ctrl.reset(18)
    copy = tmp_path / "copy.onnx"
    copy.write_bytes(exported.read_bytes() + b"\0")
    copy.with_suffix(".json").write_text(exported.with_suffix(".json").read_text())
    with pytest.raises(ValueError, match="sha256"):
        Controller(copy)
    with pytest.raises(FileNotFoundError, match="not found"):
        Controller(tmp_path / "missing.onnx")


def test_controller_needs_neither_torch_nor_mujoco(exported):
    code = (
        "import sys, numpy as np; from lorm.controller import Controller; "
        f"c = Controller({str(exported)!r}, backend='numpy'); "
        "obs = np.zeros(71, np.float32); c.step(obs); "
        "bad = [m for m in ('torch', 'mujoco', 'stable_baselines3') if m in sys.modules]; "
        "assert not bad, bad"
    )
    env = {"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"}
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=60)


def test_eval_of_the_export_matches_the_zip(exported, capsys):
    """`lorm eval X.onnx` loads the export as a ControllerPolicy and gives the zip's metrics.

    Over 10 steps, not the default 1440: the contacts make the simulation discontinuous at the
    float32 rounding of the policy. One ulp on one action of the first step moves the robot's
    state by 5e-2 at step 12, and the torch policy differs from itself by up to 5e-7 between a
    batch of 1 and a batch of 8, which alone moves a 1440-step walk by 0.29 m (docs/RESULTS.md).
    """
    assert isinstance(load_policy(exported), ControllerPolicy)
    runs = {}
    for policy in ("fast-plain", str(exported)):
        assert main(["eval", policy, "--json", "--steps", "10", "--seed", "0"]) == 0
        runs[policy] = json.loads(capsys.readouterr().out)
    zip_m, onnx_m = runs.values()
    assert abs(zip_m.pop("forward_distance_m") - onnx_m.pop("forward_distance_m")) < 1e-4
    assert zip_m.keys() == onnx_m.keys()
    for key, value in zip_m.items():
        # The walks agree to 1e-4 m over ~0.1 m: ratios of lengths to 1e-3, angles to 1e-3 rad.
        if key == "relative_deviation":
            assert onnx_m[key] == pytest.approx(value, abs=1e-3), key
        elif key.endswith("_deg"):
            assert onnx_m[key] == pytest.approx(value, abs=0.06), key
        elif isinstance(value, float):
            assert onnx_m[key] == pytest.approx(value, rel=1e-3, abs=1e-4), key
        else:
            assert onnx_m[key] == value, key


def test_export_cli_needs_an_onnx_output(capsys, exported):
    assert main(["export", "fast-plain"]) == 2
    assert "--onnx OUT.onnx" in capsys.readouterr().err
    assert main(["export", str(exported), "--onnx", "x.onnx"]) == 2
    assert "already an ONNX export" in capsys.readouterr().err


def _untrained_command_export(tmp_path, cfg, speed_loop=None):
    """An untrained policy of task command for ``cfg`` (74-D, 77-D with the observed velocity)
    that acts (larger output weights than PPO's 0.01 init), saved (with ``speed_loop``, a dict,
    as its file's loop) and exported: (policy, .onnx)."""
    import gymnasium as gym
    import torch
    from gymnasium import spaces
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    from lorm.envs.config import config_to_dict
    from lorm.envs.core import observation_size
    from lorm.export_onnx import collect_check_observations, export_onnx

    size = observation_size(cfg)

    class DummyEnv(gym.Env):  # only the spaces matter
        observation_space = spaces.Box(-np.inf, np.inf, (size,), np.float32)
        action_space = spaces.Box(-1.0, 1.0, (12,), np.float32)

        def reset(self, seed=None, options=None):
            return np.zeros(size, np.float32), {}

        def step(self, action):
            return np.zeros(size, np.float32), 0.0, True, False, {}

    model = PPO(
        "MlpPolicy", make_vec_env(DummyEnv, n_envs=1), device="cpu", seed=0,
        policy_kwargs={"net_arch": [32, 32], "activation_fn": torch.nn.Tanh},
    )  # fmt: skip
    with torch.no_grad():
        model.policy.action_net.weight.mul_(30.0)
    model.save(tmp_path / "cmd.zip")
    rng = np.random.default_rng(0)
    meta = {
        "format_version": 1, "obs_dim": size, "act_dim": 12, "env_config": config_to_dict(cfg),
        "obs_norm": {"mean": rng.normal(0, 0.1, size).tolist(),
                     "var": rng.uniform(0.5, 2, size).tolist(), "clip": 10.0},
        "train": {}, "speed_loop": speed_loop,
    }  # fmt: skip
    (tmp_path / "cmd.json").write_text(json.dumps(meta))
    policy = load_policy(tmp_path / "cmd.zip")
    obs = collect_check_observations(policy, seeds=2, steps=20, perturbations=(1.0,))
    out = export_onnx(policy, tmp_path / "cmd.onnx", check_obs=obs)
    assert out["export_check"]["max_abs_diff_onnxruntime"] <= 1e-5
    return policy, tmp_path / "cmd.onnx", out


@pytest.mark.parametrize("observe_velocity", [False, True])
def test_command_task_controller_follows_the_commanded_reference(tmp_path, observe_velocity):
    """A 74-D policy (77-D with the observed velocity; untrained, task command, a schedule that
    changes the command): the controller finds the grid's reference of each command, mirrored at
    phases 9-17."""
    from lorm.envs.config import CommandConfig, LormConfig

    schedule = ((0.0, 0.05, 0.0, 0.0), (0.3, 0.08, 0.01, 0.3), (0.6, 0.0, -0.02, -0.4))
    cfg = LormConfig(task="command", command=CommandConfig(schedule=schedule, observe_velocity=observe_velocity),
                     seed=0)  # fmt: skip
    policy, onnx, out = _untrained_command_export(tmp_path, cfg)
    assert out["reference"]["kind"] == "commanded-grid"
    assert out["observation"]["structure"]["command"] == [71, 74]
    assert out["observation"]["structure"].get("velocity") == (
        [74, 77] if observe_velocity else None
    )

    ctrl = Controller(onnx, backend="numpy")
    sim = LormBatch(dataclasses.replace(cfg, init="fsi", action_noise_std=0.0))
    obs = sim.reset()
    commands, steps, largest = set(), 0, 0.0
    while steps < 30:
        steps += 1
        action = policy(obs)
        largest = max(largest, float(np.abs(action).max()))
        expected = sim_targets_by_hand(sim, action)  # the env's grid reference of its command
        commands.add(tuple(sim.command[0]))
        np.testing.assert_allclose(ctrl.step(obs[0]), expected, atol=PARITY_RAD, rtol=0)
        obs, _, terminated, _, _ = sim.step(action)
        if terminated[0]:
            break
    assert len(commands) == 3 and steps >= 20 and largest > 0.1  # phases 9-17 included


def test_controller_runs_the_speed_loop_of_the_simulation(tmp_path, exported):
    """With a speed loop (a 3-step window, so it acts within the episode; both integrals) the
    controller's joint targets are the env's for the network fed the loop's shaped command, with
    the reference of the command as given; a policy of another task has no speed loop."""
    from lorm.envs.config import CommandConfig, LormConfig
    from lorm.robot.state import STATE_LAYOUT
    from lorm.speed_loop import SpeedLoopConfig

    cfg = LormConfig(task="command", command=CommandConfig(fixed=(0.3, 0.05, 0.2)), seed=0)
    policy, onnx, _ = _untrained_command_export(tmp_path, cfg)
    loop_cfg = SpeedLoopConfig(ki=5.0, limit=0.2, window=3, ki_y=5.0, limit_y=0.1)
    ctrl = Controller(onnx, backend="numpy", speed_loop=loop_cfg)
    plain = Controller(onnx, backend="numpy")
    sim = LormBatch(dataclasses.replace(cfg, init="fsi", action_noise_std=0.0))
    # lorm.speed_loop's table by hand, one episode (k_p 0): the torso's v_x, v_y (state entries
    # lin_vel x, y) over the last 3 observations; once 3 are in, I += k_i (v - mean) dt, clipped;
    # the network sees v_x + I and v_y + I_y clipped to the trained ranges (command entries 71,
    # 72). At phases 9-17 the observation holds v_y and the command's v_y mirrored (sign flipped,
    # the exact mirror): the loop works on them unmirrored and mirrors its v_y back.
    vx_i, vy_i = STATE_LAYOUT["lin_vel"].start, STATE_LAYOUT["lin_vel"].start + 1
    (vx_lo, vx_hi), (vy_lo, vy_hi) = cfg.command.vx_range, cfg.command.vy_range
    seen_vx, seen_vy, integral, integral_y = [], [], 0.0, 0.0
    obs, shaped_differs, steps = sim.reset(), 0, 0
    while steps < 25:
        steps += 1
        sign = -1.0 if sim.phase[0] >= 9 else 1.0
        row = obs[0].astype(np.float64)
        vx, vy = float(row[71]), sign * float(row[72])  # the user's command, unmirrored
        seen_vx, seen_vy = [*seen_vx, row[vx_i]][-3:], [*seen_vy, sign * row[vy_i]][-3:]
        if len(seen_vx) == 3:
            integral = min(max(integral + 5.0 * (vx - np.mean(seen_vx)) * 0.032, -0.2), 0.2)
            integral_y = min(max(integral_y + 5.0 * (vy - np.mean(seen_vy)) * 0.032, -0.1), 0.1)
        seen = obs.copy()
        seen[0, 71] = min(max(vx + integral, vx_lo), vx_hi)
        seen[0, 72] = sign * min(max(vy + integral_y, vy_lo), vy_hi)
        action = policy(seen)
        expected = sim_targets_by_hand(sim, action)
        np.testing.assert_allclose(ctrl.step(obs[0]), expected, atol=PARITY_RAD, rtol=0)
        shaped_differs += not np.allclose(plain.step(obs[0]), expected, atol=PARITY_RAD)
        obs, _, terminated, _, _ = sim.step(action)
        if terminated[0]:
            break
    assert steps >= 12 and shaped_differs >= 6  # the loop changed what the network saw
    assert integral != 0.0 and integral_y != 0.0
    with pytest.raises(ValueError, match="needs a commanded policy"):
        Controller(exported, speed_loop=loop_cfg)


def test_controller_runs_the_loop_its_export_names_unless_told_not_to(tmp_path, exported):
    import dataclasses as dc

    from lorm.envs.config import CommandConfig, LormConfig
    from lorm.speed_loop import SpeedLoopConfig

    cfg = LormConfig(task="command", command=CommandConfig(fixed=(0.3, 0.0, 0.0)), seed=0)
    own = SpeedLoopConfig(ki=1.0, kp=0.5)
    _, onnx, out = _untrained_command_export(tmp_path, cfg, speed_loop=dc.asdict(own))
    assert out["speed_loop"] == dc.asdict(own)  # copied from the policy file
    assert Controller(onnx, backend="numpy").speed_loop.config == own
    assert Controller(onnx, backend="numpy", speed_loop=None).speed_loop is None
    with pytest.raises(ValueError, match="speed_loop must be a SpeedLoopConfig, None or 'export'"):
        Controller(onnx, backend="numpy", speed_loop="on")
    assert Controller(exported).speed_loop is None  # an export without a loop


def test_controller_step_bench_prints_its_json_last(exported, capsys):
    sys.path.insert(0, str(BENCH))
    import controller_step

    controller_step.main(["--onnx", str(exported), "--steps", "200", "--warmup", "10",
                          "--episode", "40"])  # fmt: skip
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for backend in ("onnxruntime", "numpy"):
        assert 0 < summary[f"{backend}_ms_median"] < summary["budget_ms"]
