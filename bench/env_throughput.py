"""Control steps per second of raw physics, the batched env and the single Gymnasium env.

One control step is one 32 ms step of one simulation (8 physics substeps of 4 ms), so a batched
call over N simulations counts N control steps.

(a) raw physics, replay: the simulations of (b), replayed on a plain
    ``mujoco.batch.Batch(model, nsim=N, nthread=T)``: before the timing, (b) is run for
    --record steps while every call it makes on its batch is recorded (controls and pushes before
    each step, the states written at each reset); the replay repeats exactly those calls and
    nothing else (``Batch.step(nstep=8)`` with no forward stage after it, ``Batch.reset`` and state
    writes at the resets). It reproduces (b)'s trajectories bit for bit (checked), so (a) and (b)
    do the same physics and differ only by the environment's own work.
(a') raw physics, standing: ``Batch.step(nstep=8)`` with every simulation holding the gait
    engine's standing pose on the ground (for comparison; not used in the ratio).
(b) batched env: ``lorm.vec.LormVecEnv(LormConfig(), num_envs=N, nthread=T)`` stepping zero
    actions (the reference replayed from RSI starts, auto-reset at falls and time-outs): physics
    plus observations, rewards, terminations, resets and SB3's per-env info dicts. Every --record
    steps it is seeded and reset again, so it runs the very simulations that (a) replays (the
    cost of a simulation step depends on the robots' contacts, so comparing different
    trajectories would mix that into the ratio).
(c) single env: ``lorm.envs.LormEnv()`` stepping zero actions, reset when done.

These machines are noisy (the speed of a core drifts by 20-30 % within a minute), so the cases
are interleaved: --rounds rounds, each timing every case for --seconds / --rounds seconds in turn.
Each case's number is its median over the rounds, and the ratio batched env / raw physics is the
median over the rounds of the ratio within a round, whose two timings are seconds apart.

(a), (a') and (b) run with T = 1 and 2 threads, (c) with 1. The last line printed is one JSON
object with raw_physics_sps, batched_env_sps, single_env_sps (control steps per second) and
ratio = batched / raw, the first two and the ratio at 2 threads, plus standing_physics_sps.

Usage:  PYTHONPATH=src python bench/env_throughput.py [--num-envs 32] [--seconds 8] [--rounds 8]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import mujoco
import mujoco.batch
import numpy as np

from lorm.envs import LormEnv
from lorm.envs.config import LormConfig
from lorm.gait import WalkingEngine
from lorm.robot.model import build_model, pose_on_ground
from lorm.utils import cpu_model
from lorm.vec import LormVecEnv

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_args import check_timing_args  # noqa: E402

SUBSTEPS = 8
NO_STAGE = mujoco.mjtStage.mjSTAGE_NONE


class RecordingBatch:
    """Stands in for a LormBatch's ``mujoco.batch.Batch`` and records the calls that change the
    simulations: each step's controls and applied forces, and the ids and states of each reset."""

    def __init__(self, sim):
        self.inner = sim.batch
        self.sim = sim
        self.groups: list[list[tuple]] = [[]]  # the calls up to and including each step
        self.after_step = sim.qpos.copy()  # the qpos the last step ended with

    def reset(self, ids=None, stage=NO_STAGE):
        self.inner.reset(ids, stage=stage)
        self.groups[-1].append(("reset", np.array(ids)))

    def forward(self, ids=None, stage=NO_STAGE):
        # LormBatch.reset writes qpos/qvel/ctrl/xfrc, then calls forward: record those writes.
        s = self.sim
        ids = np.array(ids)
        self.groups[-1].append(("state", ids, s.qpos[ids].copy(), s.qvel[ids].copy()))
        self.inner.forward(ids, stage=stage)

    def step(self, ids=None, nstep=1, stage=NO_STAGE):
        s = self.sim
        self.groups[-1].append(("step", s.ctrl.copy(), s.xfrc.copy(), nstep))
        self.inner.step(ids, nstep=nstep, stage=stage)
        self.after_step = s.qpos.copy()  # before the resets of the simulations that ended here
        self.groups.append([])

    def __getattr__(self, name):
        return getattr(self.inner, name)


