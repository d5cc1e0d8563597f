"""The Darwin-OP MJCF model, written from the numbers of FACTS §1-§3, and its composition with a terrain.

Frames: z up, x forward (FACTS §0). Every body frame is axis-aligned with the torso frame T at the
zero pose and sits on its joint's axis point, so the offsets, axes, centres of mass and inertias of
FACTS §1a and §2 are used as written. The right side is the mirror image (y -> -y) of the left side:
offsets, axes and centres of mass have y negated, inertia products Ixy and Iyz negated (FACTS §2:
"Webots right-side values are exact mirrors"); mirroring the axes this way gives q_L = -q_R for every
pair, as FACTS §1c states.

Choices where the sources disagree (FACTS §6):
- Torso centre of mass and inertia: the Webots R2023b values (FACTS §2 Rec.), CoM (-0.050, 0, -0.080).
- ShoulderL/R centre of mass z: 0.0103 on both sides (FACTS §2 note 6).
- Joint ranges: the Webots motor limits (FACTS §1b Rec.).
- Collision: the Webots collision boxes (FACTS §2) as primitives; the arms and neck, which have no
  collision boxes in Webots, have visual capsules that do not collide. Self-collision is off, as in
  the Webots PROTO.
- Gyro and accelerometer are read in torso axes; the Webots mounting rotations (FACTS §3) only permute
  and negate channels.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cached_property

import mujoco
import numpy as np

from lorm.robot.constants import JOINT_NAMES, JOINT_RANGES
from lorm.robot.servo import ServoModel, get_servo_model
from lorm.terrain import Terrain, TerrainConfig, build_terrain

DEFAULT_TIMESTEP = 0.004  # [s] 8 substeps per 32 ms control step; see docs/RESULTS.md "Timestep"

# Colours of the real robot: dark grey frames, blue-grey shells.
_FRAME = "0.22 0.22 0.25 1"
_SHELL = "0.30 0.38 0.55 1"
_COLLIDE = 'contype="2" conaffinity="1"'
_VISUAL = 'contype="0" conaffinity="0" mass="0"'


@dataclass(frozen=True)
class Link:
    """One body of the left side (or the centre line), as in FACTS §1a and §2 (SI units, T axes)."""

    name: str
    parent: str
    offset: tuple[float, float, float]  # joint point relative to the parent's joint point [m]
    axis: tuple[float, float, float]
    mass: float  # [kg]
    com: tuple[float, float, float]  # relative to the joint point [m]
    inertia: tuple[float, float, float, float, float, float]  # Ixx Iyy Izz Ixy Ixz Iyz [kg·m²]
    geoms: tuple[str, ...] = ()  # MJCF geom elements in the body frame


def _box(pos, size, rgba, collide=True):
    """A box geom from its centre and full edge lengths (FACTS §2 gives full sizes)."""
    half = " ".join(f"{0.5 * s:.5f}" for s in size)
    p = " ".join(f"{v:.5f}" for v in pos)
    return f'<geom type="box" pos="{p}" size="{half}" rgba="{rgba}" {_COLLIDE if collide else _VISUAL}/>'


def _capsule(p0, p1, radius, rgba, collide=False):
    ft = " ".join(f"{v:.5f}" for v in (*p0, *p1))
    return f'<geom type="capsule" fromto="{ft}" size="{radius}" rgba="{rgba}" {_COLLIDE if collide else _VISUAL}/>'


# Left-side links and the centre line (FACTS §1a offsets and axes, FACTS §2 mass properties).
LEFT_LINKS: tuple[Link, ...] = (
    Link("ShoulderL", "torso", (0, 0.082, 0), (0, 1, 0), 0.025913, (0.0014, -0.0135, 0.0103),
         (5.477e-6, 9.776e-6, 1.051e-5, -4.52e-7, 3.34e-7, 1.69e-6),
         (_box((0, -0.008, 0), (0.03, 0.03, 0.035), _FRAME, collide=False),)),
    Link("ArmUpperL", "ShoulderL", (0, 0, -0.016), (-1, 0, 0), 0.168377, (0.0007, 0.0261, -0.0252),
         (1.134e-4, 8.214e-5, 7.798e-5, -1.91e-6, 6.67e-7, 4.197e-5),
         (_capsule((0, 0, 0), (0.008, 0.0424, -0.0424), 0.02, _SHELL),)),
    Link("ArmLowerL", "ArmUpperL", (0.016, 0.0424, -0.0424), (0, 0.7071068, 0.7071068), 0.0592885,
         (0.0458, 0.0143, -0.0048), (2.119e-5, 8.641e-5, 8.729e-5, -8.34e-6, 8.37e-7, 4.9e-9),
         (_capsule((0, 0, 0), (0.11, 0.012, -0.004), 0.016, _FRAME),)),
    Link("PelvYL", "torso", (-0.005, 0.037, -0.1222), (0, 0, -1), 0.0270692, (0.0005, 0, 0.0184),
         (6.183e-6, 1.502e-5, 1.133e-5, 0, -7.34e-7, 0),
         (_box((0, 0, 0.018), (0.03, 0.02, 0.02), _FRAME, collide=False),)),
    Link("PelvL", "PelvYL", (0, 0, 0), (-1, 0, 0), 0.167108, (-0.0182, 0.0001, -0.0139),
         (4.188e-5, 1.226e-4, 1.107e-4, 8.11e-7, -7.16e-6, 7.11e-7),
         (_box((-0.023, 0, -0.0105), (0.077, 0.036, 0.043), _FRAME),)),
    Link("LegUpperL", "PelvL", (0, 0, 0), (0, -1, 0), 0.119043, (0.0007, -0.0003, -0.0630),
         (1.149e-4, 9.795e-5, 3.285e-5, -2.12e-7, -1.95e-6, 1.21e-6),
         (_box((0.006, 0, -0.058), (0.042, 0.053, 0.035), _SHELL),)),
    Link("LegLowerL", "LegUpperL", (0, 0, -0.093), (0, -1, 0), 0.0703098, (0.0065, -0.0006, -0.0540),
         (1.135e-4, 9.337e-5, 4.630e-5, -2.40e-7, -1.286e-5, -9.36e-7),
         (_box((-0.001, 0, -0.058), (0.041, 0.064, 0.034), _SHELL),
          _box((0.016, 0, -0.020), (0.030, 0.062, 0.074), _FRAME))),
    Link("AnkleL", "LegLowerL", (0, 0, -0.093), (0, 1, 0), 0.167108, (-0.0185, -0.0002, 0.0139),
         (4.187e-5, 1.208e-4, 1.089e-4, -3.93e-7, 7.08e-6, -7.98e-7),
         (_box((-0.0205, 0, 0.010), (0.083, 0.036, 0.045), _FRAME),)),
    Link("FootL", "AnkleL", (0, 0, 0), (1, 0, 0), 0.0794462, (-0.0005, 0.0095, -0.0260),
         (3.584e-5, 6.833e-5, 8.789e-5, 2.19e-7, 9.76e-7, 2.53e-6),
         (_box((-0.001, 0.011, -0.027), (0.105, 0.066, 0.013), _SHELL),)),
)  # fmt: skip

CENTRE_LINKS: tuple[Link, ...] = (
    Link("Neck", "torso", (0, 0, 0.051), (0, 0, 1), 0.0243577, (-0.0007, 0.0014, -0.0166),
         (1.138e-5, 5.141e-6, 8.192e-6, -2.47e-8, -1.92e-7, -5.75e-7),
         (_capsule((0, 0, -0.03), (0, 0, 0), 0.012, _FRAME),)),
    Link("Head", "Neck", (0, 0, 0), (0, -1, 0), 0.158042, (0.0185, 0.0001, 0.0077),
         (1.290e-4, 1.240e-4, 1.046e-4, 5.01e-7, 1.00e-6, 6.09e-7),
         # Capsule r 0.042, length 0.018 along (0.707, 0, -0.707), centre (0.007, 0, 0.024).
         (_capsule((0.007 - 0.00636, 0, 0.024 + 0.00636), (0.007 + 0.00636, 0, 0.024 - 0.00636),
                   0.042, _SHELL, collide=True),)),
)  # fmt: skip

TORSO_MASS = 0.975599
TORSO_COM = (-0.050, 0.0, -0.080)
TORSO_INERTIA = (3.108e-3, 6.379e-3, 5.332e-3, -2.546e-4, 2.032e-3, 1.642e-4)
TORSO_GEOMS = (
    _box((-0.025, 0, -0.059), (0.091, 0.100, 0.058), _SHELL),
    _box((-0.038, 0, -0.029), (0.076, 0.114, 0.045), _SHELL),
    _box(
        (-0.027, 0, -0.006), (0.076, 0.114, 0.058), _FRAME
    ),  # pitched 0.1 rad in Webots; kept level
    _box((0.028, 0, -0.042), (0.016, 0.114, 0.046), _FRAME),
)


def _mirror_link(link: Link) -> Link:
    """Right-side twin of a left link: y -> -y for points and axes; Ixy, Iyz negated."""

    def flip(v):
        return (v[0], -v[1], v[2])

    ixx, iyy, izz, ixy, ixz, iyz = link.inertia
    geoms = tuple(_mirror_geom(g) for g in link.geoms)
    return Link(
        link.name[:-1] + "R",
        link.parent if link.parent == "torso" else link.parent[:-1] + "R",
        flip(link.offset), flip(link.axis), link.mass, flip(link.com),
        (ixx, iyy, izz, -ixy, ixz, -iyz), geoms,
    )  # fmt: skip


def _mirror_geom(geom: str) -> str:
    """Negate the y coordinates in a geom's pos or fromto attribute."""
    import re

    def flip_pos(m):
        vals = [float(v) for v in m.group(2).split()]
        for i in range(1, len(vals), 3):
            vals[i] = -vals[i]
        return f'{m.group(1)}="{" ".join(f"{v:.5f}" for v in vals)}"'

    return re.sub(r'(pos|fromto)="([^"]*)"', flip_pos, geom)


