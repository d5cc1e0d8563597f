"""Output that reads right: each command prints and plots what applies to its task, in one unit
convention, names what it ran, and shows no build machine's paths."""

from __future__ import annotations

import io
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lorm.cli import main
from lorm.evaluation.metrics import compute_metrics
from lorm.evaluation.rollout import Rollout
from lorm.evaluation.text import format_metrics
from lorm.robot.constants import CONTROL_DT, NUM_JOINTS

ROOT = Path(__file__).resolve().parents[1]
STRAIGHT_ROWS = ("mean speed", "relative deviation", "heading deviation", "lateral deviation")


def turning_rollout(steps: int = 300, v: float = 0.2, wz: float = 0.3) -> Rollout:
    """A commanded walk on a circle: v m/s forward in the body frame, turning wz rad/s left."""
    n = steps + 1
    t = np.arange(n) * CONTROL_DT
    r = v / wz
    pos = np.column_stack([r * np.sin(wz * t), r * (1 - np.cos(wz * t)), np.full(n, 0.25)])
    euler = np.column_stack([np.zeros(n), np.zeros(n), wz * t])
    qpos = np.zeros((n, 7 + NUM_JOINTS))
    qpos[:, :3], qpos[:, 3] = pos, 1.0
    return Rollout(
        base_pos=pos, euler=euler, base_lin_vel=np.gradient(pos, CONTROL_DT, axis=0),
        base_ang_vel=np.gradient(euler, CONTROL_DT, axis=0), joint_pos=np.zeros((n, NUM_JOINTS)),
        qpos=qpos, push_force=np.zeros((n, 3)), control_dt=CONTROL_DT, terrain="plain", seed=0,
        target_speed_mps=v, fall_step=None, steps=steps, policy="synthetic",
        command=np.tile([v, 0.0, wz], (n, 1)),
    )  # fmt: skip


def rows(text: str) -> dict[str, str]:
    return {line[:22].strip(): line[22:].strip() for line in text.splitlines()}


def test_a_commanded_turn_is_reported_by_command_body_speeds_yaw_rate_and_tracking():
    m = compute_metrics(turning_rollout())
    # what the paper's straight-line metrics say of it: a failure (hence not shown)
    assert m["mean_speed_mps"] < 0.1 and m["max_heading_deviation_deg"] > 150
    shown = rows(format_metrics(m))
    assert not set(STRAIGHT_ROWS) & set(shown), shown
    assert shown["command"].startswith("v_x 0.200 m/s, v_y 0.000 m/s, ω_z 0.300 rad/s")
    assert shown["body-frame speed"] == "v_x 0.200 m/s, v_y 0.000 m/s"
    assert shown["yaw rate"] == "0.300 rad/s"
    assert shown["tracking of v_x"].startswith("100.0 %")
    assert shown["fell"] == "no" and shown["steps"] == "300 (9.6 s)"


def test_a_straight_walk_shows_the_papers_metrics_with_percentages():
    m = {"steps": 1440, "duration_s": 46.08, "mean_speed_mps": 0.488, "forward_distance_m": 22.48,
         "distance_per_step_m": 0.0156, "abs_lateral_deviation_m": 0.31,
         "max_lateral_deviation_m": 0.4, "relative_deviation": 0.014,
         "max_heading_deviation_deg": 16.2, "fell": True, "fall_step": 900,
         "target_speed_mps": 0.313, "tracking_accuracy": 0.94, "policy": "p", "extra_m": 1.5}  # fmt: skip
    shown = rows(format_metrics(m))
    assert shown["relative deviation"] == "1.4 %"  # a fraction in JSON, a percentage in text
    assert shown["tracking accuracy"] == "94.0 %"
    assert shown["mean speed"].startswith("0.488 m/s") and shown["fell"] == "yes, at step 900"
    assert shown["extra_m"] == "1.5"  # a key the report does not know is still shown


