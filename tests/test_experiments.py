"""The experiment registry builds valid configs, and the runner trains, resumes, evaluates and
tabulates (on a tiny experiment, so that it runs in seconds)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from lorm.cli import main
from lorm.envs.config import LormConfig
from lorm.experiments import EXPERIMENTS, Experiment, Variant, run_experiment
from lorm.experiments.jobs import condition_config, slug, variant_config
from lorm.experiments.registry import DEFAULT_SEEDS, MIN_SEEDS, Condition
from lorm.run_folder import PROGRESS_FIELDS, read_progress

TINY_TRAIN = {"num_envs": 8, "n_steps": 128, "batch_size": 512, "checkpoint_every": 1024}


@pytest.mark.parametrize("name", list(EXPERIMENTS))
def test_every_experiment_builds_valid_configs(name):
    exp = EXPERIMENTS[name]
    assert exp.variants and exp.conditions and exp.metrics
    labels = [v.label for v in exp.variants]
    assert len(set(labels)) == len(labels) and len({slug(x) for x in labels}) == len(labels)
    columns = {f"{m}@{c.label}" for c in exp.conditions for m in exp.metrics}
    for variant in exp.variants:
        cfg = variant_config(exp, variant)  # raises on a bad field or value
        assert isinstance(cfg, LormConfig)
        for condition in exp.conditions:
            evaluated = condition_config(cfg, condition)
            assert evaluated.action_noise_std == condition.env.get("action_noise_std", 0.0)
        for key in variant.paper:  # every paper value lands in a column of the table
            assert (key if "@" in key else f"{key}@{exp.conditions[0].label}") in columns


def test_training_runs_use_the_paper_noise_unless_the_variant_sets_it():
    exp = EXPERIMENTS["table5-noise"]
    assert [variant_config(exp, v).action_noise_std for v in exp.variants] == [0.0, 0.01]
    assert variant_config(EXPERIMENTS["fig9-rsi-fsi"], Variant("x")).action_noise_std == 0.01


def test_progress_reader_skips_a_line_cut_by_a_kill(tmp_path):
    header = ",".join(PROGRESS_FIELDS)
    (tmp_path / "progress.csv").write_text(f"{header}\n4096,10,1.5,100,0.1,4000\n8192,20,2.")
    rows = read_progress(tmp_path)
    assert rows == [dict(zip(PROGRESS_FIELDS, [4096, 10, 1.5, 100, 0.1, 4000], strict=True))]


@pytest.fixture
def tiny_experiment(monkeypatch):
    exp = Experiment(
        name="tiny",
        paper="test",
        question="does the runner work end to end?",
        base={"max_episode_steps": 50},
        variants=(Variant("RSI", {"init": "rsi"}, {"mean_speed_mps": 0.1}), Variant("FSI", {"init": "fsi"})),
        conditions=(Condition("plain"), Condition("pushed", {"pushes": EXPERIMENTS["table5-noise"].conditions[1].env["pushes"]})),
        metrics=("mean_speed_mps", "falls"),
        curves=("ep_rew_mean", "ep_len_mean"),
        total_steps=1024,
    )  # fmt: skip
    monkeypatch.setitem(EXPERIMENTS, "tiny", exp)
    return exp


def test_runner_trains_evaluates_tabulates_and_skips_finished_runs(
    tiny_experiment, tmp_path, monkeypatch
):
    kw = dict(seeds=[0], eval_seeds=[1, 2], eval_steps=30, train_overrides=TINY_TRAIN, quiet=True)
    results = run_experiment("tiny", tmp_path, log=lambda _: None, **kw)
    root = tmp_path / "tiny"
    for label in ("RSI", "FSI"):
        run = root / label / "seed0"
        assert (run / "policy.zip").exists() and (run / "eval.json").exists()
        assert len(read_progress(run)) == 1  # 1024 steps = one update of 8 x 128
    rows = {r["variant"]: r for r in results["rows"]}
    assert rows["RSI"]["episodes@plain"] == 2 and rows["FSI"]["episodes@pushed"] == 2
    assert rows["RSI"]["paper"] == {"mean_speed_mps@plain": 0.1}
    assert 0 <= rows["FSI"]["falls@plain"] <= 2
    assert rows["RSI"]["mean_speed_mps@plain"] is not None and rows["RSI"]["train_wall_s"] > 0
    saved = json.loads((root / "results.json").read_text())
    assert saved["rows"] == json.loads(json.dumps(results["rows"]))
    md = (root / "results.md").read_text()
    assert "| RSI | 1 |" in md and "(paper 0.100)" in md
    assert (root / "curves.png").stat().st_size > 1000

    # Run again: nothing is trained or evaluated a second time.
    import lorm.evaluation.runner
    import lorm.training

    def fail(*a, **k):
        raise AssertionError("a finished run was redone")

    monkeypatch.setattr(lorm.training, "train", fail)
    monkeypatch.setattr(lorm.evaluation.runner, "run_episode", fail)
    again = run_experiment("tiny", tmp_path, log=lambda _: None, **kw)
    assert again["rows"] == results["rows"]


def test_an_identical_run_of_another_experiment_is_reused(tiny_experiment, tmp_path, monkeypatch):
    kw = dict(seeds=[0], eval_seeds=[1], eval_steps=20, train_overrides=TINY_TRAIN, quiet=True)
    run_experiment("tiny", tmp_path, log=lambda _: None, **kw)
    # Saved by an older lorm, without the settings added since: still the identical run.
    config_path = tmp_path / "tiny" / "RSI" / "seed0" / "config.json"
    config = json.loads(config_path.read_text())
    del config["env"]["randomization"]["sensor_ramp"], config["env"]["sensor_history"]
    config_path.write_text(json.dumps(config))
    twin = dataclasses.replace(
        tiny_experiment, name="tiny-twin",
        variants=(Variant("random start", {"init": "rsi"}), Variant("phase 3 noise", {"action_noise_std": 0.02})),
    )  # fmt: skip
    monkeypatch.setitem(EXPERIMENTS, "tiny-twin", twin)
    import lorm.training

    trained = []
    real_train = lorm.training.train
    monkeypatch.setattr(
        lorm.training, "train", lambda *a, **k: trained.append(a[2]) or real_train(*a, **k)
    )
    lines = []
    run_experiment("tiny-twin", tmp_path, log=lines.append, **kw)
    assert any("reusing the identical run" in line and "RSI" in line for line in lines)
    assert trained == [tmp_path / "tiny-twin" / "phase_3_noise" / "seed0"]  # only the new config
    copied = tmp_path / "tiny-twin" / "random_start" / "seed0"
    assert (copied / "policy.zip").read_bytes() == (
        tmp_path / "tiny" / "RSI" / "seed0" / "policy.zip"
    ).read_bytes()


def test_an_experiment_carries_its_own_evaluation_seeds(tiny_experiment, tmp_path, monkeypatch):
    monkeypatch.setitem(
        EXPERIMENTS,
        "tiny",
        dataclasses.replace(tiny_experiment, eval_seeds=(4,), metrics=("falls",)),
    )
    kw = dict(seeds=[0], eval_steps=20, train_overrides=TINY_TRAIN, quiet=True)
    results = run_experiment("tiny", tmp_path, log=lambda _: None, **kw)
    assert results["eval_seeds"] == [4] and results["rows"][0]["episodes@plain"] == 1
    given = run_experiment("tiny", tmp_path, eval_seeds=[5, 6], log=lambda _: None, **kw)
    assert given["eval_seeds"] == [5, 6] and given["rows"][0]["episodes@plain"] == 2


def test_table_skips_runs_that_are_not_trained(tiny_experiment, tmp_path):
    lines = []
    results = run_experiment("tiny", tmp_path, train_only_missing=True, log=lines.append)
    assert all(r["runs"] == 0 for r in results["rows"])
    assert sum("not trained, skipped" in line for line in lines) == 2 * len(DEFAULT_SEEDS)


def test_the_default_seeds_give_a_verdict():
    """A plain `lorm experiment run NAME` (and run_experiment) trains the seeds a verdict needs."""
    import inspect

    from lorm.cli import build_parser
    from lorm.experiments.claims import Claim, verdict

    args = build_parser().parse_args(["experiment", "run", "table4-symmetry"])
    assert tuple(args.seeds) == DEFAULT_SEEDS and len(set(DEFAULT_SEEDS)) >= MIN_SEEDS
    default = inspect.signature(run_experiment).parameters["seeds"].default
    assert tuple(default) == DEFAULT_SEEDS
    claim = Claim("T", "speed", "x", "mean_speed_mps@plain", ("a",), 0.5)
    n = len(args.seeds)
    assert verdict(claim, {"a": (0.6, 0.01, n)}) == "reproduced"  # not "inconclusive (n=...)"


def test_tables8_9_own_condition_trains_each_policy_on_the_condition_it_is_tested_on():
    own, slopes = EXPERIMENTS["tables8-9-own-condition"], EXPERIMENTS["tables7-9-robustness"]
    assert own.total_steps == slopes.total_steps  # the experiment's budget
    assert own.protocol and slopes.protocol and own.protocol != slopes.protocol
    conditions = {c.label: c for c in own.conditions}
    tested = {  # the paper's Tables 8-9: the variant, its test condition, its task
        "fast, uneven 2 cm": ("uneven 2 cm", "fast"),
        "track 0.313 m/s, uneven 2 cm": ("uneven 2 cm", "track"),
        "fast, pushes 10/6 N": ("pushes 10/6 N", "fast"),
    }
    assert [v.label for v in own.variants] == list(tested)
    for variant in own.variants:
        label, task = tested[variant.label]
        trained = variant_config(own, variant)
        evaluated = condition_config(trained, conditions[label])
        assert trained.task == task and trained.action_noise_std == 0.01
        assert trained.terrain == evaluated.terrain and trained.pushes == evaluated.pushes
        assert (trained.target_speed == 0.313) if task == "track" else True
        other = next(c for c in conditions if c not in ("plain", label))  # not trained on it
        assert (trained.terrain, trained.pushes) != (
            condition_config(trained, conditions[other]).terrain,
            condition_config(trained, conditions[other]).pushes,
        )
    slope_policy = variant_config(slopes, slopes.variants[1])  # the other protocol: slopes
    assert slope_policy.terrain.name == "slopes" and slope_policy.pushes.enabled


def _rate(env, train):
    return 512.0  # samples/s: a fixed rate instead of a probe, so that the estimate is exact


def test_run_all_states_runs_and_time_before_it_trains_and_resumes(
    tiny_experiment, tmp_path, monkeypatch
):
    from lorm.experiments.plan import run_grid

    twin = dataclasses.replace(tiny_experiment, name="tiny-twin", variants=(
        Variant("random start", {"init": "rsi"}), Variant("noisier", {"action_noise_std": 0.02})))  # fmt: skip
    monkeypatch.setitem(EXPERIMENTS, "tiny-twin", twin)
    import lorm.training

    trained, real_train = [], lorm.training.train
    monkeypatch.setattr(lorm.training, "train", lambda *a, **k: trained.append(a[2]) or real_train(*a, **k))  # fmt: skip
    kw = dict(eval_seeds=[1], eval_steps=20, train_overrides=TINY_TRAIN, quiet=True)
    lines = []
    dry = run_grid(["tiny", "tiny-twin"], tmp_path, seeds=[0, 1], dry_run=True, log=lines.append,
                   measure=_rate, eval_cost_files=[], **kw)  # fmt: skip
    assert dry == {} and trained == [] and not (tmp_path / "tiny").exists()
    assert lines.pop(0) == "probe: 512 samples/s on plain (0 s)"  # one ground, one probe
    # 8 runs; the twin's "random start" is the tiny's RSI run (the same configs): reused
    assert lines[0] == (
        "2 experiments, 8 runs at training seeds 0 1: 6 to train, 0 to resume, "
        "2 reused from identical runs, 0 finished"
    )
    assert "tiny-twin" in lines[2] and "4 runs,   2 to train (  0.0M samples)" in lines[2]
    assert lines[-1].startswith("total: 0.0M samples to train, about 0 min on this machine")

    lines.clear()
    results = run_grid(["tiny", "tiny-twin"], tmp_path, seeds=[0, 1], log=lines.append,
                       measure=_rate, eval_cost_files=[], **kw)  # fmt: skip
    assert set(results) == {"tiny", "tiny-twin"} and len(trained) == 6
    first_training = next(i for i, line in enumerate(lines) if "training to" in line)
    assert first_training > lines.index(next(x for x in lines if x.startswith("total:")))
    assert sum("reusing the identical run" in line for line in lines) == 2

    lines.clear()
    run_grid(["tiny", "tiny-twin"], tmp_path, seeds=[0, 1], dry_run=True, log=lines.append,
             measure=_rate, eval_cost_files=[], **kw)  # fmt: skip
    assert lines[0].endswith("0 to train, 0 to resume, 0 reused from identical runs, 8 finished")
    assert not any(line.startswith("probe:") for line in lines)  # nothing to train: no probe
    assert len(trained) == 6


def test_the_estimate_divides_the_samples_left_by_the_measured_rate(tiny_experiment, tmp_path):
    from lorm.experiments.plan import estimate, plan_grid

    plan = plan_grid(["tiny"], tmp_path, seeds=[0, 1, 2], eval_seeds=[1], eval_steps=20,
                     train_overrides=TINY_TRAIN)  # fmt: skip
    assert [r.state for r in plan] == ["train"] * 6 and {r.ground for r in plan} == {"plain"}
    parts = estimate(plan, {"plain": 512.0}, {"tiny": 2.0})
    assert parts["tiny"]["samples"] == 6 * 1024
    assert parts["tiny"]["train_s"] == pytest.approx(6 * 1024 / 512.0)
    # 2 conditions x 1 seed x 20 steps per run, each step worth 2 training samples
    assert parts["tiny"]["eval_s"] == pytest.approx(6 * 2 * 20 * 2.0 / 512.0)
    assert estimate(plan, {}, {})["tiny"]["train_s"] is None  # no rate: not estimated


def test_a_probe_measures_this_machines_training_rate(tmp_path):
    from lorm.experiments.plan import probe
    from lorm.training import get_preset

    cfg = get_preset("fast", total_steps=10**6, **TINY_TRAIN)
    rate = probe(LormConfig(max_episode_steps=50), cfg, updates=2)
    assert 10 < rate < 10**6  # samples/s, from two PPO updates of 8 x 128 samples


def test_cli_run_all_dry_run_prints_the_whole_grid_and_trains_nothing(
    tmp_path, capsys, monkeypatch
):
    import lorm.experiments.plan
    import lorm.training

    monkeypatch.setattr(lorm.experiments.plan, "probe", _rate)
    monkeypatch.setattr(lorm.training, "train", lambda *a, **k: pytest.fail("trained"))
    assert main(["experiment", "run", "all", "--dry-run", "--out", str(tmp_path)]) == 0
    err = [x for x in capsys.readouterr().err.splitlines() if not x.startswith("probe: 512")]
    runs = sum(len(e.variants) for e in EXPERIMENTS.values()) * len(DEFAULT_SEEDS)
    assert err[0].startswith(f"{len(EXPERIMENTS)} experiments, {runs} runs at training seeds 0 1 2")
    assert any(line.split()[0] == "tables8-9-own-condition" and "9 runs" in line for line in err)
    assert err[-1].startswith("total: ") and "on this machine" in err[-1]
    assert list(tmp_path.iterdir()) == []
    assert main(["experiment", "run", "all", "--seeds", "0", "0", "--dry-run"]) == 2
    assert "--seeds: each seed once; got 0 0" in capsys.readouterr().err
    assert main(["experiment", "table", "all"]) == 2


def test_cli_lists_experiments_and_rejects_unknown_ones(capsys):
    assert main(["experiment", "list"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in EXPERIMENTS)
    assert main(["experiment", "run", "fig99"]) == 2
    (err,) = capsys.readouterr().err.strip().splitlines()  # one line
    assert "NAME: unknown experiment 'fig99'" in err
    assert "valid choices: all, " in err and "tables8-9-own-condition" in err
    assert main(["experiment", "run"]) == 2


def test_cli_runs_a_real_experiment_at_a_tiny_scale(tmp_path, capsys):
    argv = ["experiment", "run", "fig9-rsi-fsi", "--out", str(tmp_path), "--total-steps", "1024", "--seeds", "0",
            "--num-envs", "8", "--eval-seeds", "1", "--eval-steps", "20", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "| RSI | 1 |" in out and "| FSI | 1 |" in out
    assert (tmp_path / "fig9-rsi-fsi" / "FSI" / "seed0" / "policy.zip").exists()
    table = ["experiment", "table", "fig9-rsi-fsi", "--out", str(tmp_path),
             "--total-steps", "1024", "--eval-seeds", "1", "--eval-steps", "20", "--seeds", "0"]  # fmt: skip
    assert main(table) == 0 and "| FSI | 1 |" in capsys.readouterr().out


def test_seeds_give_mean_std_per_seed_values_and_compute(tiny_experiment, tmp_path):
    one = dataclasses.replace(tiny_experiment, variants=tiny_experiment.variants[:1])
    EXPERIMENTS["tiny"] = one  # monkeypatched by the fixture: restored afterwards
    kw = dict(eval_seeds=[1], eval_steps=20, train_overrides=TINY_TRAIN, quiet=True)
    results = run_experiment("tiny", tmp_path, seeds=[0, 1], log=lambda _: None, **kw)
    (row,) = results["rows"]
    assert row["runs"] == 2 and row["seeds"] == [0, 1]
    key = "mean_speed_mps@plain"
    values = row["per_seed"][key]
    assert len(values) == 2 and values[0] != values[1]  # two seeds, two policies
    assert row[key] == pytest.approx(np.mean(values))
    assert row["std"][key] == pytest.approx(np.std(values, ddof=1))
    assert all(v in (0.0, 1.0) for v in row["per_seed"]["falls@pushed"])  # a count per run
    assert set(row["per_seed"]) >= {"ep_rew_mean@training", "ep_len_mean@final"}
    assert f"{row[key]:.3f} ± {row['std'][key]:.3f}" in results["markdown"]
    compute = results["compute"]
    assert compute["samples"] == 2 * 1024 and compute["backend"] == "local"
    assert compute["train_wall_s"] > 0 and compute["eval_wall_s"] > 0
    assert [(r["seed"], r["samples"]) for r in compute["runs"]] == [(0, 1024), (1, 1024)]
    assert "Compute: 2 runs, 2,048 env samples" in results["markdown"]
    assert (tmp_path / "tiny" / "curves.png").stat().st_size > 1000
    with pytest.raises(ValueError, match="training seeds must differ"):
        run_experiment("tiny", tmp_path, seeds=[0, 0], log=lambda _: None, **kw)


def test_the_evaluation_cache_needs_the_same_policy_and_condition_settings(
    tiny_experiment, tmp_path, monkeypatch
):
    from lorm.experiments.jobs import evaluate_run

    kw = dict(seeds=[0], eval_seeds=[1], eval_steps=20, train_overrides=TINY_TRAIN, quiet=True)
    run_experiment("tiny", tmp_path, log=lambda _: None, **kw)
    rsi, fsi = tmp_path / "tiny" / "RSI" / "seed0", tmp_path / "tiny" / "FSI" / "seed0"
    import lorm.evaluation.runner

    real = lorm.evaluation.runner.run_episode
    episodes = []
    monkeypatch.setattr(
        lorm.evaluation.runner, "run_episode", lambda *a, **k: episodes.append(1) or real(*a, **k)
    )
    first = evaluate_run(rsi, tiny_experiment, [1], 20)
    assert episodes == []  # the same policy and settings: the cache
    # The same labels, another setting of a condition: evaluated again.
    harder = dataclasses.replace(
        tiny_experiment, conditions=(Condition("plain", {"action_noise_std": 0.02}),) + tiny_experiment.conditions[1:]
    )  # fmt: skip
    evaluate_run(rsi, harder, [1], 20)
    assert len(episodes) == 2  # both conditions, one seed each
    # Another policy in the folder (retrained, replaced): evaluated again.
    episodes.clear()
    for name in ("policy.zip", "policy.json"):
        (rsi / name).write_bytes((fsi / name).read_bytes())
    again = evaluate_run(rsi, tiny_experiment, [1], 20)
    assert len(episodes) == 2 and again["key"]["policy"] != first["key"]["policy"]
    assert again["key"]["policy"]["steps"] == 1024
