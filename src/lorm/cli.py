"""The ``lorm`` command line: info, render-pose, reference, train, eval, view, policies, demo."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

import lorm  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from lorm import validate
from lorm.envs.config import (
    COMMAND_REFERENCES,
    INIT_MODES,
    PUSH_AXES,
    SYMMETRY_MODES,
    TASKS,
    PushConfig,
)  # fmt: skip
from lorm.experiments.runner import EVAL_STEPS
from lorm.robot.servo import SERVO_MODELS
from lorm.symmetry import MIRROR_MODES
from lorm.terrain import MAX_ANGLE, TERRAINS, X_MAX, X_MIN, TerrainConfig

SERVOS = tuple(SERVO_MODELS)
_TERRAIN_DEFAULTS = TerrainConfig()


class CliError(Exception):
    """A user error reported as one line and exit code 2."""


class _Parser(argparse.ArgumentParser):
    """argparse with its errors on one line, ``lorm: error: ...`` like every other error (the
    usage is one ``--help`` away)."""

    def error(self, message: str):
        self.exit(2, f"lorm: error: {_one_line(message)} (see {self.prog} --help)\n")


def _one_line(text) -> str:
    return " ".join(str(text).split())


def _integer(lo: int, hi: int | None = None):
    """An argparse type: an integer in [lo, hi] (the rule of :func:`lorm.validate.integer`)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = text
        try:
            validate.integer("value", value, lo, hi)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc).removeprefix("value ")) from None
        return value

    parse.__name__ = "integer"
    return parse


def _real(lo: float = -np.inf, hi: float = np.inf, unit: str = ""):
    """An argparse type: a finite number in [lo, hi] (the rule of :func:`lorm.validate.number`)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = text
        try:
            validate.number("value", value, lo, hi, unit=unit)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc).removeprefix("value ")) from None
        return value

    parse.__name__ = "number"
    return parse


def _out_file(flag: str, value, suffixes: tuple[str, ...]) -> None:
    """An output file option: a name (not empty, not a folder) with one of ``suffixes``, in a
    folder that exists or can be made."""
    if value is None:
        return
    if not value or Path(value).suffix.lower() not in suffixes or Path(value).is_dir():
        raise CliError(f"{flag} {value!r}: give a file name ending in {' or '.join(suffixes)}")
    _writable(flag, Path(value).parent)


def _out_dir(flag: str, value) -> None:
    """An output folder option: a name that is not empty nor an existing file, and can be made."""
    if value is not None and (not value or Path(value).is_file()):
        raise CliError(f"{flag} {value!r}: give a folder name (it is made if missing)")
    if value is not None:
        _writable(flag, Path(value))


def _writable(flag: str, folder: Path) -> None:
    """``folder`` exists and is writable, or its nearest existing ancestor is a writable folder."""
    import os

    path = folder.absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    if not path.is_dir() or not os.access(path, os.W_OK | os.X_OK):
        raise CliError(f"{flag}: cannot write in {folder} ({path} is not a writable folder)")


def _add_terrain_args(
    p: argparse.ArgumentParser, default: str | None = "plain", given: str | None = None
) -> None:
    """--terrain and the flags that shape it. ``default`` is the parser's default; ``given``
    says what an absent --terrain means when that is not ``default`` (the policy's, say)."""
    d = _TERRAIN_DEFAULTS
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


_TERRAIN_FLAGS = (("angle", "--angle", ("slope-up", "slope-down", "slopes")),
                  ("amplitude", "--amplitude", ("uneven",)),
                  ("seed", "--terrain-seed", ("uneven",)))  # fmt: skip


def _terrain(args, base: TerrainConfig | None = None) -> TerrainConfig:
    """The terrain of ``--terrain`` (else ``base``) with ``--angle``, ``--amplitude`` and
    ``--terrain-seed`` applied; each error names its flag, and a flag the terrain has no use
    for is refused."""
    name = getattr(args, "terrain", None)
    try:
        terrain = TerrainConfig(name) if name is not None else (base or TerrainConfig())
    except ValueError as exc:
        raise CliError(f"--terrain: {exc}") from None
    for field, flag, users in _TERRAIN_FLAGS:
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


def _print_json(obj) -> None:
    print(json.dumps(obj, indent=2))


# --- info --------------------------------------------------------------------------------------
def cmd_info(args) -> None:
    from lorm.robot.info import robot_info

    info = robot_info(args.servo)
    if args.json:
        _print_json(info)
        return
    print(f"Darwin-OP model (servo model: {info['servo']})")
    print(f"  total mass       {info['mass_kg']:.4f} kg")
    print(f"  standing height  {info['height_m']:.4f} m (zero pose, sole to top of head)")
    print(
        f"  timestep         {info['timestep'] * 1000:.1f} ms; control step {info['control_dt'] * 1000:.0f} ms"
    )
    print(f"  torque limit     {info['torque_limit_nm']} N·m")
    print("  joints (rad range):")
    for name in info["joints"]:
        lo, hi = info["joint_ranges"][name]
        print(f"    {name:10s} [{lo:+.2f}, {hi:+.2f}]")


# --- render-pose -------------------------------------------------------------------------------
def cmd_render_pose(args) -> None:
    from lorm.gait import WalkingEngine
    from lorm.robot.model import build_model, pose_on_ground
    from lorm.viz.video import render_still

    _out_file("--out", args.out, (".png",))
    model, terrain = build_model(_terrain(args), args.servo)
    qpos = pose_on_ground(model, terrain, WalkingEngine().standing_pose(), x=args.x)
    out = render_still(model, qpos, Path(args.out), width=args.width, height=args.height)
    print(f"wrote {out}")


# --- reference ---------------------------------------------------------------------------------
def cmd_reference(args) -> None:
    from lorm.reference.motion import load_reference, reference_path
    from lorm.robot.model import robot_checksum

    _check_reference_args(args)
    if args.action == "build":
        from lorm.reference.record import record_reference

        ref = record_reference(args.servo)
        out = ref.save(Path(args.out) if args.out else reference_path(args.servo))
        print(f"wrote {out} (robot checksum {ref.metadata['robot_checksum']})")
    elif args.action == "build-grid":
        from lorm.reference.commanded import grid_path, record_reference_grid

        grid = record_reference_grid(
            args.servo, progress=lambda i, n: print(f"cycle {i}/{n}", end="\r", file=sys.stderr)
        )
        out = grid.save(Path(args.out) if args.out else grid_path(args.servo))
        print(f"wrote {out} ({grid.states.shape[0] * grid.states.shape[1] * grid.states.shape[2]} "
              f"cycles, robot checksum {grid.metadata['robot_checksum']})")  # fmt: skip
    elif args.action == "eval":
        from lorm.evaluation.engine import evaluate_engine
        from lorm.evaluation.metrics import compute_metrics

        rollout = evaluate_engine(
            _terrain(args),
            steps=args.steps,
            servo=args.servo,
            heading_feedback=args.heading_feedback,
        )
        metrics = compute_metrics(rollout)
        metrics["policy"] = "reference"
        metrics["servo"] = args.servo
        _print_json(metrics) if args.json else print(_metrics_text(metrics))
        if args.plots:
            from lorm.viz.plots import write_all_plots

            write_all_plots(rollout, Path(args.plots), terrain_height_fn=None, prefix="reference_")
    elif args.action == "plot":
        from lorm.viz.plots import plot_reference_cycle

        ref = load_reference(servo=args.servo, expected_checksum=robot_checksum(args.servo))
        sym = ref.symmetrized()
        out = plot_reference_cycle(
            ref.actions, sym.actions, Path(args.out or "reference_cycle.png")
        )
        print(f"wrote {out}")


# lorm reference: the options each action uses (the others would be ignored).
_REFERENCE_OPTIONS = {
    "build": {"out", "servo"}, "build-grid": {"out", "servo"}, "plot": {"out", "servo"},
    "eval": {"terrain", "angle", "amplitude", "terrain_seed", "steps", "json", "plots", "servo",
             "heading_feedback"},
}  # fmt: skip
_REFERENCE_DEFAULTS = {
    "terrain": "plain", "steps": EVAL_STEPS, "json": False, "heading_feedback": False,
}  # fmt: skip


def _check_reference_args(args) -> None:
    used = _REFERENCE_OPTIONS[args.action]
    for name in ("terrain", "angle", "amplitude", "terrain_seed", "steps", "json", "out",
                 "plots", "heading_feedback"):  # fmt: skip
        if name not in used and getattr(args, name) != _REFERENCE_DEFAULTS.get(name):
            raise CliError(f"{_flag(name)} has no effect on lorm reference {args.action}")
    suffix = {"build": ".npz", "build-grid": ".npz", "plot": ".png"}.get(args.action)
    if suffix:
        _out_file("--out", args.out, (suffix,))
    _out_dir("--plots", args.plots)


def _metrics_text(m: dict) -> str:
    """One metric a line, numbers to 4 significant digits, a missing value as '-'."""

    def show(v) -> str:
        if v is None:
            return "-"
        if isinstance(v, float):
            return f"{v:.4g}"
        if isinstance(v, list | tuple):
            return "[" + ", ".join(show(x) for x in v) + "]"
        return str(v)

    return "\n".join(f"{k:28s} {show(v)}" for k, v in m.items())


# --- train -------------------------------------------------------------------------------------
# Env flags and the LormConfig field each sets.
_ENV_FLAGS = (("task", "task"), ("target_speed", "target_speed"), ("symmetry", "symmetry"),
              ("mirror", "mirror"), ("init", "init"), ("noise", "action_noise_std"),
              ("l_max", "l_max"), ("servo", "servo"), ("max_episode_steps", "max_episode_steps"))  # fmt: skip


def _flag(arg: str) -> str:
    return "--" + arg.replace("_", "-")


def _env_config_from_args(args, base=None):
    """``base`` (default: LormConfig()) with the env flags applied. Each error names the flag
    it comes from; a flag without effect on the resulting config is refused."""
    from lorm.envs.config import LormConfig, RewardWeights

    cfg = base or LormConfig()
    changes = {}

    def change(flag: str, name: str, value) -> None:
        try:  # alone first, so that the error names the flag
            dataclasses.replace(cfg, **{name: value})
        except ValueError as exc:
            raise CliError(f"{flag}: {_one_line(exc)}") from None
        changes[name] = value

    for arg, fieldname in _ENV_FLAGS:
        value = getattr(args, arg, None)
        if value is not None:
            change(_flag(arg), fieldname, value)
    if any(
        getattr(args, a, None) is not None
        for a in ("terrain", "angle", "amplitude", "terrain_seed")
    ):
        changes["terrain"] = _terrain(args, cfg.terrain)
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
        given = ", ".join(_flag(a) for a, _ in _ENV_FLAGS if getattr(args, a, None) is not None)
        raise CliError(f"{_one_line(exc)} (options given: {given or 'none'})") from None
    _refuse_no_effect(args, out)
    return out


def _refuse_no_effect(args, cfg) -> None:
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
                f"{_flag(arg)} has no effect here (task {cfg.task}, symmetry {cfg.symmetry}); "
                f"it is used only with {where}"
            )