def test_lorm_eval_json_says_the_unit_of_its_fractions(tiny_policy, capsys):
    assert main(["eval", str(tiny_policy), "--steps", "20", "--json", "--task", "track",
                 "--target-speed", "0.2"]) == 0  # fmt: skip
    m = json.loads(capsys.readouterr().out)
    assert m["units"]["tracking_accuracy"].startswith("fraction")
    assert m["units"]["relative_deviation"].startswith("fraction")
    assert "command" not in m["units"]  # units of the keys it has, only


def test_lorm_eval_of_a_commanded_turn_prints_what_applies(capsys):
    assert main(["eval", "walk", "--command", "0.2", "0", "0.3", "--steps", "60"]) == 0
    shown = rows(capsys.readouterr().out)
    assert not set(STRAIGHT_ROWS) & set(shown), shown
    assert shown["command"].startswith("v_x 0.200 m/s, v_y 0.000 m/s, ω_z 0.300 rad/s")
    assert re.fullmatch(r"-?\d\.\d{3} rad/s", shown["yaw rate"])
    assert re.fullmatch(r"-?\d+\.\d %.*", shown["tracking of v_x"])
    assert "sideways integral k_i,y 0.3/s" in shown["speed loop"]  # the walk's own loop


def test_plots_of_a_commanded_walk_and_fig13s_panels(tmp_path):
    from lorm.viz.plots import write_all_plots

    names = {p.name for p in write_all_plots(turning_rollout(40), tmp_path)}
    # the speed plot of a commanded walk is command_tracking; Fig. 14's speed along the start
    # heading reads as a failure once it turns
    assert names == {"position_orientation.png", "ankles.png", "command_tracking.png"}
    import matplotlib.pyplot as plt

    from lorm.viz import plots

    seen = []
    real_save = plots._save
    plots._save = lambda fig, out: (seen.append([a.get_title() for a in fig.axes]),
                                    real_save(fig, out))[1]  # fmt: skip
    try:
        plots.plot_position_orientation(turning_rollout(40), tmp_path / "f13.png")
    finally:
        plots._save = real_save
        plt.close("all")
    titles = seen[0]
    labels = [t.split(")")[0] + ")" for t in titles]
    assert len(set(labels)) == len(labels) == 3, titles  # every panel its own label