def all_links() -> tuple[Link, ...]:
    """All 20 links: right side, left side, centre line."""
    return tuple(_mirror_link(lk) for lk in LEFT_LINKS) + LEFT_LINKS + CENTRE_LINKS


def _fmt(v) -> str:
    return " ".join(f"{x:.7g}" for x in v)


def _body_xml(link: Link, children: dict[str, list[Link]], indent: int) -> str:
    pad = " " * indent
    lo, hi = JOINT_RANGES[link.name]
    lines = [
        f'{pad}<body name="{link.name}" pos="{_fmt(link.offset)}">',
        f'{pad}  <joint name="{link.name}" axis="{_fmt(link.axis)}" range="{lo} {hi}"/>',
        f'{pad}  <inertial pos="{_fmt(link.com)}" mass="{link.mass}" fullinertia="{_fmt(link.inertia)}"/>',
    ]
    lines += [f"{pad}  {g}" for g in link.geoms]
    if link.name.startswith("Foot"):
        side = link.name[-1]
        y = 0.011 if side == "L" else -0.011
        # Sole site for the touch sensor: the foot box, 1 mm thicker downward.
        lines.append(
            f'{pad}  <site name="sole{side}" type="box" pos="-0.001 {y} -0.0275" size="0.0525 0.033 0.007" rgba="0 0 0 0"/>'
        )
    for child in children.get(link.name, []):
        lines.append(_body_xml(child, children, indent + 2))
    lines.append(f"{pad}</body>")
    return "\n".join(lines)


