"""Evaluate the commanded policy ``walk`` on every condition of issue 10, on held-out seeds.

Conditions and pass rules: ``lorm.evaluation.walk_conditions.WALK_CONDITIONS`` (plain ground at
five speeds, turns, side steps, slopes, the slope series, uneven ground, pushes, a robot unlike the
model) and the commanded schedule of ``examples/walk-schedule.txt`` (its plot is written to
``--plot``). Each condition runs 1440 control steps per seed. The shipped ``walk`` checkpoint was
selected on seeds 100-102 (``lorm export --best ...``, the rule in its metadata): report on others.

    python bench/evaluate_walk.py                                 # walk, seeds 0 1 2
    python bench/evaluate_walk.py --policy runs/walk/checkpoints/000005000000 --seeds 0 1 2 3 4
    python bench/evaluate_walk.py --seeds 0 --every-phase         # 18 episodes, one per start
    python bench/evaluate_walk.py --no-speed-loop                 # the network alone
    python bench/evaluate_walk.py --speed-loop-set kp=1           # the loop, with k_p 1
    python bench/evaluate_walk.py --seeds 0 1 2 --conditions "pushes 10/6 N vx=0.3"   # one row

A deterministic policy's episode depends on its seed only through the reference phase it starts
at (and the pushes, where there are pushes): seeds 0 and 2 both start at phase 15, so they give the
same numbers (a warning says so). ``--every-phase`` runs each seed from each of the 18 phases of
the reference cycle (the seed still draws the pushes): every start a deterministic evaluation has.

Prints a markdown table and, last, one JSON object with every row.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

from lorm.envs.core import NUM_PHASES
from lorm.evaluation.runner import every_start
from lorm.evaluation.walk_conditions import (
    ROBOT_CONDITIONS,
    WALK_CONDITIONS,
    add_sensor_arguments,
    conditions_for,
    evaluate_conditions,
    evaluate_schedule,
    markdown_table,
    odometry_table,
    sensor_changes_from_args,
    walk_score,
    with_sensor_changes,
)
from lorm.speed_loop import add_arguments as add_speed_loop_arguments
from lorm.speed_loop import loop_from_args
from lorm.viz.plots import plot_command_tracking

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_args import at_least, policy_option  # noqa: E402

SCHEDULE = "schedule"  # --conditions' name for the commanded schedule (SCHEDULE_NAME)
CONDITION_NAMES = (*(c.name for c in WALK_CONDITIONS + ROBOT_CONDITIONS), SCHEDULE)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="walk")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--steps", type=int, default=1440)
    # No default path: a run on another policy must not overwrite the shipped walk's plot in docs/.
    ap.add_argument("--plot", default=None, help="schedule plot (PNG; default: none)")
    ap.add_argument("--every-phase", action="store_true",
                    help=f"run each seed from each of the {NUM_PHASES} reference phases")  # fmt: skip
    ap.add_argument("--conditions", nargs="+", metavar="NAME", choices=CONDITION_NAMES,
                    help="run only these rows (default: all); valid: "
                    + ", ".join(repr(n) for n in CONDITION_NAMES))  # fmt: skip
    add_sensor_arguments(ap)
    add_speed_loop_arguments(ap)
    args = ap.parse_args(argv)
    at_least(ap, args, seeds=0, steps=1)
    if args.plot and args.conditions and SCHEDULE not in args.conditions:
        ap.error(
            f"--plot {args.plot}: the plot is the schedule's; add {SCHEDULE!r} to --conditions"
        )
    policy = policy_option(ap, "--policy", args.policy, task="command")
    try:
        loop = loop_from_args(args, policy.speed_loop)
    except ValueError as exc:
        ap.error(str(exc))
    seeds, phases = tuple(args.seeds), None
    if args.every_phase:
        seeds, phases = every_start(args.seeds)
    start = time.perf_counter()

    logged: list[dict] = []

    def log(row):
        if not logged and not args.every_phase:  # the phases are known once the first row ran
            warn_repeated_starts(row["seeds"], row["start_phases"])
        logged.append(row)
        print(f"{row['condition']:24s} value {row['value']:.3f} falls {row['falls']} "
              f"{'ok' if row['passed'] else 'MISSED'}", file=sys.stderr)  # fmt: skip

    own = conditions_for(policy.env_config)
    chosen = args.conditions or (*(c.name for c in own), SCHEDULE)
    foreign = [n for n in chosen if n != SCHEDULE and n not in {c.name for c in own}]
    if foreign:
        ap.error(f"--conditions {foreign[0]!r}: a row of walks on robot observations; "
                 f"policy {policy.name} observes {policy.env_config.observation!r}")  # fmt: skip
    conditions = tuple(c for c in own if c.name in chosen)
    try:
        changes = sensor_changes_from_args(args, policy.env_config, policy.name)
    except ValueError as exc:
        ap.error(str(exc))
    conditions = with_sensor_changes(conditions, changes)
    results = evaluate_conditions(policy, seeds, args.steps, conditions, log=log,
                                  start_phases=phases, speed_loop=loop)  # fmt: skip
    schedule = None
    if SCHEDULE in chosen:
        schedule, episodes = evaluate_schedule(policy, seeds, args.steps, start_phases=phases,
                                               speed_loop=loop)  # fmt: skip
        if args.plot:
            plot_command_tracking(episodes[0][0], args.plot)
    if results:
        print(markdown_table(results))
        odometry = odometry_table(results)
        if odometry:  # a walk on robot observations: its leg odometry against the truth [m/s]
            print("\nleg odometry minus the true cycle-mean velocity [m/s]:\n" + odometry)
    if schedule is not None:
        print(f"\n{schedule['condition']}: falls {schedule['falls']}/{len(seeds)}; "
              f"plot {args.plot or 'not written (--plot FILE)'}")  # fmt: skip
    every_row = len(conditions) == len(own) and schedule is not None and not changes
    starts = phases or (schedule or results[0])["start_phases"]  # the drawn ones without phases
    print(json.dumps({
        "policy": policy.name, "seeds": list(seeds), "start_phases": list(starts),
        "every_phase": args.every_phase, "steps": args.steps, "sensor_changes": changes,
        "speed_loop": None if loop is None else dataclasses.asdict(loop),
        "passed": sum(r["passed"] for r in results), "rows": len(results),
        "score": walk_score(results, schedule) if every_row else None,
        "wall_s": round(time.perf_counter() - start, 1), "conditions": results,
        "schedule": schedule,
    }))  # fmt: skip


def warn_repeated_starts(seeds, phases) -> None:
    """Say which seeds start at the same phase (they run the same episode without pushes)."""
    by_phase: dict[int, list[int]] = {}
    for seed, phase in zip(seeds, phases, strict=True):
        by_phase.setdefault(phase, []).append(seed)
    for phase, same in sorted(by_phase.items()):
        if len(same) > 1:
            names = ", ".join(map(str, same[:-1])) + f" and {same[-1]}"
            print(f"warning: seeds {names} start at the same reference phase ({phase}): without "
                  f"pushes their episodes are the same (--every-phase runs each seed from all "
                  f"{NUM_PHASES})", file=sys.stderr)  # fmt: skip


if __name__ == "__main__":
    main()
