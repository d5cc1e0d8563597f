"""Policy files: export a trained checkpoint, load it by path or shipped name, and run it.

A policy is two files side by side: ``NAME.zip`` (the Stable-Baselines3 PPO model) and
``NAME.json`` (format version, observation and action sizes, the env config it was trained with,
the observation normalisation statistics, training information and, for a commanded policy, the
forward-speed loop its network runs in by default: ``speed_loop``, :mod:`lorm.speed_loop`). Shipped policies live in
``lorm/data/policies``; ``lorm policies`` lists them.
"""

from __future__ import annotations

import json
import shutil
import zipfile
from pathlib import Path

import numpy as np

from lorm.envs.config import LormConfig, config_from_dict, config_to_dict
from lorm.envs.core import ACT_DIM, observation_size
from lorm.run_folder import MODEL, POLICY, is_checkpoint, read_obs_norm, read_run_config
from lorm.speed_loop import loop_from_metadata
from lorm.utils import atomic_write_text

FORMAT_VERSION = 1
OBS_NORM_EPS = 1e-8  # std = sqrt(var + OBS_NORM_EPS), as SB3's VecNormalize
SHIPPED_DIR = Path(__file__).resolve().parent / "data" / "policies"


def shipped_policies() -> dict[str, Path]:
    """Names and paths of the policies shipped inside the package."""
    return {p.stem: p for p in sorted(SHIPPED_DIR.glob("*.zip")) if p.with_suffix(".json").exists()}


def write_policy_files(model_zip: Path, out: Path, meta: dict) -> Path:
    """Copy ``model_zip`` to ``out`` (.zip) and write ``meta`` as ``out``'s .json, each atomically."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    shutil.copyfile(model_zip, tmp)
    tmp.replace(out)
    atomic_write_text(out.with_suffix(".json"), json.dumps(meta, indent=1, default=str))
    return out


def export_policy(checkpoint: Path, out: Path, env_cfg: LormConfig, train_info: dict) -> Path:
    """Copy a checkpoint's model to ``out`` (.zip) and write its ``.json`` metadata beside it."""
    norm = read_obs_norm(checkpoint)
    meta = {
        "format_version": FORMAT_VERSION,
        "obs_dim": observation_size(env_cfg),
        "act_dim": ACT_DIM,
        "env_config": config_to_dict(env_cfg),
        "obs_norm": norm,
        "train": train_info,
    }
    return write_policy_files(checkpoint / MODEL, out, meta)


class Policy:
    """A loaded policy: ``policy(obs) -> actions`` for (N, 71) observations (74 for task
    "command"), deterministic: the network alone. ``speed_loop``: the
    :class:`lorm.speed_loop.SpeedLoopConfig` its file asks evaluations to run it in, or None."""

    def __init__(self, path: Path, model, meta: dict):
        self.path, self.model, self.meta = path, model, meta
        self.speed_loop = loop_from_metadata(meta)
        norm = meta["obs_norm"]
        self.mean = np.asarray(norm["mean"]) if norm["mean"] else None
        self.std = np.sqrt(np.asarray(norm["var"]) + OBS_NORM_EPS) if norm["var"] else None
        self.clip = norm["clip"]
        self.env_config: LormConfig = config_from_dict(meta["env_config"])
        self.name = path.stem

    def normalise(self, obs: np.ndarray) -> np.ndarray:
        """Raw observations -> the network's input, in float64 (identity without a
        normalisation)."""
        x = np.asarray(obs, dtype=np.float64)
        if self.mean is not None:
            x = np.clip((x - self.mean) / self.std, -self.clip, self.clip)
        return x

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        action, _ = self.model.predict(self.normalise(obs).astype(np.float32), deterministic=True)
        return action


class ControllerPolicy:
    """An exported ``.onnx`` policy run through :class:`lorm.controller.Controller`: the call
    interface of :class:`Policy`, ``policy(obs) -> actions`` for (N, 71) observations (74 for task
    "command"), with ``env_config``, ``name``, ``path`` and ``meta`` (the export's metadata)."""

    def __init__(self, controller):
        self.controller = controller
        self.path, self.meta = controller.path, controller.meta
        self.env_config: LormConfig = config_from_dict(self.meta["env_config"])
        self.name = self.path.stem
        self.speed_loop = loop_from_metadata(self.meta)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        # A walk on robot observations exports its actor alone: the env's observation begins
        # with the actor's part (lorm.envs.robot_obs), the privileged rest is not the network's.
        return self.controller.actions(np.asarray(obs)[:, : self.controller.obs_dim])


