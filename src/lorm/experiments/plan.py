"""``lorm experiment run all``: the runs of a grid of experiments, their time on this machine,
stated before anything is trained, then the experiments one after the other (each resumable).

A plan (:func:`plan_grid`) lists every (experiment, variant, seed) run and what the grid will do
with it, as :func:`lorm.experiments.runner.run_experiment` will:

==========  ==================================================================================
state       meaning
==========  ==================================================================================
finished    trained to the experiment's steps in OUT: evaluated (from its cache), not trained
resume      a checkpoint in OUT: trained on from it, for the steps left
reuse       the same env and training configs as a run finished in OUT or trained earlier in
            the grid (training is deterministic per seed): copied, not trained
train       trained from scratch
==========  ==================================================================================

Time (:func:`estimate`), from measured rates only:

==================  ===========================================================================
part                how
==================  ===========================================================================
training            samples left / this machine's training rate on the run's ground (terrain,
                    with or without pushes), measured by :func:`probe`: PROBE_UPDATES PPO
                    updates of the run's own config in a temporary folder, timed by the
                    training's own clock (rollouts and updates, not the set-up)
evaluation          evaluation control steps × the experiment's evaluation cost (what one
                    evaluation step costs in training samples, from its results file in
                    docs/experiments/: evaluation s per step / training s per sample, both on
                    the machine that recorded it, so the machine cancels) / the same rate; an
                    experiment without a record takes the median of the others
==================  ===========================================================================

The rates change with the load: a probe on cores another training is using measures the shared
machine, and says so only through its number.
"""

from __future__ import annotations

import dataclasses
import json
import statistics
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from lorm.envs.config import LormConfig, config_to_dict
from lorm.experiments.jobs import RunJob, cached_evaluation, finished_steps, jsonable
from lorm.experiments.registry import DEFAULT_SEEDS, EXPERIMENTS
from lorm.experiments.runner import EVAL_SEEDS, EVAL_STEPS, find_finished_twin, run_experiment

PROBE_UPDATES = 3  # PPO updates a probe trains (3 x 32 x 128 = 12,288 samples with fast)
ALL = "all"  # the experiment name that means every experiment of the registry
STATES = ("finished", "resume", "reuse", "train")


@dataclass(frozen=True)
class PlannedRun:
    """One run of a grid and what running the grid will do with it (module table "state")."""

    job: RunJob
    state: str
    steps_left: int  # samples to train
    eval_steps: int  # control steps to evaluate (0: its evaluation is cached)

    @property
    def ground(self) -> str:
        return ground(self.job.env)


def ground(cfg: LormConfig) -> str:
    """What sets a run's speed: its terrain, and whether it is pushed."""
    return cfg.terrain.name + (" + pushes" if cfg.pushes.enabled else "")


def _config_key(env: LormConfig, train) -> str:
    return json.dumps(
        jsonable({"env": config_to_dict(env), "train": dataclasses.asdict(train)}), sort_keys=True
    )


def check_names(names: Sequence[str]) -> list[str]:
    """The experiments ``names`` mean (``all``: every one, in the registry's order); a ValueError
    naming the bad one and the valid choices otherwise."""
    if list(names) == [ALL]:
        return list(EXPERIMENTS)
    for name in names:
        if name not in EXPERIMENTS:
            raise ValueError(
                f"experiment NAME: unknown experiment {name!r}; valid choices: {ALL}, "
                + ", ".join(EXPERIMENTS)
            )
    return list(names)


def plan_grid(
    names: Sequence[str],
    out: Path | str,
    seeds: Sequence[int] = DEFAULT_SEEDS,
    total_steps: int | None = None,
    eval_seeds: Sequence[int] | None = None,
    eval_steps: int = EVAL_STEPS,
    train_overrides: dict | None = None,
) -> list[PlannedRun]:
    """Every run of the experiments ``names`` at ``seeds`` in ``out``, in the order the grid
    runs them, with its state (module table)."""
    from lorm.training import get_preset

    out = Path(out)
    planned: list[PlannedRun] = []
    trained: set[str] = set()  # configs finished, or trained earlier in the grid
    for name in check_names(names):
        exp = EXPERIMENTS[name]
        steps = total_steps or exp.total_steps
        seeds_eval = tuple(eval_seeds or exp.eval_seeds or EVAL_SEEDS)
        per_run = len(exp.conditions) * len(seeds_eval) * eval_steps
        for variant in exp.variants:
            for seed in seeds:
                cfg = get_preset("fast", total_steps=steps, seed=seed, **(train_overrides or {}))
                job = RunJob(exp, variant, seed, cfg, seeds_eval, eval_steps)
                run_dir = out / exp.name / job.folder
                key = _config_key(job.env, cfg)
                done, checkpoint = finished_steps(run_dir, steps)
                if done:
                    state, left = "finished", 0
                elif checkpoint is not None:
                    state, left = "resume", steps - checkpoint
                elif key in trained or find_finished_twin(out, job.env, cfg) is not None:
                    state, left = "reuse", 0
                else:
                    state, left = "train", steps
                trained.add(key)
                cached = done and cached_evaluation(run_dir, exp, seeds_eval, eval_steps)
                planned.append(PlannedRun(job, state, left, 0 if cached else per_run))
    return planned


def probe(env: LormConfig, train_cfg, updates: int = PROBE_UPDATES) -> float:
    """This machine's training rate [samples/s] for a run's configs: ``updates`` PPO updates in a
    temporary folder, the rollouts and updates timed by the training's own clock."""
    from lorm.training import train

    samples = updates * train_cfg.num_envs * train_cfg.n_steps
    cfg = dataclasses.replace(train_cfg, total_steps=samples, checkpoint_every=samples)
    stats: dict = {}
    with tempfile.TemporaryDirectory(prefix="lorm-probe-") as tmp:
        train(env, cfg, Path(tmp) / "probe", quiet=True, stats=stats)
    return stats["steps"] / max(stats["rollout"] + stats["update"], 1e-9)


