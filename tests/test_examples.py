"""examples/ holds what a user runs, and each file is read by a test: the configs that rebuild the
shipped policies (tests/test_shipped_policies.py), the command schedule the walk is measured with
(tests/test_command.py), and the examples a user starts from (here): a task of one's own, a
fine-tuning, a command schedule and a Python script that trains, evaluates and exports."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"

# Every file of examples/ and the test that reads it (test_shipped_policies.py's
# test_every_example_config_reads reads every .toml). A new file needs its line here.
READ_BY = {
    "fast-plain.toml": "test_shipped_policies.py",
    "track-0.156.toml": "test_shipped_policies.py",
    "track-0.313.toml": "test_shipped_policies.py",
    "track-push.toml": "test_shipped_policies.py",
    "track-slopes.toml": "test_shipped_policies.py",
    "walk-base.toml": "test_shipped_policies.py",
    "walk.toml": "test_shipped_policies.py",
    "push-walk-side-steps.toml": "test_shipped_policies.py",
    "walk-robot.toml": "test_shipped_policies.py",  # the walk on robot observations (training)
    **{f"push-walk/{s}.toml": "test_shipped_policies.py" for s in (
        "1-back6", "2-back8", "3-back10", "4-back10", "5-fore-aft", "6-fore-aft", "7-fore-aft")},
    "push-walk/run.sh": "test_examples.py",
    "rebuild-policies.sh": "test_shipped_policies.py",
    "walk-schedule.txt": "test_command.py",
    "custom-task.toml": "test_examples.py",
    "fine-tune.toml": "test_examples.py",
    "turn-schedule.txt": "test_examples.py",
    "train_evaluate_export.py": "test_examples.py",
}  # fmt: skip


def _configs(path: Path):
    from lorm.cli import build_parser
    from lorm.cli.train import train_configs

    return train_configs(build_parser().parse_args(["train", "--config", str(path), "--out", "x"]))


def test_examples_holds_only_files_a_test_reads():
    files = {p.relative_to(EXAMPLES).as_posix() for p in EXAMPLES.rglob("*") if p.is_file()}
    files = {f for f in files if "__pycache__" not in f}
    assert files == set(READ_BY), (sorted(files - set(READ_BY)), sorted(set(READ_BY) - files))
    for name, test in READ_BY.items():  # the test named reads the file by its name
        text = (ROOT / "tests" / test).read_text()
        stem = Path(name).name if test != "test_shipped_policies.py" else None
        assert stem is None or stem in text, (name, test)


def test_custom_task_config_is_the_task_it_describes():
    env, train = _configs(EXAMPLES / "custom-task.toml")
    assert (env.task, env.target_speed) == ("track", 0.2)
    assert (env.terrain.name, env.terrain.amplitude) == ("uneven", 0.02)
    assert (env.pushes.force_x, env.pushes.force_y, env.pushes.interval) == (10.0, 6.0, 200)
    assert env.pushes.random and env.pushes.axes == "one" and env.pushes.duration == 8
    assert train.preset == "tuned" and train.total_steps == 1_500_000
    from lorm.training import get_preset

    tuned = get_preset("tuned")  # the preset's settings, only the budget changed
    assert (train.n_steps, train.batch_size, train.gamma) == (
        tuned.n_steps, tuned.batch_size, tuned.gamma)  # fmt: skip


def test_fine_tune_config_starts_from_a_shipped_policy_it_fits():
    from lorm.training.train import initial_policy

    env, train = _configs(EXAMPLES / "fine-tune.toml")
    assert (env.task, env.target_speed) == ("track", 0.25)
    assert train.init_from == "track-0.156" and train.learning_rate_end < train.learning_rate
    initial_policy(env, train)  # loads it and checks task, observation size and networks


def test_turn_schedule_reads_and_stays_in_the_trained_range(capsys):
    from lorm.cli import main
    from lorm.cli.options import read_command_schedule
    from lorm.envs.config import CommandConfig

    path = EXAMPLES / "turn-schedule.txt"
    rows = read_command_schedule(str(path))
    assert len(rows) == 6 and rows[0] == (0.0, 0.0, 0.0, 0.0) and rows[-1][1:] == (0.0, 0.0, 0.0)
    assert [t for t, *_ in rows] == sorted(t for t, *_ in rows)
    box = CommandConfig()
    for _, vx, vy, wz in rows:
        assert box.vx_range[0] <= vx <= box.vx_range[1] and box.vy_range[0] <= vy <= box.vy_range[1]
        assert box.wz_range[0] <= wz <= box.wz_range[1]
    assert any(wz < 0 for *_, wz in rows) and any(vy > 0 for _, _, vy, _ in rows)
    # the documented command runs (a few steps of it)
    argv = ["eval", "walk", "--command-schedule", str(path), "--steps", "8", "--json"]
    assert main(argv) in (0, None)
    assert '"policy": "walk"' in capsys.readouterr().out


def test_push_walk_script_names_its_steps():
    done = subprocess.run(["bash", str(EXAMPLES / "push-walk" / "run.sh"), "no-such-step"],
                          capture_output=True, text=True, timeout=60)  # fmt: skip
    assert done.returncode == 2
    steps = sorted(p.stem for p in (EXAMPLES / "push-walk").glob("*.toml"))
    assert done.stderr.strip().endswith(" ".join(steps)), done.stderr


def test_python_example_trains_evaluates_and_exports(tmp_path):
    script = EXAMPLES / "train_evaluate_export.py"
    code = [line for line in script.read_text().split('"""', 2)[2].splitlines() if line.strip()]
    assert len(code) <= 22  # about a dozen lines besides its options
    out = tmp_path / "run"
    done = subprocess.run(
        [sys.executable, str(script), "--out", str(out), "--total-steps", "1024", "--num-envs", "8"],
        capture_output=True, text=True, timeout=600, cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.startswith("walked ") and f"wrote {out}.zip" in done.stdout
    assert (tmp_path / "run.zip").is_file() and (tmp_path / "run.json").is_file()
    bad = subprocess.run([sys.executable, str(script), "--out", str(tmp_path / "b"),
                          "--total-steps", "-3"], capture_output=True, text=True, timeout=300)  # fmt: skip
    assert bad.returncode == 2 and "total_steps" in bad.stderr and "-3" in bad.stderr
    assert not (tmp_path / "b").exists()


@pytest.mark.parametrize("name", ["custom-task.toml", "fine-tune.toml"])
def test_documented_commands_of_the_user_configs_are_in_the_guide(name):
    guide = (ROOT / "docs" / "guide" / "training.md").read_text()
    assert f"examples/{name}" in guide
