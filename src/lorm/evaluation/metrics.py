"""The evaluation metrics contract: pure functions of a recorded :class:`Rollout`.

The metrics are those the LORM paper reports in its RESULTS section (Fig. 13, Fig. 14, Tables 6-9):
average speed, forward distance, absolute and relative lateral deviation, maximum heading
(Euler-angle) deviation, and speed-tracking accuracy. E.g. the paper's fast plain walk: 22.48 m in
1,440 steps of 0.032 s = 0.488 m/s, absolute deviation 0.31 m, relative deviation 1.4 %, max
heading deviation 16.2 deg; uphill tracking of 0.313 m/s at 0.295 m/s = 94 % accuracy.

Frame: everything is measured in the **start frame** -- origin at the torso position at step 0,
x axis along the start yaw (heading), z up. "Forward" is +x of that frame and "lateral" is its y,
so a robot that starts facing any direction and walks straight ahead has lateral deviation 0.

Contract of :func:`compute_metrics` (all plain Python types; ``None`` serialises to JSON null):

=============================  ==================================================================
key                            meaning
=============================  ==================================================================
steps                          control steps run (int)
control_dt                     s per control step
duration_s                     ``steps * control_dt``, s
forward_distance_m             start-frame x of the torso at the last step, m (negative = backward)
mean_speed_mps                 ``forward_distance_m / duration_s``, m/s (None if duration is 0)
distance_per_step_m            ``forward_distance_m / steps``, m (paper's x_t; None if steps is 0)
abs_lateral_deviation_m        ``|y|`` at the last step, start frame, m
max_lateral_deviation_m        ``max_k |y_k|``, m
relative_deviation             ``abs_lateral_deviation_m / forward_distance_m`` (fraction, not %);
                               None when forward distance <= MIN_FORWARD_M = 1e-6 m (undefined
                               for no forward progress; inf is not valid JSON)
max_heading_deviation_deg      ``max_k |wrap(yaw_k - yaw_0)|``, deg, wrapped to [-180, 180]
fell                           True if the episode ended by a fall
fall_step                      control step of the fall (int) or None
target_speed_mps               commanded speed, m/s, or None
tracking_accuracy              ``1 - |mean_speed - target| / target`` (paper Fig. 14), or None when
                               there is no (positive) target
terrain                        terrain name (str)
seed                           reset seed (int) or None
=============================  ==================================================================

Rollouts of task "command" (``rollout.command`` not None) add :data:`COMMAND_METRIC_KEYS`:

=============================  ==================================================================
command                        [v_x, v_y, ω_z] when one command held the whole episode, else None
mean_body_vx_mps               mean forward velocity in the robot's own heading frame, m/s: the
                               torso's step displacements rotated by the heading of each step
mean_body_vy_mps               the same sideways (positive = left), m/s
mean_yaw_rate_radps            unwrapped yaw change / duration, rad/s
net_displacement_m             horizontal distance between the torso's first and last positions, m
                               (how far a robot asked to stand has drifted)
=============================  ==================================================================

and their ``target_speed_mps`` is the command's v_x, ``tracking_accuracy``
``1 - |mean_body_vx - v_x| / v_x``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from lorm.evaluation.rollout import Rollout
from lorm.robot.state import wrap_angle  # noqa: F401  (part of this module's API)

METRIC_KEYS: tuple[str, ...] = (
    "steps",
    "control_dt",
    "duration_s",
    "forward_distance_m",
    "mean_speed_mps",
    "distance_per_step_m",
    "abs_lateral_deviation_m",
    "max_lateral_deviation_m",
    "relative_deviation",
    "max_heading_deviation_deg",
    "fell",
    "fall_step",
    "target_speed_mps",
    "tracking_accuracy",
    "terrain",
    "seed",
)

COMMAND_METRIC_KEYS: tuple[str, ...] = (
    "command",
    "mean_body_vx_mps",
    "mean_body_vy_mps",
    "mean_yaw_rate_radps",
    "net_displacement_m",
)

# Forward distances at or below this (m) count as "no forward progress": relative deviation is None.
MIN_FORWARD_M = 1e-6

# Keys that are identifiers, not quantities: never averaged by :func:`aggregate`.
_NON_NUMERIC_KEYS = ("terrain", "seed")


def start_frame_positions(rollout: Rollout) -> np.ndarray:
    """(n, 2) torso (x, y) in the start frame, m: origin at step 0, x along the start yaw.

    ``p_start = R(-yaw_0) (p_world - p_world[0])`` in the horizontal plane (paper Fig. 13A).
    """
    yaw0 = float(rollout.euler[0, 2])
    c, s = math.cos(yaw0), math.sin(yaw0)
    d = rollout.base_pos[:, :2] - rollout.base_pos[0, :2]
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)


def start_frame_velocity(rollout: Rollout) -> np.ndarray:
    """(n, 3) torso linear velocity in the start frame, m/s (x forward, y lateral, z up)."""
    yaw0 = float(rollout.euler[0, 2])
    c, s = math.cos(yaw0), math.sin(yaw0)
    v = rollout.base_lin_vel
    return np.stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1], v[:, 2]], axis=1)


def heading_deviation_rad(rollout: Rollout) -> np.ndarray:
    """(n,) yaw relative to the start yaw, rad, wrapped to [-pi, pi) (paper Fig. 13B)."""
    return wrap_angle(rollout.euler[:, 2] - rollout.euler[0, 2])


def forward_speed(rollout: Rollout, window_steps: int = 18) -> tuple[np.ndarray, np.ndarray]:
    """Forward speed averaged over a sliding window, m/s (paper Fig. 14).

    ``v_k = (x_k - x_{k-w}) / (w * control_dt)`` for ``k = w..steps`` with x in the start frame;
    the default ``w = 18`` steps is one reference gait cycle (``constants.NUM_PHASES``). If the
    episode is shorter than the window the window shrinks to ``steps``.

    Returns:
        (t, v): times ``k * control_dt`` in s and speeds in m/s; empty if ``steps == 0``.
    """
    if window_steps < 1:
        raise ValueError(f"window_steps must be >= 1, got {window_steps}")
    w = min(int(window_steps), rollout.steps)
    if w == 0:
        return np.zeros(0), np.zeros(0)
    x = start_frame_positions(rollout)[:, 0]
    v = (x[w:] - x[:-w]) / (w * rollout.control_dt)
    return rollout.time[w:], v


def body_velocities(rollout: Rollout, window_steps: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(t, v): per-step body velocities (v_x, v_y in the robot's heading frame [m/s], yaw rate
    [rad/s]), (steps, 3), averaged over a sliding window of ``window_steps`` steps (times at its
    end). Each step's displacement is rotated by the mean heading over that step."""
    yaw = np.unwrap(rollout.euler[:, 2])
    mid = 0.5 * (yaw[1:] + yaw[:-1])
    d = np.diff(rollout.base_pos[:, :2], axis=0)
    c, s = np.cos(mid), np.sin(mid)
    v = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], np.diff(yaw)], axis=1)
    v /= rollout.control_dt
    w = max(1, min(int(window_steps), len(v)))
    if len(v) == 0:
        return np.zeros(0), np.zeros((0, 3))
    kernel = np.ones(w) / w
    smooth = np.stack([np.convolve(v[:, j], kernel, mode="valid") for j in range(3)], axis=1)
    return rollout.time[w:], smooth


