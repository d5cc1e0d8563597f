"""The evaluation conditions of the commanded policy ``walk`` and their targets (issue 10's table).

Each :class:`WalkCondition` is a command, a ground, optionally pushes or a robot unlike the model,
and a pass rule over the per-seed metrics of :func:`lorm.evaluation.metrics.compute_metrics`. A
fall in any episode fails every row. The last row of the issue, a commanded schedule
(:data:`WALK_SCHEDULE`: stand, 0.3 m/s, turn left, 0.5 m/s, stop), passes without a fall.
``bench/evaluate_walk.py`` runs them all on held-out seeds; :func:`walk_score` turns them into the
selection score of ``lorm export --best walk-conditions`` (on the selection seeds).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from lorm.envs.config import LormConfig, PushConfig, RandomizationConfig
from lorm.terrain import TerrainConfig

Metrics = list[dict]


def _accuracy(at_least: float) -> Callable[[Metrics], tuple[float, bool]]:
    def rule(ms: Metrics) -> tuple[float, bool]:
        worst = min(m["tracking_accuracy"] for m in ms)
        return worst, worst >= at_least

    rule.__doc__ = f"tracking accuracy >= {at_least:.0%} in every episode"
    return rule


def _yaw_rate_within(fraction: float) -> Callable[[Metrics], tuple[float, bool]]:
    def rule(ms: Metrics) -> tuple[float, bool]:
        errs = [abs(m["mean_yaw_rate_radps"] - m["command"][2]) / abs(m["command"][2]) for m in ms]
        return max(errs), max(errs) <= fraction

    rule.__doc__ = f"mean yaw rate within {fraction:.0%} of the command in every episode"
    return rule


def _vy_within(tol: float) -> Callable[[Metrics], tuple[float, bool]]:
    def rule(ms: Metrics) -> tuple[float, bool]:
        errs = [abs(m["mean_body_vy_mps"] - m["command"][1]) for m in ms]
        return max(errs), max(errs) <= tol

    rule.__doc__ = f"mean sideways speed within {tol} m/s of the command in every episode"
    return rule


def _speed_at_least(v: float) -> Callable[[Metrics], tuple[float, bool]]:
    def rule(ms: Metrics) -> tuple[float, bool]:
        worst = min(m["mean_body_vx_mps"] for m in ms)
        return worst, worst >= v

    rule.__doc__ = f"mean forward speed >= {v} m/s in every episode"
    return rule


def _vx_within(tol: float) -> Callable[[Metrics], tuple[float, bool]]:
    def rule(ms: Metrics) -> tuple[float, bool]:
        errs = [abs(m["mean_body_vx_mps"] - m["command"][0]) for m in ms]
        return max(errs), max(errs) <= tol

    rule.__doc__ = f"mean forward speed within {tol} m/s of the command in every episode"
    return rule


def _both(first, second) -> Callable[[Metrics], tuple[float, bool]]:
    """Both rules; the value is the first's."""

    def rule(ms: Metrics) -> tuple[float, bool]:
        value, ok = first(ms)
        return value, ok and second(ms)[1]

    rule.__doc__ = f"{first.__doc__}, and {second.__doc__}"
    return rule


def _stays_within(metres: float) -> Callable[[Metrics], tuple[float, bool]]:
    def rule(ms: Metrics) -> tuple[float, bool]:
        worst = max(m["net_displacement_m"] for m in ms)
        return worst, worst < metres

    rule.__doc__ = f"the torso ends less than {metres} m from where it started in every episode"
    return rule


def _no_fall(ms: Metrics) -> tuple[float, bool]:
    """no fall in any episode"""
    falls = sum(bool(m["fell"]) for m in ms)
    return float(falls), falls == 0


@dataclass(frozen=True)
class WalkCondition:
    name: str
    command: tuple[float, float, float]
    rule: Callable[[Metrics], tuple[float, bool]]
    target: str  # the target as issue 10 states it
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    pushes: PushConfig = field(default_factory=PushConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)

    def config(self, trained: LormConfig) -> LormConfig:
        from lorm.evaluation.runner import evaluation_config

        cmd = dataclasses.replace(trained.command, fixed=self.command, schedule=())
        randomization = self.randomization
        if trained.observation == "robot":  # the sensors stay as noisy as in training
            randomization = dataclasses.replace(
                randomization, obs_noise=trained.randomization.obs_noise
            )
        return evaluation_config(
            trained, command=cmd, terrain=self.terrain, pushes=self.pushes,
            randomization=randomization,
        )  # fmt: skip

    def judge(self, metrics: Metrics) -> tuple[float, bool]:
        value, ok = self.rule(metrics)
        return value, ok and not any(m["fell"] for m in metrics)