def resolve_policy_path(name_or_path: str | Path) -> Path:
    path = Path(name_or_path)
    if path.suffix != ".zip" and path.is_dir():
        if is_checkpoint(path):
            return path  # a checkpoint folder RUN/checkpoints/<steps>
        path = path / POLICY  # a run folder
    if path.exists():
        return path
    shipped = shipped_policies()
    if str(name_or_path) in shipped:
        return shipped[str(name_or_path)]
    names = ", ".join(shipped) or "(none shipped)"
    raise FileNotFoundError(
        f"policy {str(name_or_path)!r} is neither a file nor a shipped policy; shipped policies: {names}"
    )


def checkpoint_metadata(checkpoint: Path, run_config: dict, steps: int) -> dict:
    """The policy metadata of a checkpoint before provenance: env, obs norm and train settings."""
    norm = read_obs_norm(checkpoint)
    env_cfg = config_from_dict(run_config["env"])
    return {
        "format_version": FORMAT_VERSION,
        "obs_dim": observation_size(env_cfg),
        "act_dim": ACT_DIM,
        "env_config": config_to_dict(env_cfg),
        "obs_norm": norm,
        "train": {"steps": steps, **run_config.get("train", {})},
    }


def load_checkpoint_policy(checkpoint: Path | str) -> Policy:
    """A checkpoint folder ``RUN/checkpoints/<steps>`` as a :class:`Policy`."""
    from stable_baselines3 import PPO

    checkpoint = Path(checkpoint)
    run_dir = checkpoint.parent.parent
    meta = checkpoint_metadata(checkpoint, read_run_config(run_dir), int(checkpoint.name))
    model = PPO.load(checkpoint / MODEL, device="cpu")
    policy = Policy(checkpoint / MODEL, model, meta)
    policy.name = f"{run_dir.name}@{int(checkpoint.name)}"
    return policy


def load_policy(name_or_path: str | Path) -> Policy | ControllerPolicy:
    """Load a policy by path (``.zip``, a run folder holding ``policy.zip``, or a checkpoint folder
    ``RUN/checkpoints/<steps>``) or shipped name; an ``.onnx`` file written by ``lorm export``
    loads as a :class:`ControllerPolicy`.

    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` for a corrupt file or one
    made for another observation or action size.
    """
    if Path(name_or_path).suffix == ".onnx":
        from lorm.controller import Controller

        return ControllerPolicy(Controller(name_or_path))
    from stable_baselines3 import PPO

    path = resolve_policy_path(name_or_path)
    if path.is_dir():
        return load_checkpoint_policy(path)
    meta_path = path.with_suffix(".json")
    if not meta_path.exists():
        raise ValueError(f"policy {path} has no metadata file {meta_path.name} beside it")
    try:
        meta = json.loads(meta_path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"policy metadata {meta_path} is corrupt: {exc}") from exc
    if meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"policy {path} has format version {meta.get('format_version')}; expected {FORMAT_VERSION}"
        )
    try:
        env_config = config_from_dict(meta["env_config"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"policy metadata {meta_path} has no valid env_config: {exc}") from exc
    try:
        loop_from_metadata(meta)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"policy metadata {meta_path} has no valid speed_loop: {exc}") from exc
    obs_dim = observation_size(env_config)
    if meta.get("obs_dim") != obs_dim or meta.get("act_dim") != ACT_DIM:
        raise ValueError(
            f"policy {path} was made for observations of size {meta.get('obs_dim')} and actions of "
            f"size {meta.get('act_dim')}; its environment ({env_config.task}) has {obs_dim} and "
            f"{ACT_DIM}"
        )
    if not zipfile.is_zipfile(path):
        raise ValueError(f"policy file {path} is corrupt (not a zip archive)")
    try:
        model = PPO.load(path, device="cpu")
    except Exception as exc:  # SB3 raises many kinds of errors for damaged archives
        raise ValueError(f"policy file {path} could not be loaded: {exc}") from exc
    obs_shape = model.observation_space.shape
    act_shape = model.action_space.shape
    if obs_shape != (obs_dim,) or act_shape != (ACT_DIM,):
        raise ValueError(
            f"policy {path} expects observations {obs_shape} and actions {act_shape}; this "
            f"environment has ({obs_dim},) and ({ACT_DIM},)"
        )
    return Policy(path, model, meta)
