"""``lorm train``: PPO on the batched LORM env, with a complete, resumable run folder.

The folder's format (file names, checkpoints, config.json, progress.csv) is that of
:mod:`lorm.run_folder`; this module writes it."""

from __future__ import annotations

import json
import os
import pickle
import shutil
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from lorm.envs.config import LormConfig, config_to_dict
from lorm.export import git_state
from lorm.policies import export_policy
from lorm.robot.constants import CONTROL_DT
from lorm.run_folder import (
    ENV_STATE,
    MODEL,
    OBS_NORM,
    TRAINING_STATE,
    RunLock,
    append_progress,
    checkpoint_name,
    checkpoints_dir,
    clean_run,
    has_latest,
    has_resume_state,
    latest_checkpoint,
    policy_path,
    read_progress,
    read_run_config,
    run_leftovers,
    saved_env_settings,
    stale_temp_checkpoints,
    temp_checkpoint_dir,
    tensorboard_dir,
    truncate_progress,
    write_latest,
    write_run_config,
)
from lorm.training.presets import TrainConfig, learning_rate_schedule
from lorm.utils import environment_versions, file_sha256


def _activation(name: str):
    import torch.nn as nn

    return {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU}[name]


def make_vec_env(env_cfg: LormConfig, cfg: TrainConfig):
    """The batched env, wrapped in observation normalisation when asked."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from lorm.vec import LormVecEnv

    venv = LormVecEnv(env_cfg, num_envs=cfg.num_envs, nthread=cfg.nthread, stagger=True)
    venv.seed(cfg.seed)
    venv = VecMonitor(venv)
    if cfg.normalize_obs:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=False, clip_obs=10.0, gamma=cfg.gamma)
    return venv


def _save_checkpoint(run_dir: Path, model, venv, steps: int, state: dict | None = None) -> Path:
    """Write checkpoints/<steps>/ in a temporary folder, rename it, then point latest.json at it.

    ``state`` (from :func:`_resume_state`, taken at a rollout boundary) adds what an exact
    continuation needs: env_state.npz and training_state.pkl (RESUME_FILES)."""
    final = checkpoints_dir(run_dir) / checkpoint_name(steps)
    tmp = temp_checkpoint_dir(run_dir, steps)
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    model.save(tmp / MODEL)
    _save_obs_norm(venv, tmp / OBS_NORM)
    if state is not None:
        np.savez(tmp / ENV_STATE, **state["env"])
        with open(tmp / TRAINING_STATE, "wb") as fh:
            pickle.dump(state["training"], fh, protocol=pickle.HIGHEST_PROTOCOL)
    shutil.rmtree(final, ignore_errors=True)
    os.replace(tmp, final)
    write_latest(run_dir, steps, final)
    return final


def _save_obs_norm(venv, path: Path) -> None:
    from stable_baselines3.common.vec_env import VecNormalize

    if isinstance(venv, VecNormalize):
        rms = venv.obs_rms
        np.savez(
            path,
            mean=rms.mean,
            var=rms.var,
            count=np.array(rms.count),
            clip=np.array(venv.clip_obs),
        )
    else:
        np.savez(
            path, mean=np.zeros(0), var=np.zeros(0), count=np.array(0.0), clip=np.array(np.inf)
        )


def _load_obs_norm(venv, path: Path) -> None:
    from stable_baselines3.common.vec_env import VecNormalize

    if isinstance(venv, VecNormalize):
        with np.load(path) as z:
            venv.obs_rms.mean, venv.obs_rms.var, venv.obs_rms.count = (
                z["mean"],
                z["var"],
                float(z["count"]),
            )


# --- exact continuation ------------------------------------------------------------------------
# SB3 attributes that carry over from one rollout to the next and that PPO.load does not restore
# as they were (it drops _last_obs so that learn() resets the env).
SB3_STATE = (
    "num_timesteps", "_episode_num", "_n_updates", "_current_progress_remaining", "_last_obs",
    "_last_episode_starts", "_last_original_obs", "ep_info_buffer", "ep_success_buffer",
)  # fmt: skip


def _wrappers(venv):
    """(VecNormalize or None, VecMonitor, LormVecEnv) of a make_vec_env env."""
    from stable_baselines3.common.vec_env import VecNormalize

    norm = venv if isinstance(venv, VecNormalize) else None
    monitor = venv.venv if norm is not None else venv
    return norm, monitor, monitor.venv


def global_rng_state() -> dict:
    """The global generators training draws from: torch (actions), numpy (minibatches), random."""
    import random

    import torch

    return {
        "torch": torch.get_rng_state().numpy().copy(),
        "numpy": np.random.get_state(),
        "python": random.getstate(),
    }


def set_global_rng_state(state: dict) -> None:
    import random

    import torch

    torch.set_rng_state(torch.from_numpy(np.array(state["torch"], dtype=np.uint8)))
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])


def _rms_state(rms) -> dict:
    return {"mean": rms.mean.copy(), "var": rms.var.copy(), "count": rms.count}


def _set_rms(rms, state: dict) -> None:
    rms.mean, rms.var, rms.count = state["mean"].copy(), state["var"].copy(), state["count"]


def initial_policy(env_cfg: LormConfig, cfg: TrainConfig, where: str | None = None):
    """The policy ``cfg.init_from`` names, loaded and checked against this run (task, observation
    size, network shape, normalisation), or None; every mismatch is one ValueError line starting
    with ``where`` (default: the option's name), before any work starts."""
    if cfg.init_from is None:
        return None
    from lorm.envs.core import observation_size
    from lorm.policies import Policy, load_policy

    where = where or f"training option init_from {cfg.init_from!r}"
    try:
        policy = load_policy(cfg.init_from)
    except (FileNotFoundError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from None
    if not isinstance(policy, Policy):
        raise ValueError(f"{where}: an ONNX export holds no value network; name its .zip")
    trained, meta = policy.env_config, policy.meta
    mismatches = []
    if trained.task != env_cfg.task:
        mismatches.append(f"task {trained.task} (this run: {env_cfg.task})")
    if meta["obs_dim"] != observation_size(env_cfg):
        mismatches.append(f"{meta['obs_dim']} observations (this run: {observation_size(env_cfg)})")
    shape = tuple(meta["train"].get("net_arch", ())), meta["train"].get("activation")
    if shape != (tuple(cfg.net_arch), cfg.activation):
        mismatches.append(
            f"networks {list(shape[0])} {shape[1]} (this run: {list(cfg.net_arch)} {cfg.activation})"
        )
    if bool(meta["obs_norm"]["mean"]) != cfg.normalize_obs:
        mismatches.append(
            f"normalize_obs {bool(meta['obs_norm']['mean'])} (this run: {cfg.normalize_obs})"
        )
    if mismatches:
        raise ValueError(f"{where} was trained with {'; '.join(mismatches)}")
    return policy


def start_from_policy(
    model, venv, policy, log_std: float | None = None, action_scale: float | None = None
) -> None:
    """Load ``policy``'s networks (and log std, or ``log_std`` on every action where given) into
    ``model`` and its observation normalisation into ``venv``: the running statistics continue as
    if they had seen the policy's training samples (its ``train.steps``).

    An ``action_scale`` [rad] other than the one the policy was trained with rescales the action
    network's output layer and shifts the log std by log(old / new), so that the fine-tuning starts
    from the same Gaussian over joint biases (Eq. 18) in radians; only where the policy's outputs
    passed ±1, and were clipped to ± the old scale, does the start differ (up to ± the new one)."""
    import torch

    model.policy.load_state_dict(policy.model.policy.state_dict())
    old = policy.env_config.action_scale
    if action_scale is not None and action_scale != old:
        ratio = old / action_scale
        with torch.no_grad():
            model.policy.action_net.weight.mul_(ratio)
            model.policy.action_net.bias.mul_(ratio)
            model.policy.log_std.add_(float(np.log(ratio)))
    if log_std is not None:
        with torch.no_grad():
            model.policy.log_std.fill_(log_std)
    norm, _, _ = _wrappers(venv)
    if norm is not None:
        stats = policy.meta["obs_norm"]
        _set_rms(norm.obs_rms, {
            "mean": np.asarray(stats["mean"], dtype=np.float64),
            "var": np.asarray(stats["var"], dtype=np.float64),
            "count": float(policy.meta["train"].get("steps") or 1),
        })  # fmt: skip


def _resume_state(model, venv, callback) -> dict:
    """Everything a run continues from at a rollout boundary (after a PPO update, before the next
    collection), beyond the model archive: the simulations, SB3's carried-over state, the
    normalisation and episode statistics in progress, the global generators and the callback's
    counters. Restored by :func:`_restore_resume_state`, the run continues bit-identically."""
    import copy

    norm, monitor, base = _wrappers(venv)
    training = {
        "format": 1,
        "sb3": {name: copy.deepcopy(getattr(model, name)) for name in SB3_STATE},
        "monitor": {
            "episode_returns": monitor.episode_returns.copy(),
            "episode_lengths": monitor.episode_lengths.copy(),
            "episode_count": monitor.episode_count,
        },
        "rng": global_rng_state(),
        "callback": callback.get_state(),
    }
    if norm is not None:
        training["normalize"] = {
            "obs_rms": _rms_state(norm.obs_rms),
            "ret_rms": _rms_state(norm.ret_rms),
            "returns": norm.returns.copy(),
            "old_obs": copy.deepcopy(norm.old_obs),
            "old_reward": copy.deepcopy(norm.old_reward),
        }
    return {"env": base.get_state(), "training": training}


def _restore_resume_state(ckpt: Path, model, venv) -> dict:
    """Restore a checkpoint's RESUME_FILES into a freshly loaded model and its env; returns the
    callback's saved counters. The global generators come last: loading the model reseeds them."""
    norm, monitor, base = _wrappers(venv)
    with np.load(ckpt / ENV_STATE) as z:
        base.set_state(dict(z))
    with open(ckpt / TRAINING_STATE, "rb") as fh:
        training = pickle.load(fh)
    for name, value in training["sb3"].items():
        setattr(model, name, value)
    m = training["monitor"]
    monitor.episode_returns = m["episode_returns"].copy()
    monitor.episode_lengths = m["episode_lengths"].copy()
    monitor.episode_count = m["episode_count"]
    if norm is not None:
        n = training["normalize"]
        _set_rms(norm.obs_rms, n["obs_rms"])
        _set_rms(norm.ret_rms, n["ret_rms"])
        norm.returns, norm.old_obs, norm.old_reward = n["returns"], n["old_obs"], n["old_reward"]
    set_global_rng_state(training["rng"])
    return training["callback"]


FIRST_CHECKPOINT = 20_000  # [env steps] the first checkpoint comes at min(this, checkpoint_every)


def signal_name(signum: int) -> str:
    import signal

    return signal.Signals(signum).name


class TrainingInterrupted(Exception):
    """SIGINT or SIGTERM stopped training after a checkpoint was written."""


def compare_saved(saved: dict, new: dict, what: str, allow=()) -> None:
    """Refuse a resume whose settings differ from the saved run's, naming the first field."""

    def walk(a, b, prefix):
        if isinstance(a, dict) and isinstance(b, dict):
            for key in sorted(set(a) | set(b)):
                yield from walk(a.get(key), b.get(key), f"{prefix}{key}.")
        elif a != b:
            yield prefix[:-1], a, b

    for field, old, value in walk(saved, new, ""):
        if field in allow:
            continue
        raise ValueError(
            f"--resume: {what} setting {field} is {value!r}, but the run was saved with {old!r}; "
            "--resume continues the run with its own settings (drop the option, or train into "
            "a new --out)"
        )


class ProgressCallback(BaseCallback):
    """Progress bar, reward terms and forward speed to TensorBoard, periodic checkpoints.

    Checkpoints come at rollout boundaries (after a PPO update, before the next collection), with
    the state of an exact continuation: the first once ``num_timesteps`` reaches
    min(FIRST_CHECKPOINT, checkpoint_every), then one per interval reached. A stop signal
    (``stop_signal``) is honoured at the next boundary with such a checkpoint; a second one
    (``stop_now``) stops at the next env step, with a checkpoint that resumes inexactly."""

    def __init__(self, run_dir, venv, cfg, start_steps, quiet, eval_hook, start_wall_s=0.0):
        super().__init__()
        self.start_wall_s = start_wall_s  # training wall-clock of the run before this process
        self.run_dir, self.venv, self.cfg = run_dir, venv, cfg
        first = min(cfg.checkpoint_every, FIRST_CHECKPOINT)
        self.next_ckpt = first if start_steps < first else start_steps + cfg.checkpoint_every
        self.stop_signal: int | None = None  # set by the SIGINT/SIGTERM handler
        self.stop_now = False  # a second signal: stop at the next env step
        self.stopped: str | None = None  # "signal" or "hook" once training was asked to stop
        self.checkpoint_steps = start_steps  # of the last checkpoint written
        self._announced = False
        self.quiet, self.eval_hook = quiet, eval_hook
        self.term_sums: dict[str, float] = {}
        self.term_count = 0
        self.ep_speeds: list[float] = []
        self.bar = None
        self.t0 = time.time()
        self.start_steps = start_steps
        # Wall-clock split [s]: rollout collection (env + policy inference), PPO update, eval hook.
        self.timing = {"rollout": 0.0, "update": 0.0, "eval": 0.0}
        self._mark = time.perf_counter()

    def get_state(self) -> dict:
        """The counters a continuation needs: the next checkpoint, the recent episode speeds."""
        return {"next_ckpt": self.next_ckpt, "ep_speeds": list(self.ep_speeds[-100:])}

    def set_state(self, state: dict) -> None:
        self.next_ckpt, self.ep_speeds = int(state["next_ckpt"]), list(state["ep_speeds"])

    def save_checkpoint(self, exact: bool = True) -> None:
        """Checkpoint the run at ``num_timesteps``: ``exact`` only at a rollout boundary. The next
        interval checkpoint is the first multiple of checkpoint_every past it (saved with it)."""
        while self.next_ckpt <= self.num_timesteps:
            self.next_ckpt = (self.next_ckpt // self.cfg.checkpoint_every + 1) * (
                self.cfg.checkpoint_every
            )
        state = _resume_state(self.model, self.venv, self) if exact else None
        _save_checkpoint(self.run_dir, self.model, self.venv, self.num_timesteps, state)
        self.checkpoint_steps = self.num_timesteps

    def _say(self, line: str) -> None:
        if self.bar is not None:
            self.bar.write(line, file=sys.stderr)
        else:
            print(line, file=sys.stderr, flush=True)

    def _on_rollout_start(self) -> None:
        import torch

        now = time.perf_counter()
        self.timing["update"] += now - self._mark
        self._mark = now
        # No interval checkpoint at or past the total: the one there is the final one, written
        # after the last update by train() (learn() starts no rollout there anyway).
        interval = self.next_ckpt <= self.num_timesteps < self.cfg.total_steps
        if self.stop_signal is not None:
            if self.num_timesteps != self.start_steps or not self.start_steps:
                self.save_checkpoint()  # else: the checkpoint this process resumed from stays
            self.stopped = "signal"
        elif interval:
            self.save_checkpoint()
            if not self.run_eval_hook():
                self.stopped = "hook"
        # After the hook, which may change them: the rollout's threads and curriculum.
        torch.set_num_threads(self.cfg.torch_threads)
        self.venv.unwrapped.set_curriculum_steps(self.num_timesteps)

    def _on_training_start(self) -> None:
        if not self.quiet and sys.stderr.isatty():  # a bar only on a terminal
            from tqdm import tqdm

            self.bar = tqdm(
                total=self.cfg.total_steps,
                initial=self.start_steps,
                unit="step",
                dynamic_ncols=True,
                file=sys.stderr,
            )

    def _on_step(self) -> bool:
        infos = self.locals["infos"]
        dones = self.locals["dones"]
        # The batch's own (N,) arrays where the env keeps them (LormVecEnv.last_info): their
        # floats summed in the same order as the infos' values, without reading 32 dicts.
        batch = getattr(self.venv.unwrapped, "last_info", None)
        for key in batch or infos[0]:
            if key.startswith("reward_"):
                values = batch[key].tolist() if batch else [i[key] for i in infos]
                self.term_sums[key] = self.term_sums.get(key, 0.0) + sum(values)
        self.term_count += len(infos)
        for done, info in zip(dones, infos, strict=True):
            if done and "episode" in info:  # every episode starts at x = 0
                self.ep_speeds.append(info["x_position"] / (info["episode"]["l"] * CONTROL_DT))
        if self.bar is not None:
            self.bar.update(len(infos))
        if self.stopped is not None:  # asked at the rollout boundary, checkpoint written there
            return False
        if self.stop_now:
            self.save_checkpoint(exact=False)
            self.stopped = "signal"
            return False
        if self.stop_signal is not None and not self._announced:
            self._announced = True
            self._say(
                f"lorm: {signal_name(self.stop_signal)}: stopping after this rollout's PPO update "
                "with a checkpoint that resumes exactly; send it again to stop at once"
            )
        return True

    def run_eval_hook(self) -> bool:
        """The eval hook on the checkpoint just written; False if it asks training to stop. The
        global generators are restored after it (loading a policy reseeds them), so that training
        does not depend on the hook and continues from a checkpoint as it would have."""
        if self.eval_hook is None:
            return True
        start = time.perf_counter()
        rngs = global_rng_state()
        try:
            keep_going = self.eval_hook(self.run_dir, self.num_timesteps)
        finally:
            set_global_rng_state(rngs)
        spent = time.perf_counter() - start
        self.timing["eval"] += spent
        self._mark += spent  # evaluation is neither rollout nor update time
        return keep_going is not False

    def _on_rollout_end(self) -> None:
        import torch

        torch.set_num_threads(self.cfg.update_threads)  # the update runs next
        now = time.perf_counter()
        self.timing["rollout"] += now - self._mark
        self._mark = now
        if self.term_count:
            for key, total in self.term_sums.items():
                self.logger.record(f"reward/{key.removeprefix('reward_')}", total / self.term_count)
        self.term_sums, self.term_count = {}, 0
        if self.ep_speeds:
            self.logger.record("rollout/forward_speed_mps", float(np.mean(self.ep_speeds[-100:])))
        elapsed = time.time() - self.t0
        sps = (self.num_timesteps - self.start_steps) / max(elapsed, 1e-9)
        self.logger.record("time/samples_per_s", sps)
        buf = self.model.ep_info_buffer
        rew = np.mean([e["r"] for e in buf]) if buf else float("nan")
        length = np.mean([e["l"] for e in buf]) if buf else float("nan")
        speed = np.mean(self.ep_speeds[-100:]) if self.ep_speeds else float("nan")
        wall = self.start_wall_s + elapsed - self.timing["eval"]
        row = (self.num_timesteps, wall, rew, length, speed, sps)
        append_progress(self.run_dir, row)
        if self.bar is not None:
            self.bar.set_postfix_str(
                f"{sps:,.0f} steps/s  ep_rew {rew:.1f}  ep_len {length:.0f}  speed {speed:.3f} m/s"
            )

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


def train(
    env_cfg: LormConfig,
    cfg: TrainConfig,
    run_dir: Path | str,
    resume: bool = False,
    quiet: bool = False,
    eval_hook=None,
    command: list[str] | None = None,
    stats: dict | None = None,
    clean: bool = False,
    warn=None,
) -> Path:
    """Train a policy; returns the path of the exported policy (RUN/policy.zip).

    ``run_dir`` is locked while training (a second writer is refused). ``resume`` continues the
    run from its newest complete checkpoint; every setting must equal the saved one, except a
    longer ``total_steps`` (and ``nthread``, which does not change results). Without ``resume`` a
    folder holding an earlier run's files is refused, unless ``clean`` deletes them first.

    Checkpoints are written at rollout boundaries and hold the whole state of the run (model and
    optimizer, normalisation, simulations and their generators, SB3's last observation, the
    global generators, episode statistics in progress): a run resumed from any of them, after a
    kill -9 say, ends bit-identical to an uninterrupted one. SIGINT and SIGTERM stop training
    after the PPO update of the rollout in progress, with such a checkpoint, and raise
    :class:`TrainingInterrupted`; a second signal stops at the next env step, with a checkpoint
    that resumes from fresh episodes (not identically), as do checkpoints of older versions.

    ``eval_hook(run_dir, steps)``, if given, runs after every checkpoint (used by the benchmarks);
    returning False stops training. ``stats``, if given, receives the wall-clock split [s]:
    ``rollout`` (of which ``env_step``), ``update``, ``eval`` and the env steps done.
    """

    run_dir = Path(run_dir)
    if str(run_dir) in ("", "."):
        raise ValueError("--out must name a run folder (got the current directory)")
    with RunLock(run_dir):
        return _train_locked(
            env_cfg, cfg, run_dir, resume, quiet, eval_hook, command, stats, clean, warn
        )


def _train_locked(env_cfg, cfg, run_dir, resume, quiet, eval_hook, command, stats, clean, warn):
    import signal

    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed

    warn = warn or (lambda line: print(f"lorm: warning: {line}", file=sys.stderr))
    torch.set_num_threads(cfg.torch_threads)
    set_random_seed(cfg.seed)
    config_record = {
        "env": config_to_dict(env_cfg),
        "train": asdict(cfg),
        "command": command or sys.argv,
        "versions": environment_versions(),
        "git": git_state(),
    }
    existing = latest_checkpoint(run_dir, warn=warn) if resume else None
    if resume and existing is None:
        raise FileNotFoundError(f"--resume: no checkpoint in {run_dir} (no latest.json)")
    start = initial_policy(env_cfg, cfg) if existing is None else None  # resumed: its own model
    if start is not None:
        config_record["init_from"] = {
            "policy": str(start.path),
            "name": start.name,
            "steps": start.meta["train"].get("steps"),
            "sha256": file_sha256(start.path),
        }
    if not resume:
        leftovers = run_leftovers(run_dir)
        if leftovers and has_latest(run_dir) and not clean:
            raise FileExistsError(
                f"{run_dir} already holds a run; pass --resume to continue it, --overwrite to "
                "delete it, or choose another --out"
            )
        if leftovers and not clean:
            raise FileExistsError(
                f"{run_dir} holds files of an earlier run ({', '.join(leftovers)}); pass "
                "--overwrite to delete them first, or choose another --out"
            )
        clean_run(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    if existing is not None:
        saved = read_run_config(run_dir)
        new = json.loads(json.dumps(config_record, default=str))
        compare_saved(saved_env_settings(saved["env"]), new["env"], "env")
        compare_saved(saved["train"], new["train"], "training", allow=("total_steps", "nthread"))
        if cfg.total_steps < saved["train"]["total_steps"]:
            raise ValueError(
                f"--resume: --total-steps {cfg.total_steps} is shorter than the run's "
                f"{saved['train']['total_steps']}; only a longer total is allowed"
            )
        if (
            cfg.total_steps != saved["train"]["total_steps"]
            or cfg.nthread != saved["train"]["nthread"]
        ):
            saved["train"].update(total_steps=cfg.total_steps, nthread=cfg.nthread)
            saved.setdefault("resumed", []).append({"command": config_record["command"],
                                                    "total_steps": cfg.total_steps})  # fmt: skip
            write_run_config(run_dir, saved)
    else:
        write_run_config(run_dir, config_record)

    for stale in stale_temp_checkpoints(run_dir):  # left by a run killed mid-save
        shutil.rmtree(stale, ignore_errors=True)
    venv = make_vec_env(env_cfg, cfg)
    start_steps, start_wall_s, callback_state = 0, 0.0, None
    if existing is not None:
        start_steps, ckpt = existing
        truncate_progress(run_dir, start_steps)
        earlier = read_progress(run_dir)
        start_wall_s = earlier[-1]["wall_s"] if earlier else 0.0
        _load_obs_norm(venv, ckpt / OBS_NORM)
        model = PPO.load(
            ckpt / MODEL, env=venv, device="cpu", tensorboard_log=str(tensorboard_dir(run_dir))
        )
        if has_resume_state(ckpt):
            callback_state = _restore_resume_state(ckpt, model, venv)
        elif start_steps < cfg.total_steps:
            warn(
                f"checkpoint {ckpt.name} holds no simulation state (written mid-rollout by a "
                "second stop signal, or by an older lorm): the run continues from fresh episodes, "
                "not identically to an uninterrupted one"
            )
    else:
        policy_class, extra_kwargs = "MlpPolicy", {}
        if env_cfg.observation == "robot":  # the actor sees what the robot measures
            from lorm.envs.core import observation_structure
            from lorm.training.asymmetric import AsymmetricActorCriticPolicy

            policy_class = AsymmetricActorCriticPolicy
            extra_kwargs = {"actor_dim": observation_structure(env_cfg)["actor"].stop}
        model = PPO(
            policy_class, venv,
            n_steps=cfg.n_steps, batch_size=cfg.batch_size, n_epochs=cfg.n_epochs,
            learning_rate=learning_rate_schedule(cfg), clip_range=cfg.clip_range, gamma=cfg.gamma,
            gae_lambda=cfg.gae_lambda, ent_coef=cfg.ent_coef, max_grad_norm=cfg.max_grad_norm,
            policy_kwargs={"net_arch": list(cfg.net_arch), "activation_fn": _activation(cfg.activation),
                           "log_std_init": cfg.log_std_init, **extra_kwargs},
            tensorboard_log=str(tensorboard_dir(run_dir)), seed=cfg.seed, device="cpu", verbose=0,
        )  # fmt: skip
        if start is not None:
            start_from_policy(model, venv, start, cfg.init_log_std, env_cfg.action_scale)
    remaining = cfg.total_steps - start_steps
    if remaining > 0:
        callback = ProgressCallback(
            run_dir, venv, cfg, start_steps, quiet, eval_hook, start_wall_s=start_wall_s
        )
        if callback_state is not None:
            callback.set_state(callback_state)

        def request_stop(signum, frame):  # stop at the next rollout boundary; again: at once
            callback.stop_now = callback.stop_signal is not None
            callback.stop_signal = signum

        handlers = {}
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                handlers[sig] = signal.signal(sig, request_stop)
            except ValueError:  # not the main thread: no handlers, as before
                pass
        try:
            model.learn(
                total_timesteps=remaining,
                callback=callback,
                reset_num_timesteps=existing is None,
                tb_log_name="ppo",
            )
        finally:
            for sig, handler in handlers.items():
                signal.signal(sig, handler)
        if callback.stopped == "signal":
            steps, _ = latest_checkpoint(run_dir)
            raise TrainingInterrupted(
                f"stopped by {signal_name(callback.stop_signal)} at {steps:,} steps; "
                f"checkpoint saved; continue with: lorm train --out {run_dir} --resume"
            )
        if callback.stopped is None:  # the total reached (a stop asked in the last update: moot)
            callback.save_checkpoint()  # the final checkpoint, after the last update
            callback.run_eval_hook()
        if stats is not None:  # a stop by the hook: up to its checkpoint, at a rollout boundary
            stats.update(callback.timing, env_step=venv.unwrapped.step_seconds)
            stats["steps"] = callback.checkpoint_steps - start_steps
    steps, ckpt = latest_checkpoint(run_dir, warn=warn)
    return export_policy(
        ckpt, policy_path(run_dir), env_cfg, train_info={"steps": steps, **asdict(cfg)}
    )