def _robot(**terms) -> RandomizationConfig:
    return RandomizationConfig(**{k: (v, v) for k, v in terms.items()})


SLOPE = 0.1  # [rad]
PAPER_PUSHES = PushConfig(force_x=10.0, force_y=6.0, interval=200, duration=8, start=100)

WALK_CONDITIONS: tuple[WalkCondition, ...] = (
    *(
        WalkCondition(f"plain vx={v}", (v, 0.0, 0.0), _accuracy(0.95), ">= 95 %, no fall")
        for v in (0.1, 0.2, 0.3, 0.4)
    ),
    WalkCondition("plain vx=0.6", (0.6, 0.0, 0.0), _accuracy(0.90), ">= 90 %, no fall"),
    WalkCondition("vx=0.2 wz=+0.3", (0.2, 0.0, 0.3), _yaw_rate_within(0.2), "yaw rate ±20 %"),
    WalkCondition("vx=0.2 wz=-0.3", (0.2, 0.0, -0.3), _yaw_rate_within(0.2), "yaw rate ±20 %"),
    WalkCondition("vx=0.1 vy=+0.05", (0.1, 0.05, 0.0), _vy_within(0.02), "v_y ±0.02 m/s"),
    WalkCondition("vx=0.1 vy=-0.05", (0.1, -0.05, 0.0), _vy_within(0.02), "v_y ±0.02 m/s"),
    WalkCondition(
        "slope-up 0.1 vx=0.3",
        (0.3, 0.0, 0.0),
        _accuracy(0.94),
        ">= 94 %, no fall",
        terrain=TerrainConfig("slope-up", angle=SLOPE),
    ),  # fmt: skip
    WalkCondition(
        "slope-down 0.1 vx=0.3",
        (0.3, 0.0, 0.0),
        _accuracy(0.89),
        ">= 89 %, no fall",
        terrain=TerrainConfig("slope-down", angle=SLOPE),
    ),  # fmt: skip
    WalkCondition(
        "slope series vx=0.3",
        (0.3, 0.0, 0.0),
        _accuracy(0.95),
        ">= 95 %, no fall",
        terrain=TerrainConfig("slopes", angle=SLOPE),
    ),  # fmt: skip
    WalkCondition(
        "uneven 2 cm vx=0.3",
        (0.3, 0.0, 0.0),
        _accuracy(0.95),
        ">= 95 %, no fall",
        terrain=TerrainConfig("uneven", amplitude=0.02, seed=0),
    ),  # fmt: skip
    WalkCondition(
        "uneven 2 cm vx=0.6",
        (0.6, 0.0, 0.0),
        _speed_at_least(0.453),
        ">= 0.453 m/s, no fall",
        terrain=TerrainConfig("uneven", amplitude=0.02, seed=0),
    ),  # fmt: skip
    WalkCondition(
        "pushes 10/6 N vx=0.3", (0.3, 0.0, 0.0), _no_fall, "no fall", pushes=PAPER_PUSHES
    ),
    *(
        WalkCondition(
            f"{label} vx=0.3",
            (0.3, 0.0, 0.0),
            _accuracy(0.90),
            ">= 90 %, no fall",
            randomization=_robot(**{term: value}),
        )  # fmt: skip
        for label, term, value in (
            ("mass x0.9", "mass_scale", 0.9),
            ("mass x1.1", "mass_scale", 1.1),
            ("friction 0.5", "friction", 0.5),
            ("friction 1.5", "friction", 1.5),
            ("kp x0.8", "kp_scale", 0.8),
            ("kp x1.2", "kp_scale", 1.2),
        )
    ),
)


def _sensors(obs_latency_ms=0.0, action_latency_ms=0.0, joint_offset_deg=0.0, imu_tilt_deg=0.0):
    """A robot-observation evaluation's latencies and calibration (lorm.envs.robot_obs), each at
    the given size: latencies in ms (one control step = 32 ms), joint offsets drawn U(±this) per
    joint and episode, the IMU tilted by this about an axis drawn per episode."""
    import math

    from lorm.robot.constants import CONTROL_DT

    obs, act = obs_latency_ms / 1000 / CONTROL_DT, action_latency_ms / 1000 / CONTROL_DT
    tilt = math.radians(imu_tilt_deg)
    return dict(
        obs_latency=(obs, obs), latency_min=act, latency_max=act,
        joint_offset=math.radians(joint_offset_deg), imu_tilt=(tilt, tilt),
    )  # fmt: skip


