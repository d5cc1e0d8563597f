"""Which pushes topple a policy: its falls under the paper's random pushes, each put down to the
last push before it (direction and size), or its falls under fixed fore-aft pushes.

Every seed runs from every start phase of the reference cycle (18 episodes of --steps control
steps each), on plain ground, deterministic actions; a policy of task "command" (walk) is held
at --vx m/s. The paper's pushes (paper "External force", Table 9): one axis at a time, up to 10 N
fore-aft or 6 N sideways, 8 control steps (256 ms) every 200 from step 100, seven an episode,
drawn per seed, so a seed meets the same pushes from every start.

    python bench/push_falls.py --policy walk --seeds 0 1 2 3 4 5 6 7 8 9     # 180 episodes
    python bench/push_falls.py --policy walk --seeds 0 --fixed -10 -8 8 10    # 18 each, fixed

Prints one line per size bin (pushes met, falls after) or per fixed force (falls) and, last, one
JSON line with every count. Bins: fore-aft 0-6, 6-8, 8-10 N, forward or backward; sideways 0-3,
3-6 N, every one listed (a bin no episode met says "pushes 0", and a note on stderr names it).
A bin's "pushes" counts every push an episode met before it ended, once per start.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np

from lorm.evaluation.runner import evaluation_config, every_start, run_episodes
from lorm.evaluation.walk_conditions import PAPER_PUSHES
from lorm.robot.constants import NUM_PHASES
from lorm.viz.plots import push_windows

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_args import at_least, policy_option  # noqa: E402

FORE_AFT_EDGES = (6.0, 8.0, 10.0)  # [N] upper edges of the fore-aft bins (the paper's 10 N)
SIDEWAYS_EDGES = (3.0, 6.0)  # [N] and of the sideways bins (its 6 N)


def push_bin(force) -> str:
    """The bin of one push (its world-frame force, x forward): direction and size, e.g.
    "backward 6-8 N"; a size above the largest edge gets "above N"."""
    fx, fy = float(force[0]), float(force[1])
    if fx:
        direction, size, edges = ("forward" if fx > 0 else "backward"), abs(fx), FORE_AFT_EDGES
    else:
        direction, size, edges = "sideways", abs(fy), SIDEWAYS_EDGES
    low = 0.0
    for edge in edges:
        if size <= edge:
            return f"{direction} {low:g}-{edge:g} N"
        low = edge
    return f"{direction} above {low:g} N"


def all_bins() -> list[str]:
    """Every bin :func:`push_bin` gives to a push of the paper's sizes (each bin's largest push
    named by it), backward, forward, then sideways, each by size."""
    fore_aft = [push_bin((sign * edge, 0.0)) for sign in (-1, 1) for edge in FORE_AFT_EDGES]
    return fore_aft + [push_bin((0.0, edge)) for edge in SIDEWAYS_EDGES]


def push_starts(push_force: np.ndarray, end: int) -> list[int]:
    """The steps at which a push began, up to step ``end`` included (lorm.viz.push_windows)."""
    return [first for first, _ in push_windows(push_force[: end + 1])]


def _config(policy, pushes, vx: float):
    cfg = evaluation_config(policy.env_config, pushes=pushes)
    if cfg.task == "command":
        cfg = dataclasses.replace(cfg, command=dataclasses.replace(cfg.command, fixed=(vx, 0, 0)))
    return cfg


def _every_start(policy, cfg, seeds: list[int], steps: int):
    runs, phases = every_start(seeds)
    return run_episodes(policy, cfg, steps, runs, start_phases=phases)


def falls_by_last_push(policy, seeds: list[int], steps: int = 1440, vx: float = 0.3) -> dict:
    """The paper's random pushes from every start at ``seeds``: the falls, and per bin the pushes
    met and the falls that followed one as the last push before them."""
    out = _every_start(policy, _config(policy, PAPER_PUSHES, vx), seeds, steps)
    met, after = collections.Counter(), collections.Counter()
    falls = unexplained = 0
    for rollout, _ in out:
        fell = rollout.fall_step is not None
        end = rollout.fall_step if fell else len(rollout.push_force) - 1
        starts = push_starts(rollout.push_force, end)
        for start in starts:
            met[push_bin(rollout.push_force[start])] += 1
        if fell:
            falls += 1
            if len(starts):
                after[push_bin(rollout.push_force[starts[-1]])] += 1
            else:
                unexplained += 1
    # every bin, those no episode met included (a seed draws its pushes once for all 18 starts,
    # so ten seeds can miss a bin: seeds 100-109 draw no backward push above 8 N)
    paper = all_bins()
    names = paper + sorted(set(met) - set(paper))
    bins = {b: {"pushes": met[b], "falls_after": after[b]} for b in names}
    return {"episodes": len(out), "falls": falls, "falls_before_any_push": unexplained,
            "by_last_push": bins}  # fmt: skip


def falls_under_fixed(
    policy, forces: list[float], seeds: list[int], steps: int = 1440, vx: float = 0.3
) -> dict:
    """Falls from every start at ``seeds`` under the same fore-aft push of each force [N] (x
    forward), the paper's timing (8 steps every 200 from step 100)."""
    result = {}
    for force in forces:
        pushes = dataclasses.replace(PAPER_PUSHES, random=False, force_x=force, force_y=0.0)
        out = _every_start(policy, _config(policy, pushes, vx), seeds, steps)
        result[f"{force:g}"] = sum(rollout.fall_step is not None for rollout, _ in out)
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--policy", default="walk", help="a shipped name, a file or a run folder")
    parser.add_argument(
        "--seeds", type=int, nargs="+", default=list(range(10)),
        help="seeds, each from all 18 starts (default: the held-out 0-9; selection: 100-109)",
    )  # fmt: skip
    parser.add_argument("--steps", type=int, default=1440, help="control steps per episode")
    parser.add_argument("--vx", type=float, default=0.3, help="command of a walk [m/s]")
    parser.add_argument(
        "--fixed", type=float, nargs="+", metavar="N",
        help="fixed fore-aft forces [N] (negative: backward) instead of the paper's random pushes",
    )  # fmt: skip
    args = parser.parse_args(argv)
    at_least(parser, args, seeds=0, steps=1)
    if not (math.isfinite(args.vx) and 0.0 <= args.vx <= 1.0):
        parser.error(f"--vx must be in [0, 1] m/s; got {args.vx}")
    if args.fixed and not all(math.isfinite(f) and f != 0 and abs(f) <= 100 for f in args.fixed):
        parser.error(
            f"--fixed must be forces in [-100, 100] N, not 0; got {' '.join(map(str, args.fixed))}"
        )
    policy = policy_option(parser, "--policy", args.policy)
    episodes = NUM_PHASES * len(args.seeds)
    summary = {"policy": args.policy, "seeds": args.seeds, "steps": args.steps}
    if args.fixed:
        falls = falls_under_fixed(policy, args.fixed, args.seeds, args.steps, args.vx)
        for force, n in falls.items():
            print(f"fixed fore-aft {float(force):+g} N: falls {n} of {episodes}")
        summary.update(episodes=episodes, fixed_falls=falls)
    else:
        result = falls_by_last_push(policy, args.seeds, args.steps, args.vx)
        print(f"{args.policy}: falls {result['falls']} of {result['episodes']} under the paper's "
              "pushes, from every start")  # fmt: skip
        for name, row in result["by_last_push"].items():
            print(f"  {name:18s} pushes {row['pushes']:4d}  falls after {row['falls_after']:3d}")
        missed = [name for name, row in result["by_last_push"].items() if not row["pushes"]]
        if missed:
            print(f"note: no episode at these seeds met a push of {', '.join(missed)}; their "
                  "falls are not measured here", file=sys.stderr)  # fmt: skip
        summary.update(result)
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
