"""The environment-throughput benchmark measures what it says: its raw-physics case replays the
batched env's simulations exactly, and its last line is the JSON the issue asks for."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

import env_throughput  # noqa: E402


def test_replay_reproduces_the_batched_env_bit_for_bit():
    groups, final_qpos, config = env_throughput.record_env(num_envs=4, steps=120)
    assert len(groups) == 120
    resets = sum(call[0] == "reset" for group in groups for call in group)
    assert resets >= 2  # the initial reset of all, and at least one fall (RSI, zero actions)
    for nthread in (1, 2):
        replay = env_throughput.Replay(groups, config, nthread)
        np.testing.assert_array_equal(replay.run_once(), final_qpos)
        # a second pass starts again from the recorded initial reset
        np.testing.assert_array_equal(replay.run_once(), final_qpos)


def test_replay_ends_where_the_last_recorded_step_ends():
    """A simulation that falls on the last recorded step is reset after it, by the env, before the
    next step; the replay ends with the step, so it is compared with the state before that reset
    (found on a processor where a fall landed on the last step: the bench reported no replay)."""
    case = env_throughput.BatchedEnv(32, 1, cycle=10**6)
    steps = 0
    while steps < 200 and (steps == 0 or np.all(case.env.sim.steps)):
        case.step()  # until some simulation ends on a step (and restarts: its step count is 0)
        steps += 1
    groups, final_qpos, config = env_throughput.record_env(num_envs=32, steps=steps)
    assert not np.array_equal(case.env.sim.qpos, final_qpos)  # the env has reset since
    replay = env_throughput.Replay(groups, config, 1)
    np.testing.assert_array_equal(replay.run_once(), final_qpos)


def test_batched_env_case_repeats_the_recorded_cycle():
    groups, final_qpos, _ = env_throughput.record_env(num_envs=4, steps=30)
    case = env_throughput.BatchedEnv(4, 1, cycle=30)
    for _ in range(2):
        for _ in range(30):
            case.step()
        np.testing.assert_array_equal(case.env.sim.qpos, final_qpos)


def test_last_line_is_the_json_summary(capsys):
    env_throughput.main(["--num-envs", "4", "--seconds", "0.4", "--rounds", "1", "--record", "20"])
    lines = capsys.readouterr().out.strip().splitlines()
    summary = json.loads(lines[-1])
    assert {"raw_physics_sps", "batched_env_sps", "single_env_sps", "ratio"} <= set(summary)
    assert all(summary[k] > 0 for k in summary)
    assert summary["ratio"] == round(summary["ratio"], 4)
    assert any("bit-identical: True" in line for line in lines)


def test_train_throughput_trains_both_trees_and_compares_them(capsys, monkeypatch):
    """Each round trains the working tree's code and the revision's, one process each; the JSON
    says how fast each was and whether they trained the same networks: true for a revision with
    this tree's code (whatever HEAD holds while others edit), false for one whose recipe trains
    another seed."""
    import shutil

    import train_throughput

    def revision_tree(seed: int | None):
        """extract() for a revision whose code is this tree's (so it must train the same
        networks), its examples/walk.toml's training seed set to ``seed`` if given (then not)."""

        def extract(commit, into):
            for part in ("src", "examples"):
                ignore = shutil.ignore_patterns("__pycache__")
                shutil.copytree(ROOT / part, into / part, ignore=ignore)
            if seed is not None:
                walk = into / "examples" / "walk.toml"
                text = walk.read_text()
                assert text.count("\n[train]\n") == 1
                walk.write_text(text.replace("\n[train]\n", f"\n[train]\nseed = {seed}\n"))
            return into

        return extract

    for seed, same in ((None, True), (12345, False)):
        monkeypatch.setattr(train_throughput, "extract", revision_tree(seed))
        train_throughput.main(["--samples", "4096", "--rounds", "1", "--against", "HEAD"])
        lines = capsys.readouterr().out.strip().splitlines()
        summary = json.loads(lines[-1])
        assert set(summary["samples_per_s"]) == {"this tree", "HEAD"}
        assert all(v > 0 for v in summary["samples_per_s"].values()) and summary["ratio"] > 0
        assert summary["same_networks"] is same, seed
        assert len(summary["commit"]) == 40
        assert sum(line.startswith("round 1:") for line in lines) == 2