def probe_grounds(
    plan: Sequence[PlannedRun], log: Callable[[str], None] = print, measure=None
) -> dict[str, float]:
    """The training rate of each ground the plan trains or evaluates on, one probe each (with the
    configs of its first run there)."""
    measure = measure or probe
    rates: dict[str, float] = {}
    for run in plan:
        if run.ground in rates or (not run.steps_left and not run.eval_steps):
            continue
        start = time.perf_counter()
        rates[run.ground] = measure(run.job.env, run.job.train)
        log(f"probe: {rates[run.ground]:,.0f} samples/s on {run.ground} "
            f"({time.perf_counter() - start:.0f} s)")  # fmt: skip
    return rates


def recorded_eval_costs(files: Sequence[Path]) -> dict[str, float]:
    """The evaluation cost by experiment (module table "Time"), from results files that hold their compute: evaluation
    seconds per evaluated control step over training seconds per sample."""
    costs = {}
    for path in files:
        res = json.loads(Path(path).read_text())
        compute = res.get("compute") or {}
        train_s, eval_s = compute.get("train_wall_s"), compute.get("eval_wall_s")
        episodes = sum(
            v for row in res["rows"] for k, v in row.items() if k.startswith("episodes@")
        )
        if train_s and eval_s and compute.get("samples") and episodes:
            per_step = eval_s / (episodes * res.get("eval_steps", EVAL_STEPS))
            costs[res["experiment"]] = per_step / (train_s / compute["samples"])
    return costs


def estimate(plan, rates: dict[str, float], eval_costs: dict[str, float]) -> dict[str, dict]:
    """Seconds of training and evaluation per experiment of the plan (module table "Time")."""
    fallback = statistics.median(eval_costs.values()) if eval_costs else None
    out: dict[str, dict] = {}
    for run in plan:
        name = run.job.experiment.name
        part = out.setdefault(name, {"runs": 0, "samples": 0, "train_s": 0.0, "eval_s": 0.0})
        part["runs"] += 1
        part["samples"] += run.steps_left
        for state in STATES:
            part[state] = part.get(state, 0) + (run.state == state)
        rate = rates.get(run.ground)
        cost = eval_costs.get(name, fallback)
        if run.steps_left:
            part["train_s"] = None if rate is None or part["train_s"] is None else (
                part["train_s"] + run.steps_left / rate
            )  # fmt: skip
        if run.eval_steps:
            part["eval_s"] = None if None in (rate, cost, part["eval_s"]) else (
                part["eval_s"] + run.eval_steps * cost / rate
            )  # fmt: skip
    return out


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "not estimated"
    return f"{seconds / 3600:.1f} h" if seconds >= 5400 else f"{seconds / 60:.0f} min"


def format_plan(plan, parts: dict[str, dict], seeds: Sequence[int]) -> list[str]:
    """The plan as the command prints it before it starts."""
    counts = {s: sum(r.state == s for r in plan) for s in STATES}
    lines = [
        f"{len(parts)} experiments, {len(plan)} runs at training seeds "
        f"{' '.join(map(str, seeds))}: {counts['train']} to train, {counts['resume']} to resume, "
        f"{counts['reuse']} reused from identical runs, {counts['finished']} finished"
    ]
    for name, p in parts.items():
        lines.append(
            f"  {name:26s} {p['runs']:3d} runs, {p['train'] + p['resume']:3d} to train "
            f"({p['samples'] / 1e6:5.1f}M samples): training {_duration(p['train_s'])}, "
            f"evaluation {_duration(p['eval_s'])}"
        )
    train_s = [p["train_s"] for p in parts.values()]
    eval_s = [p["eval_s"] for p in parts.values()]
    total_train = None if None in train_s else sum(train_s)
    total_eval = None if None in eval_s else sum(eval_s)
    total = None if total_train is None else total_train + (total_eval or 0.0)
    samples = sum(p["samples"] for p in parts.values())
    lines.append(
        f"total: {samples / 1e6:.1f}M samples to train, about {_duration(total)} on this machine "
        f"(training {_duration(total_train)}, evaluation {_duration(total_eval)})"
    )
    return lines


def run_grid(
    names: Sequence[str],
    out: Path | str,
    seeds: Sequence[int] = DEFAULT_SEEDS,
    dry_run: bool = False,
    log: Callable[[str], None] = print,
    measure=None,
    eval_cost_files: Sequence[Path] | None = None,
    **kw,
) -> dict[str, dict]:
    """State the plan of the experiments ``names`` (runs, states, time), then, unless
    ``dry_run``, run each with :func:`lorm.experiments.runner.run_experiment` (``kw``: its
    options). Returns the results by experiment (empty for a dry run)."""
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds: each seed once; got {' '.join(map(str, seeds))}")
    names = check_names(names)
    plan_kw = {k: kw[k] for k in ("total_steps", "eval_seeds", "eval_steps", "train_overrides")
               if k in kw}  # fmt: skip
    plan = plan_grid(names, out, seeds, **plan_kw)
    if eval_cost_files is None:
        from lorm.experiments.report import SHIPPED_DIR

        eval_cost_files = sorted(SHIPPED_DIR.glob("*.json"))
    parts = estimate(plan, probe_grounds(plan, log, measure), recorded_eval_costs(eval_cost_files))
    for line in format_plan(plan, parts, seeds):
        log(line)
    if dry_run:
        return {}
    return {name: run_experiment(name, out, seeds=seeds, log=log, **kw) for name in names}
