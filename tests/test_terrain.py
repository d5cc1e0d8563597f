"""Tests of the terrains (paper "Performance and robustness in different environments")."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from lorm.cli import main
from lorm.gait import WalkingEngine
from lorm.robot.model import RobotIndex, build_model, pose_on_ground
from lorm.terrain import RUN_IN, TERRAINS, TerrainConfig, build_terrain

BOX_TERRAINS = ("slope-up", "slope-down", "slopes")


def _h(terrain, x, y=0.0) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    return np.asarray(terrain.height(x, np.full_like(x, y)), dtype=float)


def _terrain_geoms(model: mujoco.MjModel) -> set[int]:
    return set(np.flatnonzero(model.geom_bodyid == 0).tolist())


def _foot_geoms(model: mujoco.MjModel) -> set[int]:
    idx = RobotIndex(model)
    return set(np.flatnonzero(np.isin(model.geom_bodyid, idx.feet)).tolist())


@pytest.fixture(scope="module")
def models() -> dict:
    return {name: build_model(TerrainConfig(name)) for name in TERRAINS}


@pytest.mark.parametrize("name", list(TERRAINS))
def test_every_terrain_builds_and_compiles(models, name):
    model, terrain = models[name]
    assert terrain.name == name
    assert model.nu == 20
    assert len(_terrain_geoms(model)) >= 1
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)


def test_unknown_terrain_lists_valid_names():
    with pytest.raises(ValueError) as err:
        TerrainConfig("nope")
    for name in TERRAINS:
        assert name in str(err.value)


@pytest.mark.parametrize(
    "kwargs",
    [{"amplitude": -0.01}, {"angle": 0.5}, {"angle": 0.7}, {"angle": -0.1}, {"bump_size": 0.0}],
)
def test_bad_terrain_parameters_raise(kwargs):
    with pytest.raises(ValueError):
        TerrainConfig("uneven", **kwargs)


def test_cli_rejects_unknown_terrain(tmp_path, capsys):
    out = tmp_path / "x.png"
    assert main(["render-pose", "--terrain", "nope", "--out", str(out)]) == 2
    assert "valid choices" in capsys.readouterr().err
    assert not out.exists()


def test_uneven_terrain_is_seeded():
    a = build_terrain(TerrainConfig("uneven", seed=3))
    b = build_terrain(TerrainConfig("uneven", seed=3))
    c = build_terrain(TerrainConfig("uneven", seed=4))
    np.testing.assert_array_equal(a.hfield_data, b.hfield_data)
    assert not np.array_equal(a.hfield_data, c.hfield_data)
    ma, _ = build_model(TerrainConfig("uneven", seed=3))
    mb, _ = build_model(TerrainConfig("uneven", seed=3))
    mc, _ = build_model(TerrainConfig("uneven", seed=4))
    np.testing.assert_array_equal(ma.hfield_data, mb.hfield_data)
    assert not np.array_equal(ma.hfield_data, mc.hfield_data)


def test_uneven_terrain_amplitude_and_flat_start():
    cfg = TerrainConfig("uneven", amplitude=0.03, seed=1)
    terrain = build_terrain(cfg)
    x, y = np.meshgrid(np.linspace(-1, 30, 300), np.linspace(-4, 4, 50))
    z = terrain.height(x, y)
    assert z.max() - z.min() <= cfg.amplitude + 1e-9
    assert z.max() - z.min() > 0.5 * cfg.amplitude
    assert np.allclose(terrain.height(np.array([0.0, 0.2]), np.array([0.0, 0.1])), 0.0)


@pytest.mark.parametrize("name", list(TERRAINS))
def test_terrain_spans_the_walk(models, name):
    """Ground under x in [-1, 30] m and |y| <= 4 m; the ray hit matches the height function."""
    model, terrain = models[name]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    ground = _terrain_geoms(model)
    xs = np.linspace(-1.0, 30.0, 311)
    assert np.all(np.isfinite(_h(terrain, xs)))
    for x in (-1.0, 30.0):
        for y in (0.0, 4.0):
            gid = np.array([-1], dtype=np.int32)
            dist = mujoco.mj_ray(
                model, data, np.array([x, y, 5.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, gid
            )
            assert gid[0] in ground, f"{name}: no terrain under ({x}, {y})"
            assert 5.0 - dist == pytest.approx(float(_h(terrain, x, y)), abs=1e-3)


@pytest.mark.parametrize("angle", [0.05, 0.1, 0.2])
def test_slope_up_height(angle):
    terrain = build_terrain(TerrainConfig("slope-up", angle=angle))
    assert float(_h(terrain, 0.0)) == 0.0
    assert np.all(_h(terrain, np.linspace(-2, RUN_IN, 20)) == 0.0)
    x = np.linspace(RUN_IN + 0.1, 30.0, 50)
    np.testing.assert_allclose(_h(terrain, x), (x - RUN_IN) * math.tan(angle), atol=1e-9)
    down = build_terrain(TerrainConfig("slope-down", angle=angle))
    np.testing.assert_allclose(_h(down, x), -(x - RUN_IN) * math.tan(angle), atol=1e-9)


def test_slopes_profile_is_plain_up_plain_down_plain():
    angle = 0.1
    terrain = build_terrain(TerrainConfig("slopes", angle=angle))
    x = np.arange(-2.0, 30.0, 0.01)
    gradient = np.diff(_h(terrain, x)) / 0.01
    kind = np.where(gradient > 1e-6, 1, np.where(gradient < -1e-6, -1, 0))
    parts = [int(kind[0])] + [int(k) for a, k in zip(kind[:-1], kind[1:], strict=True) if k != a]
    assert parts == [0, 1, 0, -1, 0]
    assert gradient.max() == pytest.approx(math.tan(angle), rel=1e-6)
    assert gradient.min() == pytest.approx(-math.tan(angle), rel=1e-6)
    assert float(_h(terrain, 0.0)) == 0.0
    assert float(_h(terrain, 29.0)) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("name", list(TERRAINS))
def test_robot_stands_on_every_terrain(models, name):
    model, terrain = models[name]
    pose = WalkingEngine().standing_pose()
    data = mujoco.MjData(model)
    data.qpos[:] = pose_on_ground(model, terrain, pose, x=0.0)
    data.ctrl[:] = pose
    mujoco.mj_forward(model, data)
    feet = _foot_geoms(model)
    lowest = np.inf
    for g in feet:
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX or model.geom_contype[g] == 0:
            continue
        rot = data.geom_xmat[g].reshape(3, 3)
        for sx in (-1, 1):
            for sy in (-1, 1):
                for sz in (-1, 1):
                    c = data.geom_xpos[g] + rot @ (model.geom_size[g] * np.array([sx, sy, sz]))
                    lowest = min(lowest, c[2] - float(_h(terrain, c[0], c[1])))
    assert abs(lowest) < 0.002, f"{name}: lowest sole {lowest * 1000:.2f} mm above the ground"
    while data.time < 0.2:
        mujoco.mj_step(model, data)
    ground = _terrain_geoms(model)
    pairs = {(int(c.geom1), int(c.geom2)) for c in data.contact[: data.ncon]}
    touching = [p for p in pairs if (p[0] in feet and p[1] in ground) or (p[1] in feet and p[0] in ground)]  # fmt: skip
    assert touching, f"{name}: no foot-ground contact after 0.2 s"
