"""lorm's batched env against its closest external peer, EnvPool's ``Op3Joystick-v1``, per physics step.

EnvPool (https://github.com/sail-sg/envpool) steps MuJoCo Playground's OP3 joystick task, a 20-joint
ROBOTIS OP3 humanoid, in C++ on its own thread pool. Both are stepped here in one process, with the
same number of simulations and threads, in interleaved rounds (the speed of these machines' cores
drifts within a minute, so each case is timed for --seconds / --rounds seconds per round, in turn,
and its number is the median over rounds).

    (b) lorm: ``lorm.vec.LormVecEnv(LormConfig(), num_envs=N, nthread=T)`` stepping zero actions
        (the reference gait replayed from RSI starts, auto-reset at falls and time-outs), as in
        ``bench/env_throughput.py``; one control step = 8 physics steps of 4 ms.
    (p) EnvPool: ``envpool.make("Op3Joystick-v1", env_type="gymnasium", num_envs=N,
        num_threads=T)`` in synchronous mode (batch_size = N), stepping
        - zero actions: the default pose held, the robots stand;
        - random actions: uniform in [-1, 1] (x its 0.3 rad action scale), the robots stagger, fall
          and are reset by EnvPool's early termination;
        one control step = 20 ms / 4 ms = 5 physics steps (read from the env's config).

Both sides do their whole step (physics, observation, reward, termination, auto-reset); numbers are
physics steps per second = control steps/s x substeps, and the ratios lorm / peer are medians over
rounds of the per-round ratios. EnvPool is not a dependency of lorm: install it beside it with
``pip install -e '.[peer]'`` (envpool 1.2.5 and its MuJoCo assets; it brings its own MuJoCo).

Usage:  PYTHONPATH=src python bench/peer_envpool.py [--num-envs 32] [--threads 2] [--seconds 24]

The last line printed is one JSON object: lorm_physics_sps, peer_zero_physics_sps,
peer_random_physics_sps, ratio_vs_zero, ratio_vs_random, ratio (the smaller of the two), and the
settings.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_args import check_timing_args  # noqa: E402
from env_throughput import SUBSTEPS, BatchedEnv, machine_line, timed  # noqa: E402

PEER_ID = "Op3Joystick-v1"


class PeerEnv:
    """EnvPool's OP3 joystick env; ``step`` advances every simulation one control step."""

    def __init__(self, num_envs: int, nthread: int, actions: str, seed: int = 0):
        try:
            import envpool
        except ImportError:
            sys.exit(
                "bench/peer_envpool.py needs EnvPool beside lorm: pip install -e '.[peer]' "
                "(envpool 1.2.5)"
            )
        self.env = envpool.make(
            PEER_ID, env_type="gymnasium", num_envs=num_envs, num_threads=nthread, seed=seed
        )
        cfg = self.env.spec.config
        self.substeps = round(cfg.ctrl_dt / cfg.sim_dt)
        self.ctrl_dt, self.sim_dt = cfg.ctrl_dt, cfg.sim_dt
        self.version = envpool.__version__
        self.env.reset()
        shape = (num_envs, self.env.action_space.shape[0])
        self.rng = np.random.default_rng(seed)
        self.random = actions == "random"
        self.zeros = np.zeros(shape)
        self.shape = shape
        self.resets = 0

    def step(self) -> None:
        act = self.rng.uniform(-1.0, 1.0, self.shape) if self.random else self.zeros
        _, _, terminated, truncated, _ = self.env.step(act)
        self.resets += int(np.count_nonzero(terminated | truncated))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--num-envs", type=int, default=32, help="simulations per side (default 32)"
    )
    parser.add_argument("--threads", type=int, default=2, help="threads per side (default 2)")
    parser.add_argument(
        "--seconds", type=float, default=24.0, help="timed seconds, all cases together (default 24)"
    )
    parser.add_argument("--rounds", type=int, default=8, help="interleaved rounds (default 8)")
    args = parser.parse_args(argv)
    check_timing_args(parser, args, ("num_envs", "threads", "rounds"))
    warnings.filterwarnings("ignore", message="The `render_mode` attribute is not defined")
    n, t, rounds = args.num_envs, args.threads, args.rounds
    slot = args.seconds / 3 / rounds

    lorm_env = BatchedEnv(n, t, cycle=500)
    peers = {kind: PeerEnv(n, t, kind) for kind in ("zero", "random")}
    sub = peers["zero"].substeps
    cases = {
        "lorm": (lorm_env.step, n * SUBSTEPS),
        "zero": (peers["zero"].step, n * sub),
        "random": (peers["random"].step, n * sub),
    }
    pps: dict[str, list[float]] = {key: [] for key in cases}
    for _ in range(rounds):
        for key, (step, per_call) in cases.items():
            pps[key].append(timed(step, per_call, slot))
    med = {key: float(np.median(v)) for key, v in pps.items()}
    ratio = {
        kind: float(np.median(np.array(pps["lorm"]) / np.array(pps[kind])))
        for kind in ("zero", "random")
    }

    print(machine_line())
    print(
        f"{n} simulations and {t} threads per side; {rounds} interleaved rounds of {slot:g} s per "
        f"case; EnvPool {peers['zero'].version} {PEER_ID}: control step {peers['zero'].ctrl_dt * 1e3:g}"
        f" ms = {sub} x {peers['zero'].sim_dt * 1e3:g} ms; lorm: 32 ms = {SUBSTEPS} x 4 ms\n"
    )
    names = {
        "lorm": "lorm LormVecEnv, zero actions (reference gait)",
        "zero": f"EnvPool {PEER_ID}, zero actions (standing)",
        "random": f"EnvPool {PEER_ID}, uniform random actions",
    }
    subs = {"lorm": SUBSTEPS, "zero": sub, "random": sub}
    print(
        f"| {'case':48s} | {'control steps/s':>15s} | {'physics steps/s':>15s} | {'lorm / case':>11s} |"
    )
    print(f"|{'-' * 50}|{'-' * 16}:|{'-' * 16}:|{'-' * 12}:|")
    for key in cases:
        r = "1.00" if key == "lorm" else f"{ratio[key]:.2f}x"
        print(
            f"| {names[key]:48s} | {med[key] / subs[key]:15,.0f} | {med[key]:15,.0f} | {r:>11s} |"
        )
    print(
        f"\nEnvPool resets during the timing: zero {peers['zero'].resets}, random {peers['random'].resets}"
    )
    print(
        "note: other processes on this machine compete for the cores; the numbers are then lower "
        "bounds"
    )
    print(
        json.dumps(
            {
                "lorm_physics_sps": round(med["lorm"], 1),
                "peer_zero_physics_sps": round(med["zero"], 1),
                "peer_random_physics_sps": round(med["random"], 1),
                "ratio_vs_zero": round(ratio["zero"], 3),
                "ratio_vs_random": round(ratio["random"], 3),
                "ratio": round(min(ratio.values()), 3),
                "num_envs": n,
                "threads": t,
                "peer": f"envpool {peers['zero'].version} {PEER_ID}",
            }
        )
    )


if __name__ == "__main__":
    main()
