"""One config object for the LORM environment: every option and its default, with units.

Variants are made with :func:`dataclasses.replace`, never by editing a config in place. Values are
checked when the config is made; a bad value raises ``ValueError`` naming the field and its range.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from lorm.robot.servo import SERVO_MODELS
from lorm.sensors import check_history
from lorm.symmetry import MIRROR_MODES
from lorm.termination import COM_HEIGHT_LIMIT, TILT_LIMIT_DEG
from lorm.terrain import TerrainConfig
from lorm.validate import (
    check_keys,
    flag,
    integer,
    is_finite,
    is_integer,
    is_number,
    nested,
    number,
)

TASKS = ("fast", "track", "command")
SYMMETRY_MODES = ("none", "reference", "reference+state-action")
# What the policy observes: "paper", Table 2's 71-D state (with the command for task command);
# "robot", only what a Darwin-OP measures, with a privileged critic (lorm.envs.robot_obs).
OBSERVATIONS = ("paper", "robot")
INIT_MODES = ("rsi", "fsi")
PUSH_AXES = ("one", "both")
PUSH_RECOVERY = ("imitation", "all")  # what PushConfig.recovery_steps pays in full
COMMAND_REFERENCES = ("grid", "fixed")


@dataclass(frozen=True)
class RewardWeights:
    """Weights of paper Eq. 19 and Eq. 24-25 (defaults: the paper's "Parameter selection")."""

    imitation: float = 0.62  # w_I, Eq. 19
    task: float = 0.38  # w_T, Eq. 19
    joints: float = 0.6  # w_I^t, Eq. 24
    com: float = 0.3  # w_I^c, Eq. 24
    euler: float = 0.1  # w_I^o, Eq. 24
    shoulder_joint: float = 0.05  # w_it for ShoulderR/L, Eq. 25
    leg_joint: float = 0.09  # w_it for the other ten controlled joints, Eq. 25
    heading_penalty: float = 1.0  # magnitude of Loss_y, Eq. 22


@dataclass(frozen=True)
class PushConfig:
    """External force on the torso (paper "External force"): ``duration`` control steps every
    ``interval`` steps, starting at step ``start``.

    With ``random`` and ``axes="one"`` (the paper's "up to 10N from forward and back, or up to 6N
    from the left or right") each push is either fore-aft, uniform in [-force_x, force_x], or
    sideways, uniform in [-force_y, force_y], the axis drawn with equal odds (only axes whose force
    is not zero). With ``axes="both"`` each push draws both components at once. Without
    ``random`` every push is exactly (force_x, force_y).

    ``min_scale`` (ours, not the paper's; 0 = off) keeps random pushes large: each component's size
    is uniform in [min_scale × force, force], either sign with even odds, so that the pushes that
    topple a walk are drawn more often than the paper's uniform draw gives them (at 0.6 every
    fore-aft push is 6-10 N).

    ``recovery_steps`` (ours, not the paper's; 0 = off) frees the legs after a push: for that many
    control steps from each push's start the imitation reward pays in full (R_I = 1 in Eq. 19,
    whatever the pose), so stepping away from the reference cycle to catch a push costs nothing.
    With ``recovery="all"`` the velocity terms pay their maximum too (the command's three terms,
    Eq. 20's 50 L_max, Eq. 21's 1), so that in the window only staying up counts; the heading
    penalty (Eq. 22) stays. Zeroing w_I instead would leave only the task terms, which go negative
    while a push slows the robot, and make a fall pay more than a slow recovery. It changes the
    reward, never the physics, the observations or an evaluation's metrics.

    ``fore_aft_prob`` (ours; 0.5 = the paper's even odds) is, with ``axes="one"``, the odds that a
    random push is fore-aft rather than sideways: the fore-aft pushes are the ones that topple a
    walk, so a training can meet more of them without meeting more pushes in all. At 0.5 the axis
    is drawn exactly as before it existed (the same generator calls), so no trajectory changes.

    ``ramp_steps`` (ours; 0 = off) gives the pushes a curriculum of their own: over the first
    ``ramp_steps`` training samples their forces grow from 0 to full, whatever the
    randomization's ``ramp_steps`` (which grows them otherwise), so that a training can meet
    full-size pushes before the rest of the randomization is at full strength. Outside training
    the pushes are at full size, as every other term."""

    force_x: float = 0.0  # [N] paper: up to 10 N fore-aft
    force_y: float = 0.0  # [N] paper: up to 6 N sideways
    interval: int = 200  # [control steps]
    duration: int = 8  # [control steps]
    start: int = 100  # [control steps] step of the first push
    random: bool = True
    axes: str = "one"  # random pushes: "one" axis at a time (the paper's) or "both" together
    fore_aft_prob: float = 0.5  # with axes "one": the odds of a fore-aft push (the paper's 0.5)
    min_scale: float = 0.0  # random pushes' smallest size, a fraction of force_x / force_y
    recovery_steps: int = 0  # [control steps] imitation pays in full from each push's start
    recovery: str = "imitation"  # what the window pays in full: "imitation" or "all" (+ velocity)
    ramp_steps: int = 0  # [training samples] the pushes' own curriculum, 0 = the randomization's

    def __post_init__(self) -> None:
        if not isinstance(self.axes, str) or self.axes not in PUSH_AXES:
            raise ValueError(
                f"pushes.axes must be one of {', '.join(PUSH_AXES)}; got {self.axes!r}"
            )
        if not isinstance(self.recovery, str) or self.recovery not in PUSH_RECOVERY:
            raise ValueError(
                f"pushes.recovery must be one of {', '.join(PUSH_RECOVERY)}; got {self.recovery!r}"
            )
        for name in ("force_x", "force_y"):
            force = getattr(self, name)
            if not is_finite(force) or abs(force) > 1000:
                raise ValueError(
                    f"pushes.{name} must be a finite force in [-1000, 1000] N; got {force!r}"
                )
        for name in ("interval", "duration", "start", "recovery_steps"):
            if not is_integer(getattr(self, name)):
                raise ValueError(f"pushes.{name} must be an integer; got {getattr(self, name)!r}")
        if not is_integer(self.ramp_steps) or self.ramp_steps < 0:
            raise ValueError(f"pushes.ramp_steps must be an integer >= 0; got {self.ramp_steps!r}")
        flag("pushes.random", self.random)
        if not (is_number(self.fore_aft_prob) and 0.0 <= self.fore_aft_prob <= 1.0):
            raise ValueError(f"pushes.fore_aft_prob must be in [0, 1]; got {self.fore_aft_prob!r}")
        if not (is_number(self.min_scale) and 0.0 <= self.min_scale <= 1.0):
            raise ValueError(f"pushes.min_scale must be in [0, 1]; got {self.min_scale!r}")
        if (
            self.interval < 1
            or self.duration < 0
            or self.duration > self.interval
            or self.start < 0
        ):
            raise ValueError(
                "pushes need interval >= 1, 0 <= duration <= interval and start >= 0; "
                f"got interval={self.interval}, duration={self.duration}, start={self.start}"
            )
        if not 0 <= self.recovery_steps <= self.interval:
            raise ValueError(
                f"pushes.recovery_steps must be in [0, interval={self.interval}] control steps; "
                f"got {self.recovery_steps}"
            )

    @property
    def enabled(self) -> bool:
        return self.force_x != 0.0 or self.force_y != 0.0

    def in_window(self, steps, length: int):
        """(N,) bool for (N,) step counters: whether each step lies within ``length`` control steps
        of a push's start (``duration``: a push acts; ``recovery_steps``: its reward window)."""
        k = steps - self.start
        return (k >= 0) & (k % self.interval < length)


def _tuple(obj, name: str, length: int | None = None, prefix: str = "") -> None:
    """Store a list given for a tuple field (JSON, TOML) as a tuple; check its length."""
    value = getattr(obj, name)
    if isinstance(value, list | np.ndarray):
        value = tuple(value.tolist() if isinstance(value, np.ndarray) else value)
        object.__setattr__(obj, name, value)
    if value is not None and length is not None:
        if not isinstance(value, tuple) or len(value) != length:
            raise ValueError(f"{prefix}{name} must be a list of {length} numbers; got {value!r}")


def _range(obj, name: str, lo: float, hi: float, prefix: str = "") -> None:
    """A (low, high) field: finite, low <= high, both inside [lo, hi]."""
    _tuple(obj, name, 2, prefix)
    if getattr(obj, name) is None:
        raise ValueError(f"{prefix}{name} must be two numbers (low, high); got None")
    a, b = getattr(obj, name)
    if not all(is_finite(v) for v in (a, b)):
        raise ValueError(f"{prefix}{name} must be two finite numbers; got {(a, b)!r}")
    if not lo <= a <= b <= hi:
        raise ValueError(
            f"{prefix}{name} must be (low, high) with {lo} <= low <= high <= {hi}; got {(a, b)!r}"
        )


# [m/s, m/s, rad/s] the commands a config may hold, draw or schedule: v_x, v_y, ω_z in [lo, hi]
COMMAND_LIMITS = ((-1.0, 1.0), (-0.5, 0.5), (-2.0, 2.0))


def _command_in_limits(name: str, command) -> None:
    for value, (lo, hi), axis in zip(command, COMMAND_LIMITS, ("v_x", "v_y", "ω_z"), strict=True):
        if not lo <= value <= hi:
            raise ValueError(
                f"{name}: {axis} {value!r} is outside [{lo:g}, {hi:g}] "
                f"({'rad/s' if axis == 'ω_z' else 'm/s'})"
            )


@dataclass(frozen=True)
class CommandConfig:
    """Velocity commands of task ``command`` (v_x, v_y [m/s] in the heading frame, ω_z [rad/s]).

    Training draws a command at every reset and again every ``resample_min``-``resample_max``
    control steps: all zero with odds ``zero_prob`` (stand: the engine marches in place), else v_x
    uniform in ``vx_range`` and, each with its own odds, v_y uniform in ``vy_range`` and ω_z uniform
    in ``wz_range`` (zero otherwise). Evaluation holds ``fixed`` or follows ``schedule`` (rows of
    time [s], v_x, v_y, ω_z; each row holds until the next).

    The reward of the command (one term per axis) is ``vx_weight r_vx + vy_weight
    exp(-((v̄_y - v_y) / vy_sigma)²) + wz_weight exp(-((ω̄_z - ω_z) / wz_sigma)²)``, dx the torso's
    forward step in its heading frame over one control step dt, v̄_y and ω̄_z averaged over the last
    gait cycle (the body sways sideways and yaws within a cycle). ``vx_kernel="tent"`` (default):
    r_vx = max(0, 1 - |dx - v_x dt| / (max(|v_x|, vx_tent_min) dt)), a constant slope toward the
    command like Eq. 20's (the half-width is max(vx_tent_frac |v_x|, vx_tent_min) dt; with
    ``vx_tent_floor`` < 0 the tent goes on down to that value instead of stopping at 0); ``"gauss"``:
    r_vx = exp(-vx_scale (dx - v_x dt)²), Eq. 21's form, whose slope vanishes far from the command
    (it learned too slowly, docs/RESULTS.md). ``vx_window="cycle"`` replaces dx by the forward
    speed averaged over the last gait cycle times dt (like v̄_y): the step's own dx swings with the
    gait's phase, the cycle mean is the speed the command asks for.

    ``observe_velocity`` appends the robot's own cycle-mean velocity (v̄_x, v̄_y in the heading
    frame [m/s], ω̄_z [rad/s]: what the reward measures) to the observation after the command,
    with the observation noise of the linear and angular velocity when ``obs_noise`` is on: the
    feedback to walk at the commanded speed on ground that changes it (a slope).
    """

    vx_range: tuple[float, float] = (0.0, 0.6)  # [m/s]
    vy_range: tuple[float, float] = (-0.1, 0.1)  # [m/s], positive = left
    wz_range: tuple[float, float] = (-0.5, 0.5)  # [rad/s], positive = counter-clockwise
    zero_prob: float = 0.1  # odds that a draw is the zero command
    still_prob: float = 0.0  # odds that a non-zero draw has v_x = 0 (turn or side step in place)
    lateral_prob: float = 0.3  # odds that a draw has a non-zero v_y
    turn_prob: float = 0.4  # odds that a draw has a non-zero ω_z
    resample_min: int = 100  # [control steps]
    resample_max: int = 300  # [control steps]
    fixed: tuple[float, float, float] | None = None  # hold this command (evaluation)
    schedule: tuple[tuple[float, float, float, float], ...] = ()  # (t [s], v_x, v_y, ω_z) rows
    reference: str = "grid"  # "grid": the engine's cycle for the command; "fixed": the paper's one
    vx_kernel: str = "tent"  # "tent" or "gauss"
    vx_tent_min: float = 0.15  # [m/s] the tent's least half-width
    vx_tent_frac: float = 1.0  # the tent's half-width as a fraction of |v_x| (at least vx_tent_min)
    vx_tent_floor: float = 0.0  # the tent's least value; -1 keeps its slope out to 2 half-widths
    vx_window: str = "step"  # "step": dx of the control step; "cycle": mean over the last cycle
    vx_scale: float = 1e5  # [1/m²] Eq. 21's 1e5 (kernel "gauss")
    vy_sigma: float = 0.05  # [m/s]
    wz_sigma: float = 0.15  # [rad/s]
    vx_weight: float = 0.5
    vy_weight: float = 0.25
    wz_weight: float = 0.25
    observe_velocity: bool = False  # the cycle-mean velocity in the observation (77-D)

    def __post_init__(self) -> None:
        flag("command.observe_velocity", self.observe_velocity)
        for name, (lo, hi) in zip(
            ("vx_range", "vy_range", "wz_range"), COMMAND_LIMITS, strict=True
        ):
            _range(self, name, lo, hi, "command.")
        for name in ("zero_prob", "still_prob", "lateral_prob", "turn_prob"):
            value = getattr(self, name)
            if not (is_number(value) and 0.0 <= value <= 1.0):
                raise ValueError(f"command.{name} must be in [0, 1]; got {value!r}")
        if not (
            is_integer(self.resample_min)
            and is_integer(self.resample_max)
            and 1 <= self.resample_min <= self.resample_max
        ):
            raise ValueError(
                "command.resample_min and resample_max must be integers with "
                f"1 <= min <= max; got {self.resample_min!r}, {self.resample_max!r}"
            )
        _tuple(self, "fixed", 3, "command.")
        if self.fixed is not None and not all(is_finite(v) for v in self.fixed):
            raise ValueError(f"command.fixed must be 3 finite numbers; got {self.fixed!r}")
        if self.fixed is not None:
            _command_in_limits("command.fixed", self.fixed)
        schedule_ok = isinstance(self.schedule, tuple | list) and all(
            isinstance(r, tuple | list) for r in self.schedule
        )
        rows = tuple(tuple(r) for r in self.schedule) if schedule_ok else ()
        object.__setattr__(self, "schedule", rows)
        if not schedule_ok or rows:
            if not schedule_ok or any(
                len(r) != 4 or not all(is_finite(v) for v in r) for r in rows
            ):
                raise ValueError("command.schedule rows must be 4 finite numbers: t, v_x, v_y, ω_z")
            for r in rows:
                _command_in_limits("command.schedule", r[1:])
            times = [r[0] for r in rows]
            if times[0] != 0.0 or any(b <= a for a, b in zip(times, times[1:], strict=False)):
                raise ValueError(
                    f"command.schedule times must start at 0 and increase; got {times}"
                )
        if self.fixed is not None and rows:
            raise ValueError("command.fixed and command.schedule cannot both be given")
        if self.reference not in COMMAND_REFERENCES:
            raise ValueError(
                f"command.reference must be one of {', '.join(COMMAND_REFERENCES)}; "
                f"got {self.reference!r}"
            )
        if self.vx_kernel not in ("tent", "gauss"):
            raise ValueError(f"command.vx_kernel must be tent or gauss; got {self.vx_kernel!r}")
        if self.vx_window not in ("step", "cycle"):
            raise ValueError(f"command.vx_window must be step or cycle; got {self.vx_window!r}")
        for name in ("vx_scale", "vx_tent_min", "vx_tent_frac", "vy_sigma", "wz_sigma"):
            number(f"command.{name}", getattr(self, name), 0.0, 1e12, lo_open=True)
        floor = self.vx_tent_floor
        if not (is_number(floor) and -1.0 <= floor <= 0.0):
            raise ValueError(
                f"command.vx_tent_floor must be in [-1, 0]; got {self.vx_tent_floor!r}"
            )
        for name in ("vx_weight", "vy_weight", "wz_weight"):
            number(f"command.{name}", getattr(self, name), 0.0, 1e6)

    @property
    def random(self) -> bool:
        """Whether commands are drawn at random (training) rather than held or scheduled."""
        return self.fixed is None and not self.schedule


# Standard deviation of the observation noise per part of the 35-D state at obs_noise = 1.
OBS_NOISE_STD: dict[str, float] = {
    "base_pos": 0.005,  # [m]
    "euler": 0.02,  # [rad]
    "lin_vel": 0.05,  # [m/s]
    "ang_vel": 0.1,  # [rad/s]
    "com_pos": 0.005,  # [m]
    "joint_pos": 0.01,  # [rad]
}


@dataclass(frozen=True)
class RandomizationConfig:
    """Domain randomization, drawn per simulation at every reset; every range (1, 1) or 0 is off
    (the default, and what the paper's tasks use). Factors multiply the model's value.

    ``terrains``: draw each episode's ground from these (empty: the config's ``terrain``), each as
    often as the others, or in proportion to ``terrain_weights`` (one weight per terrain, in order).

    ``ramp_steps`` > 0 is a curriculum: over the first ``ramp_steps`` training samples every range
    widens linearly from the model's value to its full width, the latency, observation noise and
    push forces grow from 0, and an episode draws from ``terrains`` (else the first one) with odds
    growing from 0 to 1. Training tells the env how far it is (``LormBatch.curriculum_steps``);
    outside training (or with 0) everything is at full strength.

    ``sensor_ramp`` = (start, end) > (0, 0) gives the robot's input and output its own curriculum
    (ours): the observation latency, the joint offsets, the IMU tilt, the sensor noise and biases
    and the action latency are off until ``start`` training samples and grow linearly to full at
    ``end``, whatever ``ramp_steps`` does; so a network can learn to follow its command with
    perfect sensors first. (0, 0): they follow ``ramp_steps`` like everything else."""

    mass_scale: tuple[float, float] = (1.0, 1.0)  # × every link's mass and inertia
    friction: tuple[float, float] = (1.0, 1.0)  # sliding friction of every contact (model: 1)
    kp_scale: tuple[float, float] = (1.0, 1.0)  # × each servo's position gain (and its bias)
    damping_scale: tuple[float, float] = (1.0, 1.0)  # × each joint's damping
    frictionloss_scale: tuple[float, float] = (1.0, 1.0)  # × each joint's friction loss
    obs_noise: float = 0.0  # × OBS_NOISE_STD, Gaussian noise on the observed robot state
    latency_max: float = 0.0  # [control steps] the new targets apply after U(0, this) of a step
    latency_min: float = 0.0  # [control steps] the least of the draw above (action latency)
    # Robot observation only (LormConfig.observation "robot", lorm.envs.robot_obs), per episode:
    obs_latency: tuple[float, float] = (0.0, 0.0)  # [control steps] the readings' age, U(lo, hi)
    joint_offset: float = 0.0  # [rad] each encoder reads its joint + U(-this, this)
    imu_tilt: tuple[float, float] = (0.0, 0.0)  # [rad] IMU mounting tilt U(lo, hi), random axis
    terrains: tuple[TerrainConfig, ...] = ()
    terrain_weights: tuple[float, ...] = ()  # relative odds of each terrain, () = equal odds
    ramp_steps: int = 0  # [training samples] curriculum length, 0 = full strength from the start
    sensor_ramp: tuple[int, int] = (0, 0)  # [training samples] the sensor model's own curriculum

    def __post_init__(self) -> None:
        if not is_integer(self.ramp_steps) or self.ramp_steps < 0:
            raise ValueError(
                f"randomization.ramp_steps must be an integer >= 0; got {self.ramp_steps!r}"
            )
        ramp = self.sensor_ramp
        if not (
            isinstance(ramp, tuple | list) and len(ramp) == 2 and all(is_integer(r) for r in ramp)
            and 0 <= ramp[0] <= ramp[1] and (ramp[1] > ramp[0] or ramp[1] == 0)
        ):  # fmt: skip
            raise ValueError(
                "randomization.sensor_ramp must be two integers 0 <= start < end training "
                f"samples, or [0, 0] (off); got {self.sensor_ramp!r}"
            )
        object.__setattr__(self, "sensor_ramp", (int(ramp[0]), int(ramp[1])))
        _range(self, "mass_scale", 0.1, 10.0, "randomization.")
        _range(self, "friction", 0.01, 10.0, "randomization.")
        _range(self, "kp_scale", 0.1, 10.0, "randomization.")
        _range(self, "damping_scale", 0.0, 100.0, "randomization.")
        _range(self, "frictionloss_scale", 0.0, 100.0, "randomization.")
        if not (is_number(self.obs_noise) and 0.0 <= self.obs_noise <= 100.0):
            raise ValueError(f"randomization.obs_noise must be in [0, 100]; got {self.obs_noise!r}")
        if not (is_number(self.latency_max) and 0.0 <= self.latency_max <= 1.0):
            raise ValueError(
                f"randomization.latency_max must be in [0, 1] control steps; got {self.latency_max!r}"
            )
        if not (is_number(self.latency_min) and 0.0 <= self.latency_min <= self.latency_max):
            raise ValueError(
                "randomization.latency_min must be in [0, latency_max] control steps; got "
                f"{self.latency_min!r}"
            )
        _range(self, "obs_latency", 0.0, 1.0, "randomization.")
        _range(self, "imu_tilt", 0.0, 0.2, "randomization.")
        if not (is_number(self.joint_offset) and 0.0 <= self.joint_offset <= 0.2):
            raise ValueError(
                f"randomization.joint_offset must be in [0, 0.2] rad; got {self.joint_offset!r}"
            )
        if not isinstance(self.terrains, tuple | list):
            raise ValueError(
                f"randomization.terrains must be a list of terrain tables (name, angle, ...); "
                f"got {self.terrains!r}"
            )
        terrains = tuple(nested("randomization.terrains", t, TerrainConfig) for t in self.terrains)
        if sum(t.name == "uneven" for t in terrains) > 1:
            raise ValueError("randomization.terrains can hold one uneven terrain at most")
        object.__setattr__(self, "terrains", terrains)
        weights = self.terrain_weights
        if isinstance(weights, tuple | list) and len(weights) == 0:
            object.__setattr__(self, "terrain_weights", ())
        else:
            if not isinstance(weights, tuple | list) or len(weights) != len(terrains):
                raise ValueError(
                    f"randomization.terrain_weights must be a list of {len(terrains)} numbers, one "
                    f"per terrain of randomization.terrains; got {weights!r}"
                )
            if not all(is_number(w) and 0.0 <= w <= 1e6 for w in weights) or sum(weights) <= 0:
                raise ValueError(
                    "randomization.terrain_weights must be numbers in [0, 1e6], not all 0; "
                    f"got {list(weights)!r}"
                )
            object.__setattr__(self, "terrain_weights", tuple(float(w) for w in weights))

    @property
    def model_terms(self) -> tuple[str, ...]:
        """The model-parameter ranges that are on (not (1, 1))."""
        names = ("mass_scale", "friction", "kp_scale", "damping_scale", "frictionloss_scale")
        return tuple(n for n in names if tuple(getattr(self, n)) != (1.0, 1.0))


@dataclass(frozen=True)
class LormConfig:
    """Every option of ``lorm/DarwinOP-v0``."""

    task: str = "fast"  # "fast" (Eq. 20), "track" (Eq. 21) or "command" (ours, CommandConfig)
    observation: str = "paper"  # "paper" (Table 2) or "robot" (what the robot measures; command)
    sensor_history: int = 0  # observation "robot": past steps of the sensors the actor sees
    target_speed: float = 0.313  # [m/s] v_t of Eq. 21b, task "track" only
    l_max: float = 0.02  # [m] L_max of Eq. 20, ceiling of the forward step reward
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    servo: str = "webots"  # servo model, see lorm.robot.servo
    init: str = "rsi"  # "rsi" random phase of the reference or "fsi" phase 0
    action_noise_std: float = (
        0.0  # [rad] Gaussian noise on the 12 outputs (paper: 0.01 in training)
    )
    symmetry: str = "reference+state-action"  # "none" | "reference" | "reference+state-action"
    # State mirror at phases 9-17: "exact" (the physical reflection) or "joints" (the paper's:
    # joint angles only). With "joints" the policy sees the same heading error in both halves of
    # the cycle but its action is mirrored, so it cannot steer consistently; "exact" reached
    # 0.5 m/s in half the samples (docs/RESULTS.md "Mirror modes").
    mirror: str = "exact"
    action_scale: float = 0.5  # [rad] a policy output of +-1 is a bias of +-action_scale
    rewards: RewardWeights = field(default_factory=RewardWeights)
    heading_penalty_deg: float = 20.0  # [deg] Eq. 22 band
    com_height_limit: float = COM_HEIGHT_LIMIT  # [m] H_limit of Eq. 28 (lorm.termination)
    tilt_limit_deg: float = TILT_LIMIT_DEG  # [deg] Eq. 28 roll and pitch limit
    heading_limit_deg: float = 60.0  # [deg] ends the episode when the heading leaves +-this
    max_episode_steps: int = 1000  # [control steps] T_limit of Eq. 28 (truncation)
    pushes: PushConfig = field(default_factory=PushConfig)
    substeps: int = 8  # physics steps per 32 ms control step (timestep = 0.032 / substeps)
    command: CommandConfig = field(default_factory=CommandConfig)  # task "command" only
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    seed: int | None = None

    def __post_init__(self) -> None:
        # Nested configs may come as tables (TOML, YAML, JSON, gym.make keyword arguments).
        for name, cls in NESTED.items():
            object.__setattr__(self, name, nested(name, getattr(self, name), cls))

        def choice(name, value, valid):
            if not isinstance(value, str) or value not in valid:
                raise ValueError(f"{name} must be one of {', '.join(valid)}; got {value!r}")

        def positive(name, value, allow_zero=False, at_most=1e6):
            if not is_number(value):
                raise ValueError(f"{name} must be a number; got {value!r}")
            low = ">= 0" if allow_zero else "> 0"
            if not (is_finite(value) and (value >= 0 if allow_zero else value > 0)):
                raise ValueError(f"{name} must be a finite number {low}; got {value!r}")
            if value > at_most:
                raise ValueError(f"{name} must be {low} and <= {at_most:g}; got {value!r}")

        choice("task", self.task, TASKS)
        choice("observation", self.observation, OBSERVATIONS)
        check_history(self.sensor_history, "sensor_history")
        if self.sensor_history and self.observation != "robot":
            raise ValueError(
                f"sensor_history {self.sensor_history} needs observation 'robot'; got observation "
                f"{self.observation!r}"
            )
        if self.observation == "robot" and self.task != "command":
            raise ValueError(f"observation 'robot' needs task command; got task {self.task!r}")
        if self.observation == "robot" and self.command.observe_velocity:
            raise ValueError(
                "observation 'robot' cannot observe the true velocity (command.observe_velocity)"
            )
        choice("init", self.init, INIT_MODES)
        choice("symmetry", self.symmetry, SYMMETRY_MODES)
        choice("mirror", self.mirror, MIRROR_MODES)
        choice("servo", self.servo, tuple(SERVO_MODELS))
        positive("target_speed", self.target_speed, at_most=2.0)  # [m/s]
        positive("l_max", self.l_max, at_most=0.2)  # [m per step]
        positive("action_noise_std", self.action_noise_std, allow_zero=True, at_most=1.0)
        positive("action_scale", self.action_scale, at_most=3.0)
        positive("com_height_limit", self.com_height_limit, allow_zero=True, at_most=1.0)
        for name in ("heading_penalty_deg", "tilt_limit_deg", "heading_limit_deg"):
            value = getattr(self, name)
            if not is_number(value) or not 0 < value <= 180:
                raise ValueError(f"{name} must be in (0, 180] deg; got {value!r}")
        if not is_integer(self.max_episode_steps) or self.max_episode_steps < 1:
            raise ValueError(
                f"max_episode_steps must be an integer >= 1; got {self.max_episode_steps!r}"
            )
        if not is_integer(self.substeps) or not 1 <= self.substeps <= 32:
            raise ValueError(f"substeps must be an integer in [1, 32]; got {self.substeps!r}")
        if self.seed is not None:
            integer("seed", self.seed, 0)
        w = self.rewards
        for f in dataclasses.fields(w):
            positive(f"rewards.{f.name}", getattr(w, f.name), allow_zero=True)
        if abs(w.imitation + w.task - 1.0) > 1e-6:
            raise ValueError(
                f"rewards.imitation + rewards.task must be 1 (paper Eq. 19b); got {w.imitation} + {w.task}"
            )
        if self.task == "command" and self.symmetry == "reference+state-action":
            if self.mirror != "exact":
                raise ValueError(
                    "task command mirrors the command with the state: it needs mirror 'exact'"
                )
        if self.task == "command" and self.symmetry == "reference":
            raise ValueError(
                "task command symmetrizes its reference only with state-action symmetry; "
                "use symmetry 'reference+state-action' or 'none'"
            )

    @property
    def timestep(self) -> float:
        from lorm.robot.constants import CONTROL_DT

        return CONTROL_DT / self.substeps


# The nested configs of LormConfig: an instance or a table of its fields (unknown keys are errors).
NESTED = {
    "terrain": TerrainConfig, "rewards": RewardWeights, "pushes": PushConfig,
    "command": CommandConfig, "randomization": RandomizationConfig,
}  # fmt: skip


def config_from_dict(data: dict) -> LormConfig:
    """Build a config from plain data (a YAML/TOML/JSON mapping); unknown keys are errors."""
    if not isinstance(data, Mapping):
        raise ValueError(f"an env config must be a table of LormConfig fields; got {data!r}")
    check_keys("env config", data, {f.name for f in dataclasses.fields(LormConfig)})
    return LormConfig(**{str(k): v for k, v in data.items()})


def replace_config(cfg: LormConfig, **changes) -> LormConfig:
    """``dataclasses.replace`` for :class:`LormConfig` with the unknown-key error of
    :func:`config_from_dict` instead of a ``TypeError`` (``gym.make`` keyword arguments)."""
    check_keys("LormConfig", changes, {f.name for f in dataclasses.fields(LormConfig)})
    return dataclasses.replace(cfg, **changes)


def config_to_dict(cfg: LormConfig) -> dict:
    return dataclasses.asdict(cfg)
