"""One config object for the LORM environment: every option and its default, with units.

Variants are made with :func:`dataclasses.replace`, never by editing a config in place. Values are
checked when the config is made; a bad value raises ``ValueError`` naming the field and its range.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from lorm.robot.servo import SERVO_MODELS
from lorm.symmetry import MIRROR_MODES
from lorm.terrain import TerrainConfig

TASKS = ("fast", "track")
SYMMETRY_MODES = ("none", "reference", "reference+state-action")
INIT_MODES = ("rsi", "fsi")
PUSH_AXES = ("one", "both")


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
    ``random`` every push is exactly (force_x, force_y)."""

    force_x: float = 0.0  # [N] paper: up to 10 N fore-aft
    force_y: float = 0.0  # [N] paper: up to 6 N sideways
    interval: int = 200  # [control steps]
    duration: int = 8  # [control steps]
    start: int = 100  # [control steps] step of the first push
    random: bool = True
    axes: str = "one"  # random pushes: "one" axis at a time (the paper's) or "both" together

    @property
    def enabled(self) -> bool:
        return self.force_x != 0.0 or self.force_y != 0.0


@dataclass(frozen=True)
class LormConfig:
    """Every option of ``lorm/DarwinOP-v0``."""

    task: str = "fast"  # "fast" (Eq. 20) or "track" (Eq. 21)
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
    com_height_limit: float = 0.12  # [m] H_limit of Eq. 28, centre of mass above the ground
    tilt_limit_deg: float = 45.0  # [deg] Eq. 28 roll and pitch limit
    heading_limit_deg: float = 60.0  # [deg] ends the episode when the heading leaves +-this
    max_episode_steps: int = 1000  # [control steps] T_limit of Eq. 28 (truncation)
    pushes: PushConfig = field(default_factory=PushConfig)
    substeps: int = 8  # physics steps per 32 ms control step (timestep = 0.032 / substeps)
    seed: int | None = None

    def __post_init__(self) -> None:
        def choice(name, value, valid):
            if value not in valid:
                raise ValueError(f"{name} must be one of {', '.join(valid)}; got {value!r}")

        def positive(name, value, allow_zero=False):
            if not (value >= 0 if allow_zero else value > 0):
                raise ValueError(f"{name} must be {'>= 0' if allow_zero else '> 0'}; got {value!r}")

        choice("task", self.task, TASKS)
        choice("init", self.init, INIT_MODES)
        choice("symmetry", self.symmetry, SYMMETRY_MODES)
        choice("mirror", self.mirror, MIRROR_MODES)
        choice("servo", self.servo, tuple(SERVO_MODELS))
        if not isinstance(self.terrain, TerrainConfig):
            raise ValueError(f"terrain must be a TerrainConfig; got {type(self.terrain).__name__}")
        positive("target_speed", self.target_speed)
        positive("l_max", self.l_max)
        positive("action_noise_std", self.action_noise_std, allow_zero=True)
        positive("action_scale", self.action_scale)
        positive("com_height_limit", self.com_height_limit, allow_zero=True)
        for name in ("heading_penalty_deg", "tilt_limit_deg", "heading_limit_deg"):
            value = getattr(self, name)
            if not 0 < value <= 180:
                raise ValueError(f"{name} must be in (0, 180] deg; got {value!r}")
        if not isinstance(self.max_episode_steps, int) or self.max_episode_steps < 1:
            raise ValueError(
                f"max_episode_steps must be an integer >= 1; got {self.max_episode_steps!r}"
            )
        if not isinstance(self.substeps, int) or not 1 <= self.substeps <= 32:
            raise ValueError(f"substeps must be an integer in [1, 32]; got {self.substeps!r}")
        w = self.rewards
        if abs(w.imitation + w.task - 1.0) > 1e-6:
            raise ValueError(
                f"rewards.imitation + rewards.task must be 1 (paper Eq. 19b); got {w.imitation} + {w.task}"
            )
        for f in dataclasses.fields(w):
            positive(f"rewards.{f.name}", getattr(w, f.name), allow_zero=True)
        p = self.pushes
        choice("pushes.axes", p.axes, PUSH_AXES)
        if p.interval < 1 or p.duration < 0 or p.duration > p.interval or p.start < 0:
            raise ValueError(
                "pushes need interval >= 1, 0 <= duration <= interval and start >= 0; "
                f"got interval={p.interval}, duration={p.duration}, start={p.start}"
            )

    @property
    def timestep(self) -> float:
        from lorm.robot.constants import CONTROL_DT

        return CONTROL_DT / self.substeps


def config_from_dict(data: dict) -> LormConfig:
    """Build a config from plain data (a YAML/TOML/JSON mapping); unknown keys are errors."""
    data = dict(data)
    nested = {"terrain": TerrainConfig, "rewards": RewardWeights, "pushes": PushConfig}
    valid = {f.name for f in dataclasses.fields(LormConfig)}
    unknown = set(data) - valid
    if unknown:
        raise ValueError(f"unknown env config keys {sorted(unknown)}; valid keys: {sorted(valid)}")
    for key, cls in nested.items():
        if key in data and isinstance(data[key], dict):
            sub_valid = {f.name for f in dataclasses.fields(cls)}
            bad = set(data[key]) - sub_valid
            if bad:
                raise ValueError(
                    f"unknown {key} keys {sorted(bad)}; valid keys: {sorted(sub_valid)}"
                )
            data[key] = cls(**data[key])
    return LormConfig(**data)


def config_to_dict(cfg: LormConfig) -> dict:
    return dataclasses.asdict(cfg)
