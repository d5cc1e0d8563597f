"""A short seeded PPO run on the batched env that measurably improves, resume, policy files."""

from __future__ import annotations

import dataclasses
import json
import re
import zipfile

import numpy as np
import pytest

from lorm.envs.config import LormConfig
from lorm.evaluation.runner import run_episode
from lorm.policies import load_policy
from lorm.run_folder import (
    MODEL,
    checkpoint_name,
    checkpoints_dir,
    latest_checkpoint,
    read_progress,
)
from lorm.training import get_preset, train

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


def test_the_checkpoint_at_the_total_is_the_final_policy(trained_run):
    """No interval checkpoint at the total before the last update: the eval hook's checkpoint at
    61,440 steps (a rollout boundary and a checkpoint multiple) holds the final parameters."""
    run, policy, returns = trained_run
    assert max(returns) == 61440

    def params(path):
        with zipfile.ZipFile(path) as z:
            name = next(n for n in z.namelist() if n.endswith("policy.pth"))
            return z.read(name)

    assert params(run / "eval-61440.zip") == params(policy)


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
    with pytest.raises(
        ValueError, match="env setting task is 'track', but the run was saved with 'fast'"
    ):
        train(dataclasses.replace(ENV, task="track"), cfg, tmp_path, resume=True, quiet=True)


def test_resume_of_a_run_saved_before_a_setting_existed(tmp_path):
    """A run saved by an older lorm lacks the settings added since; their defaults keep the old
    behaviour, so it resumes; a changed setting is still refused by name."""
    cfg = get_preset("fast", total_steps=4096, **SMALL)
    train(ENV, cfg, tmp_path, quiet=True)
    config = json.loads((tmp_path / "config.json").read_text())
    del config["env"]["randomization"]["sensor_ramp"], config["env"]["sensor_history"]
    (tmp_path / "config.json").write_text(json.dumps(config))
    longer = dataclasses.replace(cfg, total_steps=8192)
    train(ENV, longer, tmp_path, resume=True, quiet=True)
    assert latest_checkpoint(tmp_path)[0] == 8192
    with pytest.raises(ValueError, match="env setting task is 'track', but the run was saved"):
        train(dataclasses.replace(ENV, task="track"), longer, tmp_path, resume=True, quiet=True)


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
    total = 12288
    proc = subprocess.Popen([*argv, "--total-steps", str(total)], env=env)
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
    assert killed_at < total, "the run finished before it was killed; make it longer"
    resume = [sys.executable, "-m", "lorm.cli", "train", "--out", str(run), "--resume", "--quiet"]
    done = subprocess.run(resume, env=env, capture_output=True, text=True)  # --resume alone
    assert done.returncode == 0, done.stderr
    steps, _ = latest_checkpoint(run)
    assert steps >= total
    assert load_policy(run / "policy.zip").meta["train"]["steps"] == steps


# --- runs you can trust (issue 13) ----------------------------------------------------------------

CLI_RUN = ["--num-envs", "8", "--checkpoint-every", "1024", "--max-episode-steps", "100", "--quiet"]


def _cli_train(run, *extra):
    from lorm.cli import main

    return main(["train", "--out", str(run), *CLI_RUN, *extra])


def test_resume_alone_restores_the_saved_settings(tmp_path, capsys):
    run = tmp_path / "run"
    assert _cli_train(run, "--seed", "5", "--total-steps", "1024", "--task", "track") == 0
    from lorm.cli import main

    assert main(["train", "--out", str(run), "--resume", "--total-steps", "2048", "--quiet"]) == 0
    saved = json.loads((run / "config.json").read_text())
    assert saved["train"]["seed"] == 5 and saved["train"]["num_envs"] == 8
    assert saved["train"]["total_steps"] == 2048 and saved["env"]["task"] == "track"
    assert saved["resumed"][-1]["total_steps"] == 2048
    assert load_policy(run / "policy.zip").meta["train"]["steps"] >= 2048
    capsys.readouterr()
    for extra, field in ((["--seed", "6"], "seed"), (["--num-envs", "16"], "num_envs"),
                         (["--task", "fast"], "task"), (["--total-steps", "1024"], "shorter")):  # fmt: skip
        rc = main(["train", "--out", str(run), "--resume", "--quiet", *extra])
        err = capsys.readouterr().err.strip().splitlines()[-1]
        assert rc == 2 and field in err, err


