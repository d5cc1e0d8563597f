"""The ray backend of ``lorm experiment run`` on a local Ray instance gives the local backend's
results: the same folders, the same tables (training is deterministic per seed)."""

from __future__ import annotations

import json
import sys
import zipfile

import pytest

from lorm.cli import main
from lorm.experiments import EXPERIMENTS, Experiment, Variant, run_experiment
from lorm.experiments.registry import Condition

TINY_TRAIN = {"num_envs": 8, "n_steps": 128, "batch_size": 512, "checkpoint_every": 1024}
WALL_CLOCK = ("train_wall_s",)  # the only fields that may differ between two backends


def _comparable(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in WALL_CLOCK} for row in rows]


@pytest.fixture
def tiny(monkeypatch):
    exp = Experiment(
        name="tiny-ray", paper="test", question="does the ray backend match the local one?",
        base={"max_episode_steps": 50},
        variants=(Variant("RSI", {"init": "rsi"}),),
        conditions=(Condition("plain"),), metrics=("mean_speed_mps", "max_lateral_deviation_m", "falls"),
        curves=("ep_rew_mean",), total_steps=2048,
    )  # fmt: skip
    monkeypatch.setitem(EXPERIMENTS, exp.name, exp)
    return exp


@pytest.mark.slow  # a Ray instance starts and its workers import torch: 7-11 min on 35 % of a core
def test_ray_backend_gives_the_local_results(tiny, tmp_path):
    ray = pytest.importorskip("ray")
    kw = dict(
        seeds=[0, 1], eval_seeds=[1, 2], eval_steps=30, train_overrides=TINY_TRAIN, quiet=True
    )
    local = run_experiment(tiny.name, tmp_path / "local", log=lambda _: None, **kw)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        lines = []
        remote = run_experiment(tiny.name, tmp_path / "ray", backend="ray", log=lines.append, **kw)
    finally:
        ray.shutdown()
    assert sum("done on ray" in line for line in lines) == 2  # 1 variant x 2 seeds
    assert _comparable(remote["rows"]) == _comparable(local["rows"])
    assert all(
        r["runs"] == 2 and r["std"]["mean_speed_mps@plain"] is not None for r in remote["rows"]
    )
    for run in ("RSI/seed0", "RSI/seed1"):
        a, b = tmp_path / "local" / tiny.name / run, tmp_path / "ray" / tiny.name / run
        with zipfile.ZipFile(a / "policy.zip") as za, zipfile.ZipFile(b / "policy.zip") as zb:
            assert za.read("policy.pth") == zb.read("policy.pth")  # the weights (not zip dates)
        assert json.loads((b / "policy.json").read_text()) == json.loads(
            (a / "policy.json").read_text()
        )
        assert (b / "progress.csv").exists() and (b / "eval.json").exists()
        assert not (b / ".lock").exists()
    assert remote["compute"]["backend"] == "ray" and remote["compute"]["samples"] == 2 * 2048
    # Run again: everything is finished and evaluated, so nothing goes to Ray (not even started).
    again = run_experiment(tiny.name, tmp_path / "ray", backend="ray", log=lambda _: None, **kw)
    assert not ray.is_initialized() and _comparable(again["rows"]) == _comparable(local["rows"])


def test_backend_ray_without_ray_is_one_clear_line(tiny, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    argv = ["experiment", "run", tiny.name, "--out", str(tmp_path), "--backend", "ray",
            "--total-steps", "1024", "--num-envs", "8", "--quiet"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert (
        err
        == "lorm: error: --backend ray needs Ray: pip install 'lorm[cluster]' (or pip install 'ray>=2.9')"
    )
    assert not (tmp_path / tiny.name).exists()  # refused before anything was trained
    assert main(["experiment", "run", tiny.name, "--address", "auto"]) == 2
    assert "--address" in capsys.readouterr().err
