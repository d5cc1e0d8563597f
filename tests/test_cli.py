"""The command line end to end: eval JSON contract, clear errors with exit code 2, demo, reference."""

from __future__ import annotations

import json

import pytest

from lorm.cli import main
from lorm.evaluation.metrics import METRIC_KEYS


def _json_out(capsys) -> dict:
    return json.loads(capsys.readouterr().out)


def test_eval_prints_the_metrics_contract(tiny_policy, tmp_path, capsys):
    plots = tmp_path / "plots"
    rc = main(
        [
            "eval",
            str(tiny_policy),
            "--steps",
            "40",
            "--json",
            "--plots",
            str(plots),
            "--video",
            str(tmp_path / "v.mp4"),
        ]
    )
    assert rc == 0
    metrics = _json_out(capsys)
    assert set(METRIC_KEYS) <= set(metrics)
    assert metrics["terrain"] == "plain" and metrics["seed"] == 0
    assert metrics["steps"] == 40 or metrics["fell"]
    assert (tmp_path / "v.mp4").stat().st_size > 1000
    assert {p.name for p in plots.iterdir()} >= {  # named by policy
        f"{tiny_policy.stem}_position_orientation.png",
        f"{tiny_policy.stem}_speed.png",
        f"{tiny_policy.stem}_ankles.png",
    }


def test_eval_with_pushes_and_tracking(tiny_policy, capsys):
    rc = main(
        [
            "eval",
            str(tiny_policy),
            "--steps",
            "30",
            "--json",
            "--push",
            "5",
            "0",
            "--task",
            "track",
            "--target-speed",
            "0.156",
        ]
    )
    assert rc == 0
    m = _json_out(capsys)
    assert m["target_speed_mps"] == 0.156 and m["tracking_accuracy"] is not None


def test_eval_push_acts_on_the_robot(tmp_path, capsys):
    """`--push 5 0 --push-fixed` pushes the torso with exactly 5 N forward for 8 steps from step
    100 (PushConfig: start 100, duration 8), nothing else: the saved rollout's force rows 101-108
    (row k + 1 is step k) and only those, and the pushed track-push walks further than unpushed
    (5 N x 8 x 32 ms = 1.28 N s on 2.93 kg: 0.44 m/s at the push's end; measured +0.11 m over
    120 steps). `--push 5 0` alone draws one fore-aft force of at most 5 N for the same steps."""
    import numpy as np

    from lorm.evaluation.rollout import Rollout

    def run(*push: str) -> tuple[dict, np.ndarray]:
        out = tmp_path / f"r{len(push)}.npz"
        argv = ["eval", "track-push", "--steps", "120", "--json", *push, "--save-rollout", str(out)]
        assert main(argv) == 0
        return _json_out(capsys), Rollout.load(out).push_force

    calm, no_force = run()
    fixed, force = run("--push", "5", "0", "--push-fixed")
    drawn, random_force = run("--push", "5", "0")
    assert not no_force.any()
    pushed = np.flatnonzero(np.abs(force).sum(axis=1))
    assert pushed.tolist() == list(range(101, 109))
    np.testing.assert_array_equal(force[pushed], np.tile([5.0, 0.0, 0.0], (8, 1)))
    assert fixed["forward_distance_m"] > calm["forward_distance_m"] + 0.05
    assert not (calm["fell"] or fixed["fell"])
    pushed = np.flatnonzero(np.abs(random_force).sum(axis=1))
    assert pushed.tolist() == list(range(101, 109))
    fx = random_force[101, 0]
    assert 0 < abs(fx) <= 5.0 and np.all(random_force[pushed] == [fx, 0.0, 0.0])
    assert drawn["forward_distance_m"] != calm["forward_distance_m"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["eval", "no-such-policy"], "shipped policies"),
        (["eval", "TINY", "--terrain", "lava"], "valid choices"),
        (["eval", "TINY", "--terrain", "uneven", "--amplitude", "-1"], "amplitude"),
        (["eval", "TINY", "--terrain", "slope-up", "--angle", "0.6"], "angle"),
        (["reference", "eval", "--terrain", "lava"], "valid choices"),
        (["info", "--servo", "bad"], "invalid choice"),
        (["train", "--out", "OUT", "--resume"], "no checkpoint"),
    ],
)
def test_bad_input_exits_2_with_one_clear_line(argv, message, tiny_policy, tmp_path, capsys):
    argv = [
        str(tiny_policy) if a == "TINY" else str(tmp_path / "run") if a == "OUT" else a
        for a in argv
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("lorm: error:") and message in err[-1]


def test_corrupt_policy_file(tmp_path, tiny_policy, capsys):
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"garbage")
    bad.with_suffix(".json").write_text(tiny_policy.with_suffix(".json").read_text())
    assert main(["eval", str(bad)]) == 2
    assert "corrupt" in capsys.readouterr().err