def test_a_second_writer_and_leftovers_are_refused(tmp_path):
    from lorm.run_folder import RunLock

    run = tmp_path / "run"
    cfg = get_preset("fast", total_steps=1024, num_envs=8, n_steps=128, batch_size=512)
    with RunLock(run), pytest.raises(FileExistsError, match="being written by another"):
        train(ENV, cfg, run, quiet=True)
    (run / "progress.csv").write_text(
        "steps,wall_s,ep_rew_mean,ep_len_mean,forward_speed_mps,samples_per_s\n999999,1,1,1,1,1\n"
    )
    with pytest.raises(FileExistsError, match="earlier run"):
        train(ENV, cfg, run, quiet=True)
    train(ENV, cfg, run, quiet=True, clean=True)
    assert [r["steps"] for r in read_progress(run)] == [1024]  # one update; the stale row is gone
    with pytest.raises(ValueError, match="--out must name"):
        train(ENV, cfg, "", quiet=True)


def test_a_damaged_latest_checkpoint_falls_back_to_the_previous_one(tmp_path):
    from lorm.run_folder import RESUME_FILES, checkpoint_ok

    run = tmp_path / "run"
    cfg = get_preset("fast", total_steps=3072, num_envs=8, n_steps=128, batch_size=512,
                     checkpoint_every=1024)  # fmt: skip
    train(ENV, cfg, run, quiet=True)
    steps, ckpt = latest_checkpoint(run)
    (ckpt / "model.zip").write_bytes((ckpt / "model.zip").read_bytes()[:100])  # truncated
    warnings = []
    back, path = latest_checkpoint(run, warn=warnings.append)
    assert back < steps and "damaged" in warnings[0]
    first = run / "checkpoints" / f"{1024:012d}"
    (first / RESUME_FILES[0]).unlink()  # half the continuation state: damaged too
    assert not checkpoint_ok(first)
    for name in RESUME_FILES:  # a checkpoint of an older lorm: resumes, not identically
        (path / name).unlink(missing_ok=True)
    assert checkpoint_ok(path)
    longer = dataclasses.replace(cfg, total_steps=4096)
    train(ENV, longer, run, resume=True, quiet=True, warn=warnings.append)
    assert latest_checkpoint(run)[0] >= 4096
    assert "holds no simulation state" in warnings[-1] and "not identically" in warnings[-1]


