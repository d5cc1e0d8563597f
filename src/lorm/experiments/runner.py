"""Run an experiment of :mod:`lorm.experiments.registry`: train, evaluate, tabulate, plot.

Layout of the output folder (``OUT/NAME/``)::

    VARIANT/seedS/            a training run folder (see lorm.training), resumed when it exists
    VARIANT/seedS/eval.json   metrics of every evaluation episode of its final policy
    results.json, results.md  the table: every variant x condition, mean over runs and episodes
    curves.png                the learning curves of every run

Every step is resumable: a killed experiment, run again with the same command, continues the
unfinished training run from its last checkpoint and skips what is done. Files are written
atomically. Training is deterministic for a given config and seed, so a run whose env and training
configs equal those of a finished run of another experiment in the same ``OUT`` is copied from it
instead of trained again (the default config appears in several experiments).
"""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from lorm.envs.config import LormConfig
from lorm.experiments.registry import (
    EXPERIMENTS,
    TRAINING_DEFAULTS,
    Condition,
    Experiment,
    Variant,
)
from lorm.utils import atomic_write_text, environment_versions

EVAL_SEEDS = (10, 11, 12)
EVAL_STEPS = 1440


def get_experiment(name: str) -> Experiment:
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; valid choices: {', '.join(EXPERIMENTS)}")
    return EXPERIMENTS[name]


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


def evaluate_run(
    run_dir: Path,
    exp: Experiment,
    eval_seeds: Sequence[int],
    eval_steps: int,
) -> dict:
    """Metrics of every evaluation episode of the run's final policy, cached in eval.json."""
    from lorm.evaluation.metrics import compute_metrics
    from lorm.evaluation.runner import run_episode
    from lorm.policies import load_policy

    cache = run_dir / "eval.json"
    key = {
        "seeds": list(eval_seeds),
        "steps": eval_steps,
        "conditions": [c.label for c in exp.conditions],
    }
    if cache.exists():
        saved = json.loads(cache.read_text())
        if saved.get("key") == key:
            return saved
    policy = load_policy(run_dir / "policy.zip")
    episodes: dict[str, list[dict]] = {}
    for condition in exp.conditions:
        cfg = condition_config(policy.env_config, condition)
        episodes[condition.label] = [
            compute_metrics(run_episode(policy, cfg, steps=eval_steps, seed=s)[0])
            for s in eval_seeds
        ]
    result = {"key": key, "episodes": episodes}
    atomic_write_text(cache, json.dumps(result, indent=1, default=str))
    return result


def _mean(values: list) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def summarize(exp: Experiment, evaluations: dict[str, list[dict]]) -> list[dict]:
    """Table rows: one per variant, with ``metric@condition`` columns (means over runs and
    episodes; ``falls`` is a count), the paper's values, and the runs' training wall-clock."""
    rows = []
    for variant in exp.variants:
        runs = evaluations.get(variant.label, [])
        row: dict = {"variant": variant.label, "runs": len(runs)}
        for condition in exp.conditions:
            episodes = [m for run in runs for m in run["episodes"].get(condition.label, [])]
            row[f"episodes@{condition.label}"] = len(episodes)
            for metric in exp.metrics:
                key = f"{metric}@{condition.label}"
                if metric == "falls":
                    row[key] = sum(bool(m["fell"]) for m in episodes) if episodes else None
                else:
                    row[key] = _mean([m.get(metric) for m in episodes])
        row["paper"] = {_column(exp, k): v for k, v in variant.paper.items()}
        row["train_wall_s"] = _mean([run.get("train_wall_s") for run in runs])
        rows.append(row)
    return rows


def _column(exp: Experiment, key: str) -> str:
    """Paper values may name a metric alone, meaning the first condition."""
    return key if "@" in key else f"{key}@{exp.conditions[0].label}"


_PERCENT = {"relative_deviation", "tracking_accuracy"}
_HEADERS = {
    "mean_speed_mps": "speed (m/s)",
    "distance_per_step_m": "distance per step (m)",
    "relative_deviation": "relative deviation",
    "tracking_accuracy": "tracking accuracy",
    "max_lateral_deviation_m": "max lateral deviation (m)",
    "max_heading_deviation_deg": "max heading deviation (deg)",
    "falls": "falls",
}


