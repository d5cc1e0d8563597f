"""Servo step responses of every servo model, and the physics timestep choice (docs/SERVOS.md).

Part 1, step responses. For each servo model of ``lorm.robot.servo.SERVO_MODELS`` the robot holds
the gait engine's standing pose for 1 s, then the target of one joint steps (LegLowerR, the right
knee, by +0.2 rad; ShoulderR by +0.5 rad) and the joint angle is recorded every physics step for
0.5 s. Two set-ups:

- ``air``: the torso is welded to the world 0.4 m up (the free joint removed), the feet hang free;
  the joint only moves its own limb against gravity.
- ``ground``: the robot stands on plain ground (free torso), as in the environment.

Measured: rise time (10-90 % of the final change), overshoot (% of the final change beyond the
final value), 2 % settling time (last time the angle is outside +-2 % of the final change around
the final value), steady-state error (target - final value; final value = mean of the last 0.1 s),
peak joint speed, and chatter (sign changes of the joint velocity, beyond a 1e-3 rad/s dead band,
after the settling time) and jitter (sign changes of the per-step velocity change beyond
0.05 rad/s over the whole record: a smooth response has a few, a step-to-step oscillation many).

Part 2, timestep. The reference gait engine walks open loop on plain ground for 1440 control steps
(46 s) with physics timesteps 2, 4 (default) and 8 ms; reported are its mean speed, fall step and
the wall-clock physics speed; and the ShoulderR step on the ground is repeated at each timestep.

Usage:  PYTHONPATH=src python bench/servo_step_response.py [--png docs/img/servo_step_responses.png]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

from lorm.evaluation.metrics import compute_metrics
from lorm.evaluation.runner import RolloutRecorder
from lorm.gait import WalkingEngine
from lorm.reference.record import EngineWalker
from lorm.robot.constants import JOINT_INDEX, JOINT_NAMES
from lorm.robot.model import DEFAULT_TIMESTEP, build_model, pose_on_ground, scene_xml
from lorm.robot.servo import SERVO_MODELS, get_servo_model
from lorm.terrain import TerrainConfig, build_terrain
from lorm.viz.plots import plot_step_responses

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_args import at_least  # noqa: E402

STEPS = (("LegLowerR", 0.2), ("ShoulderR", 0.5))  # joint, target step [rad]
HOLD_S = 1.0  # standing before the step [s]
RECORD_S = 0.5  # recorded after the step [s]
FINAL_S = 0.1  # the final value is the mean over the last FINAL_S of the record [s]
CHATTER_DEADBAND = 1e-3  # [rad/s]
JITTER_DEADBAND = 0.05  # [rad/s] velocity change per physics step


def fixed_torso_model(servo: str, timestep: float = DEFAULT_TIMESTEP) -> mujoco.MjModel:
    """The robot with its torso welded to the world at z = 0.4 m (the feet hang in the air)."""
    xml = scene_xml(build_terrain(TerrainConfig()), get_servo_model(servo), timestep)
    return mujoco.MjModel.from_xml_string(xml.replace('<freejoint name="root"/>', ""))


def step_response(
    servo: str, joint: str, step: float, setup: str, timestep: float = DEFAULT_TIMESTEP
) -> dict:
    """Simulate one step response; returns the time, angle, velocity and target arrays."""
    pose = WalkingEngine().standing_pose()
    if setup == "air":
        model = fixed_torso_model(servo, timestep)
        data = mujoco.MjData(model)
        for name in JOINT_NAMES:
            data.joint(name).qpos[0] = pose[JOINT_INDEX[name]]
    else:
        model, terrain = build_model(servo=servo, timestep=timestep)
        data = mujoco.MjData(model)
        data.qpos[:] = pose_on_ground(model, terrain, pose)
    data.ctrl[:] = pose
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
    qadr, vadr = model.jnt_qposadr[jid], model.jnt_dofadr[jid]
    while data.time < HOLD_S - 1e-9:
        mujoco.mj_step(model, data)
    target = pose[JOINT_INDEX[joint]] + step
    data.ctrl[JOINT_INDEX[joint]] = target
    n = int(round(RECORD_S / model.opt.timestep))
    t, q, v = [0.0], [data.qpos[qadr]], [data.qvel[vadr]]
    for k in range(1, n + 1):
        mujoco.mj_step(model, data)
        t.append(k * model.opt.timestep)
        q.append(data.qpos[qadr])
        v.append(data.qvel[vadr])
    return {"t": np.array(t), "q": np.array(q), "v": np.array(v), "target": target}


def _crossing(t: np.ndarray, y: np.ndarray, level: float) -> float:
    """First time y crosses ``level`` (rising), linearly interpolated; nan if never."""
    above = np.flatnonzero(y >= level)
    if len(above) == 0:
        return float("nan")
    k = above[0]
    if k == 0:
        return float(t[0])
    return float(t[k - 1] + (level - y[k - 1]) / (y[k] - y[k - 1]) * (t[k] - t[k - 1]))


def measure(resp: dict) -> dict:
    t, q, v, target = resp["t"], resp["q"], resp["v"], resp["target"]
    q0 = q[0]
    final = float(q[t >= t[-1] - FINAL_S].mean())
    change = final - q0
    y = (q - q0) / change  # normalised: 0 at the step, 1 at the final value
    rise = _crossing(t, y, 0.9) - _crossing(t, y, 0.1)
    overshoot = max(0.0, float(y.max()) - 1.0) * 100.0
    outside = np.flatnonzero(np.abs(y - 1.0) > 0.02)
    settle_idx = outside[-1] + 1 if len(outside) else 0
    settled = settle_idx < len(t)
    settling = float(t[settle_idx]) if settled else float("nan")
    after = v[settle_idx:] if settled else v[-1:]
    s = np.sign(after[np.abs(after) > CHATTER_DEADBAND])
    sign_changes = int(np.count_nonzero(s[1:] != s[:-1])) if len(s) > 1 else 0
    dv = np.diff(v)
    a = np.sign(dv[np.abs(dv) > JITTER_DEADBAND])
    jitter = int(np.count_nonzero(a[1:] != a[:-1])) if len(a) > 1 else 0
    return {
        "rise_s": rise,
        "overshoot_pct": overshoot,
        "settling_s": settling,
        "ss_error_rad": float(target - final),
        "peak_speed": float(np.abs(v).max()),
        "sign_changes": sign_changes,
        "chatters": sign_changes > 2,
        "jitter": jitter,
    }


def _ms(x: float) -> str:
    return "n/a" if np.isnan(x) else f"{1000 * x:.0f}"


def step_table(rows: list[tuple[str, str, float, str, dict]]) -> str:
    lines = [
        "| servo | joint | step (rad) | set-up | rise 10-90 % (ms) | overshoot (%) | "
        "2 % settling (ms) | steady-state error (rad) | peak speed (rad/s) | "
        "chatter after settling | jitter |",
        "|---|---|---:|---|---:|---:|---:|---:|---:|---|---:|",
    ]
    for servo, joint, step, setup, m in rows:
        chat = f"yes ({m['sign_changes']} sign changes)" if m["chatters"] else (
            f"no ({m['sign_changes']})"
        )  # fmt: skip
        lines.append(
            f"| {servo} | {joint} | {step:+.1f} | {setup} | {_ms(m['rise_s'])} | "
            f"{m['overshoot_pct']:.1f} | {_ms(m['settling_s'])} | {m['ss_error_rad']:+.4f} | "
            f"{m['peak_speed']:.2f} | {chat} | {m['jitter']} |"
        )
    return "\n".join(lines)


def walk_engine(servo: str, timestep: float, steps: int = 1440) -> dict:
    """The gait engine open loop on plain ground, as lorm.evaluation.engine.evaluate_engine does."""
    walker = EngineWalker(None, servo, timestep=timestep)
    rec = RolloutRecorder(walker.index.joint_qpos)
    rec.record(walker.data.qpos, walker.data.qvel, np.zeros(3))
    fall_step = None
    physics_steps = 0
    t0 = time.perf_counter()
    for k in range(1, steps + 1):
        walker.step()
        physics_steps += walker.ticks_per_step * walker.substeps_per_tick
        rec.record(walker.data.qpos, walker.data.qvel, np.zeros(3))
        if walker.fallen():
            fall_step = k
            break
    wall = time.perf_counter() - t0
    rollout = rec.rollout(
        terrain="plain", seed=None, target_speed_mps=None, fall_step=fall_step, policy="reference"
    )
    m = compute_metrics(rollout)
    m["physics_sps"] = physics_steps / wall
    m["wall_s"] = wall
    return m


def timestep_table(rows: list[tuple[str, float, dict]]) -> str:
    lines = [
        "| servo | timestep (ms) | mean speed (m/s) | distance (m) | fall step | "
        "max heading dev. (deg) | physics steps/s (wall clock) | wall time (s) |",
        "|---|---:|---:|---:|---|---:|---:|---:|",
    ]
    for servo, ts, m in rows:
        fall = "none" if m["fall_step"] is None else str(m["fall_step"])
        default = " (default)" if abs(ts - DEFAULT_TIMESTEP) < 1e-12 else ""
        lines.append(
            f"| {servo} | {1000 * ts:.0f}{default} | {m['mean_speed_mps']:.3f} | "
            f"{m['forward_distance_m']:.2f} | {fall} | {m['max_heading_deviation_deg']:.1f} | "
            f"{m['physics_sps']:.0f} | {m['wall_s']:.1f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--png", default="docs/img/servo_step_responses.png")
    parser.add_argument("--steps", type=int, default=1440, help="control steps of the walk")
    parser.add_argument("--no-timestep", action="store_true", help="skip the timestep comparison")
    args = parser.parse_args(argv)
    at_least(parser, args, steps=1)

    rows, curves = [], {}
    for servo in SERVO_MODELS:
        for joint, step in STEPS:
            for setup in ("air", "ground"):
                resp = step_response(servo, joint, step, setup)
                rows.append((servo, joint, step, setup, measure(resp)))
                # Plotted normalised to the commanded step: 1 = target reached.
                curves[f"{servo} {joint} {step:+.1f} rad ({setup})"] = (
                    resp["t"],
                    (resp["q"] - resp["q"][0]) / step,
                )
    print("## Step responses\n")
    print(step_table(rows))
    out = plot_step_responses(
        next(iter(curves.values()))[0], curves, 1.0, Path(args.png),
        title="servo step responses at the standing pose (timestep 4 ms)",
        ylabel="(q - q before step) / commanded step",
    )  # fmt: skip
    print(f"\nwrote {out}")

    if not args.no_timestep:
        ts_rows = []
        for servo in SERVO_MODELS:
            for ts in (0.002, 0.004, 0.008):
                ts_rows.append((servo, ts, walk_engine(servo, ts, args.steps)))
        print(f"\n## Timestep choice (gait engine, plain ground, {args.steps} control steps)\n")
        print(timestep_table(ts_rows))
        step_rows = []
        for servo in SERVO_MODELS:
            for ts in (0.002, 0.004, 0.008):
                m = measure(step_response(servo, "ShoulderR", 0.5, "ground", ts))
                step_rows.append((servo, "ShoulderR", 0.5, f"ground, {1000 * ts:.0f} ms", m))
        print("\n## Timestep choice (ShoulderR +0.5 rad step on the ground)\n")
        print(step_table(step_rows).replace("| set-up |", "| set-up, timestep |"))


if __name__ == "__main__":
    main()