# The rows a walk on robot observations adds (what a robot owner asks first: late and
# miscalibrated sensors, standing, backward, turning and stepping in place). The sensor noise of
# training stays on in every row of such a walk (lorm.evaluation.runner.evaluation_config).
ROBOT_CONDITIONS: tuple[WalkCondition, ...] = (
    WalkCondition(
        "obs latency 32 ms vx=0.3", (0.3, 0.0, 0.0), _accuracy(0.90), ">= 90 %, no fall",
        randomization=RandomizationConfig(**_sensors(obs_latency_ms=32)),
    ),
    WalkCondition(
        "obs latency 32 ms slope series vx=0.3", (0.3, 0.0, 0.0), _accuracy(0.90),
        ">= 90 %, no fall", terrain=TerrainConfig("slopes", angle=SLOPE),
        randomization=RandomizationConfig(**_sensors(obs_latency_ms=32)),
    ),
    WalkCondition(
        "latency 16+16 ms vx=0.3", (0.3, 0.0, 0.0), _accuracy(0.90), ">= 90 %, no fall",
        randomization=RandomizationConfig(**_sensors(obs_latency_ms=16, action_latency_ms=16)),
    ),
    WalkCondition(
        "offsets 2.9 deg tilt 2 deg vx=0.3", (0.3, 0.0, 0.0), _accuracy(0.90), ">= 90 %, no fall",
        randomization=RandomizationConfig(**_sensors(joint_offset_deg=2.9, imu_tilt_deg=2.0)),
    ),
    WalkCondition("stand", (0.0, 0.0, 0.0), _stays_within(0.1), "moves < 0.1 m, no fall"),
    WalkCondition("backward vx=-0.1", (-0.1, 0.0, 0.0), _vx_within(0.03), "v_x ±0.03 m/s"),
    *(
        WalkCondition(
            f"turn in place wz={wz:+g}", (0.0, 0.0, wz),
            _both(_yaw_rate_within(0.2), _vx_within(0.03)), "yaw rate ±20 %, v_x ±0.03 m/s",
        )
        for wz in (0.4, -0.4)
    ),
    *(
        WalkCondition(
            f"side step in place vy={vy:+g}", (0.0, vy, 0.0),
            _both(_vy_within(0.02), _vx_within(0.03)), "v_y ±0.02 m/s, v_x ±0.03 m/s",
        )
        for vy in (0.05, -0.05)
    ),
)  # fmt: skip


def sensor_changes(
    obs_latency_ms=None, action_latency_ms=None, joint_offset_deg=None, imu_tilt_deg=None
) -> dict:
    """The RandomizationConfig fields of the sensor options that are given (not None): what
    ``--obs-latency MS``, ``--action-latency MS``, ``--joint-offsets DEG`` and ``--imu-tilt DEG``
    of ``lorm eval`` and ``bench/evaluate_walk.py`` set in every episode (each drawn per episode by
    the seed where it is a draw: the offsets per joint, the tilt's axis)."""
    given = {"obs_latency_ms": obs_latency_ms, "action_latency_ms": action_latency_ms,
             "joint_offset_deg": joint_offset_deg, "imu_tilt_deg": imu_tilt_deg}  # fmt: skip
    fields = {"obs_latency_ms": ("obs_latency",), "action_latency_ms": ("latency_min", "latency_max"),
              "joint_offset_deg": ("joint_offset",), "imu_tilt_deg": ("imu_tilt",)}  # fmt: skip
    out = {}
    for name, value in given.items():
        if value is not None:
            full = _sensors(**{name: value})
            out.update({f: full[f] for f in fields[name]})
    return out


# The sensor options of ``lorm eval`` and ``bench/evaluate_walk.py``, one table for both:
# (flag, keyword of sensor_changes and argparse dest, unit, largest value, meaning).
SENSOR_OPTIONS: tuple[tuple[str, str, str, float, str], ...] = (
    ("--obs-latency", "obs_latency_ms", "MS", 32.0, "the sensor readings are this old"),
    ("--action-latency", "action_latency_ms", "MS", 32.0, "the new joint targets apply this late"),
    ("--joint-offsets", "joint_offset_deg", "DEG", 10.0,
     "encoder offsets drawn U(±this) per joint by the seed"),
    ("--imu-tilt", "imu_tilt_deg", "DEG", 10.0,
     "the IMU tilted by this, about an axis drawn by the seed"),
)  # fmt: skip


def add_sensor_arguments(parser) -> None:
    """Add :data:`SENSOR_OPTIONS` to an argparse parser (read by :func:`sensor_changes_from_args`)."""
    for flag, dest, unit, most, what in SENSOR_OPTIONS:
        parser.add_argument(
            flag, dest=dest, type=float, metavar=unit, default=None,
            help=f"walks on robot observations: {what}, in [0, {most:g}] {unit.lower()} "
            "(default 0)",
        )  # fmt: skip