def test_push_resistance_runs_pushed_episodes():
    """The shipped track-push (trained under pushes, 0.313 m/s) over 120 steps from two starts,
    one 4-step push at step 100 (PushConfig's start): 2 N is nothing to it (no fall, its speed);
    60 N (0.128 s: 7.7 N s, 2.6 m/s on its 2.93 kg) topples it from both starts in every direction,
    and before it falls a push forward carries it faster than walking, a push back slower
    (measured 0.383 and 0.173 m/s against 0.318 unpushed)."""
    import push_resistance

    from lorm.policies import load_policy

    policy = load_policy("track-push")

    def run(fx: float, fy: float) -> dict:
        return push_resistance.withstands(policy, (fx, fy), seeds=[0, 1], steps=120, duration=4)

    calm, light = run(0.0, 0.0), run(2.0, 0.0)
    assert set(calm) == {"falls", "mean_speed_mps"}
    assert calm["falls"] == light["falls"] == 0
    assert calm["mean_speed_mps"] == pytest.approx(0.313, rel=0.1)
    assert light["mean_speed_mps"] == pytest.approx(calm["mean_speed_mps"], rel=0.05)
    ahead, back, side = run(60.0, 0.0), run(-60.0, 0.0), run(0.0, -60.0)
    assert ahead["falls"] == back["falls"] == side["falls"] == 2
    assert back["mean_speed_mps"] < calm["mean_speed_mps"] - 0.05
    assert ahead["mean_speed_mps"] > calm["mean_speed_mps"] + 0.03


def test_push_resistance_lists_the_falls_at_every_force(tiny_policy, capsys):
    import push_resistance

    push_resistance.main(["--policies", str(tiny_policy), "--seeds", "1", "--steps", "40",
                          "--max-x", "4", "--max-y", "2", "--every-force"])  # fmt: skip
    out = capsys.readouterr().out
    (row,) = json.loads(out.strip().splitlines()[-1])
    for label, forces in (("+x (forward)", ["2", "4"]), ("-y (right)", ["2"])):
        assert list(row[label]["falls"]) == forces  # every force tried, fall or not
        withstood = 0.0  # the largest force below the first one with a fall
        for force, falls in row[label]["falls"].items():
            if falls:
                break
            withstood = float(force)
        assert row[label]["max_force_n"] == withstood
    assert "falls of 1 at each force [N]:" in out


def test_push_falls_bins_each_push_by_direction_and_size():
    import push_falls

    cases = {(9.2, 0): "forward 8-10 N", (-7.0, 0): "backward 6-8 N", (-6.0, 0): "backward 0-6 N",
             (0, -4.0): "sideways 3-6 N", (0, 2.5): "sideways 0-3 N", (12.0, 0): "forward above 10 N"}  # fmt: skip
    for force, name in cases.items():
        assert push_falls.push_bin(force) == name
    force = np.zeros((12, 3))
    force[2:4, 0], force[7:9, 1] = -8.0, 3.0
    np.testing.assert_array_equal(push_falls.push_starts(force, 11), [2, 7])
    np.testing.assert_array_equal(push_falls.push_starts(force, 5), [2])
    assert len(push_falls.push_starts(force, 1)) == 0


def test_push_falls_counts_the_walk_under_pushes(capsys):
    """The shipped walk from every start at one seed: the paper's first push (step 100) is met by
    all 18 episodes, and a fixed 10 N backward push topples it from some starts (the network
    alone, 5 of 18 on the Intel Xeon that exported it) where 2 N topples it from none."""
    import push_falls

    push_falls.main(["--policy", "walk", "--seeds", "0", "--steps", "150"])
    captured = capsys.readouterr()
    summary = json.loads(captured.out.strip().splitlines()[-1])
    assert summary["episodes"] == 18 and summary["falls_before_any_push"] == 0
    assert sum(row["pushes"] for row in summary["by_last_push"].values()) == 18
    # one push met (the same from every start): every other bin is listed with none, and named
    assert list(summary["by_last_push"]) == push_falls.all_bins()
    unmet = [name for name, row in summary["by_last_push"].items() if not row["pushes"]]
    assert len(unmet) == len(push_falls.all_bins()) - 1
    assert f"no episode at these seeds met a push of {', '.join(unmet)}" in captured.err
    after = sum(row["falls_after"] for row in summary["by_last_push"].values())
    assert after == summary["falls"]
    from lorm.policies import load_policy

    falls = push_falls.falls_under_fixed(load_policy("walk"), [-10.0, 2.0], [0], steps=200)
    assert falls["2"] == 0 and 1 <= falls["-10"] < 18


