"""How well policies follow forward-speed commands: mean body speed per command, on plain ground.

Used to compare training designs of the commanded policy at equal sample budgets (docs/RESULTS.md,
"Commanded policy walk"), e.g. the engine-grid reference against the paper's one fixed cycle:

    lorm train --config examples/walk-base.toml --command-reference fixed --total-steps 1500000 \\
        --out runs/walk-fixed
    python bench/command_tracking.py runs/walk/checkpoints/000001500000 \\
        runs/walk-fixed/checkpoints/000001500000

Each policy runs every command of ``--commands`` (v_x values; v_y = ω_z = 0, plus one turning
command) for 1440 steps on ``--seeds`` (default: the selection seeds 100-102). Score: tracking
accuracy ``1 - |mean v_x - command| / command``, a fall counting 0. Prints a markdown table and,
last, one JSON object.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from lorm.evaluation.metrics import compute_metrics
from lorm.evaluation.runner import evaluation_config, run_episodes

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_args import at_least, policy_option, positive  # noqa: E402


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policies", nargs="+")
    ap.add_argument("--commands", type=float, nargs="+", default=[0.1, 0.2, 0.3, 0.4, 0.6])
    ap.add_argument("--seeds", type=int, nargs="+", default=[100, 101, 102])
    ap.add_argument("--steps", type=int, default=1440)
    args = ap.parse_args(argv)
    at_least(ap, args, seeds=0, steps=1)
    positive(ap, args, "commands")
    policies = {name: policy_option(ap, "policies", name, task="command") for name in args.policies}
    commands = [(v, 0.0, 0.0) for v in args.commands] + [(0.2, 0.0, 0.3)]
    rows = []
    for name, policy in policies.items():
        for c in commands:
            cmd = dataclasses.replace(policy.env_config.command, fixed=c, schedule=())
            cfg = evaluation_config(policy.env_config, command=cmd)
            ms = [compute_metrics(r) for r, _ in run_episodes(policy, cfg, args.steps, args.seeds)]
            acc = [0.0 if m["fell"] else m["tracking_accuracy"] for m in ms]
            rows.append({
                "policy": name, "command": list(c), "accuracy": float(np.mean(acc)),
                "mean_body_vx_mps": float(np.mean([m["mean_body_vx_mps"] for m in ms])),
                "mean_yaw_rate_radps": float(np.mean([m["mean_yaw_rate_radps"] for m in ms])),
                "falls": int(sum(m["fell"] for m in ms)),
            })  # fmt: skip
    print(
        "| policy | command (v_x, v_y, ω_z) | mean v_x (m/s) | mean ω_z (rad/s) | accuracy | falls |"
    )
    print("|---|---|---:|---:|---:|---:|")
    for r in rows:
        c = ", ".join(f"{v:g}" for v in r["command"])
        print(f"| {r['policy']} | ({c}) | {r['mean_body_vx_mps']:.3f} | "
              f"{r['mean_yaw_rate_radps']:+.3f} | {r['accuracy']:.1%} | {r['falls']} |")  # fmt: skip
    means = {
        p: float(np.mean([r["accuracy"] for r in rows if r["policy"] == p])) for p in args.policies
    }
    print(json.dumps({"seeds": args.seeds, "mean_accuracy": means, "rows": rows}))


if __name__ == "__main__":
    main()
