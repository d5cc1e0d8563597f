"""Run the traditional gait engine open loop in MuJoCo, evaluate it, and record its 18-phase cycle.

The engine updates its joint targets every 8 ms tick (FACTS §4a, TIME_UNIT), i.e. every two 4 ms
physics steps, as the ROBOTIS framework does. Its gyro balance reads the torso angular velocity.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from lorm.gait import GaitParams, WalkingEngine
from lorm.reference.motion import ReferenceMotion
from lorm.robot.constants import CONTROL_DT, NUM_PHASES
from lorm.robot.model import (
    DEFAULT_TIMESTEP,
    RobotIndex,
    build_model,
    pose_on_ground,
    robot_checksum,
)
from lorm.robot.state import quat_to_euler, robot_state, wrap_angle
from lorm.termination import COM_HEIGHT_LIMIT, TILT_LIMIT_DEG, termination_causes
from lorm.terrain import TerrainConfig

ENGINE_TICK = 0.008  # [s] FACTS §4a TIME_UNIT
WARMUP_CYCLES = 6  # cycles walked before the recorded one, so the gait is steady
HEADING_GAIN = 1.0  # [rad of turn command per rad of heading error] for heading_feedback


class EngineWalker:
    """The gait engine driving the MuJoCo robot, one 32 ms control step at a time."""

    def __init__(
        self,
        terrain: TerrainConfig | None = None,
        servo: str = "webots",
        params: GaitParams | None = None,
        heading_feedback: bool = False,
        timestep: float = DEFAULT_TIMESTEP,
    ):
        self.model, self.terrain = build_model(terrain, servo, timestep)
        self.data = mujoco.MjData(self.model)
        self.index = RobotIndex(self.model)
        self.engine = WalkingEngine(params or GaitParams())
        self.heading_feedback = heading_feedback
        self.ticks_per_step = int(round(CONTROL_DT / ENGINE_TICK))
        self.substeps_per_tick = int(round(ENGINE_TICK / timestep))
        if abs(self.substeps_per_tick * timestep - ENGINE_TICK) > 1e-9:
            raise ValueError(f"timestep {timestep} s must divide the 8 ms engine tick")
        self.time = 0.0
        self.data.qpos[:] = pose_on_ground(self.model, self.terrain, self.engine.standing_pose())
        self.data.ctrl[:] = self.engine.standing_pose()
        mujoco.mj_forward(self.model, self.data)

    def gyro(self) -> np.ndarray:
        return self.data.qvel[3:6].copy()  # torso angular velocity in torso axes

    def step(self) -> np.ndarray:
        """Walk one control step; returns the mean joint target over its engine ticks."""
        if self.heading_feedback:
            yaw = quat_to_euler(self.data.qpos[3:7])[2]
            self.engine.set_turn(-HEADING_GAIN * yaw)
        targets = []
        for _ in range(self.ticks_per_step):
            target = self.engine.joint_targets(self.time, self.gyro())
            self.data.ctrl[:] = target
            targets.append(target)
            mujoco.mj_step(self.model, self.data, self.substeps_per_tick)
            self.time += ENGINE_TICK
        return np.mean(targets, axis=0)

    def state(self) -> np.ndarray:
        d = self.data
        # After mj_step, xpos and subtree_com describe the state before the last substep.
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        ground = self.terrain.height(d.qpos[0:1], d.qpos[1:2])
        return robot_state(
            d.qpos[None], d.qvel[None], self.index.joint_qpos, d.xpos[self.index.feet][None],
            d.subtree_com[self.index.torso][None], ground,
        )[0]  # fmt: skip

    def fallen(
        self, com_height_limit: float = COM_HEIGHT_LIMIT, tilt_limit_deg: float = TILT_LIMIT_DEG
    ) -> bool:
        """The env's termination rule (:mod:`lorm.termination`) without the heading limit."""
        d = self.data
        com = d.subtree_com[self.index.torso]
        height = com[2:3] - self.terrain.height(com[0:1], com[1:2])
        euler = quat_to_euler(d.qpos[3:7])[None]
        diverged = np.array([not np.all(np.isfinite(d.qpos))])
        return bool(
            termination_causes(height, euler, diverged, com_height_limit, tilt_limit_deg)[0]
        )