def test_sigint_writes_a_checkpoint_and_resume_continues(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    from lorm.run_folder import RESUME_FILES

    run = tmp_path / "run"
    argv = [sys.executable, "-m", "lorm.cli", "train", "--out", str(run), *CLI_RUN,
            "--checkpoint-every", "100000"]  # fmt: skip
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.Popen([*argv, "--total-steps", "10000000"], env=env,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        deadline = time.time() + 180
        while not (run / "progress.csv").exists() or len(read_progress(run)) < 2:
            assert proc.poll() is None and time.time() < deadline, "training made no progress"
            time.sleep(0.2)
        proc.send_signal(signal.SIGINT)  # it stops after the rollout in progress and its update
        _, err = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:  # a failed test leaves no training behind
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert "checkpoint saved" in err and "--resume" in err
    steps, ckpt = latest_checkpoint(run)
    assert steps >= 2048  # not the first checkpoint (20,000) nor the interval's: the signal's
    assert steps % 1024 == 0 and all((ckpt / name).exists() for name in RESUME_FILES)  # exact


@pytest.mark.parametrize("lr_end", [None, 1e-5])
def test_a_run_killed_after_a_checkpoint_resumes_bit_identically(tmp_path, lr_end):
    """Issue 13: a run killed (os._exit in its eval hook: right after the checkpoint at 2,048 of
    4,096 samples, in another process) and resumed ends with the uninterrupted run's policy,
    optimizer and normalisation, bit for bit, and with its learning curve; with a constant step
    size and with one falling linearly (``learning_rate_end``), which the resumed run follows."""
    import os
    import subprocess
    import sys

    import torch
    from stable_baselines3 import PPO

    from lorm.run_folder import RESUME_FILES

    env = LormConfig(action_noise_std=0.01, max_episode_steps=100)
    opts = dict(num_envs=8, n_steps=64, batch_size=512, total_steps=4096, checkpoint_every=1024,
                seed=4, learning_rate_end=lr_end)  # fmt: skip
    cfg = get_preset("fast", **opts)
    train(env, cfg, tmp_path / "whole", quiet=True)
    run = tmp_path / "killed"
    script = (
        "import os\n"
        "from lorm.envs.config import LormConfig\n"
        "from lorm.training import get_preset, train\n"
        "def hook(run_dir, steps):\n"
        "    if steps == 2048:\n"
        "        os._exit(9)\n"
        "train(LormConfig(action_noise_std=0.01, max_episode_steps=100), "
        f"get_preset('fast', **{opts!r}), {str(run)!r}, quiet=True, eval_hook=hook)\n"
    )
    env_vars = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    done = subprocess.run([sys.executable, "-c", script], env=env_vars, capture_output=True)
    assert done.returncode == 9, done.stderr.decode()
    steps, ckpt = latest_checkpoint(run)
    assert steps == 2048 and all((ckpt / name).exists() for name in RESUME_FILES)
    warnings = []
    train(env, cfg, run, resume=True, quiet=True, warn=warnings.append)
    assert warnings == []

    def final(folder):
        _, ckpt = latest_checkpoint(folder)
        model = PPO.load(ckpt / "model.zip", device="cpu")
        with np.load(ckpt / "obs_norm.npz") as z:
            norm = {k: z[k] for k in z.files}
        return model, norm

    (whole, whole_norm), (resumed, resumed_norm) = final(tmp_path / "whole"), final(run)
    assert resumed.num_timesteps == whole.num_timesteps == 4096
    # the last update ran at the line's end (progress 4096 of 4096 samples), or at the constant
    last_lr = cfg.learning_rate if lr_end is None else lr_end
    for model in (whole, resumed):
        assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(last_lr, rel=1e-9)
    for (name, a), b in zip(
        whole.policy.state_dict().items(), resumed.policy.state_dict().values(), strict=True
    ):
        assert torch.equal(a, b), f"policy parameter {name} differs"
    adam = [
        whole.policy.optimizer.state_dict()["state"],
        resumed.policy.optimizer.state_dict()["state"],
    ]
    for k in adam[0]:
        for key in ("exp_avg", "exp_avg_sq"):
            assert torch.equal(adam[0][k][key], adam[1][k][key]), f"Adam {key} of {k} differs"
    for key in whole_norm:
        np.testing.assert_array_equal(whole_norm[key], resumed_norm[key])

    def curve(folder):
        return [[r[k] for k in ("steps", "ep_rew_mean", "ep_len_mean", "forward_speed_mps")]
                for r in read_progress(folder)]  # fmt: skip

    np.testing.assert_array_equal(curve(run), curve(tmp_path / "whole"))  # NaN equal to NaN


def test_a_step_size_held_until_decay_start_gives_the_constant_runs_policy_until_then(tmp_path):
    """``learning_rate_decay_start``: until that many samples the run is the constant-step-size
    run bit for bit (run v18 of docs/RESULTS.md relies on it), after it the step size falls to
    ``learning_rate_end``, reached at the last update."""
    import torch
    from stable_baselines3 import PPO

    env = LormConfig(action_noise_std=0.01, max_episode_steps=100)
    opts = dict(num_envs=8, n_steps=64, batch_size=512, total_steps=4096, checkpoint_every=1024,
                seed=5)  # fmt: skip
    train(env, get_preset("fast", **opts), tmp_path / "constant", quiet=True)
    held = get_preset("fast", **opts, learning_rate_end=1e-5, learning_rate_decay_start=2048)
    train(env, held, tmp_path / "held", quiet=True)

    def params(folder, steps):
        model = PPO.load(checkpoints_dir(folder) / checkpoint_name(steps) / MODEL, device="cpu")
        return model, model.policy.state_dict()

    for steps, same in ((2048, True), (4096, False)):
        (a, pa), (b, pb) = params(tmp_path / "constant", steps), params(tmp_path / "held", steps)
        equal = all(torch.equal(pa[k], pb[k]) for k in pa)
        assert equal is same, f"at {steps} samples"
    assert a.policy.optimizer.param_groups[0]["lr"] == held.learning_rate
    assert b.policy.optimizer.param_groups[0]["lr"] == pytest.approx(1e-5, rel=1e-9)


def test_a_run_stopped_early_ends_with_the_longer_runs_checkpoint(tmp_path):
    """With a constant step size nothing before the end depends on ``total_steps``: a run of N
    samples ends with the policy and normalisation a run of 2N holds at its checkpoint N, with a
    randomization curriculum (``ramp_steps``) longer than both. examples/walk-base.toml relies on
    it: its 5.5M samples end with the checkpoint v12's 6.25M-sample run held at 5.5M."""
    import torch
    from stable_baselines3 import PPO

    from lorm.envs.config import RandomizationConfig, TerrainConfig

    terrains = (TerrainConfig("plain"), TerrainConfig("slope-up", angle=0.1))
    env = LormConfig(task="command", action_noise_std=0.01, max_episode_steps=100,
                     randomization=RandomizationConfig(mass_scale=(0.9, 1.1), friction=(0.5, 1.5),
                                                       terrains=terrains, ramp_steps=8192))  # fmt: skip
    opts = dict(num_envs=8, n_steps=64, batch_size=512, checkpoint_every=1024, seed=6)
    train(env, get_preset("fast", total_steps=2048, **opts), tmp_path / "short", quiet=True)
    train(env, get_preset("fast", total_steps=4096, **opts), tmp_path / "long", quiet=True)

    def at(folder, steps):
        ckpt = checkpoints_dir(folder) / checkpoint_name(steps)
        with np.load(ckpt / "obs_norm.npz") as z:
            norm = {k: z[k] for k in z.files}
        return PPO.load(ckpt / MODEL, device="cpu").policy.state_dict(), norm

    assert latest_checkpoint(tmp_path / "short")[0] == 2048
    (a, norm_a), (b, norm_b) = at(tmp_path / "short", 2048), at(tmp_path / "long", 2048)
    for name in a:
        assert torch.equal(a[name], b[name]), f"policy parameter {name} differs"
    for key in norm_a:
        np.testing.assert_array_equal(norm_a[key], norm_b[key])
    final = at(tmp_path / "long", 4096)[0]
    assert not all(torch.equal(a[k], final[k]) for k in a)  # the longer run went on learning


def _fine_tune_opts(**extra):
    return get_preset("fast", num_envs=8, n_steps=64, batch_size=512, checkpoint_every=512,
                      seed=4, **extra)  # fmt: skip


def test_init_from_loads_the_policys_networks_and_normalisation(trained_run):
    """``start_from_policy``: the fresh model acts exactly as the policy it starts from, and the
    env normalises observations with that policy's statistics."""
    import torch
    from stable_baselines3 import PPO

    from lorm.training.train import initial_policy, make_vec_env, start_from_policy

    _, source_path, _ = trained_run
    cfg = _fine_tune_opts(total_steps=512, init_from=str(source_path))
    source = initial_policy(ENV, cfg)
    venv = make_vec_env(ENV, cfg)
    model = PPO("MlpPolicy", venv, policy_kwargs={"net_arch": list(cfg.net_arch),
                "activation_fn": torch.nn.Tanh, "log_std_init": cfg.log_std_init}, device="cpu")  # fmt: skip
    fresh = {k: v.clone() for k, v in model.policy.state_dict().items()}
    start_from_policy(model, venv, source)
    loaded, theirs = model.policy.state_dict(), source.model.policy.state_dict()
    assert all(torch.equal(loaded[k], theirs[k]) for k in theirs)
    assert not all(torch.equal(fresh[k], theirs[k]) for k in theirs)
    np.testing.assert_array_equal(venv.obs_rms.mean, source.mean)
    assert venv.obs_rms.count == source.meta["train"]["steps"]
    venv.training = False  # reset() would otherwise add its observations to the statistics
    obs = venv.reset()
    mine, _ = model.predict(venv.normalize_obs(venv.get_original_obs()), deterministic=True)
    np.testing.assert_allclose(mine, source(venv.get_original_obs()), atol=1e-6)
    assert obs.shape == venv.get_original_obs().shape
    start_from_policy(model, venv, source, log_std=-2.5)  # init_log_std: only the log std changes
    changed = model.policy.state_dict()
    assert torch.equal(changed["log_std"], torch.full_like(theirs["log_std"], -2.5))
    assert all(torch.equal(changed[k], theirs[k]) for k in theirs if k != "log_std")
    # The same scale changes nothing; another one keeps the Gaussian over joint biases [rad].
    old = source.env_config.action_scale
    start_from_policy(model, venv, source, action_scale=old)
    assert all(torch.equal(model.policy.state_dict()[k], theirs[k]) for k in theirs)
    x = torch.as_tensor(venv.normalize_obs(venv.get_original_obs()), dtype=torch.float32)

    def gaussian(m):
        with torch.no_grad():
            d = m.policy.get_distribution(x).distribution
        return d.mean.numpy(), d.stddev.numpy()

    mean, std = gaussian(source.model)
    start_from_policy(model, venv, source, action_scale=2.5 * old)
    new_mean, new_std = gaussian(model)
    np.testing.assert_allclose(new_mean * 2.5 * old, mean * old, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(new_std * 2.5 * old, std * old, rtol=1e-5)
    assert not np.allclose(new_mean, mean)
    value = "value_net.weight"  # the value network is the policy's own
    assert torch.equal(model.policy.state_dict()[value], theirs[value])
    venv.close()


def test_a_fine_tuning_run_starts_near_its_policy_records_it_and_resumes_bit_identically(
    trained_run, tmp_path
):
    import torch
    from stable_baselines3 import PPO

    from lorm.utils import file_sha256

    _, source_path, _ = trained_run
    source = PPO.load(source_path, device="cpu").policy.state_dict()

    def distance(run, steps):
        model = PPO.load(checkpoints_dir(run) / checkpoint_name(steps) / MODEL, device="cpu")
        mine = model.policy.state_dict()
        return max(float((mine[k] - source[k]).abs().max()) for k in source)

    tuned = _fine_tune_opts(total_steps=1024, init_from=str(source_path))
    train(ENV, tuned, tmp_path / "whole", quiet=True)
    train(ENV, _fine_tune_opts(total_steps=512), tmp_path / "fresh", quiet=True)
    assert distance(tmp_path / "whole", 512) < 0.05 < distance(tmp_path / "fresh", 512)
    record = json.loads((tmp_path / "whole" / "config.json").read_text())
    assert record["train"]["init_from"] == str(source_path)
    assert record["init_from"]["sha256"] == file_sha256(source_path)
    assert record["init_from"]["steps"] == 61440
    from lorm.export import export_run

    meta = json.loads(export_run(tmp_path / "whole", tmp_path / "p.zip").with_suffix(".json")
                      .read_text())  # fmt: skip
    assert meta["provenance"]["init_from"] == record["init_from"]
    # a file by its path (a shipped policy by its name: tests/test_export.py)
    assert meta["description"].endswith(f"fine-tuned 0.00M steps from {source_path} (0.06M steps)")
    (link,) = meta["provenance"]["lineage"]  # a run's own policy.zip, read from its run folder
    assert link["policy"] == str(source_path) and link["found"] and link["train_samples"] == 61440
    assert link["run_command"].split()[0] == "lorm" and link["train_wall_s"] > 0  # (pytest argv)
    second = dataclasses.replace(tuned, total_steps=512, init_from=str(tmp_path / "p.zip"))
    train(ENV, second, tmp_path / "second", quiet=True)  # a fine-tuning of the exported file
    chain = export_run(tmp_path / "second", tmp_path / "s.zip").with_suffix(".json").read_text()
    chain = json.loads(chain)["provenance"]["lineage"]
    assert [link["policy"] for link in chain] == [str(tmp_path / "p.zip"), str(source_path)]
    assert (
        chain[0]["train_samples"] == 1024
        and chain[0]["run_command"] == meta["provenance"]["run_command"]
    )
    (tmp_path / "p.zip").write_bytes(b"replaced")  # the file since replaced: the chain stops
    chain = export_run(tmp_path / "second", tmp_path / "s.zip").with_suffix(".json").read_text()
    assert [link["found"] for link in json.loads(chain)["provenance"]["lineage"]] == [False]

    train(ENV, dataclasses.replace(tuned, total_steps=512), tmp_path / "parts", quiet=True)
    train(ENV, tuned, tmp_path / "parts", resume=True, quiet=True)  # from its own checkpoint
    a = PPO.load(checkpoints_dir(tmp_path / "whole") / checkpoint_name(1024) / MODEL, device="cpu")
    b = PPO.load(checkpoints_dir(tmp_path / "parts") / checkpoint_name(1024) / MODEL, device="cpu")
    pa, pb = a.policy.state_dict(), b.policy.state_dict()
    assert all(torch.equal(pa[k], pb[k]) for k in pa)


def test_init_from_a_policy_unlike_the_run_is_refused_before_any_work(trained_run, tmp_path):
    _, source_path, _ = trained_run
    command = dataclasses.replace(ENV, task="command")
    cases = (
        (command, {}, "task fast (this run: command)"),
        (ENV, {"net_arch": (64, 64)}, "networks [128, 128] tanh (this run: [64, 64] tanh)"),
        (ENV, {"normalize_obs": False}, "normalize_obs True (this run: False)"),
    )
    for env, extra, message in cases:
        cfg = _fine_tune_opts(total_steps=512, init_from=str(source_path), **extra)
        with pytest.raises(
            ValueError, match=rf"init_from .* was trained with {re.escape(message)}"
        ):
            train(env, cfg, tmp_path / "run", quiet=True)
        assert not (tmp_path / "run" / "config.json").exists()
    with pytest.raises(ValueError, match=r"training option init_from 'no-such-policy': policy"):
        train(ENV, _fine_tune_opts(total_steps=512, init_from="no-such-policy"), tmp_path / "run")
    for bad in ("", 3):
        with pytest.raises(ValueError, match="training option init_from must name a policy"):
            _fine_tune_opts(total_steps=512, init_from=bad)