def read_config_file(path: str | Path, *, _chain: tuple[Path, ...] = ()) -> dict:
    """The ``env`` and ``train`` tables of a TOML/YAML config file. A file may start from another,
    ``base = "OTHER.toml"`` (a path relative to the file): its tables are merged over the base's,
    key by key and table by table (an array, e.g. the terrains, replaces the base's whole)."""
    p = Path(path)
    if not p.is_file():
        raise CliError(f"--config: config file {path!r} not found (or not a file)")
    import tomllib

    import yaml

    kind = "TOML" if p.suffix == ".toml" else "YAML"
    try:
        text = p.read_text(encoding="utf-8")
        data = tomllib.loads(text) if kind == "TOML" else yaml.safe_load(text)
    except UnicodeDecodeError:
        raise CliError(f"--config: config file {p} is not {kind} text") from None
    except (tomllib.TOMLDecodeError, yaml.YAMLError) as exc:
        raise CliError(f"--config: config file {p} is not valid {kind}: {_one_line(exc)}") from None
    if not isinstance(data, dict):
        raise CliError(
            f"--config: config file {p} must hold a mapping with 'env' and/or 'train' sections"
        )
    unknown = set(data) - {"base", "env", "train"}
    if unknown:
        raise CliError(
            f"--config: config file {p} has unknown sections {sorted(map(str, unknown))}; "
            "valid: base, env, train"
        )
    base = data.pop("base", None)
    for section, value in data.items():
        if value is not None and not isinstance(value, dict):
            raise CliError(
                f"--config: section {section!r} of {p} must be a table of options; got {value!r}"
            )
    tables = {k: v or {} for k, v in data.items()}
    if base is None:
        return tables
    if not isinstance(base, str) or not base:
        raise CliError(f"--config: base in config file {p} must name a config file; got {base!r}")
    chain = (*_chain, p)
    base_path = p.parent / base
    if not base_path.is_file():
        raise CliError(f"--config: base {base!r} of config file {p} not found (no {base_path})")
    if any(base_path.samefile(q) for q in chain):
        raise CliError(
            f"--config: base {base!r} of config file {p} is a cycle: "
            + " -> ".join(map(str, (*chain, base_path)))
        )
    return _merged(read_config_file(base_path, _chain=chain), tables)


