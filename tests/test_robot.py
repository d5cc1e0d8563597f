"""Tests of the compiled Darwin-OP model (FACTS §1-§3): mass, symmetry, joints, standing, CLI."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from lorm.cli import main
from lorm.gait import WalkingEngine
from lorm.robot.constants import (
    JOINT_NAMES,
    JOINT_RANGES,
    LEFT_RIGHT_PAIRS,
    NUM_JOINTS,
    TORQUE_LIMIT_NM,
)
from lorm.robot.info import robot_info
from lorm.robot.model import RobotIndex, build_model, pose_on_ground
from lorm.robot.servo import SERVO_MODELS

OBJ = mujoco.mjtObj


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return build_model()[0]


@pytest.fixture(scope="module")
def info() -> dict:
    return robot_info()


def _id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(model, obj, name)
    assert i >= 0, f"{obj.name} {name!r} missing from the model"
    return i


def test_total_mass(model):
    torso = _id(model, OBJ.mjOBJ_BODY, "torso")
    assert model.body_subtreemass[torso] == pytest.approx(2.925, rel=0.01)
    assert RobotIndex(model).total_mass == pytest.approx(model.body_subtreemass[torso])


def test_height_at_zero_pose(info):
    assert info["height_m"] == pytest.approx(0.465, abs=0.005)


@pytest.mark.parametrize(("right", "left"), LEFT_RIGHT_PAIRS)
def test_left_right_mirror_symmetry(model, right, left):
    r, lft = _id(model, OBJ.mjOBJ_BODY, right), _id(model, OBJ.mjOBJ_BODY, left)
    flip = np.array([1.0, -1.0, 1.0])
    assert model.body_mass[r] == pytest.approx(model.body_mass[lft], rel=1e-12)
    np.testing.assert_allclose(model.body_pos[lft], flip * model.body_pos[r], atol=1e-9)
    np.testing.assert_allclose(model.body_ipos[lft], flip * model.body_ipos[r], atol=1e-9)
    np.testing.assert_allclose(
        np.sort(model.body_inertia[lft]), np.sort(model.body_inertia[r]), rtol=1e-9, atol=1e-15
    )
    jr, jl = _id(model, OBJ.mjOBJ_JOINT, right), _id(model, OBJ.mjOBJ_JOINT, left)
    np.testing.assert_allclose(model.jnt_axis[jl], flip * model.jnt_axis[jr], atol=1e-9)
    assert model.jnt_bodyid[jl] == lft and model.jnt_bodyid[jr] == r
    # Collision and visual geoms are mirror images too.
    gr = np.flatnonzero(model.geom_bodyid == r)
    gl = np.flatnonzero(model.geom_bodyid == lft)
    assert len(gr) == len(gl)
    for a, b in zip(gr, gl, strict=True):
        assert model.geom_type[a] == model.geom_type[b]
        np.testing.assert_allclose(model.geom_size[b], model.geom_size[a], atol=1e-9)
        np.testing.assert_allclose(model.geom_pos[b], flip * model.geom_pos[a], atol=1e-5)


def test_joints_and_actuators_in_canonical_order(model):
    # Joints are numbered in tree order; RobotIndex maps them to JOINT_NAMES order.
    names = [mujoco.mj_id2name(model, OBJ.mjOBJ_JOINT, j) for j in range(model.njnt)]
    assert names[0] == "root" and model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert sorted(names[1:]) == sorted(JOINT_NAMES) and len(JOINT_NAMES) == NUM_JOINTS == 20
    assert model.nu == 20
    for i, name in enumerate(JOINT_NAMES):
        j = _id(model, OBJ.mjOBJ_JOINT, name)
        assert model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        assert model.jnt_limited[j]
        np.testing.assert_allclose(model.jnt_range[j], JOINT_RANGES[name])
        assert mujoco.mj_id2name(model, OBJ.mjOBJ_ACTUATOR, i) == name
        assert model.actuator_trnid[i, 0] == j
        assert RobotIndex(model).joint_qpos[i] == model.jnt_qposadr[j]
        np.testing.assert_allclose(model.actuator_ctrlrange[i], JOINT_RANGES[name])
        np.testing.assert_allclose(
            model.actuator_forcerange[i], (-TORQUE_LIMIT_NM, TORQUE_LIMIT_NM)
        )


@pytest.mark.parametrize("servo", sorted(SERVO_MODELS))
def test_standing_pose_held_for_20_s(servo):
    model, terrain = build_model(servo=servo)
    data = mujoco.MjData(model)
    pose = WalkingEngine().standing_pose()
    data.qpos[:] = pose_on_ground(model, terrain, pose)
    data.ctrl[:] = pose
    torso = RobotIndex(model).torso
    while data.time < 20.0:
        mujoco.mj_step(model, data)
    up = data.xmat[torso].reshape(3, 3)[:, 2]
    tilt_deg = np.degrees(np.arccos(np.clip(up[2], -1.0, 1.0)))
    assert tilt_deg < 20.0, f"{servo}: torso tilted {tilt_deg:.1f} deg"
    assert data.xpos[torso, 2] > 0.25, f"{servo}: torso fell to {data.xpos[torso, 2]:.3f} m"
    warnings = [data.warning[i].number for i in range(len(data.warning))]
    assert all(n == 0 for n in warnings), f"{servo}: MuJoCo warnings {warnings}"


def test_cli_info_json(capsys):
    assert main(["info", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("mass_kg", "height_m", "joints", "actuators", "timestep", "control_dt",
                "torque_limit_nm"):  # fmt: skip
        assert key in out, key
    assert out["joints"] == list(JOINT_NAMES)
    assert out["actuators"] == list(JOINT_NAMES)
    assert out["mass_kg"] == pytest.approx(2.925, rel=0.01)
    assert out["torque_limit_nm"] == TORQUE_LIMIT_NM


@pytest.mark.parametrize(
    ("name", "dim"), [("gyro", 3), ("accel", 3), ("torso_quat", 4), ("touchR", 1), ("touchL", 1)]
)
def test_sensors_exist(model, name, dim):
    sid = _id(model, OBJ.mjOBJ_SENSOR, name)
    assert model.sensor_dim[sid] == dim
    s = RobotIndex(model).sensor(name)
    assert s.stop - s.start == dim and s.start == model.sensor_adr[sid]


def test_robot_index_matches_name2id(model):
    idx = RobotIndex(model)
    jid = [_id(model, OBJ.mjOBJ_JOINT, n) for n in JOINT_NAMES]
    np.testing.assert_array_equal(idx.joint_qpos, model.jnt_qposadr[jid])
    np.testing.assert_array_equal(idx.joint_qvel, model.jnt_dofadr[jid])
    assert idx.torso == _id(model, OBJ.mjOBJ_BODY, "torso")
    assert list(idx.feet) == [_id(model, OBJ.mjOBJ_BODY, n) for n in ("FootR", "FootL")]
    assert list(idx.sole_sites) == [_id(model, OBJ.mjOBJ_SITE, n) for n in ("soleR", "soleL")]
    # The sole sites belong to the feet.
    assert list(model.site_bodyid[idx.sole_sites]) == list(idx.feet)
