"""The commanded-policy benchmarks run end to end on the shipped ``walk`` (a few steps) and print
their JSON last."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "bench"


def _run(script: str, *args: str, cwd: Path | None = None) -> dict:
    done = subprocess.run(
        [sys.executable, str(BENCH / script), *args],
        capture_output=True, text=True, timeout=600, cwd=cwd,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_command_tracking_bench():
    out = _run("command_tracking.py", "walk", "--commands", "0.2", "--seeds", "0", "--steps", "30")
    assert len(out["rows"]) == 2 and set(out["mean_accuracy"]) == {"walk"}


def test_evaluate_walk_bench(tmp_path):
    plot = tmp_path / "schedule.png"
    out = _run("evaluate_walk.py", "--seeds", "0", "--steps", "30", "--plot", str(plot))
    assert out["rows"] == len(out["conditions"]) >= 20 and plot.exists()
    # without --plot it writes nothing (it once wrote docs/img/walk-schedule.png by default, so an
    # evaluation of any policy replaced the shipped walk's plot)
    _run("evaluate_walk.py", "--seeds", "0", "--steps", "30", "--policy", "walk", cwd=plot.parent)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["schedule.png"]
    assert {"condition", "value", "passed", "falls"} <= set(out["conditions"][0])
