"""The commanded-policy benchmarks run end to end on the shipped ``walk`` (a few steps) and print
their JSON last."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench"
WALK = Path(__file__).resolve().parents[1] / "src" / "lorm" / "data" / "policies" / "walk.json"
WALK_LOOP = json.loads(WALK.read_text())["speed_loop"]  # the loop the shipped walk runs in


def _run(script: str, *args: str, cwd: Path | None = None, stderr: list | None = None) -> dict:
    done = subprocess.run(
        [sys.executable, str(BENCH / script), *args],
        capture_output=True, text=True, timeout=600, cwd=cwd,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    if stderr is not None:
        stderr.append(done.stderr)
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_command_tracking_bench():
    """120 steps (3.8 s) of the shipped walk at 0.2 m/s straight and 0.2 m/s turning left at
    0.3 rad/s: each row's accuracy is the docstring's 1 - |mean v_x - command| / command (no fall),
    the walk goes about as fast as told (measured 0.189 and 0.218 m/s), turns left only when told
    (+0.299 rad/s against -0.016), and the JSON's mean is the rows' mean."""
    out = _run("command_tracking.py", "walk", "--commands", "0.2", "--seeds", "0", "--steps", "120")
    straight, turning = out["rows"]
    assert (straight["command"], turning["command"]) == ([0.2, 0.0, 0.0], [0.2, 0.0, 0.3])
    for row in (straight, turning):
        assert row["falls"] == 0 and row["mean_body_vx_mps"] == pytest.approx(0.2, abs=0.05)
        assert row["accuracy"] == pytest.approx(1 - abs(row["mean_body_vx_mps"] - 0.2) / 0.2)
    assert turning["mean_yaw_rate_radps"] == pytest.approx(0.3, abs=0.1)
    assert abs(straight["mean_yaw_rate_radps"]) < 0.1
    assert out["mean_accuracy"] == {
        "walk": pytest.approx((straight["accuracy"] + turning["accuracy"]) / 2)
    }


def test_evaluate_walk_bench(tmp_path):
    plot = tmp_path / "schedule.png"
    out = _run("evaluate_walk.py", "--seeds", "0", "--steps", "30", "--plot", str(plot))
    assert out["rows"] == len(out["conditions"]) >= 20 and plot.exists()
    # without --plot it writes nothing (it once wrote docs/img/walk-schedule.png by default, so an
    # evaluation of any policy replaced the shipped walk's plot)
    _run("evaluate_walk.py", "--seeds", "0", "--steps", "30", "--policy", "walk", cwd=plot.parent)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["schedule.png"]
    assert {"condition", "value", "passed", "falls"} <= set(out["conditions"][0])
    assert out["speed_loop"] == WALK_LOOP  # the file's own loop, unless told otherwise
    # the tracking rows by their rule, recomputed from the speeds the rows report (one seed):
    # accuracy 1 - |mean v_x - v| / v, met at the rule's percentage without a fall
    tracking = [r for r in out["conditions"] if r["rule"].startswith("tracking accuracy >=")]
    assert len(tracking) >= 10
    for row in tracking:
        vx = row["command"][0]
        accuracy = 1 - abs(row["mean_body_vx_mps"] - vx) / vx
        assert row["tracking_accuracy"] == [pytest.approx(accuracy)], row["condition"]
        assert row["value"] == pytest.approx(accuracy), row["condition"]
        least = float(re.match(r"tracking accuracy >= (\d+)%", row["rule"]).group(1)) / 100
        assert row["episodes_met"] == [accuracy >= least and not row["fell"][0]], row["condition"]
        assert row["passed"] == row["episodes_met"][0]
    assert out["passed"] == sum(r["passed"] for r in out["conditions"])


def test_evaluate_walk_bench_runs_the_speed_loop():
    """60 steps: the loop acts from step 18, so plain 0.1 m/s differs from the network alone.
    walk's file names its loop (with the sideways integral): the bench runs it by default."""
    args = ("--seeds", "0", "--steps", "60")
    alone = _run("evaluate_walk.py", *args, "--no-speed-loop")
    loop = _run("evaluate_walk.py", *args, "--speed-loop")
    assert loop["speed_loop"] == WALK_LOOP and WALK_LOOP["ki_y"] > 0
    assert WALK_LOOP == {"ki": 0.3, "limit": 0.1, "window": 18, "kp": 0.0, "deadband": 0.15,
                         "kp_window": 4, "ki_y": 0.3, "limit_y": 0.05}  # fmt: skip
    assert alone["speed_loop"] is None
    assert loop["conditions"][0]["condition"] == "plain vx=0.1"
    assert loop["conditions"][0]["value"] != alone["conditions"][0]["value"]
    rows = ("--conditions", "pushes 10/6 N vx=0.3")
    react = _run("evaluate_walk.py", *args, *rows, "--speed-loop-set", "kp=1", "kp_window=2")
    assert react["speed_loop"] == dict(loop["speed_loop"], kp=1.0, kp_window=2)


def test_evaluate_walk_names_repeated_starts_and_runs_every_phase():
    err: list[str] = []
    out = _run("evaluate_walk.py", "--seeds", "0", "1", "2", "--steps", "5", stderr=err)
    assert out["start_phases"] == [15, 8, 15] and out["every_phase"] is False
    assert "warning: seeds 0 and 2 start at the same reference phase (15)" in err[0]
    out = _run("evaluate_walk.py", "--seeds", "4", "--steps", "5", "--every-phase", stderr=err)
    assert out["seeds"] == [4] * 18 and out["start_phases"] == list(range(18))
    assert out["conditions"][0]["start_phases"] == list(range(18))
    assert "warning" not in err[1] and out["conditions"][0]["falls"] <= 18
    for row in [*out["conditions"], out["schedule"]]:  # a row is met when each episode meets it
        assert len(row["episodes_met"]) == 18 and row["passed"] == all(row["episodes_met"])


def test_evaluate_walk_runs_only_the_rows_named():
    out = _run("evaluate_walk.py", "--seeds", "0", "--steps", "5", "--every-phase",
               "--conditions", "pushes 10/6 N vx=0.3")  # fmt: skip
    assert [r["condition"] for r in out["conditions"]] == ["pushes 10/6 N vx=0.3"]
    assert out["schedule"] is None and out["score"] is None and out["rows"] == 1
    assert out["start_phases"] == list(range(18))
    out = _run("evaluate_walk.py", "--seeds", "0", "--steps", "5", "--conditions", "schedule")
    assert out["conditions"] == [] and out["schedule"]["start_phases"] == [15]


def test_evaluate_walk_refuses_an_unknown_row_and_a_plot_without_the_schedule(tmp_path):
    def refused(*args: str) -> str:
        done = subprocess.run([sys.executable, str(BENCH / "evaluate_walk.py"), *args],
                              capture_output=True, text=True, timeout=120)  # fmt: skip
        assert done.returncode == 2 and done.stdout == ""
        return done.stderr.strip().splitlines()[-1]

    line = refused("--conditions", "pushes")
    assert "argument --conditions: invalid choice: 'pushes'" in line and "'schedule'" in line
    line = refused("--conditions", "plain vx=0.1", "--plot", str(tmp_path / "s.png"))
    assert line.endswith("the plot is the schedule's; add 'schedule' to --conditions")
    assert not (tmp_path / "s.png").exists()