def test_time_to_speed_report_hook_can_stop_a_run(tmp_path):
    import time_to_speed

    calls = []

    def report(steps, train_s, best):
        calls.append((steps, train_s, best))
        return False  # stop at the first checkpoint, as a tuner's pruning does

    overrides = {"num_envs": 4, "n_steps": 64, "batch_size": 256}
    r = time_to_speed.run_seed(0, "fast", 600.0, 256, tmp_path, overrides, report)
    assert len(calls) == 1 and calls[0][0] == r["steps"] == 256
    assert r["time_to_0_488_s"] is None and 0.0 <= r["best_speed_mps"] < 0.488


def test_tune_fast_starts_from_the_default_preset_and_keeps_the_study(tmp_path, capsys):
    pytest.importorskip("optuna", reason="optuna is in the test extra: pip install -e '.[test]'")
    import tune_fast

    from lorm.training import get_preset

    storage = tmp_path / "study.db"
    args = ["--trials", "1", "--budget-s", "0.1", "--checkpoint-every", "4096"]
    tune_fast.main([*args, "--storage", str(storage)])
    first = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [t["number"] for t in first["trials"]] == [0]
    default = get_preset("fast")
    best = first["best_params"]
    assert (best["num_envs"], best["n_steps"], best["batch_size"]) == (32, 128, 1024)
    assert best["learning_rate"] == default.learning_rate and best["net_arch"] == [128, 128]
    # not at 0.488 m/s after one update: scored as the budget plus the shortfall
    trial = first["trials"][0]
    assert trial["value"] == pytest.approx(0.1 + 1000.0 * (0.488 - trial["best_speed_mps"]))
    # run again with --trials 2: the stored trial is kept and one more is run
    tune_fast.main(["--trials", "2", *args[2:], "--storage", str(storage)])
    second = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [t["number"] for t in second["trials"]] == [0, 1]
    assert second["trials"][0] == trial


def test_tune_fast_second_space_starts_from_the_first_studys_preset(tmp_path, capsys):
    pytest.importorskip("optuna", reason="optuna is in the test extra: pip install -e '.[test]'")
    import tune_fast

    from lorm.training import get_preset

    args = ["--trials", "1", "--budget-s", "0.1", "--checkpoint-every", "2048", "--space", "v2"]
    tune_fast.main([*args, "--first", "tuned-v1", "--storage", str(tmp_path / "study.db")])
    best = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["best_params"]
    tuned = get_preset("tuned-v1")
    for name in ("num_envs", "n_steps", "batch_size", "n_epochs", "learning_rate", "clip_range",
                 "gamma", "gae_lambda", "log_std_init"):  # fmt: skip
        assert best[name] == getattr(tuned, name), name
    assert tuple(best["net_arch"]) == tuned.net_arch


