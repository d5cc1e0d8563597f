"""The robot loop through the simulated bus: `lorm robot sim` in a subprocess, the runtime of
`lorm robot run` (lorm.hardware) on its pseudo-terminal, then its timing and, for a policy, its
walk against `lorm eval` of the same policy, command and seed.

Timing (the run phase's steps; issue 44 asks for a median period of 32 ± 1 ms and a 99th
percentile of the step's work below 16 ms):

| key | what |
|---|---|
| ``period_ms`` | median, p1, p99 and standard deviation (jitter) of the time between step starts |
| ``work_ms`` | median and p99 of a step's work: its bulk read, controller, sync write, log line |
| ``bus_ms`` | median and p99 of a step's bulk reads (retries included) |
| ``overruns`` | steps whose work ran past the next step's deadline |
| ``counters`` | the bus's: bulk reads, retries, timeouts, corrupt replies, sync writes |

Walk (``--policy`` with the robot observation): ``speed_bus`` is the simulated torso's forward
displacement (along its heading at the first run step) over the run phase's simulated duration,
from the simulation's own record of its path (``--lockstep``: the simulation steps 32 ms per goal
write, as the env does, so that the walk does not depend on this machine's load); ``speed_eval`` is ``mean_speed_mps`` of ``lorm eval POLICY
--command VX VY WZ --seed SEED`` over as many control steps. ``--policy stand`` holds the
reference's phase-0 pose: the loop's timing without a trained policy.

The loop's timing depends on the machine: this one also runs the simulation, whose physics and
replies compete with the runtime for the cores. The printed ``cpu`` and ``load_average`` say
what the numbers were measured on. The last line printed is one JSON object.

Usage:  python bench/robot_loop.py [--policy walk] [--command 0.3 0 0] [--seconds 30] [--seed 0]
        [--lockstep] [--sim-args "--corrupt 0.01"] [--reply-timeout-ms 3]
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_args import positive  # noqa: E402

STAND = "stand"


class StandController:
    """Holds the reference's phase-0 joint targets (``--policy stand``)."""

    observation = "robot"

    def __init__(self):
        from lorm.reference.motion import load_reference

        self.pose = load_reference().actions[0]

    def start_pose(self, command):
        return self.pose.copy()

    def reset(self):
        pass

    def step_raw(self, ticks, gyro_raw, accel_raw, command):
        return self.pose.copy()


def _percentiles(values, scale=1e3) -> dict:
    v = np.asarray([x for x in values if x is not None], dtype=np.float64) * scale
    if not len(v):
        return {}
    return {"median": round(float(np.median(v)), 3), "p1": round(float(np.percentile(v, 1)), 3),
            "p99": round(float(np.percentile(v, 99)), 3), "std": round(float(np.std(v)), 3),
            "n": int(len(v))}  # fmt: skip


def _bus_speed(state: dict, run_steps: list[dict]) -> float | None:
    """Forward speed [m/s] of the simulated torso over the run phase, along its start heading."""
    path = np.array(state["trajectory"], dtype=np.float64)
    if len(path) < 2 or not run_steps:
        return None
    t0, t1 = run_steps[0]["wall"], run_steps[-1]["wall"]
    inside = path[(path[:, 0] >= t0) & (path[:, 0] <= t1)]  # rows: wall, sim time, x, y, yaw
    if len(inside) < 2:
        return None
    yaw = inside[0, 4]
    d = inside[-1, 2:4] - inside[0, 2:4]
    forward = d[0] * np.cos(yaw) + d[1] * np.sin(yaw)
    return float(forward / (inside[-1, 1] - inside[0, 1]))


def eval_speed(policy: str, command, steps: int, seed: int) -> dict:
    """``lorm eval POLICY --command ... --seed SEED`` for ``steps`` steps, through the
    lorm.evaluation API: mean forward speed and termination."""
    import dataclasses

    from lorm.evaluation.metrics import compute_metrics
    from lorm.evaluation.runner import evaluation_config, run_episode
    from lorm.policies import load_policy
    from lorm.speed_loop import loop_from_metadata

    loaded = load_policy(policy)
    trained = loaded.env_config
    cfg = evaluation_config(
        trained, command=dataclasses.replace(trained.command, fixed=tuple(command), schedule=())
    )
    rollout, summary = run_episode(loaded, cfg, steps=steps, seed=seed, label=policy,
                                   speed_loop=loop_from_metadata(loaded.meta))  # fmt: skip
    metrics = compute_metrics(rollout)
    return {"speed_eval": metrics["mean_speed_mps"], "eval_termination": summary["termination"]}


