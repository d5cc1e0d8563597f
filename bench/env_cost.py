"""What the shipped `walk`'s randomization and grounds cost the batched env, term by term.

The shipped `walk` trains on `examples/walk.toml`'s env (task command, every randomization term at
full strength, pushes, five grounds mixed). Its training runs at about two thirds of the samples/s
of the paper's tasks on plain ground (docs/RESULTS.md "Run v22"); this bench says where it goes. Each
case is ``lorm.vec.LormVecEnv(config, num_envs=N, nthread=T)`` on that config with one thing
changed:

    as trained          the config as it is
    no latency          randomization.latency_max = 0 (one physics call per control step
                        instead of one per distinct latency)
    no pushes           pushes off
    only GROUND         every episode on that one of the config's grounds
    paper's setting     plain ground, no randomization, no pushes

The robots are driven by the shipped `walk` (deterministic, its own normalisation), so they walk
and fall as a trained policy does; only ``step`` is timed (physics, observation, reward,
termination, auto-reset), not the policy. Cases are interleaved over --rounds rounds (these
machines' cores drift by 20-30 % within a minute); each number is the median over rounds of
control steps/s. Resets are counted per 1,000 control steps.

    PYTHONPATH=src python bench/env_cost.py [--num-envs 32] [--threads 2] [--seconds 96]

The last line printed is one JSON object: per case, control_steps_per_s, its ratio to the
"as trained" case (median of per-round ratios) and resets_per_1000_steps; plus the settings.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from lorm.cli import read_config_file
from lorm.envs.config import LormConfig, PushConfig, RandomizationConfig, config_from_dict
from lorm.envs.core import observation_size
from lorm.vec import LormVecEnv

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_args import check_timing_args, policy_option  # noqa: E402
from env_throughput import machine_line  # noqa: E402

CONFIG = Path(__file__).resolve().parents[1] / "examples" / "walk.toml"


def cases(config: LormConfig) -> dict[str, LormConfig]:
    """The config as trained, and each variant of it (see the module's docstring)."""
    rnd = config.randomization
    out = {
        "as trained": config,
        "no latency": dataclasses.replace(
            config, randomization=dataclasses.replace(rnd, latency_max=0.0)
        ),
        "no pushes": dataclasses.replace(config, pushes=PushConfig()),
    }
    for terrain in rnd.terrains:
        only = dataclasses.replace(rnd, terrains=(terrain,), terrain_weights=())
        out[f"only {terrain.name}"] = dataclasses.replace(config, randomization=only)
    out["paper's setting"] = dataclasses.replace(
        config, randomization=RandomizationConfig(), pushes=PushConfig()
    )
    return out


class Case:
    """One env driven by the policy; :meth:`run` steps it for a while and times ``step`` only."""

    def __init__(self, config: LormConfig, policy, num_envs: int, nthread: int, seed: int):
        self.env = LormVecEnv(config, num_envs=num_envs, nthread=nthread)
        self.env.seed(seed)
        self.obs = self.env.reset()
        self.policy = policy
        self.steps = self.resets = 0

    def run(self, seconds: float) -> float:
        """Control steps per second of ``env.step`` over about ``seconds`` of stepping."""
        stepped, busy = 0, 0.0
        while busy < seconds:
            actions = self.policy(self.obs)
            start = time.perf_counter()
            self.obs, _, done, _ = self.env.step(actions)
            busy += time.perf_counter() - start
            stepped += self.env.num_envs
            self.resets += int(done.sum())
        self.steps += stepped
        return stepped / busy


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--num-envs", type=int, default=32, help="simulations (default 32)")
    parser.add_argument("--threads", type=int, default=2, help="MuJoCo threads (default 2)")
    parser.add_argument("--seconds", type=float, default=96.0, help="timed seconds in all")
    parser.add_argument("--rounds", type=int, default=8, help="interleaved rounds (default 8)")
    parser.add_argument("--policy", default="walk", help="policy driving the robots (default walk)")
    args = parser.parse_args(argv)
    check_timing_args(parser, args, ("num_envs", "threads", "rounds"))

    config = config_from_dict(read_config_file(CONFIG)["env"])
    policy = policy_option(parser, "--policy", args.policy)
    size = observation_size(config)
    if policy.env_config.task != config.task or observation_size(policy.env_config) != size:
        parser.error(f"--policy {args.policy!r}: needs a policy of task {config.task!r} with "
                     f"{size} observations (the env of {CONFIG.name}); e.g. walk")  # fmt: skip
    # As in training's rollouts: one torch thread, else its idle threads spin beside the physics.
    torch.set_num_threads(1)
    runs = {
        name: Case(cfg, policy, args.num_envs, args.threads, seed=i)
        for i, (name, cfg) in enumerate(cases(config).items())
    }
    for case in runs.values():  # warm up: past the first resets and the caches
        case.run(0.2)
        case.steps = case.resets = 0
    slot = args.seconds / len(runs) / args.rounds
    sps: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(args.rounds):
        for name, case in runs.items():
            sps[name].append(case.run(slot))

    base = np.array(sps["as trained"])
    result = {
        name: {
            "control_steps_per_s": round(float(np.median(v)), 1),
            "ratio": round(float(np.median(np.array(v) / base)), 3),
            "resets_per_1000_steps": round(1000 * runs[name].resets / runs[name].steps, 1),
        }
        for name, v in sps.items()
    }
    print(machine_line())
    print(f"{CONFIG.name}'s env, {args.num_envs} simulations, {args.threads} threads, driven by "
          f"{args.policy}; {args.rounds} interleaved rounds of {slot:.2f} s per case\n")  # fmt: skip
    print(
        f"| {'case':20s} | {'control steps/s':>15s} | {'/ as trained':>12s} | {'resets / 1k':>11s} |"
    )
    print(f"|{'-' * 22}|{'-' * 16}:|{'-' * 13}:|{'-' * 12}:|")
    for name, r in result.items():
        print(f"| {name:20s} | {r['control_steps_per_s']:15,.0f} | {r['ratio']:12.2f} | "
              f"{r['resets_per_1000_steps']:11.1f} |")  # fmt: skip
    print("note: other processes on this machine compete for the cores; the numbers are then lower "
          "bounds")  # fmt: skip
    print(json.dumps({
        "cases": result, "num_envs": args.num_envs, "threads": args.threads,
        "policy": args.policy, "config": f"examples/{CONFIG.name}",
    }))  # fmt: skip


if __name__ == "__main__":
    main()