def _command_metrics(rollout: Rollout) -> dict:
    cmd = rollout.command
    held = bool(np.all(cmd == cmd[0]))
    _, v = body_velocities(rollout)
    mean = v.mean(axis=0) if len(v) else np.full(3, np.nan)
    return {
        "command": [float(x) for x in cmd[0]] if held else None,
        "mean_body_vx_mps": None if not len(v) else float(mean[0]),
        "mean_body_vy_mps": None if not len(v) else float(mean[1]),
        "mean_yaw_rate_radps": None if not len(v) else float(mean[2]),
        "net_displacement_m": float(
            np.hypot(*(rollout.base_pos[-1, :2] - rollout.base_pos[0, :2]))
        ),
    }


def compute_metrics(rollout: Rollout) -> dict:
    """The metrics dict of one rollout; keys are exactly :data:`METRIC_KEYS` (see module doc),
    plus :data:`COMMAND_METRIC_KEYS` for a rollout with a command."""
    pos = start_frame_positions(rollout)
    steps = rollout.steps
    duration = rollout.duration_s
    forward = float(pos[-1, 0])
    lateral = np.abs(pos[:, 1])
    abs_lat = float(lateral[-1])
    speed = forward / duration if duration > 0 else None
    target = rollout.target_speed_mps
    extra = _command_metrics(rollout) if rollout.command is not None else {}
    tracked = extra.get("mean_body_vx_mps", speed) if extra else speed
    if target is not None and target > 0 and tracked is not None:
        accuracy: float | None = 1.0 - abs(tracked - target) / target
    else:
        accuracy = None
    heading = np.abs(heading_deviation_rad(rollout))
    return {
        "steps": int(steps),
        "control_dt": float(rollout.control_dt),
        "duration_s": float(duration),
        "forward_distance_m": forward,
        "mean_speed_mps": None if speed is None else float(speed),
        "distance_per_step_m": forward / steps if steps > 0 else None,
        "abs_lateral_deviation_m": abs_lat,
        "max_lateral_deviation_m": float(lateral.max()),
        "relative_deviation": abs_lat / forward if forward > MIN_FORWARD_M else None,
        "max_heading_deviation_deg": float(np.degrees(heading.max())),
        "fell": rollout.fall_step is not None,
        "fall_step": rollout.fall_step,
        "target_speed_mps": None if target is None else float(target),
        "tracking_accuracy": None if accuracy is None else float(accuracy),
        "terrain": rollout.terrain,
        "seed": rollout.seed,
        **extra,
    }


