"""The training run folder: its file names, checkpoints, config and learning curve, in one place.

A run folder (``lorm train --out RUN``) holds everything needed to continue or reproduce a run::

    RUN/config.json          the resolved env + training config, command line, versions
    RUN/checkpoints/N/       model.zip + obs_norm.npz at N env steps, written then renamed, and
                             the rest of the run's state at that rollout boundary (simulations and
                             generators: env_state.npz; SB3, normalisation, episode statistics,
                             global generators: training_state.pkl)
    RUN/latest.json          which checkpoint is the newest (replaced atomically)
    RUN/tb/                  TensorBoard logs: reward/<term>, episode length, forward speed
    RUN/progress.csv         the learning curve, one row per update (steps, training wall-clock,
                             mean episode reward and length, forward speed, samples/s)
    RUN/policy.zip + .json   the final exported policy (see lorm.policies)
    RUN/.lock                held (flock) while a training writes the folder (:class:`RunLock`)
    RUN/eval.json            ``lorm experiment`` only: its cached evaluation of policy.zip

In detail:

``config.json``
    ``env`` (:func:`lorm.envs.config.config_to_dict`), ``train`` (the TrainConfig fields),
    ``command`` (argv as run), ``versions``, ``git``; and ``resumed``, one entry per resume that
    lengthened the run (its command and new ``total_steps``). Read with :func:`read_run_config`.
``checkpoints/N``
    ``N`` is the env steps, 12 digits, zero-padded (:func:`checkpoint_name`). A checkpoint is
    written in ``checkpoints/.tmp-N-PID``, then renamed, then ``latest.json`` is pointed at it, so a
    kill at any moment never leaves a half-written one in use. It holds :data:`MODEL` (the SB3 PPO
    archive) and :data:`OBS_NORM` (observation normalisation: mean, var, count, clip), plus, at a
    rollout boundary, :data:`RESUME_FILES` (what an exact continuation needs).
``latest.json``
    ``{"steps": N, "path": "<checkpoint folder name>"}``.
``progress.csv``
    A header of :data:`PROGRESS_FIELDS`, then one line per PPO update: env steps, training
    wall-clock [s] (evaluation hooks excluded), mean episode reward and length [control steps] over
    the last 100 episodes, forward speed [m/s], samples/s. Lines are appended whole; a last line
    cut short by a killed run is skipped by :func:`read_progress`.

``--resume`` continues from ``latest.json``; a run killed at any moment (even by kill -9) loses at
most one checkpoint interval (plus the rollout in progress), never leaves a half-written checkpoint
in use, and ends bit-identical to an uninterrupted run.

This module only reads and names; :mod:`lorm.training.train` writes the run. It imports neither
torch nor Stable-Baselines3, so that every module can use it.
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
from pathlib import Path

import numpy as np

from lorm.utils import atomic_write_text

# --- file names ----------------------------------------------------------------------------------
CONFIG = "config.json"
PROGRESS = "progress.csv"
LATEST = "latest.json"
POLICY = "policy.zip"  # with its metadata POLICY_META beside it
POLICY_META = "policy.json"
CHECKPOINTS = "checkpoints"
TENSORBOARD = "tb"
LOCK = ".lock"
EVAL_CACHE = "eval.json"  # lorm experiment's, not a training file: clean_run leaves it
TEMP_CHECKPOINTS = ".tmp-*"  # in checkpoints/: checkpoints being written (see temp_checkpoint_dir)
RUN_FILES = (CONFIG, PROGRESS, LATEST, POLICY, POLICY_META)
RUN_DIRS = (CHECKPOINTS, TENSORBOARD)

# In a checkpoint folder.
MODEL = "model.zip"  # the SB3 PPO archive
OBS_NORM = "obs_norm.npz"  # observation normalisation: mean, var, count, clip
ENV_STATE = "env_state.npz"  # the simulations (LormVecEnv.get_state), plain arrays
TRAINING_STATE = "training_state.pkl"  # SB3, VecNormalize, VecMonitor, generators, callback
RESUME_FILES = (ENV_STATE, TRAINING_STATE)

PROGRESS_FIELDS = (
    "steps", "wall_s", "ep_rew_mean", "ep_len_mean", "forward_speed_mps", "samples_per_s",
)  # fmt: skip


# --- the folder ----------------------------------------------------------------------------------
def is_run(path: Path | str) -> bool:
    """Whether ``path`` is a training run folder (it has a config.json)."""
    path = Path(path)
    return path.is_dir() and (path / CONFIG).is_file()


def run_leftovers(run_dir: Path) -> list[str]:
    """Files of a run already in ``run_dir``."""
    return [n for n in (*RUN_FILES, *RUN_DIRS) if (run_dir / n).exists()]


def clean_run(run_dir: Path) -> None:
    """Delete a run's files from ``run_dir`` (only those, nothing else in the folder)."""
    for name in RUN_FILES:
        (run_dir / name).unlink(missing_ok=True)
    for name in RUN_DIRS:
        shutil.rmtree(run_dir / name, ignore_errors=True)


