"""Paper-figure plots as pure functions of recorded data (LORM paper Figs. 5, 13, 14, 20, 21, 22).

Every function draws with matplotlib's Agg canvas (``FigureCanvasAgg`` on a bare ``Figure``; no
pyplot, no global state, no display needed), writes one PNG atomically (temp file in the same
directory, then ``os.replace``) and returns its :class:`~pathlib.Path`. Parent directories are
created. Angles are plotted in degrees, positions in m, speeds in m/s, time in s
(``k * control_dt``); positions and velocities are in the start frame of
:func:`lorm.evaluation.metrics.start_frame_positions` (x forward along the start heading, y left).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from lorm.evaluation.metrics import (
    forward_speed,
    heading_deviation_rad,
    start_frame_positions,
    start_frame_velocity,
)
from lorm.evaluation.rollout import Rollout
from lorm.robot.constants import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS, NUM_PHASES
from lorm.utils import atomic_output

_EULER_LABELS = ("roll (about x)", "pitch (about y)", "yaw - start yaw (about z)")
_DPI = 100


def _new_figure(width_in: float, height_in: float) -> Figure:
    fig = Figure(figsize=(width_in, height_in), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, out: str | os.PathLike) -> Path:
    """Write ``fig`` as PNG to ``out`` atomically and return the path."""
    out = Path(out)
    with atomic_output(out, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=_DPI)
    return out


def _title(rollout: Rollout, what: str) -> str:
    parts = [what]
    if rollout.policy:
        parts.append(rollout.policy)
    parts.append(rollout.terrain)
    if rollout.seed is not None:
        parts.append(f"seed {rollout.seed}")
    return " | ".join(parts)


def _mark_fall(ax, rollout: Rollout) -> None:
    if rollout.fall_step is not None:
        ax.axvline(rollout.fall_step * rollout.control_dt, color="red", ls=":", lw=1, label="fall")


def _euler_deg(rollout: Rollout) -> np.ndarray:
    """(n, 3) roll, pitch and yaw relative to the start (unwrapped), deg."""
    eul = rollout.euler.copy()
    eul[:, 2] = np.unwrap(heading_deviation_rad(rollout))
    return np.degrees(eul)


def push_windows(push_force: np.ndarray, tol_n: float = 1e-9) -> list[tuple[int, int]]:
    """Contiguous runs of steps with a non-zero push, as inclusive ``(first_k, last_k)`` pairs.

    A step counts as pushed when ``|push_force[k]| > tol_n`` (N). The paper's push environment
    applies a force for 8 steps in every 200 (Figs. 21-22).
    """
    active = np.linalg.norm(np.asarray(push_force, dtype=np.float64), axis=1) > tol_n
    if not active.any():
        return []
    edges = np.diff(np.concatenate([[0], active.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return [(int(a), int(b)) for a, b in zip(starts, ends, strict=True)]


def plot_position_orientation(rollout: Rollout, out: str | os.PathLike) -> Path:
    """Paper Fig. 13: (A) position, as (A1) x, y (m) over time and (A2) the x-y path; (B) Euler
    angles (deg).

    Positions are in the start frame (x forward, y lateral, m). Yaw is relative to the start yaw
    (the paper's "deviation from the expected direction"), unwrapped; roll and pitch are absolute.
    """
    t = rollout.time
    pos = start_frame_positions(rollout)
    eul = _euler_deg(rollout)
    fig = _new_figure(12, 7.5)
    fig.suptitle(_title(rollout, "Fig. 13 position and orientation"))
    grid = fig.add_gridspec(2, 2)
    ax = fig.add_subplot(grid[0, 0])
    ax.plot(t, pos[:, 0], label="x (forward)")
    ax.plot(t, pos[:, 1], label="y (lateral)")
    _mark_fall(ax, rollout)
    ax.set(xlabel="time (s)", ylabel="position (m)", title="(A1) position over time")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax = fig.add_subplot(grid[0, 1])
    ax.plot(pos[:, 0], pos[:, 1], color="C2")
    ax.plot(pos[0, 0], pos[0, 1], "go", label="start")
    ax.plot(pos[-1, 0], pos[-1, 1], "rs", label="end")
    ax.set(xlabel="x forward (m)", ylabel="y lateral (m)", title="(A2) path in the start frame")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax = fig.add_subplot(grid[1, :])
    for i, label in enumerate(_EULER_LABELS):
        ax.plot(t, eul[:, i], label=label)
    _mark_fall(ax, rollout)
    ax.set(xlabel="time (s)", ylabel="angle (deg)", title="(B) Euler angles")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, out)


def plot_speed(rollout: Rollout, out: str | os.PathLike, window_steps: int = NUM_PHASES) -> Path:
    """Paper Fig. 14: forward speed (m/s) averaged over one gait cycle vs time, with the target.

    The speed at step k is ``(x_k - x_{k-w}) / (w * control_dt)`` with ``w = window_steps``
    (default 18 = one reference cycle); the dashed line is ``target_speed_mps`` when set and the
    dotted line is the episode's mean speed.
    """
    t, v = forward_speed(rollout, window_steps)
    fig = _new_figure(10, 4.5)
    ax = fig.add_subplot()
    ax.plot(t, v, label=f"forward speed ({min(window_steps, rollout.steps)}-step mean)")
    if rollout.steps > 0:
        mean = start_frame_positions(rollout)[-1, 0] / rollout.duration_s
        ax.axhline(mean, color="C2", ls=":", label=f"episode mean {mean:.3f} m/s")
    if rollout.target_speed_mps is not None:
        ax.axhline(
            rollout.target_speed_mps,
            color="k",
            ls="--",
            label=f"target {rollout.target_speed_mps:.3f} m/s",
        )
    _mark_fall(ax, rollout)
    ax.set(xlabel="time (s)", ylabel="speed (m/s)", title=_title(rollout, "Fig. 14 speed"))
    ax.set_xlim(0, max(rollout.duration_s, rollout.control_dt))
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, out)


def plot_command_tracking(
    rollout: Rollout, out: str | os.PathLike, window_steps: int = NUM_PHASES
) -> Path:
    """Fig. 14's form for task "command": commanded against measured forward speed, sideways
    speed (both in the robot's heading frame, m/s) and turn rate (rad/s) over time, measured over
    a sliding window of one gait cycle."""
    from lorm.evaluation.metrics import body_velocities

    if rollout.command is None:
        raise ValueError("plot_command_tracking needs a rollout with a command (task 'command')")
    t, v = body_velocities(rollout, window_steps)
    fig = _new_figure(10, 7.5)
    axes = fig.subplots(3, 1, sharex=True)
    labels = ("forward speed v_x (m/s)", "sideways speed v_y (m/s)", "turn rate ω_z (rad/s)")
    for j, (ax, label) in enumerate(zip(axes, labels, strict=True)):
        ax.step(rollout.time, rollout.command[:, j], where="pre", color="k", ls="--",
                label="command")  # fmt: skip
        ax.plot(t, v[:, j], color=f"C{j}", label=f"measured ({window_steps}-step mean)")
        _mark_fall(ax, rollout)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[0].set_title(_title(rollout, "commanded vs measured velocity"))
    axes[-1].set_xlabel("time (s)")
    axes[-1].set_xlim(0, max(rollout.duration_s, rollout.control_dt))
    return _save(fig, out)


def _terrain_heights(fn: Callable, x: np.ndarray) -> np.ndarray:
    try:
        z = np.asarray(fn(x), dtype=np.float64)
        if z.shape == x.shape:
            return z
    except (TypeError, ValueError):
        pass
    return np.array([float(fn(float(xi))) for xi in x])


def plot_ankles(
    rollout: Rollout,
    out: str | os.PathLike,
    terrain_height_fn: Callable[[np.ndarray], np.ndarray] | None = None,
) -> Path:
    """Paper Fig. 20: AnkleR and AnkleL servo angles (deg) over time.

    If ``terrain_height_fn`` (world x in m -> ground height z in m; vectorised or scalar) is given,
    a second panel shows the ground height under the torso's world x, so slope phases line up
    with the ankle angles (the paper's plain-uphill-plain-downhill-plain series).
    """
    t = rollout.time
    ankles = np.degrees(rollout.joint_pos[:, [JOINT_INDEX["AnkleR"], JOINT_INDEX["AnkleL"]]])
    with_terrain = terrain_height_fn is not None
    fig = _new_figure(10, 6.5 if with_terrain else 4.5)
    axes = fig.subplots(2 if with_terrain else 1, 1, sharex=True, squeeze=False)[:, 0]
    ax = axes[0]
    ax.plot(t, ankles[:, 0], label="AnkleR")
    ax.plot(t, ankles[:, 1], label="AnkleL")
    _mark_fall(ax, rollout)
    ax.set(ylabel="angle (deg)", title=_title(rollout, "Fig. 20 ankle angles"))
    ax.grid(True, alpha=0.3)
    ax.legend()
    if with_terrain:
        z = _terrain_heights(terrain_height_fn, rollout.base_pos[:, 0])
        axes[1].plot(t, z, color="saddlebrown")
        axes[1].fill_between(t, z, z.min() - 0.01, color="saddlebrown", alpha=0.2)
        axes[1].set(ylabel="ground height (m)")
        axes[1].grid(True, alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    return _save(fig, out)


def plot_push_response(rollout: Rollout, out: str | os.PathLike) -> Path:
    """Paper Figs. 21-22: Euler angles (deg) and torso linear velocity (m/s) with pushes shaded.

    A push applied at steps ``a..b`` is shaded over ``[a * dt, (b + 1) * dt]`` and labelled with
    its mean force (N, world frame). Velocities are in the start frame (x forward, y lateral, z up).
    """
    t = rollout.time
    dt = rollout.control_dt
    eul = _euler_deg(rollout)
    vel = start_frame_velocity(rollout)
    windows = push_windows(rollout.push_force)
    fig = _new_figure(12, 7.5)
    fig.suptitle(_title(rollout, "Figs. 21-22 response to pushes"))
    ax_e, ax_v = fig.subplots(2, 1, sharex=True)
    for i, label in enumerate(_EULER_LABELS):
        ax_e.plot(t, eul[:, i], label=label)
    for i, label in enumerate(("v_x (forward)", "v_y (lateral)", "v_z (up)")):
        ax_v.plot(t, vel[:, i], label=label)
    for j, (a, b) in enumerate(windows):
        for ax in (ax_e, ax_v):
            ax.axvspan(
                a * dt, (b + 1) * dt, color="orange", alpha=0.3, label="push" if j == 0 else None
            )
        f = rollout.push_force[a : b + 1].mean(axis=0)
        ax_e.annotate(
            f"[{f[0]:.0f},{f[1]:.0f},{f[2]:.0f}] N",
            xy=(a * dt, 1.0),
            xycoords=("data", "axes fraction"),
            fontsize=7,
            va="top",
            rotation=90,
        )
    for ax in (ax_e, ax_v):
        _mark_fall(ax, rollout)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    ax_e.set(ylabel="angle (deg)", title="Fig. 21 orientation")
    ax_v.set(xlabel="time (s)", ylabel="velocity (m/s)", title="Fig. 22 linear velocity")
    return _save(fig, out)


def plot_reference_cycle(
    raw_joints: np.ndarray, symmetric_joints: np.ndarray, out: str | os.PathLike
) -> Path:
    """Paper Fig. 5: the 20 joint angles (deg) over the 18 phases of one reference cycle.

    One subplot per joint (``constants.JOINT_NAMES`` order, right/left pairs side by side); the
    raw recorded cycle is solid, the symmetrized one dashed. Inputs are (18, 20) arrays in rad.
    """
    raw = np.asarray(raw_joints, dtype=np.float64)
    sym = np.asarray(symmetric_joints, dtype=np.float64)
    for name, arr in (("raw_joints", raw), ("symmetric_joints", sym)):
        if arr.ndim != 2 or arr.shape[1] != NUM_JOINTS:
            raise ValueError(f"{name} must have shape (phases, {NUM_JOINTS}), got {arr.shape}")
    if raw.shape != sym.shape:
        raise ValueError(f"raw_joints {raw.shape} and symmetric_joints {sym.shape} differ in shape")
    phases = np.arange(raw.shape[0])
    fig = _new_figure(14, 16)
    fig.suptitle("Fig. 5 reference joint angles over one cycle (solid raw, dashed symmetrized)")
    axes = fig.subplots(NUM_JOINTS // 2, 2, sharex=True).ravel()
    for j, (ax, name) in enumerate(zip(axes, JOINT_NAMES, strict=True)):
        ax.plot(phases, np.degrees(raw[:, j]), "o-", ms=3, label="raw")
        ax.plot(phases, np.degrees(sym[:, j]), "s--", ms=3, label="symmetric")
        ax.set_title(name, fontsize=9)
        ax.set_ylabel("deg", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[0].xaxis.set_major_locator(MaxNLocator(integer=True))
    for ax in axes[-2:]:
        ax.set_xlabel("phase")
    return _save(fig, out)


def plot_step_responses(
    t: np.ndarray,
    responses: Mapping[str, tuple[np.ndarray, np.ndarray]],
    target: float | np.ndarray,
    out: str | os.PathLike,
    *,
    title: str = "servo step response",
    ylabel: str = "joint angle (rad)",
) -> Path:
    """Servo step responses: each ``label -> (t_i, q_i)`` curve against the commanded target.

    ``target`` is a scalar (horizontal line) or an array of the same length as ``t`` (s), drawn
    dashed. Units are the caller's (default rad, see ``ylabel``).
    """
    t = np.asarray(t, dtype=np.float64)
    fig = _new_figure(9, 4.5)
    ax = fig.subplots()
    target_arr = np.asarray(target, dtype=np.float64)
    if target_arr.ndim == 0:
        ax.axhline(float(target_arr), color="k", ls="--", label="target")
    else:
        if target_arr.shape != t.shape:
            raise ValueError(f"target array shape {target_arr.shape} must match t {t.shape}")
        ax.plot(t, target_arr, "k--", label="target")
    for label, (ti, qi) in responses.items():
        ax.plot(np.asarray(ti), np.asarray(qi), label=label)
    ax.set(xlabel="time (s)", ylabel=ylabel, title=title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, out)


def write_all_plots(
    rollout: Rollout,
    out_dir: str | os.PathLike,
    terrain_height_fn: Callable[[np.ndarray], np.ndarray] | None = None,
    prefix: str = "",
) -> list[Path]:
    """Write the plots that make sense for ``rollout`` into ``out_dir``; return their paths.

    Always: ``position_orientation.png`` (Fig. 13) and ``ankles.png`` (Fig. 20); the speed
    plot of the rollout's task: ``speed.png`` (Fig. 14, the speed along the start heading) for a
    straight walk, ``command_tracking.png`` (commanded against measured body-frame velocities)
    for a rollout with a command, where the start heading means nothing once it turns;
    ``push_response.png`` (Figs. 21-22) only when the rollout has pushes. ``prefix`` is
    prepended to each file name.
    """
    out_dir = Path(out_dir)
    paths = [plot_position_orientation(rollout, out_dir / f"{prefix}position_orientation.png")]
    if rollout.command is None:
        paths.append(plot_speed(rollout, out_dir / f"{prefix}speed.png"))
    paths.append(plot_ankles(rollout, out_dir / f"{prefix}ankles.png", terrain_height_fn))
    if push_windows(rollout.push_force):
        paths.append(plot_push_response(rollout, out_dir / f"{prefix}push_response.png"))
    if rollout.command is not None:
        paths.append(plot_command_tracking(rollout, out_dir / f"{prefix}command_tracking.png"))
    return paths