def test_reference_eval_json(capsys):
    assert main(["reference", "eval", "--steps", "100", "--json"]) == 0
    m = _json_out(capsys)
    assert set(METRIC_KEYS) <= set(m) and not m["fell"] and m["forward_distance_m"] > 0


def test_reference_plot(tmp_path):
    assert main(["reference", "plot", "--out", str(tmp_path / "ref.png")]) == 0
    assert (tmp_path / "ref.png").stat().st_size > 1000


def test_demo_short_variant(tiny_policy, tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--steps", "36", "--policy", str(tiny_policy)]) == 0
    text = capsys.readouterr().out
    assert "speed-up vs reference" in text and "reference" in text
    metrics = json.loads((out / "metrics.json").read_text())
    assert "reference" in metrics and len(metrics) == 2
    assert (out / "reference.mp4").exists() and (out / "policy.mp4").exists()


def test_policies_and_info(capsys):
    assert main(["policies"]) == 0
    listing = capsys.readouterr().out
    walk = next(line for line in listing.splitlines() if line.startswith("walk "))
    assert "runs in its speed loop" in walk and '"ki_y": 0.3' in walk
    assert "speed loop" not in next(
        ln for ln in listing.splitlines() if ln.startswith("fast-plain")
    )
    assert main(["policies", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows["walk"]["speed_loop"]["ki_y"] == 0.3 and rows["fast-plain"]["speed_loop"] is None
    assert main(["info"]) == 0
    assert "total mass" in capsys.readouterr().out


def test_train_from_yaml_config_with_cli_override(tmp_path):
    cfg = tmp_path / "run.yaml"
    cfg.write_text(
        "env:\n  task: track\n  target_speed: 0.156\n  max_episode_steps: 50\n  terrain: {name: slopes, angle: 0.05}\n"
        "train:\n  total_steps: 1024\n  num_envs: 8\n  n_steps: 128\n  batch_size: 512\n  checkpoint_every: 1024\n"
    )
    out = tmp_path / "run"
    assert main(["train", "--config", str(cfg), "--out", str(out), "--seed", "5", "--quiet"]) == 0
    saved = json.loads((out / "config.json").read_text())
    assert saved["env"]["task"] == "track" and saved["env"]["target_speed"] == 0.156
    assert saved["env"]["terrain"] == {
        "name": "slopes",
        "angle": 0.05,
        "amplitude": 0.02,
        "seed": 0,
        "bump_size": 0.25,
    }
    assert saved["env"]["action_noise_std"] == 0.01  # training default, paper sigma
    assert saved["train"]["seed"] == 5 and saved["train"]["num_envs"] == 8


@pytest.mark.parametrize(
    "text, message",
    [
        ("env:\n  tsak: fast\n", "unknown env config keys"),
        ("env:\n  l_max: -1\n", "l_max"),
        ("train:\n  n_epochs: 0\n", "n_epochs"),
        ("train:\n  warp: 9\n", "unknown train config keys ['warp']"),
        ("- a list\n", "mapping"),
        ("env: [unclosed\n", "not valid YAML"),
        ("envs:\n  task: fast\n", "unknown sections"),
    ],
)
def test_bad_config_file(text, message, tmp_path, capsys):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(text)
    assert main(["train", "--config", str(cfg), "--out", str(tmp_path / "r")]) == 2
    assert message in capsys.readouterr().err


def test_config_file_merged_over_its_base(tmp_path):
    """``base``: the file's tables replace the base's key by key (a nested table is merged, an
    array replaced); the path is relative to the file, not to the working directory."""
    from lorm.cli import build_parser, train_configs

    (tmp_path / "stage1").mkdir()
    (tmp_path / "stage1" / "base.toml").write_text(
        '[env]\ntask = "command"\n[env.command]\nvy_sigma = 0.08\nwz_sigma = 0.3\n'
        "[env.randomization]\nramp_steps = 1000\nfriction = [0.5, 1.5]\n"
        '[[env.randomization.terrains]]\nname = "plain"\n'
        '[[env.randomization.terrains]]\nname = "slopes"\n'
        "[train]\ntotal_steps = 5000\ncheckpoint_every = 1000\n"
    )
    (tmp_path / "stage2.toml").write_text(
        'base = "stage1/base.toml"\n[env.command]\nvy_sigma = 0.04\n'
        '[env.randomization]\nramp_steps = 0\n[[env.randomization.terrains]]\nname = "plain"\n'
        "[train]\ntotal_steps = 2000\n"
    )
    args = build_parser().parse_args(
        ["train", "--config", str(tmp_path / "stage2.toml"), "--out", str(tmp_path / "run")]
    )
    env_cfg, train_cfg = train_configs(args)
    assert env_cfg.task == "command"  # the base's
    assert (env_cfg.command.vy_sigma, env_cfg.command.wz_sigma) == (0.04, 0.3)  # merged table
    assert env_cfg.randomization.ramp_steps == 0
    assert tuple(env_cfg.randomization.friction) == (0.5, 1.5)
    assert [t.name for t in env_cfg.randomization.terrains] == ["plain"]  # the array replaced
    assert (train_cfg.total_steps, train_cfg.checkpoint_every) == (2000, 1000)


@pytest.mark.parametrize(
    "files, message",
    [
        ({"c.toml": 'base = "missing.toml"\n'}, "base 'missing.toml' of config file"),
        ({"c.toml": "base = 3\n"}, "base in config file"),
        ({"c.toml": 'base = "c.toml"\n'}, "is a cycle"),
        ({"c.toml": 'base = "b.toml"\n', "b.toml": 'base = "c.toml"\n'}, "is a cycle"),
        ({"c.toml": 'base = "b.toml"\n', "b.toml": "[train]\nwarp = 9\n"},
         "unknown train config keys ['warp']"),
    ],
)  # fmt: skip
def test_bad_base_of_a_config_file(files, message, tmp_path, capsys):
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    assert main(["train", "--config", str(tmp_path / "c.toml"), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("lorm: error:") and message in err[-1], err[-1]
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    "text, message",
    [
        ("[train]\ngamma = 5.0\n", "gamma must be in (0.0, 1.0]"),
        ("[train]\nnet_arch = 128\n", "net_arch must be a list"),
        ("[train]\nclip_range = -1\n", "clip_range must be in"),
        ("[train]\ngae_lambda = 2\n", "gae_lambda must be in"),
        ('[env]\ntarget_speed = "fast"\n', "target_speed must be a number"),
        ("[env]\ntarget_speed = inf\n", "target_speed must be a finite number"),
        ("[env.pushes]\nforce_x = nan\n", "pushes.force_x must be a finite force"),
        ("[env.command]\nvx_range = [0.5, 0.1]\n", "vx_range"),
        ("[env.randomization]\nfriction = [0, 1]\n", "friction"),
    ],
)
def test_bad_values_in_a_config_file_exit_2_before_training(text, message, tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    assert main(["train", "--config", str(cfg), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("lorm: error:") and message in err[-1], err[-1]
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--init-from", "nope"], "--init-from 'nope': policy 'nope' is neither a file"),
        (["--init-from", "fast-plain", "--task", "command"],
         "--init-from 'fast-plain' was trained with task fast (this run: command)"),
        (["--init-from", "walk"], "--init-from 'walk' was trained with task command (this run: fast)"),
    ],
)  # fmt: skip
def test_init_from_a_missing_or_unlike_policy_exits_2_before_training(args, message, tmp_path,
                                                                     capsys):  # fmt: skip
    assert main(["train", *args, "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("lorm: error:") and message in err[-1], err[-1]
    assert not (tmp_path / "run").exists()


def test_video_name_must_be_mp4_before_any_rollout(tiny_policy, tmp_path, capsys):
    assert main(["eval", str(tiny_policy), "--video", str(tmp_path / "v.gif")]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "--video" in err and ".mp4" in err
    assert not (tmp_path / "v.gif").exists()


def test_a_closed_pipe_is_not_a_traceback(tmp_path):
    import os
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.Popen([sys.executable, "-m", "lorm.cli", "policies", "--json"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    proc.stdout.close()  # the reader is gone before lorm writes (as `| head` after its lines)
    _, err = proc.communicate(timeout=120)
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert proc.returncode == 0
