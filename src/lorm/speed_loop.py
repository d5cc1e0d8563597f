"""A speed loop around a commanded policy: integral and proportional action on v_x, and an
integral on v_y (off by default).

A trained ``walk`` follows its command with a steady offset that depends on the condition (the
shipped one walks 0.108 m/s at a 0.1 m/s command on plain ground, 0.28 at 0.3 uphill;
docs/RESULTS.md "Run v36"). Such an offset is what integral action removes in any speed
controller, so the loop sits between the user's command and the network, not in training:

==========  =================================================================================
step        what the loop does, once per control step and per episode
==========  =================================================================================
measure     v̄ = mean of the observation's torso forward velocity (35-D state entry ``lin_vel``
            x, heading frame, m/s) over the last ``window`` observations (default one gait
            cycle, 18 steps = 0.576 s); unchanged by the mirror of state-action symmetry
integrate   once ``window`` observations are in and while the user's v_x > 0:
            I ← clip(I + k_i · (v_x − v̄) · Δt, −limit, limit), Δt = 0.032 s
react       (off by default, k_p = 0) once ``kp_window`` observations are in and while the
            user's v_x > 0, with v̂ the mean torso v_x over the last ``kp_window`` observations
            (4 steps = 0.128 s): P = k_p · dz(v̂ − v_x), dz(e) = sign(e) · max(|e| − deadband,
            0): nothing while the robot walks near its command, a push's speed change passed on
            beyond it
sideways    (off by default, k_i,y = 0) the same integral on the torso's sideways velocity
            (``lin_vel`` y, heading frame), over the same window, while the user's v_x > 0:
            I_y ← clip(I_y + k_i,y · (v_y − v̄_y) · Δt, −limit_y, limit_y). Under state-action
            symmetry the observation at phases 9-17 holds the command's v_y mirrored (sign
            flipped, Fig. 6), and with the ``exact`` mirror the measured v_y too (lorm.symmetry's
            tables), so the caller says which rows are mirrored (``mirrored``) and the loop
            measures and shapes v_y unmirrored: averaged as observed, the gait's sway would read
            as a steady sideways speed
shape       the network sees v_x' = clip(v_x + I + P, vx_range) and v_y' = clip(v_y + I_y,
            vy_range) (the trained ranges); ω_z and the reference stay the user's
stop        while the user's v_x is 0 (or below), I = I_y = 0 and the command passes unchanged:
            standing stays standing
==========  =================================================================================

It reads nothing but the observation (and which rows are mirrored), so the robot controller
(:class:`lorm.controller.Controller`) runs the same loop as the simulation
(:func:`lorm.evaluation.runner.run_episodes`). Not part of the paper: an extension of its
commanded task (issue 10). A policy file names the loop it runs in (``speed_loop`` in its JSON,
written by ``lorm export ... --speed-loop`` or ``--speed-loop-set NAME=VALUE``); evaluations and
the robot controller run that loop unless told ``--no-speed-loop``. The shipped ``walk`` runs in
k_i 0.3 with the sideways integral at k_i,y 0.3 (chosen on the selection seeds: its side steps'
worst error 0.004 / 0.002 m/s against 0.025 / 0.026 without it; docs/RESULTS.md "Run v54").
Measured on the walk shipped before (run v19; "Run v36", "Run v39", "Run v40"): the integral
removed its speed offsets (21 held-out rows of 21); neither term changed how often the paper's
pushes toppled it (k_p 1: 80 of 180 episodes against the network's 82), and k_p 1 added a fall
in the schedule from one start of 18, so k_p stays 0. With networks trained on backward commands too (runs v42-v44, v_x from -0.2
m/s, where the shaped command can go backward) k_p 1 takes 10-23 of 180 falls away at the
selection seeds, about what it takes from the shipped ``walk`` there (13); none halves them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from lorm.robot.constants import CONTROL_DT, NUM_PHASES
from lorm.robot.state import STATE_LAYOUT
from lorm.symmetry import COMMAND_MIRROR_SIGN, MIRROR_MODES, STATE_MIRRORS
from lorm.validate import integer, number

FORWARD_VELOCITY_INDEX = STATE_LAYOUT["lin_vel"].start  # torso v_x, heading frame, in the state
SIDEWAYS_VELOCITY_INDEX = FORWARD_VELOCITY_INDEX + 1  # torso v_y (left), heading frame


@dataclass(frozen=True)
class SpeedLoopConfig:
    """The loop's settings; every default here (chosen on the selection seeds, RESULTS "Run v36")."""

    ki: float = 0.3  # [1/s] integral gain: the correction's rate per m/s of speed error
    limit: float = 0.1  # [m/s] the most the integral adds to or takes from the command
    window: int = NUM_PHASES  # [control steps] the integral's speed is the mean over this many
    kp: float = 0.0  # [1] proportional gain on the short-window speed beyond the deadband (off)
    deadband: float = 0.15  # [m/s] speed errors within it leave the proportional term at 0
    kp_window: int = 4  # [control steps] the proportional term's speed is the mean over this many
    ki_y: float = 0.0  # [1/s] integral gain on the sideways speed (off)
    limit_y: float = 0.05  # [m/s] the most the sideways integral adds to or takes from v_y

    def __post_init__(self):
        number("speed_loop.ki", self.ki, 0.0, unit="1/s")
        number("speed_loop.limit", self.limit, 0.0, unit="m/s")
        integer("speed_loop.window", self.window, 1)
        number("speed_loop.kp", self.kp, 0.0)
        number("speed_loop.deadband", self.deadband, 0.0, unit="m/s")
        integer("speed_loop.kp_window", self.kp_window, 1)
        number("speed_loop.ki_y", self.ki_y, 0.0, unit="1/s")
        number("speed_loop.limit_y", self.limit_y, 0.0, unit="m/s")


