"""Control steps per second of raw physics, the batched env and the single Gymnasium env.

One control step is one 32 ms step of one simulation (8 physics substeps of 4 ms), so a batched
call over N simulations counts N control steps.

(a) raw physics: ``mujoco.batch.Batch(model, nsim=N, nthread=T).step(nstep=8)`` only, on the env's
    model (``lorm.robot.model.build_model()``, plain ground, Webots servos); every simulation holds
    the gait engine's standing pose on the ground (ctrl = that pose), so its contacts are those of
    a standing robot. No forward stage after the step (the env asks for mjSTAGE_POS).
(b) batched env: ``lorm.vec.LormVecEnv(LormConfig(), num_envs=N, nthread=T)`` stepping zero actions
    (the reference replayed, auto-reset at falls and time-outs): physics plus observations,
    rewards, terminations and SB3's per-env info dicts.
(c) single env: ``lorm.envs.LormEnv()`` stepping zero actions, reset when done.

(a) and (b) run with T = 1 and 2 threads, (c) with 1. Each is timed for --seconds after a warm-up
of --warmup seconds. The last line printed is one JSON object with raw_physics_sps,
batched_env_sps, single_env_sps (control steps per second) and ratio = batched / raw, the first two
and the ratio at 2 threads.

Usage:  PYTHONPATH=src python bench/env_throughput.py [--num-envs 32] [--seconds 5]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
import warnings
from collections.abc import Callable

import mujoco
import mujoco.batch
import numpy as np

from lorm.envs import LormEnv
from lorm.envs.config import LormConfig
from lorm.gait import WalkingEngine
from lorm.robot.model import build_model, pose_on_ground
from lorm.vec import LormVecEnv

SUBSTEPS = 8


def timed(step: Callable[[], None], per_call: int, seconds: float, warmup: float) -> float:
    """Control steps per second of ``step`` (each call = ``per_call`` control steps)."""
    end = time.perf_counter() + warmup
    while time.perf_counter() < end:
        step()
    calls = 0
    start = time.perf_counter()
    while True:
        step()
        calls += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return calls * per_call / elapsed


def raw_physics(num_envs: int, nthread: int, seconds: float, warmup: float) -> float:
    model, terrain = build_model()
    pose = WalkingEngine().standing_pose()
    batch = mujoco.batch.Batch(model, nsim=num_envs, nthread=nthread)
    batch.bind("qpos")[:] = pose_on_ground(model, terrain, pose)
    batch.bind("ctrl")[:] = pose
    batch.forward()

    def step() -> None:
        batch.step(nstep=SUBSTEPS)

    return timed(step, num_envs, seconds, warmup)


def batched_env(num_envs: int, nthread: int, seconds: float, warmup: float) -> float:
    env = LormVecEnv(LormConfig(), num_envs=num_envs, nthread=nthread)
    env.seed(0)
    env.reset()
    zeros = np.zeros((num_envs, env.action_space.shape[0]), dtype=np.float32)

    def step() -> None:
        env.step(zeros)

    sps = timed(step, num_envs, seconds, warmup)
    env.close()
    return sps


def single_env(seconds: float, warmup: float) -> float:
    env = LormEnv()
    env.reset(seed=0)
    zeros = np.zeros(env.action_space.shape, dtype=np.float32)

    def step() -> None:
        _, _, terminated, truncated, _ = env.step(zeros)
        if terminated or truncated:
            env.reset()

    sps = timed(step, 1, seconds, warmup)
    env.close()
    return sps


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--num-envs", type=int, default=32, help="N simulations (default 32)")
    parser.add_argument("--seconds", type=float, default=5.0, help="timed seconds per case")
    parser.add_argument("--warmup", type=float, default=0.5, help="warm-up seconds per case")
    args = parser.parse_args(argv)
    # SB3's VecEnv.__init__ looks for render_mode before LormVecEnv sets it; harmless here.
    warnings.filterwarnings("ignore", message="The `render_mode` attribute is not defined")
    n, sec, warm = args.num_envs, args.seconds, args.warmup

    rows: list[tuple[str, int, int, float]] = []
    raw, batched = {}, {}
    for t in (1, 2):
        raw[t] = raw_physics(n, t, sec, warm)
        rows.append(("(a) raw physics: Batch.step(nstep=8)", n, t, raw[t]))
    for t in (1, 2):
        batched[t] = batched_env(n, t, sec, warm)
        rows.append(("(b) batched env: LormVecEnv, zero actions", n, t, batched[t]))
    single = single_env(sec, warm)
    rows.append(("(c) single env: LormEnv, zero actions", 1, 1, single))

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"machine: {os.cpu_count()} CPUs, {cpu_model()}; load average (1 min) {load:.2f}")
    print(f"each case timed {sec:g} s after a {warm:g} s warm-up; 1 control step = 8 x 4 ms\n")
    print(f"| {'case':44s} | {'sims':>4s} | {'threads':>7s} | {'control steps/s':>15s} |")
    print(f"|{'-' * 46}|{'-' * 5}:|{'-' * 8}:|{'-' * 16}:|")
    for name, sims, threads, sps in rows:
        print(f"| {name:44s} | {sims:4d} | {threads:7d} | {sps:15,.0f} |")
    print(
        f"\nbatched env / raw physics: {batched[1] / raw[1]:.2f} at 1 thread, "
        f"{batched[2] / raw[2]:.2f} at 2 threads; 2-thread speed-up: raw "
        f"{raw[2] / raw[1]:.2f}x, batched env {batched[2] / batched[1]:.2f}x; "
        f"batched env (2 threads) / single env: {batched[2] / single:.1f}x"
    )
    print(
        "note: other processes on this machine (e.g. a training job) compete for the cores; "
        "the numbers are then lower bounds, and the 2-thread ones suffer most"
    )
    print(
        json.dumps(
            {
                "raw_physics_sps": round(raw[2], 1),
                "batched_env_sps": round(batched[2], 1),
                "single_env_sps": round(single, 1),
                "ratio": round(batched[2] / raw[2], 4),
            }
        )
    )


if __name__ == "__main__":
    main()