def measure(policy: str = "walk", command=(0.3, 0.0, 0.0), seconds: float = 30.0, seed: int = 0,
            sim_args: tuple[str, ...] = (), compare: bool = True,
            reply_timeout_ms: float | None = None, lockstep: bool = False) -> dict:  # fmt: skip
    """One run through the simulated bus; the module's keys as a dict."""
    from lorm.hardware.cli import find_cm730, load_controller, open_port, policy_p_gain, run_robot
    from lorm.hardware.loop import RunOptions, constant_command
    from lorm.hardware.runlog import read_log
    from lorm.utils import cpu_model

    if policy == STAND:
        controller, p_gain = StandController(), None
    else:
        controller = load_controller(policy)
        p_gain = policy_p_gain(controller)
    # Overruns are counted here, not a stop: the bench measures the loop on a machine that may
    # be slower than the robot's.
    options = RunOptions(seconds=seconds, overrun_steps=10**9,
                         **({} if p_gain is None else {"p_gain": p_gain}))  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        state_path, log_path = Path(tmp) / "state.json", Path(tmp) / "run.jsonl"
        sim = subprocess.Popen(
            [sys.executable, "-m", "lorm.hardware.cli", "robot", "sim", "--state-out",
             str(state_path), *(("--lockstep",) if lockstep else ()), *sim_args], stdout=subprocess.PIPE, text=True, cwd=ROOT,
        )  # fmt: skip
        try:
            port = sim.stdout.readline().strip()
            bus = open_port(port, 1_000_000, reply_timeout_ms)
            find_cm730(bus)
            try:
                stop = run_robot(controller, bus, constant_command(command), options, log_path,
                                 {"policy": policy, "port": port})  # fmt: skip
            finally:
                bus.close()
        finally:
            sim.terminate()
            sim.wait(timeout=30)
        state = json.loads(state_path.read_text())
        log = read_log(log_path)
    run = [s for s in log["steps"] if s["mode"] == "run"]
    result = {
        "policy": policy, "command": list(command), "seconds": seconds, "seed": seed,
        "lockstep": lockstep, "stop": stop.code, "stop_message": stop.message,
        "run_steps": len(run),
        "reply_timeout_ms": bus.reply_timeout_s * 1e3,
        "period_ms": _percentiles([s["period_s"] for s in run[1:]]),
        "work_ms": _percentiles([s["work_s"] for s in run]),
        "bus_ms": _percentiles([s["bus_s"] for s in run]),
        "overruns": int(sum(s["overrun"] for s in run)),
        "bulk_reads_per_step": round(float(np.mean([s["bulk_reads"] for s in run])), 3)
        if run else None,
        "counters": log["stop"]["counters"], "sim_skipped_physics_steps": state["skipped_steps"],
        "fell": run != [] and state["fall_wall"] is not None
        and state["fall_wall"] <= run[-1]["wall"],  # not the collapse after torque off
        "speed_bus": _bus_speed(state, run),
        "cpu": cpu_model(), "load_average": [round(x, 2) for x in os.getloadavg()],
    }  # fmt: skip
    if compare and policy != STAND and run:  # a run stopped before its first step: no walk
        result.update(eval_speed(policy, command, len(run), seed))
        if result["speed_bus"] is not None and result["speed_eval"]:
            result["speed_ratio"] = round(result["speed_bus"] / result["speed_eval"], 4)
    return result


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policy", default="walk", help=f"a robot-observation policy, or {STAND!r}")
    p.add_argument("--command", nargs=3, type=float, default=[0.3, 0.0, 0.0],
                   metavar=("VX", "VY", "WZ"))  # fmt: skip
    p.add_argument("--seconds", type=float, default=30.0, help="of the run phase (default 30)")
    p.add_argument("--seed", type=int, default=0, help="of lorm eval (default 0)")
    p.add_argument("--sim-args", default="", help="options of lorm robot sim, quoted")
    p.add_argument("--no-eval", action="store_true", help="skip the lorm eval comparison")
    p.add_argument("--reply-timeout-ms", type=float, help="as lorm robot run's (default: its)")
    p.add_argument("--lockstep", action="store_true", help="the simulation steps per goal write")
    args = p.parse_args(argv)
    positive(p, args, "seconds")
    from lorm.hardware.cli import UsageError

    try:  # a policy is checked before the simulation starts
        result = measure(args.policy, tuple(args.command), args.seconds, args.seed,
                         tuple(shlex.split(args.sim_args)), compare=not args.no_eval,
                         reply_timeout_ms=args.reply_timeout_ms, lockstep=args.lockstep)  # fmt: skip
    except UsageError as exc:
        p.error(f"{exc} (--policy {STAND}: the loop without a policy)")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