def format_markdown(exp: Experiment, rows: list[dict], eval_steps: int = EVAL_STEPS) -> str:
    columns = [f"{m}@{c.label}" for c in exp.conditions for m in exp.metrics]

    def fmt(key: str, value) -> str:
        if value is None:
            return "-"
        metric = key.split("@")[0]
        if metric == "falls":
            return str(int(value))
        if metric in _PERCENT:
            return f"{100 * value:.1f} %"
        return f"{value:.4f}" if metric == "distance_per_step_m" else f"{value:.3f}"

    def header(key: str) -> str:
        metric, condition = key.split("@")
        name = _HEADERS.get(metric, metric)
        return name if len(exp.conditions) == 1 else f"{name}, {condition}"

    lines = [
        f"**{exp.name}** ({exp.paper}): {exp.question}",
        "",
        "| variant | runs | " + " | ".join(header(c) for c in columns) + " | training (min) |",
        "|---|---:|" + "---:|" * len(columns) + "---:|",
    ]
    for row in rows:
        cells = []
        for key in columns:
            cell = fmt(key, row.get(key))
            if key in row["paper"]:
                cell += f" (paper {fmt(key, row['paper'][key])})"
            cells.append(cell)
        wall = "-" if row["train_wall_s"] is None else f"{row['train_wall_s'] / 60:.1f}"
        lines.append(f"| {row['variant']} | {row['runs']} | " + " | ".join(cells) + f" | {wall} |")
    counts = sorted({row[f"episodes@{c.label}"] for row in rows for c in exp.conditions})
    per_cell = str(counts[0]) if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
    lines += [
        "",
        f"Means over training runs and evaluation episodes ({per_cell} episodes per cell, "
        f"{eval_steps} control steps each, deterministic actions).",
    ]
    return "\n".join(lines) + "\n"


