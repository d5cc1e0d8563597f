"""Why does a fast walk drift sideways? The paper's fast walk deviates 1.4 % over 1440 steps (Fig. 13).

Measures, per evaluation episode of a policy (default the shipped ``fast-plain``) and for the
walking engine open loop (the reference gait), the parts of the sideways deviation:

=========================  =======================================================================
column                     meaning
=========================  =======================================================================
relative_deviation         ``|y_end| / x_end`` in the start frame (``lorm.evaluation.metrics``)
heading_part               ``|Σ_k Δx_k sin ψ_k| / x_end``: the drift the heading ψ alone explains
                           (ψ = yaw − start yaw; Δx the forward progress of step k)
crab_part                  ``|Σ_k (Δy_k cos ψ_k - Δx_k sin ψ_k)| / x_end``: sideways steps in the
                           robot's own frame
mean_heading_deg           mean ψ after the first gait cycle (18 steps), deg
max_heading_deg            max |ψ|, deg; Eq. 22's penalty starts at ``heading_penalty_deg``
from_cycle_2               the relative deviation measured from the frame at the end of the first
                           gait cycle instead of step 0 (the "evaluation start" hypothesis)
=========================  =======================================================================

    PYTHONPATH=src python bench/straightness.py                          # fast-plain, seeds 0-19
    PYTHONPATH=src python bench/straightness.py --policy runs/x/policy.zip --seeds 0 1 2 3

Prints one row per episode and, last, one JSON object (means, standard deviations, per seed).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from lorm.evaluation.engine import evaluate_engine
from lorm.evaluation.metrics import (
    compute_metrics,
    heading_deviation_rad,
    start_frame_positions,
)
from lorm.evaluation.runner import evaluation_config, run_episodes
from lorm.robot.constants import NUM_PHASES

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_args import at_least, policy_option  # noqa: E402


def decompose(rollout) -> dict:
    """The columns of the module table for one rollout."""
    m = compute_metrics(rollout)
    psi = heading_deviation_rad(rollout)
    dx, dy = np.diff(start_frame_positions(rollout), axis=0).T  # per step, start frame
    forward = float(dx.sum())
    heading_y = float(np.sum(dx * np.sin(psi[1:])))
    crab_y = float(np.sum(dy * np.cos(psi[1:]) - dx * np.sin(psi[1:])))
    k0 = min(NUM_PHASES, rollout.steps)
    yaw1 = float(rollout.euler[k0, 2])
    c1, s1 = math.cos(yaw1), math.sin(yaw1)
    p = rollout.base_pos[k0:, :2] - rollout.base_pos[k0, :2]
    x1, y1 = c1 * p[-1, 0] + s1 * p[-1, 1], -s1 * p[-1, 0] + c1 * p[-1, 1]
    return {
        "fell": bool(m["fell"]),
        "mean_speed_mps": m["mean_speed_mps"],
        "relative_deviation": m["relative_deviation"],
        "heading_part": abs(heading_y) / forward,
        "crab_part": abs(crab_y) / forward,
        "signed_heading_y_m": heading_y,
        "signed_crab_y_m": crab_y,
        "mean_heading_deg": float(np.degrees(psi[k0:].mean())),
        "max_heading_deg": m["max_heading_deviation_deg"],
        "from_cycle_2": abs(y1) / x1 if x1 > 0 else None,
    }


def summary(rows: list[dict]) -> dict:
    out = {}
    for key in rows[0]:
        values = [r[key] for r in rows if isinstance(r[key], float)]
        if values:
            out[key] = {
                "mean": float(np.mean(values)),
                "std": float(np.std(values, ddof=1)) if len(values) > 1 else 0.0,
                "min": min(values),
                "max": max(values),
            }
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="fast-plain")
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(20)))
    ap.add_argument("--steps", type=int, default=1440)
    args = ap.parse_args(argv)
    at_least(ap, args, seeds=0, steps=1)
    policy = policy_option(ap, "--policy", args.policy)
    t0 = time.perf_counter()
    cfg = evaluation_config(policy.env_config)
    episodes = run_episodes(policy, cfg, args.steps, args.seeds, label=args.policy)
    rows = [decompose(rollout) for rollout, _ in episodes]
    engine = decompose(evaluate_engine(steps=args.steps))
    cols = ("relative_deviation", "heading_part", "crab_part", "mean_heading_deg",
            "max_heading_deg", "from_cycle_2")  # fmt: skip
    print("| episode | " + " | ".join(cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    for name, row in [
        *((f"seed {s}", r) for s, r in zip(args.seeds, rows, strict=True)),
        ("engine", engine),
    ]:
        cells = [f"{row[c]:.4f}" if isinstance(row[c], float) else str(row[c]) for c in cols]
        print(f"| {name} | " + " | ".join(cells) + " |")
    print(json.dumps({
        "policy": args.policy, "seeds": args.seeds, "steps": args.steps,
        "heading_penalty_deg": policy.env_config.heading_penalty_deg,
        "summary": summary(rows), "episodes": rows, "engine": engine,
        "wall_s": round(time.perf_counter() - t0, 1),
    }))  # fmt: skip


if __name__ == "__main__":
    main()