def robot_xml(servo: ServoModel) -> str:
    """The robot as an MJCF fragment: defaults, the torso body tree, actuators and sensors."""
    links = all_links()
    children: dict[str, list[Link]] = {}
    for lk in links:
        children.setdefault(lk.parent, []).append(lk)
    body = "\n".join(_body_xml(c, children, 6) for c in children["torso"])
    torso_geoms = "\n".join(f"      {g}" for g in TORSO_GEOMS)
    actuators = "\n".join(
        f'    <position name="{n}" joint="{n}" kp="{servo.kp}" kv="{servo.kv}" '
        f'ctrlrange="{JOINT_RANGES[n][0]} {JOINT_RANGES[n][1]}" '
        f'forcerange="{-servo.torque_limit} {servo.torque_limit}"/>'
        for n in JOINT_NAMES
    )
    return f"""
  <default>
    <joint damping="{servo.damping}" armature="{servo.armature}" frictionloss="{servo.frictionloss}"/>
    <geom condim="3" friction="1 0.005 0.0001"/>
  </default>
  <worldbody_robot>
    <body name="torso" pos="0 0 0.4">
      <freejoint name="root"/>
      <inertial pos="{_fmt(TORSO_COM)}" mass="{TORSO_MASS}" fullinertia="{_fmt(TORSO_INERTIA)}"/>
{torso_geoms}
      <site name="imu" pos="0 0 -0.068" size="0.005"/>
      <camera name="track" mode="trackcom" pos="0.3 -1.0 0.2" xyaxes="0.958 0.287 0 -0.08 0.27 0.96"/>
{body}
    </body>
  </worldbody_robot>
  <actuator>
{actuators}
  </actuator>
  <sensor>
    <gyro name="gyro" site="imu"/>
    <accelerometer name="accel" site="imu"/>
    <framequat name="torso_quat" objtype="body" objname="torso"/>
    <touch name="touchR" site="soleR"/>
    <touch name="touchL" site="soleL"/>
  </sensor>
"""