def sensor_changes_from_args(args, config: LormConfig, policy_name: str) -> dict:
    """:func:`sensor_changes` of the options ``args`` holds (absent ones count as not given);
    ``ValueError``, one line naming the flag, for a value out of its range or for a policy whose
    ``config`` does not observe the robot's sensors."""
    given = {dest: getattr(args, dest, None) for _, dest, _, _, _ in SENSOR_OPTIONS}
    for flag, dest, unit, most, _ in SENSOR_OPTIONS:
        value = given[dest]
        if value is None:
            continue
        if config.observation != "robot":
            raise ValueError(
                f"{flag} {value:g}: sensor latency and calibration apply to walks on robot "
                f"observations; {policy_name!r} observes {config.observation!r}"
            )
        if not (np.isfinite(value) and 0.0 <= value <= most):
            raise ValueError(f"{flag} {value:g}: must be in [0, {most:g}] {unit.lower()}")
    return sensor_changes(**given)


def with_sensor_changes(conditions, changes: dict) -> tuple[WalkCondition, ...]:
    """``conditions`` with ``changes`` (:func:`sensor_changes`) in each row's randomization."""
    return tuple(
        dataclasses.replace(c, randomization=dataclasses.replace(c.randomization, **changes))
        for c in conditions
    )


def conditions_for(config: LormConfig) -> tuple[WalkCondition, ...]:
    """The rows a commanded walk is judged on: :data:`WALK_CONDITIONS`, and for a walk on robot
    observations :data:`ROBOT_CONDITIONS` after them."""
    if config.observation == "robot":
        return WALK_CONDITIONS + ROBOT_CONDITIONS
    return WALK_CONDITIONS


def _label(policy, speed_loop) -> str:
    """The episodes' policy label: its name, and "+ speed loop" when the loop runs."""
    return policy.name if speed_loop is None else f"{policy.name} + speed loop"


def evaluate_conditions(
    policy,
    seeds: tuple[int, ...],
    steps: int = 1440,
    conditions=None,
    log=None,
    start_phases: tuple[int, ...] | None = None,
    speed_loop=None,
) -> list[dict]:
    """Run every condition on ``seeds`` (episode i from ``start_phases[i]`` if given, else from
    the phase its seed draws), with ``speed_loop`` (a :class:`lorm.speed_loop.SpeedLoopConfig`)
    between command and policy if given; one result dict per condition."""
    from lorm.evaluation.metrics import compute_metrics
    from lorm.evaluation.runner import run_episodes

    if conditions is None:
        conditions = conditions_for(policy.env_config)
    results = []
    for cond in conditions:
        episodes = run_episodes(policy, cond.config(policy.env_config), steps, seeds,
                                _label(policy, speed_loop), start_phases=start_phases,
                                speed_loop=speed_loop)  # fmt: skip
        metrics = [compute_metrics(r) for r, _ in episodes]
        value, ok = cond.judge(metrics)
        row = {
            "condition": cond.name,
            "command": list(cond.command),
            "target": cond.target,
            "rule": cond.rule.__doc__,
            "value": value,
            "passed": ok,
            "falls": sum(bool(m["fell"]) for m in metrics),
            "seeds": list(seeds),
            "start_phases": [info["start_phase"] for _, info in episodes],
            "mean_body_vx_mps": float(np.mean([m["mean_body_vx_mps"] for m in metrics])),
            "mean_body_vy_mps": float(np.mean([m["mean_body_vy_mps"] for m in metrics])),
            "mean_yaw_rate_radps": float(np.mean([m["mean_yaw_rate_radps"] for m in metrics])),
            "tracking_accuracy": [m["tracking_accuracy"] for m in metrics],
            "fell": [bool(m["fell"]) for m in metrics],
            "episodes_met": [cond.judge([m])[1] for m in metrics],  # each episode by the rule
        }
        errors = [info["odometry_error"] for _, info in episodes if "odometry_error" in info]
        if errors:
            row["odometry_error_mps"] = odometry_error_summary(np.concatenate(errors))
        results.append(row)
        if log is not None:
            log(row)
    return results