def test_tune_fast_refuses_a_first_preset_outside_the_space(tmp_path, capsys):
    pytest.importorskip("optuna", reason="optuna is in the test extra: pip install -e '.[test]'")
    import tune_fast

    storage = tmp_path / "study.db"
    with pytest.raises(SystemExit) as exc:
        tune_fast.main(["--space", "v1", "--first", "tuned", "--storage", str(storage)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "--first tuned: the preset is outside --space v1: rollout 32x32" in err
    assert not storage.exists()  # refused before any study is made


def test_peer_bench_steps_envpool_and_prints_the_ratio(capsys):
    pytest.importorskip("envpool", reason="the peer is an extra: pip install -e '.[peer]'")
    import peer_envpool

    peer = peer_envpool.PeerEnv(4, 1, "random")
    assert peer.substeps == 5  # 20 ms control step of 4 ms physics steps
    peer.step()
    peer_envpool.main(["--num-envs", "4", "--threads", "1", "--seconds", "0.6", "--rounds", "1"])
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["ratio"] == min(summary["ratio_vs_zero"], summary["ratio_vs_random"]) > 0


def test_straightness_splits_the_drift_into_heading_and_sideways_steps():
    import straightness
    from test_metrics import make_rollout

    n, step, psi = 400, 0.02, 0.05
    k = np.arange(n + 1)
    along = np.column_stack([k * step * np.cos(psi), k * step * np.sin(psi)])
    yaw = np.where(k == 0, 0.0, psi)  # turned by psi from the start, walking where it faces
    turned = straightness.decompose(make_rollout(along, yaw))
    assert turned["heading_part"] == pytest.approx(np.sin(psi), rel=1e-3)
    assert turned["crab_part"] < 1e-3
    assert turned["relative_deviation"] == pytest.approx(np.tan(psi), rel=1e-3)
    assert turned["mean_heading_deg"] == pytest.approx(np.degrees(psi))
    crabbing = straightness.decompose(make_rollout(along, 0.0))  # facing ahead, stepping sideways
    assert crabbing["heading_part"] == 0.0
    assert crabbing["crab_part"] == pytest.approx(np.tan(psi), rel=1e-3)
    assert crabbing["from_cycle_2"] == pytest.approx(np.tan(psi), rel=1e-3)


def test_precision_divergence_starts_together():
    """Over a few steps the four forward passes walk the same distance; the bench's last line is
    its JSON summary."""
    import precision_divergence

    summary = precision_divergence.main(["--steps", "8", "--seeds", "0"])
    assert len(summary["forward_distance_m"]) == 4
    assert summary["max_diff_float64_m"] < 1e-6 and summary["max_diff_float32_m"] < 1e-5


def test_env_cost_changes_one_term_per_case_and_prints_every_case(capsys):
    import env_cost

    from lorm.envs.config import config_from_dict

    config = config_from_dict(env_cost.read_config_file(env_cost.CONFIG)["env"])
    variants = env_cost.cases(config)
    assert variants["as trained"] is config
    assert config.randomization.latency_max > 0 and config.pushes.force_x > 0
    assert variants["no latency"].randomization.latency_max == 0.0
    assert variants["no latency"].pushes == config.pushes
    assert variants["no pushes"].pushes.force_x == variants["no pushes"].pushes.force_y == 0.0
    assert variants["no pushes"].randomization == config.randomization
    grounds = [t.name for t in config.randomization.terrains]
    assert [n for n in variants if n.startswith("only ")] == [f"only {g}" for g in grounds]
    assert variants["only uneven"].randomization.terrains == (config.randomization.terrains[-1],)
    paper = variants["paper's setting"]
    assert paper.randomization.terrains == () and paper.randomization.latency_max == 0.0
    assert paper.command == config.command  # the task stays the commanded one

    env_cost.main(["--num-envs", "4", "--threads", "1", "--seconds", "0.9", "--rounds", "1"])
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert list(summary["cases"]) == list(variants)
    assert summary["cases"]["as trained"]["ratio"] == 1.0
    assert all(c["control_steps_per_s"] > 0 for c in summary["cases"].values())


def test_time_to_speed_parses_each_field_as_its_type():
    import time_to_speed

    got = time_to_speed.parse_overrides(
        ["num_envs=64", "total_steps=1e5", "net_arch=64,64", "learning_rate=3e-4",
         "normalize_obs=false", "learning_rate_end=none", "activation=relu", "init_from=runs/a"],
        "fast",
    )  # fmt: skip
    assert got == {
        "num_envs": 64, "total_steps": 100_000, "net_arch": (64, 64), "learning_rate": 3e-4,
        "normalize_obs": False, "learning_rate_end": None, "activation": "relu",
        "init_from": "runs/a",
    }  # fmt: skip


@pytest.mark.parametrize(
    ("bench", "argv", "says"),
    [
        ("evaluate_walk", ["--steps", "0"], "--steps must be >= 1; got 0"),
        ("evaluate_walk", ["--seeds", "0", "-1"], "--seeds must be >= 0; got 0 -1"),
        ("evaluate_walk", ["--policy", "nope"], "--policy: policy 'nope' is neither a file nor"),
        ("evaluate_walk", ["--policy", "fast-plain"], "a policy of task 'fast'; this bench needs"),
        ("command_tracking", ["walk", "--commands", "0.1", "0"], "--commands must be > 0"),
        ("command_tracking", ["track-0.313"], "policies 'track-0.313': a policy of task 'track'"),
        ("evaluate_policies", ["--seeds", "0"], "--seeds must be >= 1; got 0"),
        ("evaluate_policies", ["--policies", "x.zip"], "--policies: policy 'x.zip' is neither"),
        ("straightness", ["--steps", "-5"], "--steps must be >= 1; got -5"),
        ("push_resistance", ["--step", "0"], "--step must be > 0; got 0.0"),
        ("push_resistance", ["--max-x", "inf"], "--max-x must be > 0; got inf"),
        ("push_falls", ["--seeds", "-1"], "--seeds must be >= 0; got -1"),
        ("push_falls", ["--fixed", "0"], "--fixed must be forces in [-100, 100] N, not 0; got 0.0"),
        ("push_falls", ["--vx", "2"], "--vx must be in [0, 1] m/s; got 2.0"),
        ("push_falls", ["--policy", "nope"], "--policy: policy 'nope' is neither a file nor"),
        ("kill_resume", ["--runs", "0"], "--runs must be >= 1; got 0"),
        ("train_throughput", ["--samples", "100"], "--samples must be >= 4096; got 100"),
        ("train_throughput", ["--against", "no-such-rev"], "--against 'no-such-rev': not a commit"),
        ("precision_divergence", ["--policy", "nope"], "--policy: policy 'nope' is neither"),
        ("servo_step_response", ["--steps", "0"], "--steps must be >= 1; got 0"),
        ("controller_step", ["--warmup", "-1"], "--warmup must be >= 0; got -1"),
        ("controller_step", ["--onnx", "missing.onnx"], "--onnx: no such file 'missing.onnx'"),
        ("env_cost", ["--policy", "nosuch"], "--policy: policy 'nosuch' is neither a file nor a"),
        ("env_cost", ["--policy", "fast-plain"], "--policy 'fast-plain': needs a policy of task"),
        ("env_cost", ["--rounds", "0"], "--rounds must be >= 1; got 0"),
        ("env_cost", ["--seconds", "-1"], "--seconds must be > 0; got -1.0"),
        ("env_throughput", ["--seconds", "0"], "--seconds must be > 0; got 0.0"),
        ("env_throughput", ["--record", "0"], "--record must be >= 1; got 0"),
        ("time_to_speed", ["--seeds", "0"], "--seeds must be >= 1; got 0"),
        ("tune_fast", ["--trials", "0"], "--trials must be >= 1; got 0"),
        ("tune_fast", ["--budget-s", "nan"], "--budget-s must be > 0; got nan"),
        ("time_to_speed", ["--budget-minutes", "-1"], "--budget-minutes must be > 0; got -1.0"),
        ("time_to_speed", ["--checkpoint-every", "0"], "--checkpoint-every must be >= 1; got 0"),
        ("time_to_speed", ["--set", "num_envs"], "--set 'num_envs': expected FIELD=VALUE"),
        ("time_to_speed", ["--set", "foo=1"], "--set 'foo=1': unknown field 'foo'; valid: total_"),
        ("time_to_speed", ["--set", "num_envs=2.5"], "num_envs takes an integer; got '2.5'"),
        (
            "time_to_speed",
            ["--set", "normalize_obs=yes"],
            "normalize_obs takes true or false; got 'yes'",
        ),
        ("time_to_speed", ["--set", "batch_size=1000"], "batch_size=1000: num_envs × n_steps"),
        ("time_to_speed", ["--set", "net_arch=64,x"], "net_arch takes integers separated by"),
        ("time_to_speed", ["--set", "gamma=high"], "--set 'gamma=high': gamma takes a number; got"),
    ],
)
def test_benches_refuse_bad_input_in_one_line(bench, argv, says, capsys):
    """Every bench checks its options before any work: exit 2 and one line that names the option
    as written, the value and what is valid (bench/bench_args.py)."""
    import importlib

    if bench == "tune_fast":
        pytest.importorskip(
            "optuna", reason="optuna is in the test extra: pip install -e '.[test]'"
        )
    module = importlib.import_module(bench)
    with pytest.raises(SystemExit) as exit_info:
        module.main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert says in err[-1], err[-1]
