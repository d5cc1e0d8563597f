"""Evaluate the shipped policies and the reference gait on every terrain and under pushes.

The paper's robustness experiments ("Performance and robustness in different environments",
Tables 4-9): plain, slope up and down (0.1 rad), the series of slopes, uneven ground, and pushes
of up to 10 N fore-aft and 6 N sideways for 8 steps every 200. Each policy runs 1440 control steps
per seed (deterministic actions; the seed sets the random start phase and the push draws).

    python bench/evaluate_policies.py                  # all shipped policies, seeds 10-14
    python bench/evaluate_policies.py --policies fast-plain --seeds 10 --first-seed 100

Prints a markdown table (mean over seeds; falls counted) and, last, one JSON line with every row.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from lorm.evaluation.engine import evaluate_engine
from lorm.evaluation.metrics import aggregate, compute_metrics
from lorm.evaluation.runner import run_episode
from lorm.experiments.jobs import condition_config
from lorm.experiments.registry import ROBUSTNESS_CONDITIONS
from lorm.policies import shipped_policies

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_args import at_least, policy_option  # noqa: E402

CONDITIONS = {c.label: c for c in ROBUSTNESS_CONDITIONS}


def _row(name: str, condition: str, metrics: list[dict]) -> dict:
    agg = aggregate(metrics)

    def mean(key):
        entry = agg.get(key)
        return None if not entry or entry.get("mean") is None else entry["mean"]

    return {
        "policy": name, "condition": condition, "episodes": len(metrics),
        "falls": sum(bool(m["fell"]) for m in metrics),
        "mean_speed_mps": mean("mean_speed_mps"), "relative_deviation": mean("relative_deviation"),
        "max_heading_deviation_deg": mean("max_heading_deviation_deg"),
        "tracking_accuracy": mean("tracking_accuracy"),
    }  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--policies", nargs="*", help="shipped names or paths (default: all shipped)"
    )
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--first-seed", type=int, default=10)
    parser.add_argument("--steps", type=int, default=1440)
    parser.add_argument("--conditions", nargs="*", choices=list(CONDITIONS), help="default: all")
    args = parser.parse_args(argv)
    at_least(parser, args, seeds=1, first_seed=0, steps=1)
    policies = [
        policy_option(parser, "--policies", name) for name in args.policies or shipped_policies()
    ]
    conditions = args.conditions or list(CONDITIONS)
    rows = []
    for condition in conditions:
        env = CONDITIONS[condition].env
        if not env["pushes"].enabled:  # the open-loop engine is deterministic and takes no pushes
            rows.append(
                _row(
                    "reference",
                    condition,
                    [compute_metrics(evaluate_engine(env["terrain"], steps=args.steps))],
                )
            )
    for policy in policies:
        for condition in conditions:
            cfg = condition_config(policy.env_config, CONDITIONS[condition])
            metrics = [
                compute_metrics(
                    run_episode(policy, cfg, steps=args.steps, seed=s, label=policy.name)[0]
                )
                for s in range(args.first_seed, args.first_seed + args.seeds)
            ]
            rows.append(_row(policy.name, condition, metrics))

    def f(v, fmt):
        return "-" if v is None else format(v, fmt)

    print(
        "| policy | condition | episodes | falls | mean speed (m/s) | relative deviation (%) | max heading dev. (deg) | tracking accuracy (%) |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        acc = None if r["tracking_accuracy"] is None else 100 * r["tracking_accuracy"]
        dev = None if r["relative_deviation"] is None else 100 * r["relative_deviation"]
        print(f"| {r['policy']} | {r['condition']} | {r['episodes']} | {r['falls']} | {f(r['mean_speed_mps'], '.3f')} "
              f"| {f(dev, '.1f')} | {f(r['max_heading_deviation_deg'], '.1f')} | {f(acc, '.1f')} |")  # fmt: skip
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