def odometry_error_summary(error: np.ndarray) -> dict:
    """(k, 2) leg odometry minus true cycle-mean (v_x, v_y) [m/s] -> mean (the bias), mean |e|
    and the 95th percentile of |e|, each [v_x, v_y], rounded to the millimetre per second."""
    if len(error) == 0:
        return {"bias": None, "mean_abs": None, "p95_abs": None}
    r = lambda a: [round(float(v), 3) for v in a]  # noqa: E731
    return {"bias": r(error.mean(0)), "mean_abs": r(np.abs(error).mean(0)),
            "p95_abs": r(np.percentile(np.abs(error), 95, axis=0))}  # fmt: skip


def odometry_table(results: list[dict]) -> str:
    """Markdown: each row's leg odometry error (rows without one are left out)."""
    lines = [
        "| condition | bias v_x | bias v_y | mean abs v_x | mean abs v_y | p95 abs v_x | "
        "p95 abs v_y |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        e = r.get("odometry_error_mps")
        if not e or e["bias"] is None:
            continue
        cells = [f"{v:+.3f}" for v in e["bias"]] + [
            f"{v:.3f}" for v in e["mean_abs"] + e["p95_abs"]
        ]
        lines.append(f"| {r['condition']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) if len(lines) > 2 else ""


def markdown_table(results: list[dict]) -> str:
    lines = [
        "| condition | command (v_x, v_y, ω_z) | target | worst episode | mean v_x | mean v_y | "
        "mean ω_z | falls | episodes met | met |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in results:
        c = ", ".join(f"{v:g}" for v in r["command"])
        lines.append(
            f"| {r['condition']} | ({c}) | {r['target']} | {r['value']:.3f} | "
            f"{r['mean_body_vx_mps']:.3f} | {r['mean_body_vy_mps']:+.3f} | "
            f"{r['mean_yaw_rate_radps']:+.3f} | {r['falls']}/{len(r['seeds'])} | "
            f"{sum(r['episodes_met'])}/{len(r['seeds'])} | {'yes' if r['passed'] else '**no**'} |"
        )
    return "\n".join(lines)


# (t [s], v_x [m/s], v_y [m/s], ω_z [rad/s]) rows, each held until the next: the schedule,
# also written out as examples/walk-schedule.txt (tests/test_command.py checks the two agree).
WALK_SCHEDULE: tuple[tuple[float, float, float, float], ...] = (
    (0.0, 0.0, 0.0, 0.0),
    (6.0, 0.3, 0.0, 0.0),
    (16.0, 0.3, 0.0, 0.3),
    (24.0, 0.5, 0.0, 0.0),
    (38.0, 0.0, 0.0, 0.0),
)
SCHEDULE_NAME = "schedule: stand, 0.3 m/s, turn left, 0.5 m/s, stop"


def evaluate_schedule(
    policy,
    seeds: tuple[int, ...],
    steps: int = 1440,
    schedule=WALK_SCHEDULE,
    start_phases: tuple[int, ...] | None = None,
    speed_loop=None,
) -> tuple[dict, list]:
    """Run the commanded ``schedule`` on ``seeds`` (and ``start_phases`` and ``speed_loop``, as
    :func:`evaluate_conditions`): its result dict (passed: no fall in any episode) and the
    episodes (rollout, info) for plotting."""
    from lorm.evaluation.runner import evaluation_config, run_episodes

    trained = policy.env_config
    cfg = evaluation_config(
        trained, command=dataclasses.replace(trained.command, fixed=None, schedule=schedule)
    )
    episodes = run_episodes(policy, cfg, steps, seeds, _label(policy, speed_loop),
                            start_phases=start_phases, speed_loop=speed_loop)  # fmt: skip
    falls = sum(r.fall_step is not None for r, _ in episodes)
    result = {"condition": SCHEDULE_NAME, "falls": falls, "seeds": list(seeds),
              "start_phases": [info["start_phase"] for _, info in episodes],
              "episodes_met": [r.fall_step is None for r, _ in episodes],
              "passed": falls == 0}  # fmt: skip
    return result, episodes


def walk_score(results: list[dict], schedule: dict) -> float:
    """The selection score of the issue's rows: the fraction met (every condition and the
    schedule), plus 0.01 × the mean tracking accuracy over every condition's episodes that have
    one (a fallen episode counts 0, accuracies clipped to [0, 1]; standing, turning or stepping
    in place has none) to order policies that meet as many; that term
    is below one row's worth (1/22), so a row met always outweighs it."""
    met = sum(bool(r["passed"]) for r in results) + bool(schedule["passed"])
    accuracies = [
        0.0 if fell else min(1.0, max(0.0, acc))
        for r in results
        for acc, fell in zip(r["tracking_accuracy"], r["fell"], strict=True)
        if acc is not None or fell  # rows without a forward command have no accuracy
    ]
    return met / (len(results) + 1) + 0.01 * float(np.mean(accuracies))