def _merged(base: dict, over: dict) -> dict:
    """``over``'s keys replace ``base``'s; a table in both is merged the same way."""
    out = dict(base)
    for key, value in over.items():
        both = isinstance(value, dict) and isinstance(base.get(key), dict)
        out[key] = _merged(base[key], value) if both else value
    return out


def _train_env_defaults():
    """lorm train's env config before --config and the flags: the defaults with
    TRAINING_DEFAULTS (the paper's action noise sigma = 0.01), as every experiment's run."""
    from lorm.envs.config import config_from_dict
    from lorm.experiments.registry import TRAINING_DEFAULTS

    return config_from_dict(dict(TRAINING_DEFAULTS))


def cmd_train(args) -> None:
    from lorm.training import train

    env_cfg, cfg = train_configs(args)
    if args.init_from is not None and not args.resume:  # checked before any work, by its flag
        from lorm.training.train import initial_policy

        try:
            initial_policy(env_cfg, cfg, where=f"--init-from {args.init_from!r}")
        except ValueError as exc:
            raise CliError(_one_line(exc)) from None
    out = train(
        env_cfg, cfg, Path(args.out), resume=args.resume, quiet=args.quiet, command=sys.argv,
        clean=args.overwrite,
    )  # fmt: skip
    print(f"policy written to {out}")


def train_configs(args):
    """The env and training configs ``lorm train`` runs with for these parsed arguments: the
    defaults, then the config file (or, with --resume, the run's saved settings), then the flags.
    Checks everything and raises CliError before any work."""
    from lorm.envs.config import config_from_dict
    from lorm.experiments.registry import TRAINING_DEFAULTS
    from lorm.training import TrainConfig, get_preset

    if not args.out:
        raise CliError("--out must name a run folder; got an empty name")
    _out_dir("--out", args.out)
    if args.resume and args.overwrite:
        raise CliError("--resume continues the run in --out, --overwrite deletes it: give one")
    file_cfg = read_config_file(args.config) if args.config else {}
    where = f"config file {args.config}" if args.config else "the run's saved settings"
    saved = _saved_run(Path(args.out)) if args.resume else None
    try:
        if saved is not None:  # --resume: the run's own settings; flags may only agree with them
            env_base = config_from_dict(saved["env"])
            if file_cfg.get("env"):
                env_base = config_from_dict({**saved["env"], **file_cfg["env"]})
            train_over = {k: v for k, v in saved["train"].items() if k != "preset"}
            train_over.update(file_cfg.get("train") or {})
            preset_default = saved["train"].get("preset", TrainConfig.preset)
        else:
            # Training defaults to the paper's action noise (sigma = 0.01); file and flags override.
            env_base = config_from_dict({**TRAINING_DEFAULTS, **(file_cfg.get("env") or {})})
            train_over = dict(file_cfg.get("train", {}))
            preset_default = TrainConfig.preset
    except ValueError as exc:
        raise CliError(f"{where}: env: {_one_line(exc)}") from None
    env_cfg = _env_config_from_args(args, env_base)
    if isinstance(train_over.get("net_arch"), list):
        train_over["net_arch"] = tuple(train_over["net_arch"])
    preset = args.preset or train_over.pop("preset", preset_default)
    train_over.pop("preset", None)
    try:
        get_preset(preset, **train_over)
    except ValueError as exc:
        raise CliError(f"{where}: train: {_one_line(exc)}") from None
    return env_cfg, _train_config_from_args(args, preset, train_over)


_TRAIN_FLAGS = ("total_steps", "seed", "num_envs", "nthread", "checkpoint_every", "init_from")


def _train_config_from_args(args, preset: str, overrides: dict):
    """The training config of ``preset`` with ``overrides`` and the training flags; each error
    names its flag."""
    from lorm.training import get_preset

    overrides = dict(overrides)
    for arg in _TRAIN_FLAGS:
        value = getattr(args, arg, None)
        if value is None:
            continue
        try:
            get_preset(preset, **{**overrides, arg: value})
        except ValueError as exc:
            raise CliError(f"{_flag(arg)}: {_one_line(exc)}") from None
        overrides[arg] = value
    return get_preset(preset, **overrides)


def _saved_run(run: Path) -> dict | None:
    from lorm.run_folder import CorruptRunConfig, is_run, read_run_config

    if not is_run(run):
        return None  # train() reports the missing checkpoint
    try:
        return read_run_config(run)
    except CorruptRunConfig as exc:
        raise CliError(
            f"--resume: the run's {exc.path} is corrupt: {_one_line(exc.reason)}"
        ) from None


# --- eval --------------------------------------------------------------------------------------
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


def _command_changes(args, trained) -> dict:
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
        raise CliError(f"{flag} {_one_line(exc)}") from None
    return {"command": cmd}


def _robot_changes(args) -> dict:
    """Eval config changes for a robot unlike the model: fixed mass, friction and kp factors."""
    from lorm.envs.config import RandomizationConfig

    terms = {}
    for flag, name in (("mass_scale", "mass_scale"), ("friction", "friction"),
                       ("kp_scale", "kp_scale")):  # fmt: skip
        value = getattr(args, flag, None)
        if value is not None:
            try:
                RandomizationConfig(**{name: (value, value)})
            except ValueError as exc:
                raise CliError(f"{_flag(flag)}: {_one_line(exc)}") from None
            terms[name] = (value, value)
    return {"randomization": RandomizationConfig(**terms)} if terms else {}


# Flags of the env options that lorm eval has no use for, and why.
_EVAL_NO_EFFECT = {
    "l_max": "lorm eval reports the paper's metrics, not rewards",
    "w_imitation": "lorm eval reports the paper's metrics, not rewards",
    "max_episode_steps": "an evaluation episode lasts --steps control steps",
}