SETTING_NAMES = tuple(f.name for f in dataclasses.fields(SpeedLoopConfig))


def require_command(task: str) -> None:
    """The loop shapes a command: ``ValueError`` for a policy of another task."""
    if task != "command":
        raise ValueError(
            f"the speed loop needs a commanded policy (task command); this one is task {task!r}"
        )


def loop_from_metadata(meta: dict) -> SpeedLoopConfig | None:
    """The loop a policy file's metadata runs its network in (its ``speed_loop`` entry, written
    by ``lorm export --speed-loop``), or None; ``ValueError`` for an entry that is not one."""
    entry = meta.get("speed_loop")
    if entry is None:
        return None
    if not isinstance(entry, dict) or set(entry) - set(SETTING_NAMES):
        raise ValueError(
            f"speed_loop must be null or a table of {', '.join(SETTING_NAMES)}; got {entry!r}"
        )
    return SpeedLoopConfig(**entry)


SETTINGS_OPTION = "--speed-loop-set"


def parse_setting(item: str) -> tuple[str, float | int]:
    """One ``NAME=VALUE`` of ``--speed-loop-set`` (e.g. ``kp=1``) -> (name, value), checked
    against :class:`SpeedLoopConfig`'s own limits; ``ValueError`` in one line that names the
    item as written, and the valid names."""
    name, sep, text = str(item).partition("=")
    if not sep or name not in SETTING_NAMES:
        raise ValueError(f"{SETTINGS_OPTION} {item!r}: give NAME=VALUE with NAME one of "
                         f"{', '.join(SETTING_NAMES)}")  # fmt: skip
    kind = type(getattr(SpeedLoopConfig(), name))
    try:
        value = kind(text)
    except ValueError:
        raise ValueError(f"{SETTINGS_OPTION} {item!r}: {name} must be "
                         f"{'an integer' if kind is int else 'a number'}") from None  # fmt: skip
    try:
        SpeedLoopConfig(**{name: value})
    except ValueError as exc:
        raise ValueError(f"{SETTINGS_OPTION} {item!r}: {exc}") from None
    return name, value


