"""An Optuna study of the fast preset's PPO settings: the shortest training time to 0.488 m/s.

Each trial trains task fast on plain ground from scratch (as ``bench/time_to_speed.py`` does, with
its evaluation: 1440 deterministic steps on plain at every checkpoint, no fall) with the trial's
settings, until the policy walks >= 0.488 m/s or --budget-s seconds of training are spent. The
objective (minimised) is the training wall-clock to 0.488 m/s; a trial that does not get there
scores the budget plus 1000 s per m/s it stayed short of 0.488 (so slower failures rank lower).
At every checkpoint the trial reports 0.488 minus its best speed so far, and Optuna's median
pruner stops trials that are behind the median of earlier trials at the same number of samples.

The study tunes on its own training seeds (--seed, default 100, one per trial) so that the
settings it picks can be checked on others: ``bench/time_to_speed.py --seeds 3`` trains seeds 0-2.

    pip install -e '.[tune]'
    PYTHONPATH=src python bench/tune_fast.py --trials 16 --budget-s 150 --storage runs/tune.db

``--space v2 --first tuned-v1`` is the second study (docs/notebook/2026-12-tuning.md "The second study"): around
the first study's best (the preset ``tuned-v1``, its first trial), with GAE's lambda, shorter
rollouts and smaller minibatches added; its best is the preset ``tuned``.

The study is kept in --storage (SQLite), so an interrupted study continues where it stopped when
the command is run again. The last line printed is one JSON object: the best trial's number,
value and settings, the default preset's settings, and every trial (state, value, settings,
training seconds, samples).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_args import at_least, positive  # noqa: E402
from time_to_speed import THRESHOLDS, run_seed  # noqa: E402

from lorm.training import get_preset  # noqa: E402
from lorm.training.presets import PRESETS  # noqa: E402

TARGET = THRESHOLDS[-1]  # [m/s] the paper's fast walk (Table 4)
SHORTFALL_PENALTY = 1000.0  # [s per m/s] below the target at the end of the budget
ROLLOUTS = {  # name -> (simulations, steps per simulation between updates)
    "32x64": (32, 64), "32x128": (32, 128), "64x64": (64, 64), "16x128": (16, 128),
    "32x32": (32, 32), "64x32": (64, 32), "16x64": (16, 64), "64x16": (64, 16), "16x32": (16, 32),
}  # fmt: skip


@dataclass(frozen=True)
class Space:
    """One study's search space: the choices and ranges of each PPO setting."""

    rollouts: tuple[str, ...]  # keys of ROLLOUTS
    minibatches: tuple[int, ...]  # minibatches per update (batch_size = rollout samples / this)
    n_epochs: tuple[int, int]
    learning_rate: tuple[float, float]  # sampled on a log scale
    clip_range: tuple[float, float]
    gamma: tuple[float, ...]
    gae_lambda: tuple[float, float] | None  # None: the preset's 0.95, not searched
    log_std_init: tuple[float, float]
    net_arch: tuple[str, ...]


SPACES = {
    # The first study's (the default preset's values are inside every range).
    "v1": Space(
        ("32x64", "32x128", "64x64", "16x128"), (1, 2, 4, 8), (2, 10), (1e-4, 3e-3), (0.1, 0.4),
        (0.98, 0.99, 0.995), None, (-2.0, 0.0), ("64,64", "128,128", "256,256"),
    ),
    # The second study's: tuned-v1's values inside every range (and its best, tuned), plus GAE's
    # lambda, rollouts of 1,024 samples and minibatches down to a sixteenth of the rollout.
    "v2": Space(
        ("32x64", "32x128", "64x64", "16x128", "32x32", "64x32"), (2, 4, 8, 16), (2, 10),
        (5e-5, 2e-3), (0.1, 0.5), (0.97, 0.98, 0.99), (0.85, 0.99), (-2.5, -0.5),
        ("64,64", "128,128", "256,256"),
    ),
    # The third study's: narrowed around the second study's four fastest trials (rollouts of
    # 1,024 samples, gamma 0.97-0.98, lambda 0.85-0.88), with rollouts of 512.
    "v3": Space(
        ("32x32", "16x64", "64x16", "16x32"), (4, 8, 16), (2, 8), (6e-5, 4e-4), (0.2, 0.4),
        (0.96, 0.97, 0.98), (0.8, 0.93), (-1.9, -1.0), ("128,128", "256,256"),
    ),
}  # fmt: skip


def suggest(trial, space: Space) -> dict:
    """The trial's settings (training-config fields) drawn from ``space``."""
    num_envs, n_steps = ROLLOUTS[trial.suggest_categorical("rollout", list(space.rollouts))]
    minibatches = trial.suggest_categorical("minibatches", list(space.minibatches))
    out = {
        "num_envs": num_envs,
        "n_steps": n_steps,
        "batch_size": num_envs * n_steps // minibatches,
        "n_epochs": trial.suggest_int("n_epochs", *space.n_epochs),
        "learning_rate": trial.suggest_float("learning_rate", *space.learning_rate, log=True),
        "clip_range": trial.suggest_float("clip_range", *space.clip_range),
        "gamma": trial.suggest_categorical("gamma", list(space.gamma)),
    }
    if space.gae_lambda is not None:
        out["gae_lambda"] = trial.suggest_float("gae_lambda", *space.gae_lambda)
    out["log_std_init"] = trial.suggest_float("log_std_init", *space.log_std_init)
    out["net_arch"] = trial.suggest_categorical("net_arch", list(space.net_arch))
    return out