def _check_outputs(args) -> None:
    """Refuse output and other options that cannot be used, before the rollout runs."""
    for arg, why in _EVAL_NO_EFFECT.items():
        if getattr(args, arg, None) is not None:
            raise CliError(f"{_flag(arg)} has no effect on lorm eval: {why}")
    if getattr(args, "video", None) is not None and (
        Path(args.video).suffix.lower() != ".mp4" or Path(args.video).is_dir()
    ):
        raise CliError(
            f"--video {args.video!r}: lorm writes H.264 MP4 videos; give a file name ending in .mp4"
        )
    _out_file("--video", getattr(args, "video", None), (".mp4",))
    _out_dir("--plots", getattr(args, "plots", None))
    _out_file("--save-rollout", getattr(args, "save_rollout", None), (".npz",))


def _untrained_settings(trained, cfg) -> list[str]:
    """The settings of evaluation config ``cfg`` a policy trained in ``trained`` never saw."""

    def terrain(t) -> str:
        extra = {"uneven": f" (amplitude {t.amplitude} m, seed {t.seed})",
                 "plain": ""}.get(t.name, f" (angle {t.angle} rad)")  # fmt: skip
        return t.name + extra

    out = []
    for name in ("task", "symmetry", "mirror", "init", "servo"):
        if getattr(cfg, name) != getattr(trained, name):
            out.append(f"{name} {getattr(cfg, name)} (trained: {getattr(trained, name)})")
    if cfg.task == "track" and trained.task == "track" and cfg.target_speed != trained.target_speed:
        out.append(f"target speed {cfg.target_speed} m/s (trained: {trained.target_speed})")
    if cfg.task == "command" and cfg.command.reference != trained.command.reference:
        out.append(f"command reference {cfg.command.reference} "
                   f"(trained: {trained.command.reference})")  # fmt: skip
    known = (trained.terrain, *trained.randomization.terrains)
    if cfg.terrain not in known:
        out.append(f"terrain {terrain(cfg.terrain)} (trained: "
                   f"{', '.join(terrain(t) for t in known)})")  # fmt: skip
    p, q = cfg.pushes, trained.pushes
    if p.enabled and (abs(p.force_x) > abs(q.force_x) or abs(p.force_y) > abs(q.force_y)):
        out.append(f"pushes of {p.force_x:g}, {p.force_y:g} N (trained: up to "
                   f"{q.force_x:g}, {q.force_y:g} N)")  # fmt: skip
    for name in cfg.randomization.model_terms:
        lo, hi = getattr(cfg.randomization, name)
        tlo, thi = getattr(trained.randomization, name)
        if lo < tlo or hi > thi:
            out.append(f"{name} {lo:g} (trained: {tlo:g} to {thi:g})")
    return out


def _add_speed_loop_arg(p) -> None:
    from lorm.speed_loop import add_arguments

    add_arguments(p)


