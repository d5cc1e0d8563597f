"""lorm's Python API: the five calls behind ``lorm train``, ``lorm eval`` and ``lorm export``.

| call | does | the command it matches |
|---|---|---|
| :func:`make_env` | the Gymnasium env ``lorm/DarwinOP-v0`` with a config | — |
| :func:`train` | PPO training into a run folder; returns its policy file | ``lorm train`` |
| :func:`load_policy` | a shipped name, policy file, run folder or checkpoint as a policy | — |
| :func:`evaluate` | one evaluation episode and the paper's metrics | ``lorm eval`` |
| :func:`export_policy` | a run's checkpoint as a policy file; a policy as ONNX | ``lorm export`` |

Each is a thin, typed wrapper over :mod:`lorm.envs`, :mod:`lorm.training`,
:mod:`lorm.evaluation` and :mod:`lorm.export`, with the command's defaults; a bad value raises
``ValueError`` naming it before any work starts. Importing this module is cheap: the simulator,
torch and Stable-Baselines3 load on the first call. A dozen lines from nothing to a robot file::

    import lorm

    policy_file = lorm.train("runs/mine", total_steps=20_000)          # a short run
    result = lorm.evaluate(policy_file, steps=480)
    print(result.metrics["mean_speed_mps"], result.metrics["fell"])
    lorm.export_policy(policy_file, onnx="runs/mine/policy.onnx")      # for lorm robot

Units follow the metrics contract (:mod:`lorm.evaluation.metrics`): metres, seconds, m/s, rad/s,
accuracies and deviations as fractions (1.0 = 100 %).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import gymnasium as gym

    from lorm.envs.config import LormConfig
    from lorm.evaluation.rollout import Rollout
    from lorm.policies import ControllerPolicy, Policy

__all__ = ["Evaluation", "evaluate", "export_policy", "load_policy", "make_env", "train"]

EVAL_STEPS = 1440  # control steps of an evaluation episode: the paper's 46 s (Figs. 13-14)


def make_env(config: LormConfig | None = None, **options: Any) -> gym.Env:
    """The environment ``lorm/DarwinOP-v0`` (:class:`lorm.envs.LormEnv`, whose docstring is its
    specification), as ``gymnasium.make`` builds it.

    Args:
        config: the full settings (default: ``LormConfig()``, the paper's).
        **options: fields of :class:`lorm.envs.LormConfig` to change, e.g. ``task="track",
            target_speed=0.313``.
    """
    import gymnasium as gym

    from lorm.envs import ENV_ID

    return gym.make(ENV_ID, config=config, **options)


def train(
    out: str | Path,
    env: LormConfig | dict[str, Any] | None = None,
    *,
    preset: str = "fast",
    resume: bool = False,
    overwrite: bool = False,
    quiet: bool = True,
    **train_options: Any,
) -> Path:
    """Train a policy with PPO into the run folder ``out``, as ``lorm train`` does; returns the
    path of its policy file, ``out/policy.zip``.

    Args:
        out: the run folder (made if missing; see :mod:`lorm.run_folder`).
        env: the env settings: a :class:`lorm.envs.LormConfig`, or a dict of its fields applied
            over ``lorm train``'s defaults (the paper's, with action noise σ = 0.01 rad).
        preset: the training preset of :data:`lorm.training.PRESETS` (``fast``, ``paper``,
            ``tuned``, ...).
        resume: continue the run in ``out`` from its last checkpoint, with its saved settings.
        overwrite: delete an earlier run's files in ``out`` first.
        quiet: no progress bar (there is one only on a terminal anyway).
        **train_options: fields of :class:`lorm.training.TrainConfig` to change, e.g.
            ``total_steps=200_000, seed=1, num_envs=16``.
    """
    from lorm.envs.config import LormConfig, config_from_dict
    from lorm.experiments.registry import TRAINING_DEFAULTS
    from lorm.training import get_preset
    from lorm.training import train as run_training

    if isinstance(env, LormConfig):
        env_cfg = env
    elif env is None or isinstance(env, dict):
        env_cfg = config_from_dict({**TRAINING_DEFAULTS, **(env or {})})
    else:
        raise ValueError(f"env must be a LormConfig or a dict of its fields; got {env!r}")
    cfg = get_preset(preset, **train_options)
    return run_training(env_cfg, cfg, Path(out), resume=resume, quiet=quiet, clean=overwrite)


def load_policy(policy: str | Path) -> Policy | ControllerPolicy:
    """A policy by shipped name (``lorm policies``), policy file (``.zip`` with its ``.json``),
    run folder, checkpoint folder or ``.onnx`` export: ``policy(obs) -> actions``, with its
    ``env_config`` and ``speed_loop``. See :func:`lorm.policies.load_policy`."""
    from lorm.policies import load_policy as load

    return load(policy)


@dataclass(frozen=True)
class Evaluation:
    """What :func:`evaluate` returns."""

    metrics: dict[str, Any]
    """The metrics contract of :func:`lorm.evaluation.compute_metrics` (units in its keys:
    ``mean_speed_mps`` m/s, ``forward_distance_m`` m, ``tracking_accuracy`` a fraction, ...),
    plus ``policy``, ``servo`` and ``termination`` (the term that ended the episode, or None)."""
    rollout: Rollout
    """The recorded episode (:class:`lorm.evaluation.Rollout`): for plots, video, replay."""
    config: LormConfig
    """The env settings it ran in."""


def evaluate(
    policy: str | Path | Policy | ControllerPolicy,
    *,
    steps: int = EVAL_STEPS,
    seed: int = 0,
    speed_loop: bool = True,
    **changes: Any,
) -> Evaluation:
    """One evaluation episode of ``policy`` in its evaluation config, as ``lorm eval`` runs it:
    the policy's own settings without training noise, pushes or randomization (for a commanded
    policy, the held command :data:`lorm.evaluation.runner.DEFAULT_EVAL_COMMAND`), for ``steps``
    control steps of 32 ms or until a fall.

    Args:
        policy: a policy from :func:`load_policy`, or what it accepts.
        steps: control steps (default 1440, 46 s).
        seed: the episode's seed (start state and noise).
        speed_loop: run the policy in the speed loop its file names (if any); False: the network
            alone.
        **changes: fields of :class:`lorm.envs.LormConfig` that differ from the evaluation config,
            e.g. ``terrain=TerrainConfig("slopes")`` or ``command=...``.
    """
    from lorm import validate
    from lorm.evaluation.metrics import compute_metrics
    from lorm.evaluation.runner import evaluation_config, run_episode

    validate.integer("steps", steps, 1)
    validate.integer("seed", seed, 0)
    pol = load_policy(policy) if isinstance(policy, str | Path) else policy
    cfg = evaluation_config(pol.env_config, **changes)
    loop = pol.speed_loop if speed_loop else None
    rollout, summary = run_episode(pol, cfg, steps=steps, seed=seed, label=pol.name,
                                   speed_loop=loop)  # fmt: skip
    metrics = compute_metrics(rollout)
    metrics.update(policy=pol.name, servo=cfg.servo, termination=summary["termination"])
    return Evaluation(metrics, rollout, cfg)


def onnx_replaces(policy_file: str | Path | None, onnx: str | Path | None) -> str | None:
    """Why ``onnx`` must not be written beside ``policy_file``: its metadata, ``OUT.json``, would
    replace the policy file's ``NAME.json`` (the same folder and name), and the policy file could
    no longer be loaded; None when they are apart."""
    if policy_file is None or onnx is None:
        return None
    meta = Path(policy_file).with_suffix(".json")
    if Path(onnx).with_suffix(".json").absolute() != meta.absolute():
        return None
    return f"its metadata would replace {meta} of the policy file; give the ONNX file another name"


def export_policy(
    source: str | Path,
    out: str | Path | None = None,
    *,
    onnx: str | Path | None = None,
    best: str | None = None,
    steps: int | None = None,
) -> Path:
    """Write a policy file and/or an ONNX graph, as ``lorm export`` does; returns the last file
    written (the ``.onnx`` when asked for, else the ``.zip``).

    Args:
        source: a training run folder (its checkpoint becomes ``out``), or a policy file or
            shipped name (exported as ``onnx``).
        out: the policy file to write from a run, ``NAME.zip`` (+ ``NAME.json``); a run needs it.
        onnx: also write an ONNX graph (raw observation -> action) with its ``.npz`` and
            ``.json``, for :mod:`lorm.controller` and the robot.
        best: pick the checkpoint by this rule of :data:`lorm.export.SELECTION_RULES` (default:
            the latest, or the one at ``steps``).
        steps: the checkpoint at these env steps.
    """
    from lorm.run_folder import is_run

    if out is None and onnx is None:
        raise ValueError("export needs an output: out='NAME.zip' and/or onnx='OUT.onnx'")
    written = Path(source)
    source_is_run = is_run(written)
    clash = onnx_replaces(out if out is not None or source_is_run else written, onnx)
    if clash is not None:
        raise ValueError(f"onnx {onnx}: {clash}")
    if source_is_run:
        if out is None:
            raise ValueError(f"exporting the run {source} needs out='NAME.zip'")
        from lorm.export import export_run

        written = export_run(written, out, steps=steps, best=best)
    elif best is not None or steps is not None:
        raise ValueError(f"best and steps pick a checkpoint of a run; {source} is not a run")
    elif out is not None:
        raise ValueError(f"out writes a run's checkpoint; {source} is not a run folder")
    if onnx is None:
        return written
    from lorm.export_onnx import export_onnx
    from lorm.policies import Policy

    policy = load_policy(written)
    if not isinstance(policy, Policy):
        raise ValueError(f"{source} is already an ONNX export")
    export_onnx(policy, onnx)
    return Path(onnx)