def preset_params(name: str, space: Space) -> dict:
    """The trial parameters that give preset ``name`` in ``space`` (the study's first trial)."""
    p = get_preset(name)
    params = {
        "rollout": f"{p.num_envs}x{p.n_steps}",
        "minibatches": p.num_envs * p.n_steps // p.batch_size,
        "n_epochs": p.n_epochs,
        "learning_rate": p.learning_rate,
        "clip_range": p.clip_range,
        "gamma": p.gamma,
        "log_std_init": p.log_std_init,
        "net_arch": ",".join(str(n) for n in p.net_arch),
    }
    if space.gae_lambda is not None:
        params["gae_lambda"] = p.gae_lambda
    return params


def outside(params: dict, space: Space) -> list[str]:
    """The parameters of ``params`` (as preset_params gives them) that ``space`` cannot draw."""
    out = []
    for key, value in params.items():
        allowed = getattr(space, "rollouts" if key == "rollout" else key)
        ranged = key in ("n_epochs", "learning_rate", "clip_range", "gae_lambda", "log_std_init")
        if (not allowed[0] <= value <= allowed[1]) if ranged else value not in allowed:
            out.append(f"{key} {value} (space: {', '.join(map(str, allowed))})")
    return out


def to_overrides(params: dict) -> dict:
    out = dict(params)
    out["net_arch"] = tuple(int(n) for n in str(out["net_arch"]).split(","))
    return out


def main(argv: list[str] | None = None) -> None:
    import optuna

    parser = argparse.ArgumentParser(
        description=__doc__.split("\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--trials", type=int, default=16, help="trials to run (default 16)")
    parser.add_argument("--budget-s", type=float, default=150.0, help="training s per trial")
    parser.add_argument("--checkpoint-every", type=int, default=131_072, help="samples between evaluations")  # fmt: skip
    parser.add_argument("--seed", type=int, default=100, help="training seed of trial 0 (+1 per trial)")  # fmt: skip
    parser.add_argument("--storage", default=None, help="SQLite file that keeps the study")
    parser.add_argument("--name", default="fast-preset", help="study name in the storage")
    parser.add_argument("--space", default="v1", choices=sorted(SPACES), help="search space (default v1, the first study's)")  # fmt: skip
    parser.add_argument("--first", default="fast", choices=tuple(PRESETS), help="preset run as the first trial (default fast)")  # fmt: skip
    args = parser.parse_args(argv)
    at_least(parser, args, trials=1, checkpoint_every=1, seed=0)
    positive(parser, args, "budget_s")
    space = SPACES[args.space]
    first = preset_params(args.first, space)
    if outside(first, space):
        parser.error(f"--first {args.first}: the preset is outside --space {args.space}: "
                     f"{'; '.join(outside(first, space))}")  # fmt: skip
    storage = f"sqlite:///{Path(args.storage).resolve()}" if args.storage else None
    study = optuna.create_study(
        study_name=args.name,
        storage=storage,
        load_if_exists=True,
        direction="minimize",
        sampler=optuna.samplers.TPESampler(seed=args.seed, n_startup_trials=6),
        pruner=optuna.pruners.MedianPruner(n_startup_trials=4, n_warmup_steps=0),
    )
    if not study.trials:  # a preset is the first trial, the baseline to beat
        study.enqueue_trial(first)

    def objective(trial) -> float:
        overrides = to_overrides(suggest(trial, space))
        seed = args.seed + trial.number

        def report(steps: int, train_s: float, best: float) -> bool:
            trial.report(max(0.0, TARGET - best), steps)
            return not trial.should_prune()

        with tempfile.TemporaryDirectory() as tmp:
            r = run_seed(
                seed, "fast", args.budget_s, args.checkpoint_every, Path(tmp), overrides, report
            )
        trial.set_user_attr("seed", seed)
        trial.set_user_attr("train_s", round(r["train_wall_s"], 1))
        trial.set_user_attr("steps", r["steps"])
        trial.set_user_attr("best_speed_mps", round(r["best_speed_mps"], 4))
        trial.set_user_attr("samples_per_s", round(r["samples_per_s"], 1))
        if r["time_to_0_488_s"] is not None:
            return r["time_to_0_488_s"]
        if trial.should_prune():
            raise optuna.TrialPruned()
        return args.budget_s + SHORTFALL_PENALTY * (TARGET - r["best_speed_mps"])

    remaining = args.trials - len([t for t in study.trials if t.state.is_finished()])
    if remaining > 0:
        study.optimize(objective, n_trials=remaining)

    rows = []
    for t in study.trials:
        rows.append(
            {
                "number": t.number,
                "state": t.state.name,
                "value": t.value,
                "params": t.params,
                **t.user_attrs,
            }
        )
    print(f"\n{'#':>3} {'state':>9} {'value':>8} {'train s':>8} {'samples':>9} {'best m/s':>8}  settings")  # fmt: skip
    for r in rows:
        value = f"{r['value']:.1f}" if r["value"] is not None else "-"
        print(
            f"{r['number']:>3} {r['state']:>9} {value:>8} {r.get('train_s', '-'):>8} "
            f"{r.get('steps', '-'):>9} {r.get('best_speed_mps', '-'):>8}  {r['params']}"
        )
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    best = min(done, key=lambda t: t.value) if done else None
    print(
        json.dumps(
            {
                "best_trial": best.number if best else None,
                "best_value_s": best.value if best else None,
                "best_params": to_overrides(suggest(optuna.trial.FixedTrial(best.params), space))
                if best
                else None,
                "budget_s": args.budget_s,
                "trials": rows,
            },
            default=str,
        )
    )


if __name__ == "__main__":
    main()