def speed_loop_arg(args, policy):
    """The :class:`lorm.speed_loop.SpeedLoopConfig` to run ``policy`` in: its file's loop unless
    ``--speed-loop`` (the file's, else the defaults), ``--speed-loop-set`` (that loop with some
    settings changed) or ``--no-speed-loop`` (None) says otherwise; either of the first two is
    refused for a policy without a command."""
    from lorm.speed_loop import loop_from_args

    asked = getattr(args, "speed_loop", None) or getattr(args, "speed_loop_set", None)
    task = policy.env_config.task
    if asked and task != "command":
        raise CliError(f"--speed-loop needs a commanded policy (task command, e.g. walk); "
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
    base = evaluation_config(trained, **_command_changes(args, trained), **_robot_changes(args))
    return _env_config_from_args(args, base)  # --noise and the other env flags, checked there


def evaluate_policy_cli(args):
    from tqdm import tqdm

    from lorm.envs.core import observation_size
    from lorm.evaluation.metrics import compute_metrics
    from lorm.evaluation.runner import run_episode
    from lorm.policies import load_policy

    policy = load_policy(args.policy)
    trained = policy.env_config
    env_cfg = policy_eval_config(args, policy)
    if observation_size(env_cfg) != observation_size(trained):
        raise CliError(
            f"--task {env_cfg.task}: policy {policy.name} was trained for task {trained.task}, "
            f"whose observations have {observation_size(trained)} values; task {env_cfg.task} "
            f"has {observation_size(env_cfg)}"
        )
    loop = speed_loop_arg(args, policy)
    unseen = _untrained_settings(trained, env_cfg)
    if unseen:
        print(f"lorm: warning: {policy.name} was not trained with: {'; '.join(unseen)}",
              file=sys.stderr)  # fmt: skip
    with tqdm(total=args.steps, desc=f"eval {policy.name}", unit="step", file=sys.stderr,
              disable=None, leave=False, dynamic_ncols=True) as bar:  # fmt: skip
        rollout, summary = run_episode(
            policy, env_cfg, steps=args.steps, seed=args.seed, label=policy.name,
            progress=lambda k: bar.update(1), speed_loop=loop,
        )  # fmt: skip
    metrics = compute_metrics(rollout)
    metrics.update(policy=policy.name, servo=env_cfg.servo, termination=summary["termination"])
    if loop is not None:
        metrics["speed_loop"] = dataclasses.asdict(loop)
    return rollout, metrics, env_cfg


def cmd_eval(args) -> None:
    _check_outputs(args)
    rollout, metrics, env_cfg = evaluate_policy_cli(args)
    _print_json(metrics) if args.json else print(_metrics_text(metrics))
    if args.save_rollout:
        rollout.save(args.save_rollout)
        print(f"wrote {args.save_rollout}", file=sys.stderr)
    if not (args.plots or args.video):
        return
    from lorm.robot.model import build_model

    model, terrain = build_model(env_cfg.terrain, env_cfg.servo)
    if args.plots:
        from lorm.viz.plots import write_all_plots

        paths = write_all_plots(
            rollout, Path(args.plots), terrain_height_fn=terrain.profile,
            prefix=f"{metrics['policy']}_",
        )  # fmt: skip
        print(f"wrote {len(paths)} plots to {args.plots}", file=sys.stderr)
    if args.video:
        from lorm.viz.video import write_video

        write_video(model, rollout.qpos, Path(args.video), fps=1 / rollout.control_dt)
        print(f"wrote {args.video}", file=sys.stderr)


def _check_listen(host: str, port: int) -> None:
    """Refuse a --host or --port the viewer could not listen on, before anything is loaded."""
    import socket

    if not 0 <= port <= 65535:
        raise CliError(f"--port {port}: must be 0 (the first free port from 8080) or 1-65535")
    try:  # port 0: only the host is checked (the viewer scans for a free port itself)
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise CliError(f"--host {host!r}: not an address of this machine ({exc})") from None
    family, _, _, _, address = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(address)
        except OSError as exc:
            where = f"--port {port} --host {host}" if port else f"--host {host}"
            raise CliError(f"{where}: cannot listen there: {exc.strerror}") from None


def cmd_view(args) -> None:
    """``lorm view``: a policy walking live (or a rollout replayed) in the browser."""
    if (args.policy is None) == (args.rollout is None):
        raise CliError("lorm view needs a POLICY or --rollout FILE.npz (one of them)")
    if args.rollout is not None:
        for flag, given in (("--reference", args.reference), ("--command", args.command),
                            ("--speed-loop", args.speed_loop)):  # fmt: skip
            if given:
                raise CliError(f"{flag} needs a POLICY; a rollout is a recorded episode")
    _check_listen(args.host, args.port)
    terrain = _terrain(args) if args.terrain is not None else None  # a bad terrain fails here
    from lorm.viz.viewer import LiveViewer, PolicyScene, RolloutScene

    if args.rollout is not None:
        from lorm.evaluation.rollout import Rollout

        rollout = Rollout.load(args.rollout)
        scene = RolloutScene(rollout, terrain)
        what = f"rollout {args.rollout} ({rollout.policy}, {rollout.steps} steps)"
    else:
        from lorm.policies import load_policy

        policy = load_policy(args.policy)
        env_cfg = policy_eval_config(args, policy)
        scene = PolicyScene(policy, env_cfg, seed=args.seed, reference=args.reference,
                            speed_loop=speed_loop_arg(args, policy))  # fmt: skip
        what = f"policy {policy.name} on {env_cfg.terrain.name}"
        if scene.commanded:
            what += f", command {' '.join(f'{v:g}' for v in scene.command)}"
        if scene.loop is not None:
            what += ", in the speed loop"
    viewer = LiveViewer(scene, host=args.host, port=args.port, light=args.light)
    url = viewer.start()
    keys = "arrows: v_x / ω_z, A/D: v_y, space: stop, " if scene.commanded else ""
    import signal

    # Ctrl-C is ours, not the viewer's, from before the URL is printed: a Ctrl-C right after the
    # line once reached the viewer's handler, and the exit crashed in its server threads
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        print(f"lorm view: {what} at {url} ({keys}R: restart; Ctrl-C to quit)", flush=True)
        viewer.wait()
    except KeyboardInterrupt:
        import os

        print("lorm view: stopped", file=sys.stderr, flush=True)
        sys.stdout.flush()
        os._exit(0)  # Studio's server threads need not end at once; nothing is left to write


def cmd_policies(args) -> None:
    from lorm.policies import shipped_policies

    if args.refresh_regression:
        from lorm.export import refresh_regression

        for name in args.refresh_regression:
            rec = refresh_regression(name)
            print(f"{name}: regression episode seed {rec['seed']}, {rec['steps']} steps on "
                  f"{rec['terrain']}: {rec['metrics']}")  # fmt: skip
        return
    shipped = shipped_policies()
    rows = {}
    for name, path in shipped.items():
        meta = json.loads(path.with_suffix(".json").read_text())
        rows[name] = {
            "path": str(path),
            "task": meta["env_config"]["task"],
            "steps": meta["train"].get("steps"),
            "description": meta.get("description", ""),
            "provenance": meta.get("provenance"),
            "selection": meta.get("selection"),
            "speed_loop": meta.get("speed_loop"),  # the loop its network runs in (lorm.speed_loop)
        }
    if args.json:
        _print_json(rows)
        return
    if not shipped:
        print("no policies are shipped with this installation")
    for name, row in rows.items():
        loop = row["speed_loop"]
        in_loop = f"; runs in its speed loop {json.dumps(loop)}" if loop else ""
        print(
            f"{name:16s} task={row['task']:8s} steps={row['steps']}  {row['description']}{in_loop}"
        )


def cmd_demo(args) -> None:
    from lorm.demo import DEFAULT_POLICY, run_demo
    from lorm.policies import resolve_policy_path

    _out_dir("--out", args.out)
    if args.policy is not None:
        resolve_policy_path(args.policy)  # a policy asked for by name must exist
    run_demo(
        Path(args.out), steps=args.steps, video=not args.no_video,
        policy=args.policy or DEFAULT_POLICY,
    )  # fmt: skip


# --- export ------------------------------------------------------------------------------------
def cmd_export(args) -> None:
    """Export SOURCE: a run's checkpoint as a policy file (--out), and/or a policy as an ONNX
    graph for a robot (--onnx)."""
    from lorm.export import export_run
    from lorm.run_folder import CONFIG, is_run, read_run_config
    from lorm.speed_loop import chosen_loop

    source = Path(args.source)
    _out_file("--out", args.out, (".zip",))
    _out_file("--onnx", args.onnx, (".onnx",))
    if args.steps is not None and args.best:
        raise CliError("give --steps or --best, not both")
    source_is_run = is_run(source)
    if not source_is_run and (args.steps is not None or args.best):
        raise CliError(
            f"--steps and --best pick a checkpoint of a training run; {args.source!r} is not a "
            f"run folder (it has no {CONFIG})"
        )
    if (args.speed_loop is not None or args.speed_loop_set) and not args.out:
        raise CliError("--speed-loop, --no-speed-loop and --speed-loop-set set the loop of the "
                       "file --out writes; give --out NAME.zip")  # fmt: skip
    settings = dict(args.speed_loop_set or ())
    try:  # the options' combination; a policy file's own loop is read by rewrite_policy
        run_loop = chosen_loop(args.speed_loop, None, settings)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    if source_is_run:
        read_run_config(source)  # a clear error for a damaged run before anything is written
        if not args.out:
            raise CliError("exporting a run needs --out NAME.zip (and optionally --onnx OUT.onnx)")
        out = export_run(
            source, Path(args.out), steps=args.steps, best=args.best,
            seeds=tuple(args.select_seeds), candidates=args.candidates,
            log=lambda line: print(line, file=sys.stderr),
            speed_loop=run_loop,
        )  # fmt: skip
        meta = json.loads(out.with_suffix(".json").read_text())
        print(f"wrote {out} and {out.with_suffix('.json').name}: checkpoint "
              f"{meta['selection']['chosen_steps']} ({meta['selection']['rule']})"
              + (" in the speed loop" if meta.get("speed_loop") else ""))  # fmt: skip
        source = out
    elif args.out:
        from lorm.export import rewrite_policy

        try:
            out = rewrite_policy(source, Path(args.out), speed_loop=args.speed_loop,
                                 settings=settings)  # fmt: skip
        except (FileNotFoundError, ValueError) as exc:
            raise CliError(f"{args.source}: {exc}") from None
        loop = json.loads(out.with_suffix(".json").read_text()).get("speed_loop")
        print(
            f"wrote {out} and {out.with_suffix('.json').name}: the network of {args.source}, "
            + ("in the speed loop " + json.dumps(loop) if loop else "without the speed loop")
        )
        source = out
    elif not args.onnx:
        raise CliError("lorm export POLICY needs an output: --out NAME.zip or --onnx OUT.onnx")
    if args.onnx:
        from lorm.export_onnx import export_onnx
        from lorm.policies import Policy, load_policy

        policy = load_policy(source)
        if not isinstance(policy, Policy):
            raise CliError(
                f"policy {args.source} is already an ONNX export; export its .zip instead"
            )
        meta = export_onnx(policy, Path(args.onnx))
        check = meta["export_check"]
        print(
            f"wrote {args.onnx} with {meta['weights']['file']} and {Path(args.onnx).stem}.json "
            f"(policy {policy.name}); max |onnx - torch| = "
            f"{check['max_abs_diff_onnxruntime']:.2g} (numpy {check['max_abs_diff_numpy']:.2g}) "
            f"over {check['observations']} observations"
        )


# --- experiment --------------------------------------------------------------------------------
def _seed_list(seeds) -> str:
    """Seeds for a reader (three or more consecutive ones as a range: 10-19)."""
    seeds = list(seeds)
    if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}-{seeds[-1]}"
    return " ".join(map(str, seeds))


