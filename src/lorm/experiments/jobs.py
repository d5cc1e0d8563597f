"""One (variant, seed) run of an experiment: its env config, its evaluation (cached in the run
folder) and the job that does both, for whichever backend runs it.

The experiment runner (:mod:`lorm.experiments.runner`) makes the jobs and tabulates what they
leave; a backend does them: ``local`` in this process, ``ray`` as tasks on a cluster
(:mod:`lorm.experiments.distributed`). Both import this module and neither imports the other at
module level, so the layers stay acyclic: ``jobs`` -> ``distributed`` -> ``runner``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from lorm.envs.config import LormConfig, config_from_dict, config_to_dict
from lorm.experiments.registry import TRAINING_DEFAULTS, Condition, Experiment, Variant
from lorm.run_folder import (
    EVAL_CACHE,
    POLICY_META,
    has_latest,
    latest_checkpoint,
    policy_path,
)
from lorm.utils import atomic_write_text

if TYPE_CHECKING:
    from lorm.training.presets import TrainConfig


def slug(label: str) -> str:
    """A folder name for a variant label."""
    return re.sub(r"[^A-Za-z0-9.=+-]+", "_", label).strip("_")


def variant_config(exp: Experiment, variant: Variant) -> LormConfig:
    return dataclasses.replace(LormConfig(), **{**TRAINING_DEFAULTS, **exp.base, **variant.env})


def condition_config(trained: LormConfig, condition: Condition) -> LormConfig:
    """Evaluation config: the policy's default evaluation config
    (:func:`lorm.evaluation.runner.evaluation_config`: no training noise, pushes or randomization,
    a held command for task command) with the condition's overrides."""
    from lorm.evaluation.runner import evaluation_config

    return evaluation_config(trained, **condition.env)


def jsonable(obj):
    return json.loads(json.dumps(obj, default=str))


def policy_identity(policy_zip: Path) -> dict:
    """What identifies a trained policy: its training steps and the SHA-256 of its two files (the
    weights, and the metadata that holds the observation normalisation and the env config)."""
    meta_path = policy_zip.with_suffix(".json")
    digest = hashlib.sha256(policy_zip.read_bytes())
    digest.update(meta_path.read_bytes())
    meta = json.loads(meta_path.read_text())
    return {"steps": meta.get("train", {}).get("steps"), "sha256": digest.hexdigest()}


def evaluation_key(
    run_dir: Path, exp: Experiment, eval_seeds: Sequence[int], eval_steps: int
) -> dict:
    """The evaluation cache key of a run: the policy (:func:`policy_identity`), the evaluation
    seeds and steps, and every condition's label with its complete env config. A cached evaluation
    is reused only when all of it is equal, so a retrained policy or a changed condition setting
    is evaluated again even under the same labels."""
    trained = config_from_dict(json.loads((run_dir / POLICY_META).read_text())["env_config"])
    conditions = [
        {"label": c.label, "env": jsonable(config_to_dict(condition_config(trained, c)))}
        for c in exp.conditions
    ]
    return {
        "policy": policy_identity(policy_path(run_dir)),
        "seeds": list(eval_seeds),
        "steps": eval_steps,
        "conditions": conditions,
    }


def cached_evaluation(
    run_dir: Path, exp: Experiment, eval_seeds: Sequence[int], eval_steps: int
) -> dict | None:
    """The run's eval.json if it holds this evaluation (:func:`evaluation_key`), else None."""
    cache = run_dir / EVAL_CACHE
    if not cache.exists() or not policy_path(run_dir).exists():
        return None
    try:
        saved = json.loads(cache.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return (
        saved if saved.get("key") == evaluation_key(run_dir, exp, eval_seeds, eval_steps) else None
    )


def evaluate_run(
    run_dir: Path,
    exp: Experiment,
    eval_seeds: Sequence[int],
    eval_steps: int,
) -> dict:
    """Metrics of every evaluation episode of the run's final policy, cached in eval.json (with
    the evaluation's wall-clock ``wall_s``)."""
    from lorm.evaluation.metrics import compute_metrics
    from lorm.evaluation.runner import run_episode
    from lorm.policies import load_policy

    saved = cached_evaluation(run_dir, exp, eval_seeds, eval_steps)
    if saved is not None:
        return saved
    start = time.perf_counter()
    key = evaluation_key(run_dir, exp, eval_seeds, eval_steps)
    policy = load_policy(policy_path(run_dir))
    episodes: dict[str, list[dict]] = {}
    for condition in exp.conditions:
        cfg = condition_config(policy.env_config, condition)
        episodes[condition.label] = [
            compute_metrics(run_episode(policy, cfg, steps=eval_steps, seed=s)[0])
            for s in eval_seeds
        ]
    result = {"key": key, "episodes": episodes, "wall_s": round(time.perf_counter() - start, 3)}
    atomic_write_text(run_dir / EVAL_CACHE, json.dumps(result, indent=1, default=str))
    return jsonable(result)


@dataclass(frozen=True)
class RunJob:
    """One (variant, seed) training run of an experiment and its evaluation: all that a worker
    needs to do it (:func:`execute_job`), picklable."""

    experiment: Experiment
    variant: Variant
    seed: int
    train: TrainConfig
    eval_seeds: tuple[int, ...]
    eval_steps: int
    quiet: bool = True

    @property
    def env(self) -> LormConfig:
        return variant_config(self.experiment, self.variant)

    @property
    def folder(self) -> str:
        """The run folder relative to the experiment's folder."""
        return f"{slug(self.variant.label)}/seed{self.seed}"

    @property
    def cpus(self) -> int:
        """CPU cores the training uses: its MuJoCo threads, or its torch threads if more."""
        return max(self.train.nthread, self.train.torch_threads, self.train.update_threads)


def execute_job(job: RunJob, run_dir: Path) -> dict:
    """Train the job's run in ``run_dir`` (resumed from its last checkpoint, or from scratch)
    unless it is finished, then evaluate it (:func:`evaluate_run`, cached)."""
    from lorm.training import train

    finished, checkpoint_steps = finished_steps(run_dir, job.train.total_steps)
    if not finished:
        resume = checkpoint_steps is not None
        train(
            job.env, job.train, run_dir, resume=resume, quiet=job.quiet,
            command=["lorm", "experiment", "run", job.experiment.name],
            clean=not resume,  # a run killed before its first checkpoint starts over
        )  # fmt: skip
    return evaluate_run(run_dir, job.experiment, job.eval_seeds, job.eval_steps)


def finished_steps(run_dir: Path, total_steps: int) -> tuple[bool, int | None]:
    """(whether the run reached ``total_steps`` and exported its policy, its latest checkpoint's
    steps or None when it has none)."""
    latest = latest_checkpoint(run_dir) if has_latest(run_dir) else None
    steps = None if latest is None else latest[0]
    done = steps is not None and steps >= total_steps and policy_path(run_dir).exists()
    return done, steps