def record_env(num_envs: int, steps: int) -> tuple[list[list[tuple]], np.ndarray, LormConfig]:
    """Run case (b) for ``steps`` steps; return its recorded calls and the qpos its last step
    ended with."""
    config = LormConfig()
    env = LormVecEnv(config, num_envs=num_envs, nthread=1)
    recorder = RecordingBatch(env.sim)
    env.sim.batch = recorder
    env.seed(0)
    env.reset()
    zeros = np.zeros((num_envs, env.action_space.shape[0]), dtype=np.float32)
    for _ in range(steps):
        env.step(zeros)
    # The replay ends with the last step; the resets that followed it belong to the next one.
    return recorder.groups[:-1], recorder.after_step, config


class Replay:
    """Case (a): the recorded calls of (b) on a plain batch; ``step`` runs the next control step."""

    def __init__(self, groups: list[list[tuple]], config: LormConfig, nthread: int):
        model, _ = build_model(config.terrain, config.servo, config.timestep)
        self.batch = mujoco.batch.Batch(model, nsim=groups[0][0][1].size, nthread=nthread)
        b = self.batch
        self.qpos, self.qvel = b.bind("qpos"), b.bind("qvel")
        self.ctrl, self.xfrc = b.bind("ctrl"), b.bind("xfrc_applied")
        self.groups = groups
        self.next = 0

    def step(self) -> None:
        for call in self.groups[self.next]:  # the first group resets every simulation
            if call[0] == "step":
                self.ctrl[:] = call[1]
                self.xfrc[:] = call[2]
                self.batch.step(nstep=call[3])
            elif call[0] == "reset":
                self.batch.reset(call[1], stage=NO_STAGE)
            else:
                self.qpos[call[1]] = call[2]
                self.qvel[call[1]] = call[3]
        self.next = (self.next + 1) % len(self.groups)

    def run_once(self) -> np.ndarray:
        """Replay every recorded step once from the start; returns the final qpos."""
        self.next = 0
        for _ in self.groups:
            self.step()
        return self.qpos.copy()


def standing_physics(num_envs: int, nthread: int) -> Callable[[], None]:
    model, terrain = build_model()
    pose = WalkingEngine().standing_pose()
    batch = mujoco.batch.Batch(model, nsim=num_envs, nthread=nthread)
    batch.bind("qpos")[:] = pose_on_ground(model, terrain, pose)
    batch.bind("ctrl")[:] = pose
    batch.forward()
    return lambda: batch.step(nstep=SUBSTEPS)


class BatchedEnv:
    """Case (b); every ``cycle`` steps it starts again from the same seeded reset, so that it runs
    exactly the simulations that (a) replays."""

    def __init__(self, num_envs: int, nthread: int, cycle: int):
        self.env = LormVecEnv(LormConfig(), num_envs=num_envs, nthread=nthread)
        self.zeros = np.zeros((num_envs, self.env.action_space.shape[0]), dtype=np.float32)
        self.cycle = cycle
        self.count = 0

    def step(self) -> None:
        if self.count % self.cycle == 0:
            self.env.seed(0)
            self.env.reset()
        self.env.step(self.zeros)
        self.count += 1


def single_env() -> Callable[[], None]:
    env = LormEnv()
    env.reset(seed=0)
    zeros = np.zeros(env.action_space.shape, dtype=np.float32)

    def step() -> None:
        _, _, terminated, truncated, _ = env.step(zeros)
        if terminated or truncated:
            env.reset()

    return step