def scene_xml(terrain: Terrain, servo: ServoModel, timestep: float) -> str:
    """Robot plus terrain as one MJCF document."""
    robot = robot_xml(servo)
    head, rest = robot.split("<worldbody_robot>")
    robot_body, tail = rest.split("</worldbody_robot>")
    return f"""<mujoco model="darwin-op on {terrain.name}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{timestep}" integrator="implicitfast"/>
  <visual>
    <global offwidth="1280" offheight="720"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.1 0.15 0.25" width="256" height="256"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.82 0.80" rgb2="0.66 0.68 0.70" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true"/>
    <material name="slope" rgba="0.72 0.62 0.48 1"/>
    {terrain.asset_xml}
  </asset>
{head}
  <worldbody>
    <light name="sun" pos="0 0 5" dir="0 0.3 -1" directional="true"/>
    {terrain.worldbody_xml}
{robot_body}
  </worldbody>
{tail}
</mujoco>
"""


def build_model(
    terrain: TerrainConfig | None = None,
    servo: str | ServoModel = "webots",
    timestep: float = DEFAULT_TIMESTEP,
) -> tuple[mujoco.MjModel, Terrain]:
    """Compile the robot on a terrain. Returns the model and the terrain (for its height function)."""
    if not 0.0 < timestep <= 0.032:
        raise ValueError(f"timestep must be in (0, 0.032] s, got {timestep}")
    servo_model = get_servo_model(servo) if isinstance(servo, str) else servo
    terrain_obj = build_terrain(terrain or TerrainConfig())
    model = mujoco.MjModel.from_xml_string(scene_xml(terrain_obj, servo_model, timestep))
    if terrain_obj.hfield_data is not None:
        model.hfield_data[:] = terrain_obj.hfield_data.ravel()
    return model, terrain_obj


