"""Evaluate the commanded policy ``walk`` on every condition of issue 10, on held-out seeds.

Conditions and pass rules: ``lorm.evaluation.walk_conditions.WALK_CONDITIONS`` (plain ground at
five speeds, turns, side steps, slopes, the slope series, uneven ground, pushes, a robot unlike the
model) and the commanded schedule of ``examples/walk-schedule.txt`` (its plot is written to
``--plot``). Each condition runs 1440 control steps per seed. The shipped ``walk`` checkpoint was
selected on seeds 100-102 (``lorm export --best ...``, the rule in its metadata): report on others.

    python bench/evaluate_walk.py                                 # walk, seeds 0 1 2
    python bench/evaluate_walk.py --policy runs/walk/checkpoints/000005000000 --seeds 0 1 2 3 4

Prints a markdown table and, last, one JSON object with every row.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from lorm.evaluation.walk_conditions import (
    evaluate_conditions,
    evaluate_schedule,
    markdown_table,
    walk_score,
)
from lorm.policies import load_policy
from lorm.viz.plots import plot_command_tracking


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="walk")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--steps", type=int, default=1440)
    # No default path: a run on another policy must not overwrite the shipped walk's plot in docs/.
    ap.add_argument("--plot", default=None, help="schedule plot (PNG; default: none)")
    args = ap.parse_args()

    policy = load_policy(args.policy)
    start = time.perf_counter()
    results = evaluate_conditions(
        policy, tuple(args.seeds), args.steps,
        log=lambda r: print(f"{r['condition']:24s} value {r['value']:.3f} falls {r['falls']} "
                            f"{'ok' if r['passed'] else 'MISSED'}", file=sys.stderr),
    )  # fmt: skip
    schedule, episodes = evaluate_schedule(policy, tuple(args.seeds), args.steps)
    if args.plot:
        plot_command_tracking(episodes[0][0], args.plot)
    print(markdown_table(results))
    print(f"\n{schedule['condition']}: falls {schedule['falls']}/{len(args.seeds)}; "
          f"plot {args.plot or 'not written (--plot FILE)'}")  # fmt: skip
    print(json.dumps({
        "policy": policy.name, "seeds": args.seeds, "steps": args.steps,
        "passed": sum(r["passed"] for r in results), "rows": len(results),
        "score": walk_score(results, schedule),
        "wall_s": round(time.perf_counter() - start, 1), "conditions": results,
        "schedule": schedule,
    }))  # fmt: skip


if __name__ == "__main__":
    main()
