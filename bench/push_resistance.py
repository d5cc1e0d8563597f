"""The largest push each policy withstands, per direction (paper Table 9, "Max force in x/y-axis").

For each policy and each direction (+x forward, -x backward, +y left, -y right), pushes of a fixed
force act on the torso for --duration (8) control steps every 200 (the first at step 100: seven
pushes in the 1440-step episode), on plain ground, deterministic actions. Forces rise in steps of --step N from
--step up to --max-x (fore-aft) or --max-y (sideways); a force counts as withstood when no episode
of the --seeds start phases falls, and the search along a direction stops at the first force that
is not withstood (with --every-force it tries every force; the largest withstood is still the one
below the first fall, and each row lists the falls at every force tried: a direction need not be
monotone).

    python bench/push_resistance.py                               # every shipped policy
    python bench/push_resistance.py --policies track-slopes --seeds 3
    python bench/push_resistance.py --policies walk --seeds 6 --every-force

Prints a markdown table (largest force withstood per direction, and the speed under it) and, last,
one JSON line with every row.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from lorm.envs.config import PushConfig
from lorm.evaluation.metrics import compute_metrics
from lorm.evaluation.runner import evaluation_config, run_episodes
from lorm.policies import shipped_policies
from lorm.terrain import TerrainConfig

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_args import at_least, policy_option, positive  # noqa: E402

DIRECTIONS = {"+x (forward)": (1.0, 0.0), "-x (backward)": (-1.0, 0.0),
              "+y (left)": (0.0, 1.0), "-y (right)": (0.0, -1.0)}  # fmt: skip


def withstands(
    policy, force: tuple[float, float], seeds: list[int], steps: int, duration: int = 8
) -> dict:
    pushes = PushConfig(force_x=force[0], force_y=force[1], random=False, duration=duration)
    cfg = evaluation_config(policy.env_config, terrain=TerrainConfig("plain"), pushes=pushes)
    metrics = [compute_metrics(r) for r, _ in run_episodes(policy, cfg, steps, seeds)]
    return {
        "falls": sum(bool(m["fell"]) for m in metrics),
        "mean_speed_mps": float(np.mean([m["mean_speed_mps"] for m in metrics])),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--policies", nargs="*", help="shipped names or paths (default: all)")
    parser.add_argument("--seeds", type=int, default=3, help="start phases (seeds 10, 11, ...)")
    parser.add_argument("--steps", type=int, default=1440)
    parser.add_argument("--step", type=float, default=2.0, help="force increment [N]")
    parser.add_argument("--max-x", type=float, default=10.0, help="largest fore-aft force [N]")
    parser.add_argument("--max-y", type=float, default=6.0, help="largest sideways force [N]")
    parser.add_argument(
        "--duration", type=int, default=8, help="control steps of 32 ms per push (default 8)"
    )
    parser.add_argument(
        "--every-force", action="store_true",
        help="try every force up to the largest, not only those up to the first fall",
    )  # fmt: skip
    args = parser.parse_args(argv)
    at_least(parser, args, seeds=1, steps=1, duration=1)
    positive(parser, args, "step", "max_x", "max_y")
    policies = [
        policy_option(parser, "--policies", name) for name in args.policies or shipped_policies()
    ]
    seeds = list(range(10, 10 + args.seeds))
    rows = []
    for policy in policies:
        row = {"policy": policy.name}
        for label, (ux, uy) in DIRECTIONS.items():
            limit = args.max_x if ux else args.max_y
            best, best_speed, fell, falls = 0.0, None, False, {}
            for force in np.arange(args.step, limit + 1e-9, args.step):
                force_xy = (ux * force, uy * force)
                result = withstands(policy, force_xy, seeds, args.steps, args.duration)
                falls[f"{force:g}"] = result["falls"]
                fell = fell or result["falls"] > 0
                if not fell:
                    best, best_speed = float(force), result["mean_speed_mps"]
                elif not args.every_force:
                    break
            row[label] = {"max_force_n": best, "mean_speed_mps": best_speed, "falls": falls}
        rows.append(row)

    print("| policy | " + " | ".join(DIRECTIONS) + " |")
    print("|---|" + "---:|" * len(DIRECTIONS))
    for row in rows:
        cells = []
        for label in DIRECTIONS:
            r = row[label]
            speed = "" if r["mean_speed_mps"] is None else f" ({r['mean_speed_mps']:.3f} m/s)"
            cells.append(f"{r['max_force_n']:g} N{speed}")
        print(f"| {row['policy']} | " + " | ".join(cells) + " |")
    print(
        f"\nlargest fixed force withstood ({len(seeds)} episodes of {args.steps} steps each, a push "
        f"of {args.duration} steps ({args.duration * 32} ms) every 200 steps from step 100, plain; "
        f"0 N: falls at {args.step:g} N already)"
    )
    if args.every_force:
        print("\nfalls of " + str(len(seeds)) + " at each force [N]:")
        for row in rows:
            for label in DIRECTIONS:
                cells = ", ".join(f"{f} N: {n}" for f, n in row[label]["falls"].items())
                print(f"  {row['policy']} {label}: {cells}")
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