def chosen_loop(
    asked: bool | None, own: SpeedLoopConfig | None, settings: dict | None = None
) -> SpeedLoopConfig | None:
    """The loop to run a policy in: its file's own (``own``) unless ``asked`` says otherwise
    (``--speed-loop``: the file's, else the defaults; ``--no-speed-loop``: none). ``settings``
    (``--speed-loop-set``: {name: value}) change that loop's settings, or the defaults', and
    imply ``--speed-loop``; with ``--no-speed-loop`` they are a ``ValueError``."""
    if settings:
        if asked is False:
            raise ValueError(f"{SETTINGS_OPTION} sets the speed loop's settings; "
                             "it cannot go with --no-speed-loop")  # fmt: skip
        return dataclasses.replace(own or SpeedLoopConfig(), **settings)
    if asked is None:
        return own
    return (own or SpeedLoopConfig()) if asked else None


def describe(loop: SpeedLoopConfig) -> str:
    """A loop's settings in one phrase, with their units (``--help``, ``lorm eval``'s report)."""
    sideways = (f"sideways integral k_i,y {loop.ki_y:g}/s up to ±{loop.limit_y:g} m/s"
                if loop.ki_y else "no sideways integral (k_i,y 0)")  # fmt: skip
    return (f"integral k_i {loop.ki:g}/s up to ±{loop.limit:g} m/s, proportional k_p "
            f"{loop.kp:g} beyond ±{loop.deadband:g} m/s, {sideways}")  # fmt: skip


def add_arguments(parser, what: str = "", shipped: str = "") -> None:
    """``--speed-loop`` / ``--no-speed-loop`` and ``--speed-loop-set NAME=VALUE ...`` on an
    argparse parser (``lorm eval``, ``lorm view``, ``lorm export``, bench/evaluate_walk.py);
    read them back with :func:`chosen_loop` (``args.speed_loop``, ``args.speed_loop_set``).
    ``shipped``: what the help says of the shipped policies' own loops (the default), e.g.
    ``"the shipped walk's: ..."``."""
    import argparse

    parser.add_argument(
        "--speed-loop", action=argparse.BooleanOptionalAction, default=None,
        help=f"commanded policies: {what or 'run the network'} in a speed loop (lorm.speed_loop), "
        "or not (--no-speed-loop) (default: the loop the policy file names"
        f"{'; ' + shipped if shipped else ''}; none from a run). --speed-loop where the file "
        f"names none: the defaults, {describe(SpeedLoopConfig())}",
    )  # fmt: skip

    def setting(item):
        try:
            return parse_setting(item)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    parser.add_argument(
        SETTINGS_OPTION, nargs="+", metavar="NAME=VALUE", type=setting, default=None,
        help="the speed loop with these settings changed (implies --speed-loop), e.g. kp=1 "
        f"deadband=0.15; NAME one of {', '.join(SETTING_NAMES)} (default: none changed)",
    )  # fmt: skip


def loop_from_args(args, own: SpeedLoopConfig | None) -> SpeedLoopConfig | None:
    """:func:`chosen_loop` for the options :func:`add_arguments` added."""
    settings = getattr(args, "speed_loop_set", None)
    return chosen_loop(getattr(args, "speed_loop", None), own, dict(settings or ()))


