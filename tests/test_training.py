"""A short seeded PPO run on the batched env that measurably improves, resume, policy files."""

from __future__ import annotations

import dataclasses
import json
import zipfile

import numpy as np
import pytest

from lorm.envs.config import LormConfig
from lorm.evaluation.runner import run_episode
from lorm.policies import load_policy
from lorm.training import get_preset, train
from lorm.training.train import latest_checkpoint

ENV = LormConfig(action_noise_std=0.01, max_episode_steps=200)
SMALL = dict(num_envs=16, n_steps=64, batch_size=512, checkpoint_every=4096, seed=3)


def _episode_return(policy_path, seeds=(0, 1, 2)) -> float:
    """Deterministic return of a policy over 200-step FSI episodes (the same starts every time)."""
    policy = load_policy(policy_path)
    cfg = dataclasses.replace(ENV, action_noise_std=0.0, init="fsi")
    total = 0.0
    for seed in seeds:
        _, summary = run_episode(policy, cfg, steps=200, seed=seed)
        total += summary["reward_sums"]["reward_total"]
    return total / len(seeds)


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("run")
    returns = {}

    def hook(run_dir, steps):
        from lorm.policies import export_policy

        _, ckpt = latest_checkpoint(run_dir)
        path = export_policy(ckpt, run_dir / f"eval-{steps}.zip", ENV, {"steps": steps})
        returns[steps] = _episode_return(path)

    policy = train(
        ENV, get_preset("fast", total_steps=61440, **SMALL), run, quiet=True, eval_hook=hook
    )
    return run, policy, returns


def test_short_training_improves_return(trained_run):
    _, policy, returns = trained_run
    values = [returns[k] for k in sorted(returns)]
    first, last = np.mean(values[:3]), np.mean(values[-3:])
    # Measured on the dev machine: 42 over the first three checkpoints, 101 over the last three.
    assert last > first + 20.0, f"deterministic returns along training: {returns}"


def test_run_folder_is_complete(trained_run):
    run, policy, _ = trained_run
    config = json.loads((run / "config.json").read_text())
    assert config["env"]["max_episode_steps"] == 200 and config["train"]["seed"] == 3
    assert "mujoco" in config["versions"] and config["command"]
    assert list((run / "tb").rglob("events.out.tfevents.*"))
    assert policy.exists() and policy.with_suffix(".json").exists()


def test_resume_continues_from_checkpoint(tmp_path):
    cfg = get_preset("fast", total_steps=4096, **SMALL)
    train(ENV, cfg, tmp_path, quiet=True)
    steps, _ = latest_checkpoint(tmp_path)
    assert steps == 4096
    with pytest.raises(FileExistsError):
        train(ENV, cfg, tmp_path, quiet=True)
    train(ENV, dataclasses.replace(cfg, total_steps=8192), tmp_path, resume=True, quiet=True)
    steps, _ = latest_checkpoint(tmp_path)
    assert steps == 8192
    with pytest.raises(ValueError, match="env config differs"):
        train(dataclasses.replace(ENV, task="track"), cfg, tmp_path, resume=True, quiet=True)


def test_resume_without_checkpoint_is_an_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        train(ENV, get_preset("fast", total_steps=4096, **SMALL), tmp_path, resume=True, quiet=True)


def test_bad_policy_files_are_rejected(trained_run, tmp_path):
    _, policy, _ = trained_run
    with pytest.raises(FileNotFoundError, match="shipped policies"):
        load_policy(tmp_path / "missing.zip")
    corrupt = tmp_path / "corrupt.zip"
    corrupt.write_bytes(b"not a zip")
    corrupt.with_suffix(".json").write_text(policy.with_suffix(".json").read_text())
    with pytest.raises(ValueError, match="corrupt"):
        load_policy(corrupt)
    mismatched = tmp_path / "mismatched.zip"
    mismatched.write_bytes(policy.read_bytes())
    meta = json.loads(policy.with_suffix(".json").read_text())
    meta["obs_dim"] = 70
    mismatched.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="observations of size 70"):
        load_policy(mismatched)
    assert zipfile.is_zipfile(policy)


def test_policy_runs_and_is_deterministic(trained_run):
    _, policy_path, _ = trained_run
    policy = load_policy(policy_path)
    obs = np.zeros((2, 71))
    np.testing.assert_array_equal(policy(obs), policy(obs))
    assert policy(obs).shape == (2, 12)


def test_training_presets():
    paper = get_preset("paper")
    # paper Table 1
    assert paper.num_envs * paper.n_steps == 2048
    assert (paper.clip_range, paper.n_epochs, paper.learning_rate, paper.batch_size) == (
        0.1,
        10,
        1e-4,
        64,
    )
    assert (paper.gamma, paper.gae_lambda, len(paper.net_arch)) == (0.99, 0.95, 2)
    with pytest.raises(ValueError, match="valid choices"):
        get_preset("slow")
    with pytest.raises(ValueError, match="multiple of batch_size"):
        get_preset("fast", batch_size=1000)


def test_kill_9_then_resume(tmp_path):
    """A run killed with SIGKILL leaves a usable checkpoint, and --resume continues from it."""
    import os
    import signal
    import subprocess
    import sys
    import time

    run = tmp_path / "run"
    argv = [sys.executable, "-m", "lorm.cli", "train", "--out", str(run), "--num-envs", "8",
            "--checkpoint-every", "1024", "--max-episode-steps", "100", "--quiet", "--seed", "1"]  # fmt: skip
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.Popen([*argv, "--total-steps", "10000000"], env=env)
    try:
        deadline = time.time() + 120
        while not (run / "latest.json").exists():
            assert proc.poll() is None and time.time() < deadline, (
                "training never wrote a checkpoint"
            )
            time.sleep(0.2)
        time.sleep(1.5)  # let it get somewhere between checkpoints
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    killed_at, ckpt = latest_checkpoint(run)
    assert (ckpt / "model.zip").exists() and (ckpt / "obs_norm.npz").exists()
    target = killed_at + 2048
    done = subprocess.run(
        [*argv, "--total-steps", str(target), "--resume"], env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    steps, _ = latest_checkpoint(run)
    assert steps >= target
    assert load_policy(run / "policy.zip").meta["train"]["steps"] == steps
