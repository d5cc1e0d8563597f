"""Figures of the robot model, as printed by ``lorm info``."""

from __future__ import annotations

import mujoco
import numpy as np

from lorm.robot.constants import CONTROL_DT, JOINT_NAMES, JOINT_RANGES
from lorm.robot.model import RobotIndex, build_model, pose_on_ground


def capsule_top(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> float:
    """Exact top of a capsule geom (the bounding box of a tilted capsule overestimates it)."""
    radius, half_len = model.geom_size[g, 0], model.geom_size[g, 1]
    axis = data.geom_xmat[g].reshape(3, 3)[:, 2]
    return float(data.geom_xpos[g][2] + half_len * abs(axis[2]) + radius)


def robot_info(servo: str = "webots") -> dict:
    """The figures of ``lorm info --json``."""
    model, terrain = build_model(servo=servo)
    index = RobotIndex(model)
    qpos = pose_on_ground(model, terrain, np.zeros(len(JOINT_NAMES)), clearance=0.0)
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    top = max(
        capsule_top(model, data, g) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
        else standing_height_of_box(model, data, g)
        for g in range(model.ngeom) if model.geom_bodyid[g] != 0 and model.geom_contype[g] != 0
    )  # fmt: skip
    return {
        "mass_kg": index.total_mass,
        "height_m": top,  # the soles are at z = 0
        "joints": list(JOINT_NAMES),
        "actuators": [
            mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(model.nu)
        ],
        "joint_ranges": {n: list(JOINT_RANGES[n]) for n in JOINT_NAMES},
        "timestep": model.opt.timestep,
        "control_dt": CONTROL_DT,
        "torque_limit_nm": float(model.actuator_forcerange[0, 1]),
        "servo": servo,
        "kp": float(model.actuator_gainprm[0, 0]),
    }


def standing_height_of_box(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> float:
    """Top of a box geom."""
    rot = data.geom_xmat[g].reshape(3, 3)
    return float(data.geom_xpos[g][2] + np.abs(rot[2]) @ model.geom_size[g])
