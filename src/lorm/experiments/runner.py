"""Run an experiment of :mod:`lorm.experiments.registry`: train, evaluate, tabulate, plot.

Layout of the output folder (``OUT/NAME/``)::

    VARIANT/seedS/            a training run folder (see lorm.run_folder), resumed when it exists
    VARIANT/seedS/eval.json   metrics of every evaluation episode of its final policy
    results.json, results.md  the table: every variant x condition, mean +- std over training seeds
    curves.png                the learning curves: mean over training seeds, with a +-std band

Every step is resumable: a killed experiment, run again with the same command, continues the
unfinished training run from its last checkpoint and skips what is done. Files are written
atomically. Training is deterministic for a given config and seed, so a run whose env and training
configs equal those of a finished run of another experiment in the same ``OUT`` is copied from it
instead of trained again (the default config appears in several experiments).

Statistics (:func:`summarize`): a run's value of a metric is its mean over the evaluation episodes
(``falls``: their count); a table cell is the mean of the runs' values over training seeds, with
their sample standard deviation (none for one seed) and the per-seed values beside it in
results.json. Learning curves are summarized the same way as ``CURVE@training`` columns: the
curve's average over the run (the area under it divided by its length, a training-efficiency
measure) and ``CURVE@final``, its last value.

Backends: ``local`` runs the jobs one after the other in this process; ``ray`` sends each
(variant, seed) job to a Ray cluster (:mod:`lorm.experiments.distributed`). Both produce the same
folders and the same tables.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from lorm.envs.config import LormConfig, config_to_dict
from lorm.experiments.jobs import (
    RunJob,
    cached_evaluation,
    evaluate_run,
    execute_job,
    finished_steps,
    jsonable,
)
from lorm.experiments.registry import DEFAULT_SEEDS, EXPERIMENTS, Experiment
from lorm.run_folder import (
    CONFIG,
    EVAL_CACHE,
    TEMP_CHECKPOINTS,
    read_progress,
    read_run_config,
    saved_env_settings,
)
from lorm.utils import atomic_write_text, environment_versions

EVAL_SEEDS = (10, 11, 12)
EVAL_STEPS = 1440
BACKENDS = ("local", "ray")


def get_experiment(name: str) -> Experiment:
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; valid choices: {', '.join(EXPERIMENTS)}")
    return EXPERIMENTS[name]


def _finite(value) -> float | None:
    return float(value) if value is not None and math.isfinite(value) else None


def _curve_summary(progress: list[dict], key: str) -> dict[str, float | None]:
    """A learning curve as two numbers: ``training``, its mean over the PPO updates (equally
    spaced in samples, so the area under the curve divided by its length) and ``final``, its
    last value."""
    values = [v for v in (_finite(r.get(key)) for r in progress) if v is not None]
    if not values:
        return {"training": None, "final": None}
    return {"training": float(np.mean(values)), "final": values[-1]}


def _stats(values: list) -> tuple[float | None, float | None]:
    """(mean, sample standard deviation) of the values that are not None; the std is None for
    fewer than two."""
    values = [v for v in values if v is not None]
    if not values:
        return None, None
    std = float(np.std(values, ddof=1)) if len(values) > 1 else None
    return float(np.mean(values)), std


def _run_value(run: dict, condition: str, metric: str) -> float | None:
    """A run's value of a metric under a condition: its mean over the evaluation episodes, for
    ``falls`` their count; for a learning curve (condition ``training`` or ``final``) its summary."""
    if condition in ("training", "final") and metric in run.get("curves", {}):
        return run["curves"][metric][condition]
    episodes = run["episodes"].get(condition, [])
    if not episodes:
        return None
    if metric == "falls":
        return float(sum(bool(m["fell"]) for m in episodes))
    values = [m.get(metric) for m in episodes if m.get(metric) is not None]
    return float(np.mean(values)) if values else None


def summarize(exp: Experiment, evaluations: dict[str, list[dict]]) -> list[dict]:
    """Table rows: one per variant, with ``metric@condition`` columns and ``CURVE@training`` /
    ``CURVE@final`` columns for the learning curves. A column holds the mean over training seeds
    of the runs' values (:func:`_run_value`); ``std`` holds their sample standard deviation (None
    for one seed), ``per_seed`` the values in ``seeds`` order. Also the paper's values and the
    runs' mean training wall-clock."""
    columns = [f"{m}@{c.label}" for c in exp.conditions for m in exp.metrics]
    columns += [f"{k}@{part}" for k in exp.curves for part in ("training", "final")]
    rows = []
    for variant in exp.variants:
        runs = evaluations.get(variant.label, [])
        row: dict = {"variant": variant.label, "runs": len(runs)}
        row["seeds"] = [run.get("seed") for run in runs]
        for condition in exp.conditions:
            row[f"episodes@{condition.label}"] = sum(
                len(run["episodes"].get(condition.label, [])) for run in runs
            )
        row["std"], row["per_seed"] = {}, {}
        for key in columns:
            metric, condition = key.split("@")
            values = [_run_value(run, condition, metric) for run in runs]
            row[key], row["std"][key] = _stats(values)
            row["per_seed"][key] = values
        row["paper"] = {_column(exp, k): v for k, v in variant.paper.items()}
        row["train_wall_s"] = _stats([run.get("train_wall_s") for run in runs])[0]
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