def plot_curves(exp: Experiment, curves: dict[str, list[list[dict]]], out: Path) -> Path | None:
    """One panel per curve of the experiment, one line per run, coloured by variant."""
    if not any(curves.values()) or not exp.curves:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lorm.utils import atomic_output

    fig, axes = plt.subplots(
        1, len(exp.curves), figsize=(5.5 * len(exp.curves), 3.8), squeeze=False
    )
    names = {
        "ep_rew_mean": "mean episode reward",
        "ep_len_mean": "mean episode length (steps)",
        "forward_speed_mps": "forward speed in training (m/s)",
    }
    for ax, key in zip(axes[0], exp.curves, strict=True):
        for i, variant in enumerate(exp.variants):
            for j, rows in enumerate(curves.get(variant.label, [])):
                steps = [r["steps"] / 1e6 for r in rows]
                ax.plot(steps, [r[key] for r in rows], color=f"C{i}", lw=1.2,
                        label=variant.label if j == 0 else None)  # fmt: skip
        ax.set_xlabel("env steps (millions)")
        ax.set_ylabel(names.get(key, key))
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.suptitle(f"{exp.name} ({exp.paper})", fontsize=10)
    fig.tight_layout()
    with atomic_output(out, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return out


def finished_steps(run_dir: Path, total_steps: int) -> tuple[bool, int | None]:
    """(whether the run reached ``total_steps`` and exported its policy, its latest checkpoint's
    steps or None when it has none)."""
    from lorm.training.train import latest_checkpoint

    latest = latest_checkpoint(run_dir) if (run_dir / "latest.json").exists() else None
    steps = None if latest is None else latest[0]
    done = steps is not None and steps >= total_steps and (run_dir / "policy.zip").exists()
    return done, steps


def find_finished_twin(out: Path, env_cfg: LormConfig, train_cfg) -> Path | None:
    """A finished run folder under ``out`` (any experiment) trained with exactly these configs."""
    from lorm.envs.config import config_to_dict

    wanted = json.loads(
        json.dumps(
            {"env": config_to_dict(env_cfg), "train": dataclasses.asdict(train_cfg)}, default=str
        )
    )
    for config_path in sorted(out.glob(f"*/*/seed{train_cfg.seed}/config.json")):
        run = config_path.parent
        try:
            saved = json.loads(config_path.read_text())
        except (OSError, json.JSONDecodeError):
            continue
        if {"env": saved.get("env"), "train": saved.get("train")} != wanted:
            continue
        if finished_steps(run, train_cfg.total_steps)[0]:
            return run
    return None


def run_experiment(
    name: str,
    out: Path | str,
    seeds: Sequence[int] = (0,),
    total_steps: int | None = None,
    eval_seeds: Sequence[int] = EVAL_SEEDS,
    eval_steps: int = EVAL_STEPS,
    train_overrides: dict | None = None,
    train_only_missing: bool = False,
    quiet: bool = False,
    log: Callable[[str], None] = print,
) -> dict:
    """Train (or resume) every run of experiment ``name``, evaluate it, and write the results.

    With ``train_only_missing`` (``lorm experiment table``) nothing is trained: only finished
    runs are evaluated and tabulated. Returns the results dict written to results.json.
    """
    from lorm.training import get_preset, read_progress, train

    exp = get_experiment(name)
    root = Path(out) / exp.name
    steps = total_steps or exp.total_steps
    jobs = [(v, s) for v in exp.variants for s in seeds]
    evaluations: dict[str, list[dict]] = {}
    curves: dict[str, list[list[dict]]] = {}
    for k, (variant, seed) in enumerate(jobs, 1):
        run_dir = root / slug(variant.label) / f"seed{seed}"
        finished, checkpoint_steps = finished_steps(run_dir, steps)
        resume = checkpoint_steps is not None
        if not finished:
            if train_only_missing:
                log(f"[{k}/{len(jobs)}] {variant.label}, seed {seed}: not trained, skipped")
                continue
            cfg = get_preset(
                "fast",
                **{"total_steps": steps, "seed": seed, **(train_overrides or {})},
            )
            env_cfg = variant_config(exp, variant)
            twin = None if resume else find_finished_twin(Path(out), env_cfg, cfg)
            if twin is not None:
                # Training is deterministic for a given config and seed (the same run gives the
                # same policy), so an identical finished run of another experiment is reused.
                log(
                    f"[{k}/{len(jobs)}] {variant.label}, seed {seed}: reusing the identical run {twin}"
                )
                shutil.copytree(twin, run_dir, ignore=shutil.ignore_patterns("eval.json", ".tmp-*"))
            else:
                state = "resuming" if resume else "training"
                log(f"[{k}/{len(jobs)}] {variant.label}, seed {seed}: {state} to {steps:,} steps")
                train(
                    env_cfg, cfg, run_dir, resume=resume, quiet=quiet,
                    command=["lorm", "experiment", "run", exp.name],
                    clean=not resume,  # a run killed before its first checkpoint starts over
                )  # fmt: skip
        log(f"[{k}/{len(jobs)}] {variant.label}, seed {seed}: evaluating")
        result = evaluate_run(run_dir, exp, eval_seeds, eval_steps)
        progress = read_progress(run_dir)
        result["train_wall_s"] = progress[-1]["wall_s"] if progress else None
        evaluations.setdefault(variant.label, []).append(result)
        curves.setdefault(variant.label, []).append(progress)

    rows = summarize(exp, evaluations)
    results = {
        "experiment": exp.name,
        "paper": exp.paper,
        "question": exp.question,
        "total_steps": steps,
        "seeds": list(seeds),
        "eval_seeds": list(eval_seeds),
        "eval_steps": eval_steps,
        "rows": rows,
        "written": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
        "versions": environment_versions(),
    }
    root.mkdir(parents=True, exist_ok=True)
    atomic_write_text(root / "results.json", json.dumps(results, indent=1, default=str))
    markdown = format_markdown(exp, rows, eval_steps)
    atomic_write_text(root / "results.md", markdown)
    plot_curves(exp, curves, root / "curves.png")
    results["markdown"] = markdown
    return results