def test_lorm_train_ends_with_a_summary_line_without_a_terminal(tiny_policy, tmp_path, capsys,
                                                                monkeypatch):  # fmt: skip
    import lorm.training
    from lorm.cli.train import summary_line

    line = summary_line(tiny_policy)
    assert re.fullmatch(
        rf"policy written to {re.escape(str(tiny_policy))}: 1,024 samples in \d+ min \d\d s of "
        r"training; final forward speed (-?\d+\.\d{3}|-) m/s, episode reward (-?\d+\.\d|-)",
        line,
    ), line
    monkeypatch.setattr(lorm.training, "train", lambda *a, **k: tiny_policy)
    assert main(["train", "--out", str(tmp_path / "run"), "--total-steps", "1024"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == line


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize("stream, bar", [(io.StringIO, False), (_Terminal, True)])
def test_the_training_progress_bar_shows_only_on_a_terminal(stream, bar, monkeypatch):
    from lorm.training import TrainConfig
    from lorm.training.train import ProgressCallback

    monkeypatch.setattr(sys, "stderr", stream())
    cb = ProgressCallback.__new__(ProgressCallback)
    cb.quiet, cb.bar, cb.cfg, cb.start_steps = False, None, TrainConfig(total_steps=10), 0
    cb._on_training_start()
    assert (cb.bar is not None) == bar
    if cb.bar is not None:
        cb.bar.close()


def test_the_demo_names_its_seed_and_the_published_numbers_seeds():
    from lorm.demo import DEMO_SEED, RESULTS_SEEDS, seed_note

    note = seed_note("fast-plain", 1440)
    assert f"seed {DEMO_SEED} (lorm eval fast-plain --seed {DEMO_SEED})" in note
    assert f"{len(RESULTS_SEEDS)} held-out seeds, 10-19" in note
    # the command it names is the one the results page was measured with
    results = (ROOT / "docs" / "RESULTS.md").read_text()
    assert f"--seeds {len(RESULTS_SEEDS)} --first-seed {RESULTS_SEEDS[0]}" in results
    assert "held-out" not in seed_note("my.zip", 36, shipped=False)


def test_the_speed_loop_help_says_what_the_walk_runs_and_what_the_defaults_are():
    from lorm.cli import build_parser
    from lorm.cli_reference import help_text, subcommands
    from lorm.speed_loop import SpeedLoopConfig

    walk = json.loads((ROOT / "src/lorm/data/policies/walk.json").read_text())["speed_loop"]
    assert walk["ki_y"] != SpeedLoopConfig().ki_y  # else there is nothing to tell apart
    for name, (parser, _) in subcommands(build_parser()).items():
        for action in parser._actions:
            if "--speed-loop" in action.option_strings:
                text = " ".join(help_text(parser, action).split())
                assert f"the shipped walk's: integral k_i {walk['ki']:g}/s" in text, name
                assert f"sideways integral k_i,y {walk['ki_y']:g}/s" in text, name
                assert "the defaults, " in text and "no sideways integral (k_i,y 0)" in text


def test_lorm_policies_shows_no_build_machine_paths(capsys):
    from lorm.cli.policies import REBUILD_STAGES

    assert main(["policies"]) == 0
    out = capsys.readouterr().out
    assert "runs/" not in out and "/work/" not in out
    walk = next(line for line in out.splitlines() if line.startswith("walk "))
    assert "fine-tuned 0.19M steps from stage 3 of examples/rebuild-policies.sh walk" in walk
    assert main(["policies", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert all("runs/" not in row["description"] for row in rows.values())
    # the stages are the ones the script's header says make those files
    header = (ROOT / "examples" / "rebuild-policies.sh").read_text().split("set -euo")[0]
    for path, stage in REBUILD_STAGES.items():
        number = stage.split()[1]
        assert re.search(rf"stage {number}\b.*-> {re.escape(path)}\s*$", header, re.M), path


def test_the_reference_robot_stays_beside_the_policys_in_the_viewer():
    from lorm.cli import build_parser, policy_eval_config
    from lorm.policies import load_policy
    from lorm.viz.viewer import REFERENCE_OFFSET, PolicyScene

    args = build_parser().parse_args(["view", "fast-plain", "--reference"])
    policy = load_policy("fast-plain")
    scene = PolicyScene(policy, policy_eval_config(args, policy), reference=True)
    for _ in range(120):
        scene.step()
    nq = scene.nq
    robot, ghost = scene.qpos[:nq], scene.qpos[nq:]
    assert scene.sim.qpos[0, 0] - scene.ref.qpos[0, 0] > 1.0  # the reference is left behind...
    assert ghost[0] == robot[0]  # ...but drawn beside the policy's robot
    assert ghost[1] == pytest.approx(scene.ref.qpos[0, 1] + REFERENCE_OFFSET)
    assert ghost[2] == pytest.approx(scene.ref.qpos[0, 2])  # plain ground: the same height
    np.testing.assert_array_equal(ghost[3:], scene.ref.qpos[0, 3:])  # its own pose


def test_no_progress_bar_reaches_a_pipe(tiny_policy):
    proc = subprocess.run(
        [sys.executable, "-m", "lorm.cli", "eval", str(tiny_policy), "--steps", "20"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "it/s" not in proc.stderr and "step/s" not in proc.stderr and "%|" not in proc.stderr


def test_the_demo_of_a_commanded_walk_prints_its_command_and_body_frame_speeds(tmp_path, capsys):
    # The side-by-side table is the straight-line one; a commanded walk's demo adds what it was
    # asked (its evaluation command, 0.3 0 0) and what it did in its own frame.
    from lorm.demo import run_demo

    results = run_demo(tmp_path / "demo", steps=40, video=False, policy="walk")
    out = capsys.readouterr().out
    assert "walk (commanded):" in out
    assert "v_x 0.300 m/s, v_y 0.000 m/s, ω_z 0.000 rad/s (held)" in out
    vx = results["walk"]["mean_body_vx_mps"]
    assert f"v_x {vx:.3f} m/s" in out.split("walk (commanded):")[1]