def cmd_experiment(args) -> None:
    from lorm.experiments import EXPERIMENTS, run_experiment

    if args.action == "list":
        if args.name is not None:
            raise CliError(f"lorm experiment list takes no NAME; got {args.name!r}")
        for name, exp in EXPERIMENTS.items():
            runs = len(exp.variants)
            seeds = f" Evaluation seeds {_seed_list(exp.eval_seeds)}." if exp.eval_seeds else ""
            print(f"{name:26s} {exp.paper:28s} {runs} runs x {exp.total_steps / 1e6:g}M steps: "
                  f"{exp.question}{seeds}")  # fmt: skip
        return
    if args.action == "report":
        from lorm.experiments.report import write_report

        path = write_report(args.results or _default_results(args.out), args.page)
        print(f"wrote {path}")
        return
    if args.name is None:
        raise CliError(f"experiment {args.action} needs a NAME; valid: {', '.join(EXPERIMENTS)}")
    if args.address is not None and args.backend != "ray":
        raise CliError("--address is the Ray cluster's address; it needs --backend ray")
    if args.name not in EXPERIMENTS:
        raise CliError(f"unknown experiment {args.name!r}; valid: {', '.join(EXPERIMENTS)}")
    _out_dir("--out", args.out)
    for flag, seeds in (("--seeds", args.seeds), ("--eval-seeds", args.eval_seeds or ())):
        if len(set(seeds)) != len(seeds):
            raise CliError(f"{flag}: each seed once; got {' '.join(map(str, seeds))}")
    train_over = {}
    if args.num_envs is not None:
        train_over["num_envs"] = args.num_envs
        _train_config_from_args(args, "fast", {})  # --num-envs checked by the training config
    results = run_experiment(
        args.name, Path(args.out), seeds=args.seeds, total_steps=args.total_steps,
        eval_seeds=args.eval_seeds, eval_steps=args.eval_steps, train_overrides=train_over,
        train_only_missing=args.action == "table", quiet=args.quiet,
        log=lambda line: print(line, file=sys.stderr), backend=args.backend,
        address=args.address,
    )  # fmt: skip
    print(results["markdown"])
    print(f"results written to {Path(args.out) / args.name}", file=sys.stderr)


def _default_results(out: str) -> list[Path]:
    """Results files for ``lorm experiment report``: docs/experiments/*.json (the measured tables
    shipped with the repository) and OUT/*/results.json, the latter winning for the same name."""
    files = sorted(Path("docs/experiments").glob("*.json")) + sorted(
        Path(out).glob("*/results.json")
    )
    if not files:
        raise CliError(
            f"no results files in docs/experiments/ or {out}/*/; pass --results FILE ..."
        )
    return files


