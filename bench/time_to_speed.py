"""How long `lorm train --preset fast` takes, from scratch, to a policy that walks fast on plain ground.

Trains the fast preset (task fast, plain, action noise 0.01, seeded) and, at every checkpoint,
evaluates the policy with the project's own evaluation (`lorm eval`: 1440 control steps on plain,
deterministic, no noise). Reports the training wall-clock and env steps at which a policy first walks
>= 0.3 m/s and >= 0.488 m/s for 1440 steps without falling, the overall samples/s, and the split of
training time between simulation (env step), policy inference (the rest of rollout collection) and
the PPO update. Evaluation time is measured separately and not counted as training time.

    python bench/time_to_speed.py                    # one seed, stops by itself within 20 minutes
    python bench/time_to_speed.py --seeds 3          # median and spread over seeds 0, 1, 2
    python bench/time_to_speed.py --preset paper     # the Table 1 settings
    python bench/time_to_speed.py --preset tuned     # the Optuna studies' best (docs/guide/training.md)

The last line printed is one JSON object with the keys time_to_0_3_s, time_to_0_488_s (null where
not reached), steps_to_0_488, samples_per_s (medians over seeds).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from lorm.envs.config import LormConfig
from lorm.evaluation.metrics import compute_metrics
from lorm.evaluation.runner import run_episode
from lorm.policies import export_policy, load_policy
from lorm.run_folder import latest_checkpoint
from lorm.training import get_preset, train
from lorm.training.presets import PRESETS

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_args import at_least, positive  # noqa: E402

THRESHOLDS = (0.3, 0.488)  # [m/s] the second is the paper's fast walk (Table 4)


def run_seed(
    seed: int,
    preset: str,
    budget_s: float,
    checkpoint_every: int,
    out: Path,
    overrides: dict,
    report: Callable[[int, float, float], bool] | None = None,
) -> dict:
    """Train one seed until it walks 0.488 m/s or ``budget_s`` of training is spent.

    ``report(steps, train_s, best_speed)`` is called at every checkpoint (best no-fall speed so
    far); returning False stops the run there (a tuner's pruning)."""
    env_cfg = LormConfig(task="fast", action_noise_std=0.01)
    cfg = get_preset(
        preset, seed=seed, total_steps=50_000_000, checkpoint_every=checkpoint_every, **overrides
    )
    eval_cfg = dataclasses.replace(env_cfg, action_noise_std=0.0)
    reached: dict[float, tuple[float, int] | None] = dict.fromkeys(THRESHOLDS)
    start = time.perf_counter()
    eval_seconds = [0.0]
    best = [0.0]
    history = []

    def hook(run_dir: Path, steps: int) -> bool:
        t_eval = time.perf_counter()
        train_wall = t_eval - start - eval_seconds[0]
        _, ckpt = latest_checkpoint(run_dir)
        path = export_policy(ckpt, run_dir / "eval.zip", env_cfg, {"steps": steps})
        rollout, _ = run_episode(load_policy(path), eval_cfg, steps=1440, seed=0)
        m = compute_metrics(rollout)
        speed = m["mean_speed_mps"] if not m["fell"] else 0.0
        history.append(
            {
                "steps": steps,
                "train_s": round(train_wall, 1),
                "speed": m["mean_speed_mps"],
                "fell": m["fell"],
            }
        )
        print(f"  seed {seed}: {steps:>9,d} steps {train_wall:7.0f} s  speed {m['mean_speed_mps']:.3f} m/s"
              f"  fell {m['fell']}  dev {m['relative_deviation']}", file=sys.stderr, flush=True)  # fmt: skip
        for v in THRESHOLDS:
            if reached[v] is None and speed >= v:
                reached[v] = (train_wall, steps)
        eval_seconds[0] += time.perf_counter() - t_eval
        done = reached[THRESHOLDS[-1]] is not None
        best[0] = max(best[0], speed)
        if report is not None and not done and not report(steps, train_wall, best[0]):
            return False
        return not done and train_wall < budget_s

    stats: dict = {}
    train(env_cfg, cfg, out / f"seed{seed}", quiet=True, eval_hook=hook, stats=stats)
    train_wall = time.perf_counter() - start - eval_seconds[0]
    env_s = stats["env_step"]
    return {
        "seed": seed,
        "time_to_0_3_s": reached[0.3][0] if reached[0.3] else None,
        "steps_to_0_3": reached[0.3][1] if reached[0.3] else None,
        "time_to_0_488_s": reached[0.488][0] if reached[0.488] else None,
        "steps_to_0_488": reached[0.488][1] if reached[0.488] else None,
        "train_wall_s": train_wall,
        "best_speed_mps": best[0],
        "eval_s": eval_seconds[0],
        "steps": stats["steps"],
        "samples_per_s": stats["steps"] / train_wall,
        "split_s": {
            "simulation": env_s,
            "policy_inference": stats["rollout"] - env_s,
            "ppo_update": stats["update"],
        },
        "history": history,
    }


def _median(values):
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else None


def parse_overrides(items: list[str], preset: str) -> dict:
    """``--set FIELD=VALUE ...`` as training-preset overrides, each value of its field's type
    (``net_arch=64,64``; integers also as ``1e5``; ``learning_rate_end=none``). Raises ValueError
    with one line naming the item, for a malformed item, an unknown field or a bad value."""
    base = get_preset(preset)
    types = {
        f.name: str(f.type) for f in dataclasses.fields(base) if f.name not in ("preset", "extra")
    }
    overrides: dict = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key or not text:
            raise ValueError(f"--set {item!r}: expected FIELD=VALUE, e.g. --set num_envs=64")
        if key not in types:
            raise ValueError(f"--set {item!r}: unknown field {key!r}; valid: {', '.join(types)}")
        kind = types[key]
        try:
            if "None" in kind and text.lower() == "none":  # learning_rate_end, init_from
                value = None
            elif kind.startswith("tuple"):  # net_arch=64,64
                value = tuple(int(v) for v in text.split(","))
            elif kind.startswith("bool"):
                if text.lower() not in ("true", "false"):
                    raise ValueError
                value = text.lower() == "true"
            elif kind.startswith("int"):
                number = float(text)
                if not number.is_integer():
                    raise ValueError
                value = int(number)
            elif kind.startswith("float"):
                value = float(text)
            else:  # str
                value = text
        except ValueError:
            shown = {"tuple": "integers separated by commas", "bool": "true or false",
                     "int": "an integer", "float": "a number", "float | None": "a number or none"}  # fmt: skip
            raise ValueError(
                f"--set {item!r}: {key} takes {shown.get(kind.split('[')[0], kind)}; got {text!r}"
            ) from None
        overrides[key] = value
    return overrides


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--seeds", type=int, default=1, help="how many seeds: 0, 1, ... (default 1)"
    )
    parser.add_argument("--preset", default="fast", choices=tuple(PRESETS))
    parser.add_argument("--budget-minutes", type=float, default=18.0, help="training time per seed")
    parser.add_argument("--checkpoint-every", type=int, default=200_000)
    parser.add_argument("--out", help="keep the run folders here (default: a temporary folder)")
    parser.add_argument(
        "--set", nargs="*", default=[], metavar="FIELD=VALUE",
        help="override training preset fields, e.g. --set num_envs=64 n_steps=64 net_arch=64,64",
    )  # fmt: skip
    args = parser.parse_args(argv)
    at_least(parser, args, seeds=1, checkpoint_every=1)
    positive(parser, args, "budget_minutes")
    try:
        overrides = parse_overrides(args.set, args.preset)
    except ValueError as err:
        parser.error(str(err))
    try:  # the whole training config (e.g. batch_size dividing the rollout), before any training
        get_preset(args.preset, checkpoint_every=args.checkpoint_every, **overrides)
    except ValueError as err:
        parser.error(f"--set {' '.join(args.set)}: {err}")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out) if args.out else Path(tmp)
        results = [
            run_seed(
                s, args.preset, 60 * args.budget_minutes, args.checkpoint_every, out, overrides
            )
            for s in range(args.seeds)
        ]
    print(
        f"\npreset {args.preset} {overrides or ''}, {args.seeds} seed(s), "
        f"budget {args.budget_minutes} min of training per seed"
    )
    print(
        f"{'seed':>4} {'to 0.3 m/s':>12} {'to 0.488 m/s':>13} {'steps to 0.488':>15} {'samples/s':>10}  split sim / inference / update"
    )
    for r in results:
        s = r["split_s"]
        total = sum(s.values())

        def fmt(v):
            return f"{v:.0f} s" if v is not None else "not reached"

        print(f"{r['seed']:>4} {fmt(r['time_to_0_3_s']):>12} {fmt(r['time_to_0_488_s']):>13} "
              f"{r['steps_to_0_488'] or '-':>15} {r['samples_per_s']:>10,.0f}  "
              f"{100 * s['simulation'] / total:.0f} % / {100 * s['policy_inference'] / total:.0f} % / {100 * s['ppo_update'] / total:.0f} %")  # fmt: skip
    t488 = [r["time_to_0_488_s"] for r in results]
    if args.seeds > 1:
        reached = [v for v in t488 if v is not None]
        spread = f"{min(reached):.0f}-{max(reached):.0f} s" if reached else "-"
        print(
            f"median time to 0.488 m/s: {_median(t488)} s (reached by {len(reached)}/{len(t488)} seeds, range {spread})"
        )
    print(json.dumps({
        "time_to_0_3_s": _median([r["time_to_0_3_s"] for r in results]),
        "time_to_0_488_s": _median(t488) if all(v is not None for v in t488) else None,
        "steps_to_0_488": _median([r["steps_to_0_488"] for r in results]) if all(v is not None for v in t488) else None,
        "samples_per_s": _median([r["samples_per_s"] for r in results]),
        "seeds": [{k: v for k, v in r.items() if k != "history"} for r in results],
    }))  # fmt: skip


if __name__ == "__main__":
    main()