def policy_path(run_dir: Path | str) -> Path:
    """The run's final exported policy, RUN/policy.zip (its metadata: RUN/policy.json)."""
    return Path(run_dir) / POLICY


def tensorboard_dir(run_dir: Path | str) -> Path:
    return Path(run_dir) / TENSORBOARD


class RunLock:
    """An exclusive lock on a run folder (``RUN/.lock``, flock): a second writer is refused."""

    def __init__(self, run_dir: Path):
        self.path = run_dir / LOCK
        self.fh = None

    def __enter__(self):
        import fcntl

        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fh = open(self.path, "a+")
        try:
            fcntl.flock(self.fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self.fh.seek(0)
            holder = self.fh.read().strip() or "another process"
            self.fh.close()
            raise FileExistsError(
                f"{self.path.parent} is being written by another training ({holder}); "
                "wait for it or choose another --out"
            ) from None
        self.fh.seek(0)
        self.fh.truncate()
        self.fh.write(f"pid {os.getpid()}")
        self.fh.flush()
        return self

    def __exit__(self, *exc):
        import fcntl

        fcntl.flock(self.fh, fcntl.LOCK_UN)
        self.fh.close()
        return False


# --- config.json ---------------------------------------------------------------------------------
class CorruptRunConfig(ValueError):
    """A run's config.json that cannot be read as a run config; ``path`` and ``reason``."""

    def __init__(self, path: Path, reason: str):
        super().__init__(f"run config {path} is corrupt: {reason}")
        self.path, self.reason = path, reason


def config_path(run_dir: Path | str) -> Path:
    return Path(run_dir) / CONFIG


def read_run_config(run_dir: Path | str) -> dict:
    """The run's config.json: a dict with ``env`` and ``train`` tables. FileNotFoundError when the
    folder is not a run, :class:`CorruptRunConfig` (a ValueError) when the file is damaged."""
    path = config_path(run_dir)
    if not path.is_file():
        raise FileNotFoundError(f"{run_dir} is not a training run folder (no {CONFIG})")
    try:
        saved = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CorruptRunConfig(path, str(exc)) from exc
    if not (isinstance(saved, dict) and isinstance(saved.get("env"), dict)
            and isinstance(saved.get("train"), dict)):  # fmt: skip
        raise CorruptRunConfig(path, "no 'env' and 'train' tables")
    return saved


def saved_env_settings(saved_env: dict) -> dict:
    """A run's saved env table, as JSON data, with the default of every setting added since it
    was saved (a new setting's default keeps the behaviour of the code before it): what a resume
    and a reused identical run compare with the settings asked for. A table this version cannot
    read comes back as it is, so that the comparison names its first differing field."""
    from lorm.envs.config import config_from_dict, config_to_dict

    try:
        filled = config_to_dict(config_from_dict(saved_env))
    except (TypeError, ValueError):
        return saved_env
    return json.loads(json.dumps(filled, default=str))


def write_run_config(run_dir: Path | str, record: dict) -> None:
    """Write config.json atomically."""
    atomic_write_text(config_path(run_dir), json.dumps(record, indent=2, default=str))


# --- checkpoints ---------------------------------------------------------------------------------
def checkpoint_name(steps: int) -> str:
    """The folder name of the checkpoint at ``steps`` env steps: 12 digits, zero-padded."""
    return f"{steps:012d}"


def checkpoints_dir(run_dir: Path | str) -> Path:
    return Path(run_dir) / CHECKPOINTS


def temp_checkpoint_dir(run_dir: Path | str, steps: int) -> Path:
    """Where this process writes the checkpoint at ``steps`` before renaming it."""
    return checkpoints_dir(run_dir) / f".tmp-{checkpoint_name(steps)}-{os.getpid()}"


def stale_temp_checkpoints(run_dir: Path | str) -> list[Path]:
    """Checkpoints left half-written by a run killed mid-save."""
    return list(checkpoints_dir(run_dir).glob(TEMP_CHECKPOINTS))


def write_latest(run_dir: Path | str, steps: int, checkpoint: Path) -> None:
    """Point latest.json at ``checkpoint`` (atomically)."""
    info = {"steps": steps, "path": checkpoint.name}
    atomic_write_text(Path(run_dir) / LATEST, json.dumps(info))


def has_latest(run_dir: Path | str) -> bool:
    """Whether the run has written a checkpoint pointer (latest.json)."""
    return (Path(run_dir) / LATEST).exists()


def is_checkpoint(path: Path | str) -> bool:
    """Whether ``path`` is a checkpoint folder RUN/checkpoints/N (model and normalisation there)."""
    path = Path(path)
    return (path / MODEL).is_file() and (path / OBS_NORM).is_file()


def read_obs_norm(checkpoint: Path | str) -> dict:
    """A checkpoint's observation normalisation as policy metadata stores it: mean, var, clip."""
    with np.load(Path(checkpoint) / OBS_NORM) as z:
        return {"mean": z["mean"].tolist(), "var": z["var"].tolist(), "clip": float(z["clip"])}


def _numbered(run_dir: Path) -> list[Path]:
    """The checkpoint folders of a run (named by their steps), fewest steps first."""
    root = checkpoints_dir(run_dir)
    if not root.is_dir():
        return []
    found = [p for p in root.glob("[0-9]*") if p.name.isdigit()]
    return sorted(found, key=lambda p: (int(p.name), p))


def list_checkpoints(run_dir: Path | str) -> dict[int, Path]:
    """Complete checkpoints of a run, by steps (a folder without ``model.zip`` is skipped)."""
    return {int(p.name): p for p in _numbered(Path(run_dir)) if is_checkpoint(p)}


def checkpoint_ok(path: Path) -> bool:
    """Whether a checkpoint folder is complete and readable (model archive and normalisation, and
    the state of an exact continuation when it has one: both RESUME_FILES or neither)."""
    import zipfile

    try:
        if not zipfile.is_zipfile(path / MODEL):
            return False
        with zipfile.ZipFile(path / MODEL) as z:
            if z.testzip() is not None:
                return False
        with np.load(path / OBS_NORM) as z:
            z["mean"], z["var"]
        present = [(path / name).exists() for name in RESUME_FILES]
        if any(present):
            if not all(present):
                return False
            with np.load(path / ENV_STATE) as z:
                z["mj_state"], z["rngs"]
            return _training_state_ok(path / TRAINING_STATE)
        return True
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return False


def _training_state_ok(path: Path) -> bool:
    try:
        with open(path, "rb") as fh:
            return isinstance(pickle.load(fh), dict)
    except Exception:  # a damaged pickle can raise almost anything
        return False


def has_resume_state(checkpoint: Path) -> bool:
    """Whether a checkpoint holds the state of an exact continuation (both RESUME_FILES)."""
    return all((checkpoint / name).exists() for name in RESUME_FILES)


def latest_checkpoint(run_dir: Path, warn=None) -> tuple[int, Path] | None:
    """The newest complete checkpoint: the one latest.json points at, or, when that one is
    damaged (a truncated archive, say), the newest complete one before it, reported to ``warn``.
    None when the run has no checkpoint; ValueError when every checkpoint is damaged."""
    pointer = run_dir / LATEST
    root = checkpoints_dir(run_dir)
    if not pointer.exists() and not root.is_dir():
        return None
    try:
        info = json.loads(pointer.read_text())
        steps, path = int(info["steps"]), root / info["path"]
    except (OSError, ValueError, KeyError):
        steps, path = None, None
    if path is not None and checkpoint_ok(path):
        return steps, path
    found = [(int(p.name), p) for p in _numbered(run_dir) if checkpoint_ok(p)]
    if steps is not None:
        found = [f for f in found if f[0] < steps]
    if not found:
        if path is None and not pointer.exists():
            return None
        raise ValueError(f"{run_dir}: every checkpoint is damaged; the run cannot be resumed")
    if warn is not None:
        what = (
            f"checkpoint {path.name} is damaged" if path is not None else "latest.json is damaged"
        )
        warn(f"{run_dir}: {what}; continuing from the previous one, {found[-1][1].name}")
    return found[-1]


# --- progress.csv --------------------------------------------------------------------------------
def read_progress(run_dir: Path | str) -> list[dict[str, float]]:
    """The learning curve of a run (RUN/progress.csv): one row per PPO update, oldest first.

    A last line cut short by a killed run is skipped."""
    path = Path(run_dir) / PROGRESS
    if not path.exists():
        return []
    rows = []
    lines = path.read_text().splitlines()
    for line in lines[1:]:
        values = line.split(",")
        if len(values) != len(PROGRESS_FIELDS):
            continue
        try:
            rows.append({k: float(v) for k, v in zip(PROGRESS_FIELDS, values, strict=True)})
        except ValueError:
            continue
    return rows


def progress_line(values) -> str:
    """One line of progress.csv (``values`` in PROGRESS_FIELDS order)."""
    return ",".join(f"{v:.6g}" for v in values) + "\n"


def append_progress(run_dir: Path | str, values) -> None:
    """Append one row (``values`` in PROGRESS_FIELDS order), with the header on a new file."""
    path = Path(run_dir) / PROGRESS
    new = not path.exists()
    with open(path, "a") as fh:  # appended whole lines; read_progress skips a cut-off one
        if new:
            fh.write(",".join(PROGRESS_FIELDS) + "\n")
        fh.write(progress_line(values))


def truncate_progress(run_dir: Path | str, steps: int) -> None:
    """On resume, drop the curve rows past the checkpoint the run continues from."""
    kept = [r for r in read_progress(run_dir) if r["steps"] <= steps]
    text = ",".join(PROGRESS_FIELDS) + "\n"
    text += "".join(progress_line(r[k] for k in PROGRESS_FIELDS) for r in kept)
    atomic_write_text(Path(run_dir) / PROGRESS, text)