def build_mixed_model(
    terrains: tuple[TerrainConfig, ...],
    servo: str | ServoModel = "webots",
    timestep: float = DEFAULT_TIMESTEP,
) -> tuple[mujoco.MjModel, list[Terrain], list[np.ndarray]]:
    """Compile the robot with several terrains laid over each other, for training on a mix.

    Terrain k's geoms are renamed ``t<k>_<name>``. Every terrain collides as built; a batch keeps
    one terrain per simulation by giving the other terrains' geoms contype = conaffinity = 0
    (``mujoco.batch`` per-simulation model fields). Returns the model, the terrains (for their
    height functions) and each terrain's geom ids.
    """
    import re

    if not 0.0 < timestep <= 0.032:
        raise ValueError(f"timestep must be in (0, 0.032] s, got {timestep}")
    servo_model = get_servo_model(servo) if isinstance(servo, str) else servo
    built = [build_terrain(cfg) for cfg in terrains]
    bodies = [re.sub(r'name="', f'name="t{k}_', t.worldbody_xml) for k, t in enumerate(built)]
    mixed = Terrain(
        "mixed", "\n".join(bodies), built[0].height, asset_xml="\n".join(t.asset_xml for t in built)
    )
    model = mujoco.MjModel.from_xml_string(scene_xml(mixed, servo_model, timestep))
    for t in built:
        if t.hfield_data is not None:
            model.hfield_data[:] = t.hfield_data.ravel()
    names = [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(model.ngeom)
    ]
    groups = [
        np.array([g for g, n in enumerate(names) if n.startswith(f"t{k}_")], dtype=np.int64)
        for k in range(len(built))
    ]
    return model, built, groups


def robot_checksum(servo: str | ServoModel = "webots", timestep: float = DEFAULT_TIMESTEP) -> str:
    """SHA-256 (first 16 hex digits) of the robot MJCF, servo model and timestep.

    The recorded reference motion stores it, so a reference recorded on another model is refused.
    """
    servo_model = get_servo_model(servo) if isinstance(servo, str) else servo
    text = robot_xml(servo_model) + f"timestep={timestep}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class RobotIndex:
    """Addresses of the named parts of a compiled model, in the canonical joint order."""

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
        self.joint_qpos = np.array([model.jnt_qposadr[j] for j in jid])
        self.joint_qvel = np.array([model.jnt_dofadr[j] for j in jid])
        act = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in JOINT_NAMES]
        assert act == list(range(len(JOINT_NAMES))), "actuators must follow JOINT_NAMES"
        self.torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso")
        self.feet = np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in ("FootR", "FootL")]
        )
        self.sole_sites = np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n) for n in ("soleR", "soleL")]
        )

    def sensor(self, name: str) -> slice:
        sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, name)
        adr = self.model.sensor_adr[sid]
        return slice(adr, adr + self.model.sensor_dim[sid])

    @cached_property
    def total_mass(self) -> float:
        return float(self.model.body_subtreemass[self.torso])


def pose_on_ground(
    model: mujoco.MjModel, terrain: Terrain, joint_angles: np.ndarray, x: float = 0.0,
    y: float = 0.0, yaw: float = 0.0, clearance: float = 0.0005,
) -> np.ndarray:  # fmt: skip
    """qpos that puts the robot in ``joint_angles`` with the left sole flat and the lowest sole
    ``clearance`` m above the ground at (x, y), heading ``yaw`` rad."""
    idx = RobotIndex(model)
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    data.qpos[3:7] = (1, 0, 0, 0)
    data.qpos[idx.joint_qpos] = joint_angles
    mujoco.mj_kinematics(model, data)
    foot_rot = data.xmat[idx.feet[1]].reshape(3, 3)
    torso_rot = foot_rot.T  # rotate the torso so that the foot frame is level
    yaw_rot = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, (yaw_rot @ torso_rot).ravel())
    data.qpos[3:7] = quat
    data.qpos[0:3] = (x, y, 0.0)
    mujoco.mj_kinematics(model, data)
    lowest = np.inf
    for site in idx.sole_sites:
        centre = data.site_xpos[site]
        rot = data.site_xmat[site].reshape(3, 3)
        half = model.site_size[site]
        for sx in (-1, 1):
            for sy in (-1, 1):
                corner = centre + rot @ (half * np.array([sx, sy, -1]))
                ground = float(terrain.height(np.array(corner[0]), np.array(corner[1])))
                # The sole site is 1 mm thicker than the foot box (see _body_xml).
                lowest = min(lowest, corner[2] + 0.001 - ground)
    data.qpos[2] = clearance - lowest
    return data.qpos.copy()