def _yaw_rotate(qpos: np.ndarray, qvel: np.ndarray, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """Rotate the free joint of qpos/qvel by ``yaw`` about z and move the torso to x = y = 0."""
    qpos, qvel = qpos.copy(), qvel.copy()
    half = 0.5 * yaw
    rot_quat = np.array([np.cos(half), 0.0, 0.0, np.sin(half)])
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, rot_quat, qpos[3:7])
    qpos[3:7] = out
    qpos[0:2] = 0.0
    c, s = np.cos(yaw), np.sin(yaw)
    vx, vy = qvel[0], qvel[1]
    qvel[0], qvel[1] = c * vx - s * vy, s * vx + c * vy  # world linear velocity; angular is local
    return qpos, qvel


def record_reference(
    servo: str = "webots",
    params: GaitParams | None = None,
    warmup_cycles: int = WARMUP_CYCLES,
    return_velocity: bool = False,
) -> ReferenceMotion | tuple[ReferenceMotion, list[float]]:
    """Record one steady cycle of the engine on plain ground: 18 phases, one per control step.

    At phase k the state is measured at the start of control step k of the cycle, and the action is
    the mean of the engine's four 8 ms targets during that step (the policy holds a target for the
    whole 32 ms step). Poses are stored with the torso at x = y = 0 and the yaw measured from the
    heading at the cycle start, so phase k means the same thing wherever the robot is.

    With ``return_velocity`` also returns the recorded cycle's mean body velocity [v_x, v_y, ω_z]
    (m/s, m/s, rad/s; v in the heading frame of the cycle start).
    """
    params = params or GaitParams()
    walker = EngineWalker(None, servo, params)
    period_steps = params.period_s / CONTROL_DT
    if abs(period_steps - NUM_PHASES) > 1e-9:
        raise ValueError(
            f"the gait period must be {NUM_PHASES} control steps ({NUM_PHASES * CONTROL_DT:.3f} s), "
            f"got {params.period_s} s"
        )
    for _ in range(warmup_cycles * NUM_PHASES):
        walker.step()
        if walker.fallen():
            raise RuntimeError(
                "the gait engine fell during warm-up; the reference cannot be recorded"
            )
    yaw0 = quat_to_euler(walker.data.qpos[3:7])[2]
    start_xy = walker.data.qpos[0:2].copy()
    states, actions, qpos, qvel = [], [], [], []
    for _ in range(NUM_PHASES):
        p, v = _yaw_rotate(walker.data.qpos, walker.data.qvel, -yaw0)
        s = walker.state()
        s[5] -= yaw0  # yaw relative to the cycle start
        states.append(s)
        qpos.append(p)
        qvel.append(v)
        actions.append(walker.step())
    if walker.fallen():
        raise RuntimeError("the gait engine fell in the recorded cycle")
    period = NUM_PHASES * CONTROL_DT
    dx, dy = walker.data.qpos[0:2] - start_xy
    c, s_ = np.cos(yaw0), np.sin(yaw0)
    dyaw = wrap_angle(quat_to_euler(walker.data.qpos[3:7])[2] - yaw0)
    velocity = [(c * dx + s_ * dy) / period, (-s_ * dx + c * dy) / period, dyaw / period]
    metadata = {
        "engine_params": dataclasses.asdict(params),
        "servo": servo,
        "robot_checksum": robot_checksum(servo, walker.model.opt.timestep),
        "timestep": walker.model.opt.timestep,
        "control_dt": CONTROL_DT,
        "engine_tick": ENGINE_TICK,
        "warmup_cycles": warmup_cycles,
        "joint_qpos": walker.index.joint_qpos.tolist(),
        "joint_qvel": walker.index.joint_qvel.tolist(),
        "symmetrized": False,
    }
    ref = ReferenceMotion(
        np.array(states), np.array(actions), np.array(qpos), np.array(qvel), metadata
    )
    return (ref, [float(v) for v in velocity]) if return_velocity else ref