def machine_line() -> str:
    """What the bench ran on: CPUs, processor and the 1-minute load average (printed first)."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return f"machine: {os.cpu_count()} CPUs, {cpu_model()}; load average (1 min) {load:.2f}"


def timed(step: Callable[[], None], per_call: int, seconds: float) -> float:
    """Control steps per second of ``step`` (each call = ``per_call`` control steps)."""
    step()  # warm caches after the other cases ran
    calls = 0
    start = time.perf_counter()
    while True:
        step()
        calls += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return calls * per_call / elapsed


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--num-envs", type=int, default=32, help="N simulations (default 32)")
    parser.add_argument("--seconds", type=float, default=8.0, help="timed seconds per case")
    parser.add_argument("--rounds", type=int, default=8, help="interleaved rounds (default 8)")
    parser.add_argument("--record", type=int, default=500, help="steps of (b) replayed in (a)")
    args = parser.parse_args(argv)
    check_timing_args(parser, args, ("num_envs", "rounds", "record"))
    # SB3's VecEnv.__init__ looks for render_mode before LormVecEnv sets it; harmless here.
    warnings.filterwarnings("ignore", message="The `render_mode` attribute is not defined")
    n, rounds = args.num_envs, args.rounds
    slot = args.seconds / rounds

    groups, final_qpos, config = record_env(n, args.record)
    replays = {t: Replay(groups, config, t) for t in (1, 2)}
    identical = all(np.array_equal(r.run_once(), final_qpos) for r in replays.values())
    resets = sum(call[0] == "reset" for g in groups for call in g) - 1
    cases: dict[tuple[str, int], tuple[Callable[[], None], int]] = {}
    for t in (1, 2):
        cases["replay", t] = (replays[t].step, n)
        cases["standing", t] = (standing_physics(n, t), n)
        cases["env", t] = (BatchedEnv(n, t, len(groups)).step, n)
    cases["single", 1] = (single_env(), 1)

    sps: dict[tuple[str, int], list[float]] = {key: [] for key in cases}
    for _ in range(rounds):
        for key, (step, per_call) in cases.items():
            sps[key].append(timed(step, per_call, slot))
    med = {key: float(np.median(v)) for key, v in sps.items()}
    ratio = {
        t: float(np.median(np.array(sps["env", t]) / np.array(sps["replay", t]))) for t in (1, 2)
    }

    names = {
        "replay": "(a) raw physics: replay of (b)'s batch calls",
        "standing": "(a') raw physics: standing pose",
        "env": "(b) batched env: LormVecEnv, zero actions",
        "single": "(c) single env: LormEnv, zero actions",
    }
    print(machine_line())
    print(
        f"{rounds} interleaved rounds of {slot:g} s per case; 1 control step = 8 x 4 ms; "
        f"(a) replays {len(groups)} recorded steps of (b) ({resets} resets), bit-identical: "
        f"{identical}\n"
    )
    print(f"| {'case':46s} | {'sims':>4s} | {'threads':>7s} | {'control steps/s':>15s} |")
    print(f"|{'-' * 48}|{'-' * 5}:|{'-' * 8}:|{'-' * 16}:|")
    for kind in ("replay", "standing", "env", "single"):
        for t in (1, 2):
            if (kind, t) in med:
                sims = 1 if kind == "single" else n
                print(f"| {names[kind]:46s} | {sims:4d} | {t:7d} | {med[kind, t]:15,.0f} |")
    print(
        f"\nbatched env / raw physics (median of per-round ratios): {ratio[1]:.2f} at 1 thread, "
        f"{ratio[2]:.2f} at 2 threads; against the standing pose: "
        f"{med['env', 2] / med['standing', 2]:.2f} at 2 threads; 2-thread speed-up: raw "
        f"{med['replay', 2] / med['replay', 1]:.2f}x, batched env "
        f"{med['env', 2] / med['env', 1]:.2f}x; batched env (2 threads) / single env: "
        f"{med['env', 2] / med['single', 1]:.1f}x"
    )
    if not identical:
        print("warning: the replay did not reproduce (b)'s trajectories; (a) is not comparable")
    print(
        "note: other processes on this machine (e.g. a training job) compete for the cores; "
        "the numbers are then lower bounds, and the 2-thread ones suffer most"
    )
    print(
        json.dumps(
            {
                "raw_physics_sps": round(med["replay", 2], 1),
                "batched_env_sps": round(med["env", 2], 1),
                "single_env_sps": round(med["single", 1], 1),
                "ratio": round(ratio[2], 4),
                "standing_physics_sps": round(med["standing", 2], 1),
            }
        )
    )


if __name__ == "__main__":
    main()
