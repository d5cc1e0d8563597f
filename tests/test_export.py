"""``lorm export``: a checkpoint of a run becomes a policy file whose metadata is written by code;
``lorm eval`` of checkpoints and of commanded policies."""

from __future__ import annotations

import json

import pytest

from lorm.cli import main
from lorm.envs.config import LormConfig
from lorm.export import export_run, list_checkpoints, load_checkpoint_policy
from lorm.policies import load_policy
from lorm.training import get_preset, train


@pytest.fixture(scope="module")
def command_run(tmp_path_factory):
    """A commanded run of two PPO updates with a checkpoint after each."""
    run = tmp_path_factory.mktemp("cmd") / "run"
    cfg = get_preset(
        "fast", total_steps=2048, num_envs=8, n_steps=128, batch_size=512, checkpoint_every=1024
    )
    train(LormConfig(task="command", max_episode_steps=100), cfg, run, quiet=True,
          command=["lorm", "train", "--out", str(run)])  # fmt: skip
    return run


def test_export_latest_and_by_steps_write_provenance(command_run, tmp_path):
    ckpts = list_checkpoints(command_run)
    assert sorted(ckpts) == [1024, 2048]
    out = export_run(command_run, tmp_path / "p.zip")
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["selection"]["rule"] == "latest" and meta["selection"]["chosen_steps"] == 2048
    prov = meta["provenance"]
    for key in ("train_command", "run_command", "export_command", "commit", "dirty",
                "robot_checksum", "reference_sha256", "train_wall_s", "train_samples"):  # fmt: skip
        assert key in prov
    assert set(prov["reference_sha256"]) == {"reference_webots.npz", "reference_grid_webots.npz"}
    assert prov["run_command"].startswith("lorm train")
    assert meta["obs_dim"] == 74 and meta["env_config"]["task"] == "command"
    assert meta["regression"]["command"] == [0.3, 0.0, 0.0]
    first = export_run(command_run, tmp_path / "q.zip", steps=1024)
    assert json.loads(first.with_suffix(".json").read_text())["train"]["steps"] == 1024
    policy = load_policy(first)
    assert policy.env_config.task == "command"


def test_export_refuses_bad_requests(command_run, tmp_path):
    with pytest.raises(ValueError, match="no such checkpoint"):
        export_run(command_run, tmp_path / "p.zip", steps=5)
    with pytest.raises(ValueError, match="must end in .zip"):
        export_run(command_run, tmp_path / "p.json")
    with pytest.raises(ValueError, match="for task fast runs"):
        export_run(command_run, tmp_path / "p.zip", best="speed")
    with pytest.raises(FileNotFoundError, match="not a training run"):
        export_run(tmp_path, tmp_path / "p.zip")


def test_export_best_scores_the_candidates(command_run, tmp_path, monkeypatch):
    import lorm.export as ex

    monkeypatch.setattr(ex, "SELECTION_COMMANDS", ((0.2, 0.0, 0.0),))
    monkeypatch.setattr(ex, "score_policy", _short_score(ex.score_policy))
    out = export_run(command_run, tmp_path / "b.zip", best="command-tracking", seeds=(100,),
                     candidates=2)  # fmt: skip
    sel = json.loads(out.with_suffix(".json").read_text())["selection"]
    assert sel["candidates"] == [1024, 2048] and sel["seeds"] == [100]
    best = max(sel["scores"], key=lambda k: (sel["scores"][k], int(k)))
    assert sel["chosen_steps"] == int(best)


def test_export_best_walk_conditions_scores_in_the_files_loop(command_run, tmp_path, monkeypatch):
    """A file written with a speed loop has its checkpoint picked by walk-conditions in that loop
    (the selection records it); without one, alone."""
    import lorm.export as ex
    from lorm.speed_loop import SpeedLoopConfig

    seen = []

    def score(policy, rule, seeds, speed_loop=None):
        seen.append(speed_loop)
        return len(seen)

    monkeypatch.setattr(ex, "score_policy", score)
    loop = SpeedLoopConfig(ki_y=0.3)
    out = export_run(command_run, tmp_path / "l.zip", best="walk-conditions", seeds=(100,),
                     candidates=2, speed_loop=loop)  # fmt: skip
    meta = json.loads(out.with_suffix(".json").read_text())
    assert seen == [loop, loop] and meta["selection"]["in_speed_loop"] is True
    assert meta["regression"]["in_speed_loop"] is True  # the episode runs as the file will
    assert meta["speed_loop"]["ki_y"] == 0.3 and meta["selection"]["chosen_steps"] == 2048
    out = export_run(command_run, tmp_path / "a.zip", best="walk-conditions", seeds=(100,),
                     candidates=2)  # fmt: skip
    assert seen[2:] == [None, None]
    alone = json.loads(out.with_suffix(".json").read_text())
    assert alone["selection"]["in_speed_loop"] is False
    assert alone["regression"]["in_speed_loop"] is False
    monkeypatch.undo()
    with pytest.raises(ValueError, match="only walk-conditions scores it in a speed loop"):
        ex.score_policy(load_policy(out), "command-tracking", (100,), speed_loop=loop)


