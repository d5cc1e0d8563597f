"""The argument groups several ``lorm`` commands share, each with the code that reads it back
into a config, so that a flag means the same everywhere:

| group | flags | read by | used by |
|---|---|---|---|
| terrain | ``--terrain --angle --amplitude --terrain-seed`` | :func:`terrain_from_args` | render-pose, reference, train, eval, view |
| env | ``--task --target-speed --symmetry ... --push ...`` | :func:`env_config_from_args` | train, eval |
| command | ``--command VX VY WZ``, ``--command-schedule FILE`` | :func:`command_changes` | eval, view |
| robot changes | ``--mass-scale --friction --kp-scale`` | :func:`robot_changes` | eval |
| speed loop | ``--speed-loop``, ``--no-speed-loop``, ``--speed-loop-set`` | :func:`speed_loop_arg` | eval, view, export |

Every reader raises :class:`lorm.cli.common.CliError` naming the flag, and refuses a flag that
would have no effect (``--angle`` on plain ground, ``--target-speed`` outside task track).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from lorm.cli.common import CliError, one_line, option_name, servo_option
from lorm.envs.config import (
    COMMAND_REFERENCES,
    INIT_MODES,
    PUSH_AXES,
    SYMMETRY_MODES,
    TASKS,
    PushConfig,
)  # fmt: skip
from lorm.symmetry import MIRROR_MODES
from lorm.terrain import MAX_ANGLE, TERRAINS, TerrainConfig

TERRAIN_DEFAULTS = TerrainConfig()


def add_terrain_args(
    p: argparse.ArgumentParser, default: str | None = "plain", given: str | None = None
) -> None:
    """--terrain and the flags that shape it. ``default`` is the parser's default; ``given``
    says what an absent --terrain means when that is not ``default`` (the policy's, say)."""
    d = TERRAIN_DEFAULTS
    given = given or f"default {default}"
    p.add_argument("--terrain", default=default, help=f"terrain: {', '.join(TERRAINS)} ({given})")
    p.add_argument(
        "--angle", type=float,
        help=f"slope angle of slope-up, slope-down, slopes [rad] in [0, {MAX_ANGLE}) "
        f"(default {d.angle})",
    )  # fmt: skip
    p.add_argument(
        "--amplitude", type=float,
        help=f"peak-to-peak height of uneven ground [m] in [0, 0.2] (default {d.amplitude})",
    )  # fmt: skip
    p.add_argument(
        "--terrain-seed", type=int, help=f"random seed of uneven ground (default {d.seed})"
    )


# The flags that shape a terrain: (TerrainConfig field, flag, the terrains it shapes).
TERRAIN_FLAGS = (("angle", "--angle", ("slope-up", "slope-down", "slopes")),
                 ("amplitude", "--amplitude", ("uneven",)),
                 ("seed", "--terrain-seed", ("uneven",)))  # fmt: skip


def terrain_from_args(args, base: TerrainConfig | None = None) -> TerrainConfig:
    """The terrain of ``--terrain`` (else ``base``) with ``--angle``, ``--amplitude`` and
    ``--terrain-seed`` applied; each error names its flag, and a flag the terrain has no use
    for is refused."""
    name = getattr(args, "terrain", None)
    try:
        terrain = TerrainConfig(name) if name is not None else (base or TerrainConfig())
    except ValueError as exc:
        raise CliError(f"--terrain: {exc}") from None
    for field, flag, users in TERRAIN_FLAGS:
        value = getattr(args, field if field != "seed" else "terrain_seed", None)
        if value is None:
            continue
        if terrain.name not in users:
            raise CliError(
                f"{flag} has no effect on terrain {terrain.name}; it shapes {', '.join(users)}"
            )
        try:
            terrain = dataclasses.replace(terrain, **{field: value})
        except ValueError as exc:
            raise CliError(f"{flag}: {exc}") from None
    return terrain


# Env flags and the LormConfig field each sets.
ENV_FLAGS = (("task", "task"), ("target_speed", "target_speed"), ("symmetry", "symmetry"),
             ("mirror", "mirror"), ("init", "init"), ("noise", "action_noise_std"),
             ("l_max", "l_max"), ("servo", "servo"), ("max_episode_steps", "max_episode_steps"))  # fmt: skip


# Flags of the env options that lorm eval has no use for, and why.
EVAL_NO_EFFECT = {
    "l_max": "lorm eval reports the paper's metrics, not rewards",
    "w_imitation": "lorm eval reports the paper's metrics, not rewards",
    "max_episode_steps": "an evaluation episode lasts --steps control steps",
}


def env_options(p, defaults) -> None:
    """The env flags; ``defaults`` is the config they change (lorm train's, without
    --config), or None for lorm eval, where an absent flag keeps the policy's setting."""

    def default(get, name: str = "") -> str:  # what an absent flag means
        if defaults is not None:
            return f"default {get(defaults)}"
        if name in EVAL_NO_EFFECT:  # lorm eval refuses it
            return f"refused by lorm eval: {EVAL_NO_EFFECT[name]}"
        return "default the policy's"

    p.add_argument(
        "--task", choices=TASKS, help=f"{', '.join(TASKS)} ({default(lambda c: c.task)})"
    )
    p.add_argument(
        "--target-speed", type=float,
        help=f"v_t of task track [m/s] in (0, 2] ({default(lambda c: c.target_speed)}; "
        "paper: 0.313, 0.156)",
    )  # fmt: skip
    p.add_argument(
        "--symmetry", choices=SYMMETRY_MODES,
        help="none; reference: the symmetrized reference; reference+state-action: also "
        f"mirrored states and actions at phases 9-17 ({default(lambda c: c.symmetry)})",
    )  # fmt: skip
    p.add_argument(
        "--mirror", choices=MIRROR_MODES,
        help="state mirror of symmetry reference+state-action "
        f"({default(lambda c: c.mirror)})",
    )  # fmt: skip
    p.add_argument(
        "--init", choices=INIT_MODES,
        help=f"rsi: random phase of the reference; fsi: phase 0 ({default(lambda c: c.init)})",
    )  # fmt: skip
    noise = (
        f"default {defaults.action_noise_std:g}, the paper's"
        if defaults is not None
        else "default 0: an evaluation has no training noise"
    )
    p.add_argument("--noise", type=float, help=f"action noise std [rad] in [0, 1] ({noise})")
    p.add_argument(
        "--l-max", type=float,
        help="L_max of Eq. 20, task fast [m] in (0, 0.2] "
        f"({default(lambda c: c.l_max, 'l_max')})",
    )  # fmt: skip
    p.add_argument(
        "--w-imitation", type=float,
        help="w_I of Eq. 19 in [0, 1] (w_T = 1 - w_I; "
        f"{default(lambda c: c.rewards.imitation, 'w_imitation')})",
    )  # fmt: skip
    servo_option(p, default=None, given=default(lambda c: c.servo))
    p.add_argument(
        "--max-episode-steps", type=int,
        help="T_limit of Eq. 28 [control steps] >= 1 "
        f"({default(lambda c: c.max_episode_steps, 'max_episode_steps')})",
    )  # fmt: skip
    p.add_argument(
        "--push", type=float, nargs=2, metavar=("FX", "FY"),
        help="push the torso: force [N] in [-1000, 1000] fore-aft and sideways "
        f"(every {PushConfig.interval} steps for {PushConfig.duration}; default no pushes)",
    )  # fmt: skip
    p.add_argument(
        "--push-fixed", action="store_true", help="push with exactly (FX, FY) instead of random"
    )
    p.add_argument(
        "--push-axes", choices=PUSH_AXES,
        help="random pushes along one axis at a time (the paper's, default "
        f"{PushConfig.axes}) or both together",
    )  # fmt: skip
    p.add_argument(
        "--command-reference", choices=COMMAND_REFERENCES,
        help="task command: the engine's cycle for the command (grid) or the paper's one "
        f"cycle for every command (fixed) ({default(lambda c: c.command.reference)})",
    )  # fmt: skip
    add_terrain_args(p, None, given=default(lambda c: c.terrain.name))


def env_config_from_args(args, base=None):
    """``base`` (default: LormConfig()) with the env flags applied. Each error names the flag
    it comes from; a flag without effect on the resulting config is refused."""
    from lorm.envs.config import LormConfig, RewardWeights

    cfg = base or LormConfig()
    changes = {}

    def change(flag: str, name: str, value) -> None:
        try:  # alone first, so that the error names the flag
            dataclasses.replace(cfg, **{name: value})
        except ValueError as exc:
            raise CliError(f"{flag}: {one_line(exc)}") from None
        changes[name] = value

    for arg, fieldname in ENV_FLAGS:
        value = getattr(args, arg, None)
        if value is not None:
            change(option_name(arg), fieldname, value)
    if any(
        getattr(args, a, None) is not None
        for a in ("terrain", "angle", "amplitude", "terrain_seed")
    ):
        changes["terrain"] = terrain_from_args(args, cfg.terrain)
    if getattr(args, "w_imitation", None) is not None:
        w = args.w_imitation
        weights = dataclasses.replace(
            cfg.rewards if base else RewardWeights(), imitation=w, task=round(1 - w, 10)
        )
        change("--w-imitation", "rewards", weights)
    if getattr(args, "command_reference", None) is not None:
        change(
            "--command-reference", "command",
            dataclasses.replace(cfg.command, reference=args.command_reference),
        )  # fmt: skip
    if getattr(args, "push", None) is not None:
        fx, fy = args.push
        try:
            pushes = PushConfig(
                force_x=fx,
                force_y=fy,
                random=not args.push_fixed,
                axes=args.push_axes or PushConfig.axes,
            )
        except ValueError as exc:
            raise CliError(f"--push: {exc}") from None
        changes["pushes"] = pushes
    elif getattr(args, "push_fixed", False) or getattr(args, "push_axes", None) is not None:
        raise CliError("--push-fixed and --push-axes shape the pushes of --push FX FY; give it too")
    try:
        out = dataclasses.replace(cfg, **changes)
    except ValueError as exc:  # options fine alone, not together (task command and symmetry)
        given = ", ".join(
            option_name(a) for a, _ in ENV_FLAGS if getattr(args, a, None) is not None
        )
        raise CliError(f"{one_line(exc)} (options given: {given or 'none'})") from None
    refuse_no_effect(args, out)
    return out


def refuse_no_effect(args, cfg) -> None:
    """Refuse a flag the resulting config has no use for (it would be ignored silently)."""
    rules = (
        ("target_speed", cfg.task == "track", "task track"),
        ("l_max", cfg.task == "fast", "task fast"),
        ("command_reference", cfg.task == "command", "task command"),
        ("mirror", cfg.symmetry == "reference+state-action", "symmetry reference+state-action"),
    )
    for arg, used, where in rules:
        if getattr(args, arg, None) is not None and not used:
            raise CliError(
                f"{option_name(arg)} has no effect here (task {cfg.task}, symmetry {cfg.symmetry}); "
                f"it is used only with {where}"
            )


def read_command_schedule(path: str) -> tuple[tuple[float, float, float, float], ...]:
    """Rows ``t v_x v_y ω_z`` (s, m/s, m/s, rad/s) from a text file: commas or spaces between
    values, ``#`` comments and one header line of names allowed. Each row holds until the next."""
    p = Path(path)
    if not p.is_file():
        raise CliError(f"--command-schedule: file {path!r} not found")
    rows: list[tuple[float, ...]] = []
    header_seen = False
    for n, line in enumerate(p.read_text().splitlines(), 1):
        text = line.split("#", 1)[0].replace(",", " ").split()
        if not text:
            continue
        try:
            values = [float(v) for v in text]
        except ValueError:
            if not rows and not header_seen:  # one header line of names before the rows
                header_seen = True
                continue
            raise CliError(
                f"--command-schedule: {path} line {n}: expected 4 numbers t vx vy wz, got {line!r}"
            ) from None
        if len(values) != 4 or not all(np.isfinite(values)):
            raise CliError(
                f"--command-schedule: {path} line {n}: expected 4 finite numbers t vx vy wz, "
                f"got {line!r}"
            )
        rows.append(tuple(values))
    if not rows:
        raise CliError(f"--command-schedule: {path} holds no rows (t vx vy wz)")
    return tuple(rows)


def add_command_args(p: argparse.ArgumentParser, live: bool = False) -> None:
    """--command VX VY WZ (and, unless ``live``, --command-schedule FILE) of a commanded policy.
    ``live``: the command a viewer starts from, changed on its page (lorm view)."""
    from lorm.evaluation.runner import DEFAULT_EVAL_COMMAND

    if live:
        p.add_argument(
            "--command", type=float, nargs=3, metavar=("VX", "VY", "WZ"),
            help="commanded policies: the starting v_x [m/s], v_y [m/s] (left +), ω_z [rad/s] "
            "(left +), changed live on the page; default "
            f"{' '.join(map(str, DEFAULT_EVAL_COMMAND))}",
        )  # fmt: skip
        return
    p.add_argument(
        "--command", type=float, nargs=3, metavar=("VX", "VY", "WZ"),
        help="commanded policies: hold v_x [m/s], v_y [m/s] (left +), ω_z [rad/s] (left +); "
        f"default {' '.join(map(str, DEFAULT_EVAL_COMMAND))}",
    )  # fmt: skip
    p.add_argument(
        "--command-schedule", metavar="FILE",
        help="commanded policies: text file of rows 't vx vy wz' (s, m/s, m/s, rad/s), each "
        "held until the next; e.g. examples/walk-schedule.txt (default: one held --command)",
    )  # fmt: skip


def add_robot_args(p: argparse.ArgumentParser) -> None:
    """--mass-scale, --friction, --kp-scale: a robot unlike the model (read by
    :func:`robot_changes`)."""
    from lorm.envs.config import RandomizationConfig

    model = RandomizationConfig()  # the model's own factors: no randomization
    p.add_argument(
        "--mass-scale", type=float,
        help="robot unlike the model: × every link mass, in [0.1, 10] "
        f"(default {model.mass_scale[0]:g}: the model)",
    )  # fmt: skip
    p.add_argument(
        "--friction", type=float,
        help="robot unlike the model: contact friction, in [0.01, 10] "
        f"(default {model.friction[0]:g}: the model)",
    )  # fmt: skip
    p.add_argument(
        "--kp-scale", type=float,
        help="robot unlike the model: × every servo kp, in [0.1, 10] "
        f"(default {model.kp_scale[0]:g}: the model)",
    )  # fmt: skip
    from lorm.evaluation.walk_conditions import add_sensor_arguments

    add_sensor_arguments(p)


def command_changes(args, trained) -> dict:
    """Eval config changes of the command options (task "command" only)."""
    from lorm.evaluation.runner import DEFAULT_EVAL_COMMAND

    schedule = getattr(args, "command_schedule", None)
    given = args.command is not None or schedule is not None
    if trained.task != "command":
        if given:
            raise CliError(
                f"--command and --command-schedule need a commanded policy (task command); "
                f"{args.policy!r} was trained for task {trained.task}"
            )
        return {}
    if args.command is not None and schedule is not None:
        raise CliError("give --command or --command-schedule, not both")
    if schedule is not None:
        rows = read_command_schedule(schedule)
        flag, changes = "--command-schedule", {"fixed": None, "schedule": rows}
    else:
        values = tuple(args.command) if args.command is not None else DEFAULT_EVAL_COMMAND
        if not all(np.isfinite(values)):
            raise CliError(f"--command: values must be finite numbers; got {list(values)}")
        flag, changes = "--command", {"fixed": values, "schedule": ()}
    try:
        cmd = dataclasses.replace(trained.command, **changes)
    except ValueError as exc:
        raise CliError(f"{flag} {one_line(exc)}") from None
    return {"command": cmd}


def robot_changes(args, trained) -> dict:
    """Eval config changes for a robot unlike the model: fixed mass, friction and kp factors, and
    for a walk on robot observations the sensor latency and calibration (its sensor noise kept)."""
    from lorm.envs.config import RandomizationConfig
    from lorm.evaluation.walk_conditions import sensor_changes_from_args

    try:
        terms = sensor_changes_from_args(args, trained, args.policy)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    if trained.observation == "robot":
        terms["obs_noise"] = trained.randomization.obs_noise
    for flag, name in (("mass_scale", "mass_scale"), ("friction", "friction"),
                       ("kp_scale", "kp_scale")):  # fmt: skip
        value = getattr(args, flag, None)
        if value is not None:
            try:
                RandomizationConfig(**{name: (value, value)})
            except ValueError as exc:
                raise CliError(f"{option_name(flag)}: {one_line(exc)}") from None
            terms[name] = (value, value)
    only_noise = set(terms) <= {"obs_noise"}
    return {} if only_noise else {"randomization": RandomizationConfig(**terms)}


def shipped_loops() -> str:
    """The speed loops the shipped policies' files name, for ``--help``: "the shipped walk's:
    integral k_i 0.3/s ..." (read from their metadata, so the help says what they run)."""
    import json

    from lorm.policies import shipped_policies
    from lorm.speed_loop import describe, loop_from_metadata

    parts = []
    for name, path in shipped_policies().items():
        loop = loop_from_metadata(json.loads(path.with_suffix(".json").read_text()))
        if loop is not None:
            parts.append(f"the shipped {name}'s: {describe(loop)}")
    return "; ".join(parts)


def add_speed_loop_args(p, what: str = "") -> None:
    """--speed-loop / --no-speed-loop and --speed-loop-set (:func:`lorm.speed_loop.add_arguments`),
    the help naming the shipped policies' own loops."""
    from lorm.speed_loop import add_arguments

    add_arguments(p, what, shipped=shipped_loops())


def speed_loop_arg(args, policy):
    """The :class:`lorm.speed_loop.SpeedLoopConfig` to run ``policy`` in: its file's loop unless
    ``--speed-loop`` (the file's, else the defaults), ``--speed-loop-set`` (that loop with some
    settings changed) or ``--no-speed-loop`` (None) says otherwise; either of the first two is
    refused for a policy without a command."""
    from lorm.speed_loop import loop_from_args

    asked = getattr(args, "speed_loop", None) or getattr(args, "speed_loop_set", None)
    task = policy.env_config.task
    if asked and task != "command":
        option = "--speed-loop" if getattr(args, "speed_loop", None) else "--speed-loop-set"
        raise CliError(f"{option} needs a commanded policy (task command, e.g. walk); "
                       f"{policy.name} is task {task}")  # fmt: skip
    try:
        return loop_from_args(args, policy.speed_loop)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def policy_eval_config(args, policy):
    """The env config ``lorm eval`` (and ``lorm view``) run ``policy`` in: its evaluation config
    (:func:`lorm.evaluation.runner.evaluation_config`) changed by the command line's options."""
    from lorm.evaluation.runner import evaluation_config

    trained = policy.env_config
    base = evaluation_config(
        trained, **command_changes(args, trained), **robot_changes(args, trained)
    )
    return env_config_from_args(args, base)  # --noise and the other env flags, checked there