def build_parser() -> argparse.ArgumentParser:
    from lorm.envs.config import RandomizationConfig
    from lorm.evaluation.runner import DEFAULT_EVAL_COMMAND
    from lorm.experiments.runner import BACKENDS, EVAL_SEEDS
    from lorm.export import DEFAULT_SELECTION_SEEDS, SELECTION_RULES
    from lorm.robot.constants import CONTROL_DT
    from lorm.training.presets import PRESETS, TrainConfig
    from lorm.training.train import FIRST_CHECKPOINT

    train_defaults = TrainConfig()
    train_env = _train_env_defaults()  # what the env flags of lorm train change
    control_steps = f"control steps of {CONTROL_DT * 1000:g} ms"
    steps = _integer(1, 10**7)
    seed = _integer(0)
    parser = _Parser(
        prog="lorm",
        description="LORM: a Darwin-OP learns to walk from, then faster than, a reference gait.",
    )
    parser.add_argument("--version", action="version", version=f"lorm {lorm.__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def servo_option(p, default: str | None = "webots", given: str | None = None) -> None:
        given = given or f"default {default}"  # what an absent --servo means
        p.add_argument(
            "--servo", choices=SERVOS, default=default,
            help=f"servo model: {', '.join(SERVOS)} ({given})",
        )  # fmt: skip

    p = sub.add_parser("info", help="robot model figures")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    servo_option(p)
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("render-pose", help="render the robot standing on a terrain to a PNG")
    _add_terrain_args(p)
    p.add_argument("--out", required=True, help="PNG file to write")
    p.add_argument(
        "--x", type=_real(X_MIN, X_MAX, "m"), default=0.0,
        help=f"where to stand along the terrain [m] in [{X_MIN:g}, {X_MAX:g}] "
        "(default %(default)g)",
    )  # fmt: skip
    p.add_argument(
        "--width", type=_integer(16, 4096), default=800,
        help="image width [pixels] in [16, 4096] (default %(default)s)",
    )  # fmt: skip
    p.add_argument(
        "--height", type=_integer(16, 4096), default=600,
        help="image height [pixels] in [16, 4096] (default %(default)s)",
    )  # fmt: skip
    servo_option(p)
    p.set_defaults(func=cmd_render_pose)

    p = sub.add_parser("reference", help="build, evaluate or plot the reference gait")
    p.add_argument(
        "action", choices=("build", "build-grid", "eval", "plot"),
        help="build: record the 18-phase reference; build-grid: record the commanded reference "
        "grid (task command); eval: the engine open loop; plot: Fig. 5",
    )  # fmt: skip
    _add_terrain_args(p)
    p.add_argument(
        "--steps",
        type=steps,
        default=EVAL_STEPS,
        help=f"eval: {control_steps} (default %(default)s)",
    )
    p.add_argument("--json", action="store_true", help="eval: print JSON instead of text")
    p.add_argument(
        "--out", help="output file (build, build-grid: .npz, default the packaged file; plot: "
        ".png, default reference_cycle.png)",
    )  # fmt: skip
    p.add_argument("--plots", help="eval: folder for PNG plots (default: no plots)")
    servo_option(p)
    p.add_argument(
        "--heading-feedback", action="store_true", help="eval: steer with the engine's turn command"
    )
    p.set_defaults(func=cmd_reference)

    def env_options(p, defaults) -> None:
        """The env flags; ``defaults`` is the config they change (lorm train's, without
        --config), or None for lorm eval, where an absent flag keeps the policy's setting."""

        def default(get, name: str = "") -> str:  # what an absent flag means
            if defaults is not None:
                return f"default {get(defaults)}"
            if name in _EVAL_NO_EFFECT:  # lorm eval refuses it
                return f"refused by lorm eval: {_EVAL_NO_EFFECT[name]}"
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
        _add_terrain_args(p, None, given=default(lambda c: c.terrain.name))

    p = sub.add_parser("train", help="train a LORM policy with PPO")
    env_options(p, train_env)
    p.add_argument(
        "--preset", choices=tuple(PRESETS),
        help="fast: ours for 2 cores; paper: Table 1; tuned: the second Optuna study of "
        f"docs/TUNING.md; tuned-v1: its first (default {TrainConfig.preset})",
    )  # fmt: skip
    p.add_argument(
        "--config",
        help="YAML or TOML file with 'env' and 'train' sections (e.g. examples/walk.toml), "
        "optionally 'base = OTHER' (a file it is merged over, table by table); its values replace "
        "the defaults shown here, and flags replace its values (default: none)",
    )  # fmt: skip
    p.add_argument(
        "--total-steps", type=int, help=f"env steps (default {train_defaults.total_steps})"
    )
    p.add_argument("--seed", type=int, help=f"random seed >= 0 (default {train_defaults.seed})")
    p.add_argument(
        "--num-envs", type=int, help=f"simulations per batch (default {train_defaults.num_envs})"
    )
    p.add_argument("--nthread", type=int, help=f"MuJoCo threads (default {train_defaults.nthread})")
    p.add_argument(
        "--checkpoint-every", type=int,
        help=f"env steps between checkpoints (default {train_defaults.checkpoint_every}; the "
        f"first comes at min({FIRST_CHECKPOINT}, this), each after the PPO update that reaches "
        "it); Ctrl-C or SIGTERM also writes one, after the update in progress",
    )  # fmt: skip
    p.add_argument(
        "--init-from", metavar="POLICY",
        help="start from this policy's networks and observation normalisation instead of fresh "
        "ones (fine-tuning): a shipped name, .zip, run folder or checkpoint trained for the same "
        "task and networks (default: fresh)",
    )  # fmt: skip
    p.add_argument("--out", required=True, help="run folder")
    p.add_argument(
        "--resume", action="store_true",
        help="continue the run in --out with its saved settings (only a longer --total-steps "
        "may be given)",
    )  # fmt: skip
    p.add_argument(
        "--overwrite", action="store_true", help="delete an earlier run's files in --out first"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("eval", help="evaluate a policy with the paper's metrics")
    p.add_argument("policy", help="policy file, run folder or shipped name (see `lorm policies`)")
    env_options(p, None)
    p.add_argument(
        "--steps", type=steps, default=EVAL_STEPS, help=f"{control_steps} (default %(default)s)"
    )
    p.add_argument("--seed", type=seed, default=0, help="episode seed (default %(default)s)")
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
    _add_speed_loop_arg(p)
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
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument(
        "--plots", help="folder for PNG plots, named POLICY_<plot>.png (default: no plots)"
    )
    p.add_argument("--video", help="MP4 file (H.264) (default: no video)")
    p.add_argument(
        "--save-rollout", metavar="FILE.npz",
        help="write the episode (lorm.evaluation.Rollout) for `lorm view --rollout FILE.npz` "
        "(default: not written)",
    )  # fmt: skip
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser(
        "view",
        help="watch a policy walk live in the browser (MuJoCo Studio's web viewer), or replay a "
        "rollout",
    )  # fmt: skip
    p.add_argument(
        "policy", nargs="?",
        help="policy file, run folder, checkpoint, .onnx or shipped name (see `lorm policies`)",
    )  # fmt: skip
    p.add_argument("--rollout", metavar="FILE.npz", help="replay a recorded episode instead "
                   "(lorm eval --save-rollout FILE.npz; default: the policy walks live)")  # fmt: skip
    _add_terrain_args(p, default=None, given="default the policy's or the rollout's")
    p.add_argument(
        "--command", type=float, nargs=3, metavar=("VX", "VY", "WZ"),
        help="commanded policies: the starting v_x [m/s], v_y [m/s] (left +), ω_z [rad/s] (left "
        f"+), changed live on the page; default {' '.join(map(str, DEFAULT_EVAL_COMMAND))}",
    )  # fmt: skip
    p.add_argument(
        "--reference", action="store_true",
        help="the open-loop reference gait walks beside the policy (translucent robot)",
    )  # fmt: skip
    _add_speed_loop_arg(p)
    p.add_argument(
        "--seed", type=int, default=0, help="episode seed, as lorm eval's (default %(default)s)"
    )
    p.add_argument(
        "--port", type=int, default=0,
        help="HTTP port (default %(default)s: the first free one from 8080)",
    )  # fmt: skip
    p.add_argument(
        "--host", default="127.0.0.1",
        help="interface to listen on (default %(default)s; 0.0.0.0 for other machines: the "
        "viewer has no authentication)",
    )  # fmt: skip
    p.add_argument(
        "--light", action="store_true",
        help="no shadows, reflections or post-processing (for browsers without a GPU)",
    )  # fmt: skip
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("policies", help="list shipped policies")
    p.add_argument("--json", action="store_true", help="with provenance and selection")
    p.add_argument(
        "--refresh-regression", nargs="+", metavar="POLICY",
        help="maintainers: re-record the regression episode of these policies (after a change "
        "that alters trajectories on purpose; default: none)",
    )  # fmt: skip
    p.set_defaults(func=cmd_policies)

    p = sub.add_parser(
        "export",
        help="a run's checkpoint as a policy file (metadata written by code); a policy as ONNX",
    )
    p.add_argument(
        "source",
        help="training run folder (lorm train --out RUN), or a policy file or shipped name (to "
        "write it again with --out and --speed-loop / --no-speed-loop, or as --onnx)",
    )  # fmt: skip
    p.add_argument(
        "--out",
        help="policy file to write, NAME.zip (+ NAME.json): a run's checkpoint, or a policy "
        "file's network with its metadata (default: none; a run needs it)",
    )  # fmt: skip
    p.add_argument(
        "--onnx", metavar="OUT.onnx",
        help="also write an ONNX graph (raw observation -> action), OUT.npz and OUT.json "
        "(default: none)",
    )  # fmt: skip
    p.add_argument(
        "--steps", type=_integer(1), help="the checkpoint at these env steps (default: the latest)"
    )
    p.add_argument(
        "--best", choices=SELECTION_RULES,
        help="pick the best of the last --candidates checkpoints by this rule, on --select-seeds "
        "(default: the latest checkpoint)",
    )  # fmt: skip
    p.add_argument(
        "--select-seeds", type=seed, nargs="+", default=list(DEFAULT_SELECTION_SEEDS),
        help="evaluation seeds that select the checkpoint (report on others; default "
        f"{' '.join(map(str, DEFAULT_SELECTION_SEEDS))})",
    )  # fmt: skip
    p.add_argument(
        "--candidates", type=_integer(1, 1000), default=4,
        help="last checkpoints compared, in [1, 1000] (default %(default)s)",
    )  # fmt: skip
    from lorm.speed_loop import add_arguments

    add_arguments(p, "the file --out writes runs its network, wherever it is evaluated, viewed "
                  "or exported to the robot,")  # fmt: skip
    p.set_defaults(func=cmd_export)

    p = sub.add_parser(
        "experiment",
        help="reproduce a table or figure of the paper: train, evaluate, tabulate (resumable)",
    )
    p.add_argument("action", choices=("list", "run", "table", "report"),
                   help="list the experiments; run (or resume) one; table: tabulate finished runs; "
                   "report: the verdict on every claim of the paper (docs/REPRODUCTION.md)")  # fmt: skip
    p.add_argument("name", nargs="?", help="experiment name (see `lorm experiment list`)")
    p.add_argument("--out", default="runs/experiments", help="output folder (default %(default)s)")
    p.add_argument(
        "--seeds", type=seed, nargs="+", default=[train_defaults.seed],
        help=f"training seeds (default {train_defaults.seed})",
    )  # fmt: skip
    p.add_argument(
        "--total-steps", type=_integer(1), help="env steps per run (default: the experiment's)"
    )
    p.add_argument(
        "--eval-seeds", type=seed, nargs="+",
        help="evaluation seeds (default: the experiment's own, else "
        f"{' '.join(map(str, EVAL_SEEDS))}; lorm experiment list shows them)",
    )  # fmt: skip
    p.add_argument(
        "--eval-steps", type=steps, default=EVAL_STEPS,
        help=f"{control_steps} per evaluation episode (default %(default)s)",
    )  # fmt: skip
    p.add_argument(
        "--num-envs", type=int,
        help=f"simulations per training run (default {train_defaults.num_envs})",
    )  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--backend", choices=BACKENDS, default="local",
        help="local: the runs one after the other here (default); ray: each (variant, seed) run "
        "as a task on a Ray cluster (pip install 'lorm[cluster]')",
    )  # fmt: skip
    p.add_argument(
        "--address", help="the Ray cluster to use, HOST:PORT or auto (default: RAY_ADDRESS, else "
        "the cluster last started on this machine, else a new Ray instance here)",
    )  # fmt: skip
    p.add_argument(
        "--results", nargs="+", type=Path, metavar="FILE",
        help="report: the results files to read (default docs/experiments/*.json and "
        "OUT/*/results.json)",
    )  # fmt: skip
    p.add_argument(
        "--page", type=Path, default=Path("docs/REPRODUCTION.md"),
        help="report: the page to write (default %(default)s)",
    )  # fmt: skip
    p.set_defaults(func=cmd_experiment)

    from lorm.demo import DEFAULT_POLICY

    p = sub.add_parser(
        "demo", help="evaluate the shipped policy against the reference, with plots and video"
    )
    p.add_argument("--out", default="lorm-demo", help="output folder (default %(default)s)")
    p.add_argument(
        "--steps", type=steps, default=EVAL_STEPS, help=f"{control_steps} (default %(default)s)"
    )
    p.add_argument(
        "--policy",
        help=f"policy file or shipped name, on its own ground (default {DEFAULT_POLICY})",
    )
    p.add_argument("--no-video", action="store_true", help="plots and metrics only")
    p.set_defaults(func=cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line. An expected failure (a bad option or file, a missing, unreadable or
    corrupt file, a full disk, permissions) is one line on stderr and exit code 2; anything else
    is a bug in lorm and prints its traceback with a request to report it."""
    from lorm.training.train import TrainingInterrupted

    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # a bad option (one line, see _Parser), --help or --version
        return exc.code if isinstance(exc.code, int) else 2
    try:
        args.func(args)
    except (CliError, ValueError, OSError, RuntimeError) as exc:
        if isinstance(exc, BrokenPipeError):
            return _reader_left()
        print(f"lorm: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lorm: interrupted", file=sys.stderr)
        return 130
    except TrainingInterrupted as exc:
        print(f"lorm: interrupted: {exc}", file=sys.stderr)
        return 130
    except Exception:
        import traceback

        traceback.print_exc()
        print(
            "lorm: internal error: this is a bug in lorm, not in your input; please report it "
            "with the command line and the traceback above",
            file=sys.stderr,
        )
        return 1
    return 0


def _reader_left() -> int:
    """`lorm eval ... --json | head`: the reader left, not an error."""
    import os

    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


if __name__ == "__main__":
    sys.exit(main())