def format_value(key: str, value: float | None) -> str:
    """A metric value as the tables print it (``key`` is ``metric@condition`` or a metric)."""
    if value is None:
        return "-"
    metric = key.split("@")[0]
    if metric == "falls":
        return str(int(value)) if float(value).is_integer() else f"{value:.1f}"
    if metric in _PERCENT:
        return f"{100 * value:.1f} %"
    return f"{value:.4f}" if metric == "distance_per_step_m" else f"{value:.3f}"


def format_spread(key: str, mean: float | None, std: float | None) -> str:
    """``mean ± std`` (just the mean without a std), in the metric's format."""
    if mean is None or std is None:
        return format_value(key, mean)
    spread = format_value(key, std).removesuffix(" %")
    return f"{format_value(key, mean).removesuffix(' %')} ± {spread}" + (
        " %" if key.split("@")[0] in _PERCENT else ""
    )


def format_markdown(
    exp: Experiment, rows: list[dict], eval_steps: int = EVAL_STEPS, compute: dict | None = None
) -> str:
    columns = [f"{m}@{c.label}" for c in exp.conditions for m in exp.metrics]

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
            cell = format_spread(key, row.get(key), row.get("std", {}).get(key))
            if key in row["paper"]:
                cell += f" (paper {format_value(key, row['paper'][key])})"
            cells.append(cell)
        wall = "-" if row["train_wall_s"] is None else f"{row['train_wall_s'] / 60:.1f}"
        lines.append(f"| {row['variant']} | {row['runs']} | " + " | ".join(cells) + f" | {wall} |")
    counts = sorted(
        {row[f"episodes@{c.label}"] // max(row["runs"], 1) for row in rows for c in exp.conditions}
    )
    per_run = str(counts[0]) if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
    lines += [
        "",
        f"Mean ± standard deviation over training runs (seeds) of each run's mean over its "
        f"evaluation episodes ({per_run} episodes per run and condition, {eval_steps} control "
        "steps each, deterministic actions); falls are counted per run; no ± with one run.",
    ]
    if compute:
        lines.append("")
        lines.append(format_compute(compute))
    return "\n".join(lines) + "\n"


def format_compute(compute: dict) -> str:
    """One sentence: the compute the experiment's runs took."""

    def minutes(seconds):
        return "-" if seconds is None else f"{seconds / 60:.1f} min"

    return (
        f"Compute: {len(compute['runs'])} runs, {compute['samples']:,} env samples; training "
        f"{minutes(compute['train_wall_s'])} and evaluation {minutes(compute['eval_wall_s'])} "
        f"of wall-clock summed over the runs; this invocation {minutes(compute['wall_s'])} "
        f"({compute['backend']} backend)."
    )


def _band(runs: list[list[dict]], key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(steps, mean, std) of a curve over runs, at the steps every run has reached."""
    common = sorted(set.intersection(*({r["steps"] for r in rows} for rows in runs)))
    table = np.array(
        [[next(r[key] for r in rows if r["steps"] == s) for s in common] for rows in runs],
        dtype=float,
    )
    std = table.std(axis=0, ddof=1) if len(runs) > 1 else np.zeros(len(common))
    return np.asarray(common, dtype=float), table.mean(axis=0), std


def plot_curves(exp: Experiment, curves: dict[str, list[list[dict]]], out: Path) -> Path | None:
    """One panel per curve of the experiment, one line per variant: the mean over its runs
    (training seeds), with a band of ± one standard deviation when it has several."""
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
            runs = [rows for rows in curves.get(variant.label, []) if rows]
            if not runs:
                continue
            steps, mean, std = _band(runs, key)
            label = variant.label if len(runs) == 1 else f"{variant.label} ({len(runs)} seeds)"
            ax.plot(steps / 1e6, mean, color=f"C{i}", lw=1.2, label=label)
            if len(runs) > 1:
                ax.fill_between(steps / 1e6, mean - std, mean + std, color=f"C{i}", alpha=0.2, lw=0)
        ax.set_xlabel("env steps (millions)")
        ax.set_ylabel(names.get(key, key))
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.suptitle(f"{exp.name} ({exp.paper}): mean over training seeds ± std", fontsize=10)
    fig.tight_layout()
    with atomic_output(out, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return out


def find_finished_twin(out: Path, env_cfg: LormConfig, train_cfg) -> Path | None:
    """A finished run folder under ``out`` (any experiment) trained with exactly these configs."""
    wanted = jsonable({"env": config_to_dict(env_cfg), "train": dataclasses.asdict(train_cfg)})
    for config_path in sorted(out.glob(f"*/*/seed{train_cfg.seed}/{CONFIG}")):
        run = config_path.parent
        try:
            saved = read_run_config(run)
        except (OSError, ValueError):  # unreadable or corrupt: not a twin
            continue
        if {"env": saved_env_settings(saved["env"]), "train": saved["train"]} != wanted:
            continue
        if finished_steps(run, train_cfg.total_steps)[0]:
            return run
    return None


def collect_run(job: RunJob, run_dir: Path) -> tuple[dict, list[dict]]:
    """(the finished run's evaluation with its seed, learning-curve summaries, samples and
    training wall-clock; its learning curve)."""
    result = dict(evaluate_run(run_dir, job.experiment, job.eval_seeds, job.eval_steps))
    progress = read_progress(run_dir)
    result["seed"] = job.seed
    result["train_wall_s"] = progress[-1]["wall_s"] if progress else None
    result["samples"] = int(progress[-1]["steps"]) if progress else 0
    result["curves"] = {k: _curve_summary(progress, k) for k in job.experiment.curves}
    return result, progress


def run_experiment(
    name: str,
    out: Path | str,
    seeds: Sequence[int] = DEFAULT_SEEDS,
    total_steps: int | None = None,
    eval_seeds: Sequence[int] | None = None,
    eval_steps: int = EVAL_STEPS,
    train_overrides: dict | None = None,
    train_only_missing: bool = False,
    quiet: bool = False,
    log: Callable[[str], None] = print,
    backend: str = "local",
    address: str | None = None,
) -> dict:
    """Train (or resume) every run of experiment ``name``, evaluate it, and write the results.

    Every (variant, seed) pair is one run. With ``train_only_missing`` (``lorm experiment
    table``) nothing is trained: only finished runs are evaluated and tabulated. ``backend``
    ``local`` does the runs here, one after the other; ``ray`` sends them to the Ray cluster at
    ``address`` (None: a running local one, else a new one on this machine) as tasks that ask for
    the cores they use, and writes what comes back into the same folders. Returns the results
    dict written to results.json.
    """
    from lorm.training import get_preset

    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid choices: {', '.join(BACKENDS)}")
    if backend == "ray":
        from lorm.experiments.distributed import import_ray

        import_ray()  # a clear error now, before anything is trained
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"training seeds must differ; got {' '.join(map(str, seeds))}")
    started = time.perf_counter()
    exp = get_experiment(name)
    if eval_seeds is None:
        eval_seeds = exp.eval_seeds or EVAL_SEEDS
    root = Path(out) / exp.name
    steps = total_steps or exp.total_steps
    pairs = [(v, s) for v in exp.variants for s in seeds]
    included: list[tuple[RunJob, Path]] = []
    remote: list[tuple[str, RunJob, Path]] = []
    for k, (variant, seed) in enumerate(pairs, 1):
        cfg = get_preset("fast", **{"total_steps": steps, "seed": seed, **(train_overrides or {})})
        job = RunJob(exp, variant, seed, cfg, tuple(eval_seeds), eval_steps, quiet)
        run_dir = root / job.folder
        tag = f"[{k}/{len(pairs)}] {variant.label}, seed {seed}"
        finished, checkpoint_steps = finished_steps(run_dir, steps)
        if not finished:
            if train_only_missing:
                log(f"{tag}: not trained, skipped")
                continue
            resume = checkpoint_steps is not None
            twin = None if resume else find_finished_twin(Path(out), job.env, cfg)
            if twin is not None:
                # Training is deterministic for a given config and seed (the same run gives the
                # same policy), so an identical finished run of another experiment is reused.
                log(f"{tag}: reusing the identical run {twin}")
                shutil.copytree(
                    twin, run_dir, ignore=shutil.ignore_patterns(EVAL_CACHE, TEMP_CHECKPOINTS)
                )
                finished = True
            else:
                state = "resuming" if resume else "training"
                log(f"{tag}: {state} to {steps:,} steps" + (" on ray" if backend == "ray" else ""))
        included.append((job, run_dir))
        if backend == "ray":
            if not finished or cached_evaluation(run_dir, exp, eval_seeds, eval_steps) is None:
                remote.append((tag, job, run_dir))
            continue
        if finished:
            log(f"{tag}: evaluating")
        execute_job(job, run_dir)
    if remote:
        from lorm.experiments.distributed import run_on_ray

        run_on_ray(remote, address=address, log=log)

    evaluations: dict[str, list[dict]] = {}
    curves: dict[str, list[list[dict]]] = {}
    all_runs = []
    for job, run_dir in included:
        result, progress = collect_run(job, run_dir)
        evaluations.setdefault(job.variant.label, []).append(result)
        curves.setdefault(job.variant.label, []).append(progress)
        all_runs.append((job, result))
    compute = {
        "backend": backend,
        "wall_s": round(time.perf_counter() - started, 3),
        "samples": sum(r["samples"] for _, r in all_runs),
        "train_wall_s": _sum([r["train_wall_s"] for _, r in all_runs]),
        "eval_wall_s": _sum([r.get("wall_s") for _, r in all_runs]),
        "runs": [
            {
                "variant": job.variant.label,
                "seed": job.seed,
                "samples": r["samples"],
                "train_wall_s": r["train_wall_s"],
                "eval_wall_s": r.get("wall_s"),
            }
            for job, r in all_runs
        ],  # fmt: skip
    }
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
        "compute": compute,
        "written": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
        "versions": environment_versions(),
    }
    root.mkdir(parents=True, exist_ok=True)
    atomic_write_text(root / "results.json", json.dumps(results, indent=1, default=str))
    markdown = format_markdown(exp, rows, eval_steps, compute)
    atomic_write_text(root / "results.md", markdown)
    plot_curves(exp, curves, root / "curves.png")
    results["markdown"] = markdown
    return results


def _sum(values: list) -> float | None:
    """The sum of the values that are not None (None when there are none)."""
    values = [v for v in values if v is not None]
    return round(float(sum(values)), 3) if values else None
