"""One evaluation's metrics as text for a reader (``lorm eval``, ``lorm reference eval``): the
metrics that apply to the episode's task, each with its unit.

The paper's metrics (Fig. 13-14, Tables 6-9: mean speed along the start heading, lateral and
relative deviation, heading deviation) measure a *straight* walk: on a commanded turn the robot
is meant to leave the start heading, so they read as failures (a 0.2 m/s walk turning at
0.3 rad/s: mean speed 0.005 m/s, relative deviation 158 %, heading deviation 180°). A commanded
episode (its metrics hold ``mean_body_vx_mps``, :mod:`lorm.evaluation.metrics`) is therefore
shown by what was asked and what the robot did in its own frame:

| episode | rows |
|---|---|
| commanded (task command) | command; body-frame v_x, v_y [m/s]; yaw rate [rad/s]; tracking of v_x [%]; net displacement [m] |
| straight (tasks fast, track; the reference) | mean speed [m/s], forward distance [m], distance per step [m], lateral deviation [m], relative deviation [%], heading deviation [deg]; target speed [m/s] and tracking [%] when there is a target |

Both end with the episode (steps, duration [s], fall) and the run's settings (policy, terrain,
seed, servo, termination, speed loop). One unit convention in text: accuracies and relative
deviations in percent (the JSON of ``--json`` keeps :func:`~lorm.evaluation.compute_metrics`'s
fractions, ``tracking_accuracy`` 0.976 is 97.6 %, and says so in its ``units``:
:data:`JSON_UNITS`).
"""

from __future__ import annotations

from collections.abc import Mapping

LABEL_WIDTH = 22  # characters of the label column
# The keys the rows below show, or leave out on purpose (the straight-line metrics of a commanded
# episode, the time step); any other key of a metrics dict is shown as it is, after them.
KNOWN_KEYS = frozenset((
    "steps", "control_dt", "duration_s", "forward_distance_m", "mean_speed_mps",
    "distance_per_step_m", "abs_lateral_deviation_m", "max_lateral_deviation_m",
    "relative_deviation", "max_heading_deviation_deg", "fell", "fall_step", "target_speed_mps",
    "tracking_accuracy", "terrain", "seed", "command", "mean_body_vx_mps", "mean_body_vy_mps",
    "mean_yaw_rate_radps", "net_displacement_m", "policy", "servo", "termination", "speed_loop",
    "units",
))  # fmt: skip


# The unit of each key of the metrics' JSON whose name does not carry it (the others end in
# _m, _s, _mps, _radps, _deg, _n); ``lorm eval --json`` writes it beside them as "units".
JSON_UNITS = {
    "control_dt": "s",
    "relative_deviation": "fraction (0.014 = 1.4 %)",
    "tracking_accuracy": "fraction (0.976 = 97.6 %)",
    "command": "[v_x m/s, v_y m/s, ω_z rad/s]",
    "steps": "control steps",
    "fall_step": "control step",
}


def units_of(m: Mapping) -> dict[str, str]:
    """:data:`JSON_UNITS` for the keys of metrics ``m``."""
    return {key: unit for key, unit in JSON_UNITS.items() if key in m}


def _number(value, fmt: str, unit: str = "", scale: float = 1.0) -> str:
    if value is None:
        return "-"
    return f"{float(value) * scale:{fmt}}{' ' + unit if unit else ''}"


def _percent(value) -> str:
    return _number(value, ".1f", "%", 100.0)


def commanded(m: Mapping) -> bool:
    """Whether metrics ``m`` are of a commanded episode (task command)."""
    return "mean_body_vx_mps" in m


def _command_rows(m: Mapping) -> list[tuple[str, str]]:
    cmd = m.get("command")
    if cmd is not None:
        asked = (f"v_x {cmd[0]:.3f} m/s, v_y {cmd[1]:.3f} m/s, ω_z {cmd[2]:.3f} rad/s "
                 "(held)")  # fmt: skip
    else:
        asked = "a schedule (commanded against measured: --plots command_tracking.png)"
    rows = [
        ("command", asked),
        ("body-frame speed", f"v_x {_number(m.get('mean_body_vx_mps'), '.3f', 'm/s')}, "
                             f"v_y {_number(m.get('mean_body_vy_mps'), '.3f', 'm/s')}"),
        ("yaw rate", _number(m.get("mean_yaw_rate_radps"), ".3f", "rad/s")),
    ]  # fmt: skip
    if m.get("tracking_accuracy") is not None:
        rows.append(("tracking of v_x", f"{_percent(m['tracking_accuracy'])} "
                     "(1 - |v_x - command| / command)"))  # fmt: skip
    rows.append(("net displacement", _number(m.get("net_displacement_m"), ".3f", "m")))
    return rows


def format_command(m: Mapping) -> str:
    """The commanded rows alone of :func:`format_metrics` (command, body-frame speeds, yaw rate,
    tracking, net displacement): what a side-by-side straight-line table leaves out."""
    return "\n".join(f"{label:{LABEL_WIDTH}s} {value}" for label, value in _command_rows(m))


def _straight_rows(m: Mapping) -> list[tuple[str, str]]:
    rows = [
        ("mean speed", _number(m.get("mean_speed_mps"), ".3f", "m/s") + " along the start heading"),
        ("forward distance", _number(m.get("forward_distance_m"), ".3f", "m")),
        ("distance per step", _number(m.get("distance_per_step_m"), ".4f", "m")),
        ("lateral deviation", _number(m.get("abs_lateral_deviation_m"), ".3f", "m") + " at the "
         f"end, {_number(m.get('max_lateral_deviation_m'), '.3f', 'm')} at most"),
        ("relative deviation", _percent(m.get("relative_deviation"))),
        ("heading deviation", _number(m.get("max_heading_deviation_deg"), ".1f", "deg")
         + " at most"),
    ]  # fmt: skip
    if m.get("target_speed_mps") is not None:
        rows.append(("target speed", _number(m["target_speed_mps"], ".3f", "m/s")))
        rows.append(("tracking accuracy", _percent(m.get("tracking_accuracy"))))
    return rows


def _episode_rows(m: Mapping) -> list[tuple[str, str]]:
    fell = "no"
    if m.get("fell"):
        fell = f"yes, at step {m['fall_step']}" if m.get("fall_step") is not None else "yes"
    rows = [
        ("steps", f"{m.get('steps')} ({_number(m.get('duration_s'), '.1f', 's')})"),
        ("fell", fell),
    ]
    for key in ("policy", "terrain", "seed", "servo", "termination"):
        if key in m:
            rows.append((key, "-" if m[key] is None else str(m[key])))
    loop = m.get("speed_loop")
    if loop is not None:
        from lorm.speed_loop import SpeedLoopConfig, describe

        rows.append(("speed loop", describe(SpeedLoopConfig(**loop))))
    rows += [(key, _number(v, ".4g") if isinstance(v, float) else str(v))
             for key, v in m.items() if key not in KNOWN_KEYS]  # fmt: skip
    return rows


def format_metrics(m: Mapping) -> str:
    """The text report of one episode's metrics ``m`` (see the module doc for the rows)."""
    rows = (_command_rows(m) if commanded(m) else _straight_rows(m)) + _episode_rows(m)
    return "\n".join(f"{label:{LABEL_WIDTH}s} {value}" for label, value in rows)