def aggregate(metrics_list: Sequence[Mapping]) -> dict:
    """Statistics of each numeric metric over several rollouts (e.g. seeds).

    Returns ``{key: {"mean", "std", "min", "max", "n"}}`` for every key of :data:`METRIC_KEYS`
    except ``terrain`` and ``seed``, plus ``"num_rollouts"`` (int) and ``"seeds"`` (list).
    ``std`` is the population standard deviation (ddof = 0). ``None`` values are skipped and
    ``n`` counts the values used (all stats are None when ``n == 0``). Booleans count as 0/1, so
    ``fell["mean"]`` is the fall rate.
    """
    if not metrics_list:
        raise ValueError("aggregate() needs at least one metrics dict, got an empty sequence")
    out: dict = {"num_rollouts": len(metrics_list), "seeds": [m.get("seed") for m in metrics_list]}
    keys = METRIC_KEYS + tuple(k for k in COMMAND_METRIC_KEYS[1:] if k in metrics_list[0])
    for key in keys:
        if key in _NON_NUMERIC_KEYS:
            continue
        values = [float(m[key]) for m in metrics_list if m.get(key) is not None]
        if values:
            arr = np.asarray(values)
            out[key] = {
                "mean": float(arr.mean()),
                "std": float(arr.std()),
                "min": float(arr.min()),
                "max": float(arr.max()),
                "n": len(values),
            }
        else:
            out[key] = {"mean": None, "std": None, "min": None, "max": None, "n": 0}
    return out


def _fmt(value: object, fmt: str, scale: float = 1.0) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    return format(float(value) * scale, fmt)  # type: ignore[arg-type]


def format_table(rows: Mapping[str, Mapping]) -> str:
    """Side-by-side text table of named metrics dicts (columns), like the paper's Tables 6-9.

    ``rows`` maps a column label to a :func:`compute_metrics` dict, e.g.
    ``{"reference": m_ref, "fast-plain": m_fast}``. The last row is the speed-up of each column's
    mean speed over the first column's (the paper's "5.8 times improvement").
    """
    if not rows:
        raise ValueError("format_table() needs at least one column, got an empty mapping")
    labels = list(rows)
    metrics = [rows[label] for label in labels]
    base_speed = metrics[0].get("mean_speed_mps")

    def speedup(m: Mapping) -> str:
        speed = m.get("mean_speed_mps")
        if speed is None or base_speed is None or base_speed <= 0:
            return "-"
        return f"{speed / base_speed:.2f}x"

    def fell(m: Mapping) -> str:
        if not m.get("fell"):
            return "no"
        return f"yes@{m['fall_step']}" if m.get("fall_step") is not None else "yes"

    lines_spec: list[tuple[str, list[str]]] = [
        ("terrain", [str(m.get("terrain", "-")) for m in metrics]),
        ("steps", [str(m.get("steps", "-")) for m in metrics]),
        ("mean speed (m/s)", [_fmt(m.get("mean_speed_mps"), ".3f") for m in metrics]),
        ("forward distance (m)", [_fmt(m.get("forward_distance_m"), ".2f") for m in metrics]),
        ("distance/step (m)", [_fmt(m.get("distance_per_step_m"), ".4f") for m in metrics]),
        ("abs lateral dev. (m)", [_fmt(m.get("abs_lateral_deviation_m"), ".3f") for m in metrics]),
        ("max lateral dev. (m)", [_fmt(m.get("max_lateral_deviation_m"), ".3f") for m in metrics]),
        ("relative dev. (%)", [_fmt(m.get("relative_deviation"), ".1f", 100.0) for m in metrics]),
        (
            "max heading dev. (deg)",
            [_fmt(m.get("max_heading_deviation_deg"), ".1f") for m in metrics],
        ),
        ("target speed (m/s)", [_fmt(m.get("target_speed_mps"), ".3f") for m in metrics]),
        (
            "tracking accuracy (%)",
            [_fmt(m.get("tracking_accuracy"), ".1f", 100.0) for m in metrics],
        ),
        ("fell", [fell(m) for m in metrics]),
        (f"speed-up vs {labels[0]}", [speedup(m) for m in metrics]),
    ]
    name_w = max(len(name) for name, _ in lines_spec)
    col_w = [
        max(len(label), *(len(vals[i]) for _, vals in lines_spec)) for i, label in enumerate(labels)
    ]
    header = (
        " " * name_w + "  " + "  ".join(lab.rjust(w) for lab, w in zip(labels, col_w, strict=True))
    )
    out = [header, "-" * len(header)]
    for name, vals in lines_spec:
        out.append(
            name.ljust(name_w)
            + "  "
            + "  ".join(v.rjust(w) for v, w in zip(vals, col_w, strict=True))
        )
    return "\n".join(out)