class SpeedLoop:
    """The loop's state for ``num_episodes`` episodes at once (one row each).

    ``loop(obs, mirrored)`` takes the (N, obs_dim) observations of one control step, rows in
    episode order, and which of them hold the mirrored state and command (phases 9-17 under
    state-action symmetry; None: none), updates each episode's measured speed and integrals, and
    returns a copy with the shaped v_x and v_y in the command's first two entries
    (``command_index``, v_y mirrored back where the row is); call it exactly once per control
    step.
    ``reset(rows)`` starts those episodes again."""

    def __init__(
        self,
        config: SpeedLoopConfig,
        num_episodes: int,
        command_index: int,
        vx_range: tuple[float, float],
        vy_range: tuple[float, float] = (-np.inf, np.inf),
        mirror: str = "exact",
    ):
        if mirror not in STATE_MIRRORS:
            raise ValueError(f"unknown mirror mode {mirror!r}; valid choices: "
                             f"{', '.join(MIRROR_MODES)}")  # fmt: skip
        self.config = config
        # what a mirrored row multiplies the measured and the commanded v_y by (the env's mirror)
        self.measured_vy_sign = float(STATE_MIRRORS[mirror][1][SIDEWAYS_VELOCITY_INDEX])
        self.command_vy_sign = float(COMMAND_MIRROR_SIGN[1])
        self.command_index = int(command_index)
        self.vx_low, self.vx_high = (float(v) for v in vx_range)
        self.vy_low, self.vy_high = (float(v) for v in vy_range)
        self.history = np.zeros((num_episodes, config.window))
        self.history_y = np.zeros((num_episodes, config.window))
        self.recent = np.zeros((num_episodes, config.kp_window))
        self.count = np.zeros(num_episodes, dtype=int)
        self.integral = np.zeros(num_episodes)
        self.integral_y = np.zeros(num_episodes)

    @classmethod
    def for_config(cls, config: SpeedLoopConfig, env_config, num_episodes: int) -> SpeedLoop:
        """The loop for a commanded env config (its command entry, trained v_x and v_y ranges and
        mirror mode)."""
        from lorm.envs.core import observation_structure

        require_command(env_config.task)
        index = observation_structure(env_config)["command"].start
        command = env_config.command
        return cls(config, num_episodes, index, command.vx_range, command.vy_range,
                   env_config.mirror)  # fmt: skip

    def reset(self, rows=None) -> None:
        rows = slice(None) if rows is None else rows
        self.history[rows] = 0.0
        self.history_y[rows] = 0.0
        self.recent[rows] = 0.0
        self.count[rows] = 0
        self.integral[rows] = 0.0
        self.integral_y[rows] = 0.0

    def __call__(self, obs: np.ndarray, mirrored: np.ndarray | None = None) -> np.ndarray:
        obs = np.asarray(obs)
        if obs.ndim != 2 or obs.shape[0] != len(self.count):
            raise ValueError(f"the speed loop holds {len(self.count)} episodes; got observations "
                             f"of shape {obs.shape}")  # fmt: skip
        c = self.config
        rows = np.arange(len(self.count))
        self.history[rows, self.count % c.window] = obs[:, FORWARD_VELOCITY_INDEX]
        flip = np.zeros(len(rows), dtype=bool) if mirrored is None else np.asarray(mirrored, bool)
        measured_sign = np.where(flip, self.measured_vy_sign, 1.0)
        command_sign = np.where(flip, self.command_vy_sign, 1.0)
        self.history_y[rows, self.count % c.window] = (
            measured_sign * obs[:, SIDEWAYS_VELOCITY_INDEX]
        )
        self.recent[rows, self.count % c.kp_window] = obs[:, FORWARD_VELOCITY_INDEX]
        self.count += 1
        command = obs[:, self.command_index].astype(np.float64)
        moving = command > 0
        ready = moving & (self.count >= c.window)
        error = command - self.history.mean(axis=1)
        step = np.where(ready, c.ki * error * CONTROL_DT, 0.0)
        self.integral = np.where(moving, np.clip(self.integral + step, -c.limit, c.limit), 0.0)
        off = self.recent.mean(axis=1) - command  # the short window's speed error
        beyond = np.sign(off) * np.maximum(np.abs(off) - c.deadband, 0.0)
        react = np.where(moving & (self.count >= c.kp_window), c.kp * beyond, 0.0)
        shaped = np.where(moving, np.clip(command + self.integral + react, self.vx_low,
                                          self.vx_high), command)  # fmt: skip
        out = obs.copy()
        out[:, self.command_index] = shaped
        if c.ki_y > 0:
            vy = command_sign * obs[:, self.command_index + 1].astype(np.float64)  # the user's
            step_y = np.where(ready, c.ki_y * (vy - self.history_y.mean(axis=1)) * CONTROL_DT, 0.0)
            self.integral_y = np.where(moving, np.clip(self.integral_y + step_y, -c.limit_y,
                                                       c.limit_y), 0.0)  # fmt: skip
            shaped_y = np.where(
                moving, np.clip(vy + self.integral_y, self.vy_low, self.vy_high), vy
            )
            out[:, self.command_index + 1] = command_sign * shaped_y
        return out