def _short_score(score):
    return lambda policy, rule, seeds, speed_loop=None: score(
        policy, rule, seeds, steps=60, speed_loop=speed_loop
    )


def test_eval_of_a_checkpoint_folder_and_commands(command_run, tmp_path, capsys):
    ckpt = list_checkpoints(command_run)[2048]
    assert load_checkpoint_policy(ckpt).name.endswith("@2048")
    rc = main(["eval", str(ckpt), "--steps", "30", "--json", "--command", "0.2", "0", "0.1"])
    assert rc == 0
    m = json.loads(capsys.readouterr().out)
    assert m["command"] == [0.2, 0.0, 0.1] and m["target_speed_mps"] == 0.2
    for key in ("mean_body_vx_mps", "mean_body_vy_mps", "mean_yaw_rate_radps"):
        assert isinstance(m[key], float)
    sched = tmp_path / "s.txt"
    sched.write_text("t vx vy wz\n0 0 0 0\n0.5, 0.3, 0, 0  # walk\n")
    plots = tmp_path / "plots"
    rc = main(["eval", str(ckpt), "--steps", "30", "--json", "--command-schedule", str(sched),
               "--plots", str(plots)])  # fmt: skip
    assert rc == 0
    m = json.loads(capsys.readouterr().out)
    assert m["command"] is None and len(list(plots.glob("*command_tracking.png"))) == 1


@pytest.mark.parametrize(
    "extra, text, message",
    [
        (["--command", "0.3", "0", "0"], None, "need a commanded policy"),
        (["--command-schedule", "SCHED"], "0 0.1 0 0\n1 nope 0 0\n", "line 2"),
        (["--command-schedule", "SCHED"], "# nothing\n", "holds no rows"),
        (["--command-schedule", "SCHED"], "0 0.1 0\n", "expected 4"),
        (["--command-schedule", "SCHED"], "1 0.1 0 0\n", "start at 0"),
        (["--command-schedule", "missing.txt"], None, "not found"),
    ],
)
def test_bad_command_input_exits_2(extra, text, message, command_run, tiny_policy, tmp_path,
                                   capsys):  # fmt: skip
    target = tiny_policy if message == "need a commanded policy" else command_run / "policy.zip"
    if text is not None:
        (tmp_path / "s.txt").write_text(text)
    extra = [str(tmp_path / "s.txt") if a == "SCHED" else a for a in extra]
    assert main(["eval", str(target), "--steps", "5", *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("lorm: error:") and message in err[-1]


def test_walk_conditions_rule_scores_every_row(command_run):
    """``--best walk-conditions`` is walk_score over every condition and the schedule."""
    from lorm.evaluation.walk_conditions import (
        WALK_CONDITIONS,
        evaluate_conditions,
        evaluate_schedule,
        walk_score,
    )
    from lorm.export import score_policy

    policy = load_checkpoint_policy(list_checkpoints(command_run)[1024])
    score = score_policy(policy, "walk-conditions", (100,), steps=20)
    rows = evaluate_conditions(policy, (100,), 20)
    schedule, _ = evaluate_schedule(policy, (100,), 20)
    assert len(rows) == len(WALK_CONDITIONS) and score == walk_score(rows, schedule)
    with pytest.raises(ValueError, match="for task command runs"):
        from lorm.export import check_rule

        check_rule("walk-conditions", LormConfig(task="fast"))


def test_describe_names_the_policy_a_fine_tuning_started_from():
    """A shipped policy by its name, any other file by its path as the run recorded it."""
    from lorm.export import describe
    from lorm.policies import SHIPPED_DIR

    cfg = LormConfig(task="command")
    shipped = {"policy": str(SHIPPED_DIR / "walk.zip"), "name": "walk", "steps": 5_500_928}
    assert describe(cfg, 188_416, shipped).endswith(
        ", fine-tuned 0.19M steps from walk (5.50M steps)"
    )
    file = dict(shipped, policy="runs/walk-base/selected-wc.zip", name="selected-wc")
    assert describe(cfg, 188_416, file).endswith(
        " from runs/walk-base/selected-wc.zip (5.50M steps)"
    )
    assert describe(cfg, 188_416).endswith(", 0.19M steps")
