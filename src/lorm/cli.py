"""The ``lorm`` command line: info, render-pose, reference, train, eval, policies, demo."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

import lorm  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from lorm.envs.config import COMMAND_REFERENCES
from lorm.terrain import TERRAINS, TerrainConfig


class CliError(Exception):
    """A user error reported as one line and exit code 2."""


def _add_terrain_args(p: argparse.ArgumentParser, default: str = "plain") -> None:
    p.add_argument(
        "--terrain", default=default, help=f"terrain: {', '.join(TERRAINS)} (default {default})"
    )
    p.add_argument(
        "--angle", type=float, default=0.1, help="slope angle [rad] (default 0.1, < 0.5)"
    )
    p.add_argument(
        "--amplitude", type=float, default=0.02, help="uneven ground height [m] (default 0.02)"
    )
    p.add_argument("--terrain-seed", type=int, default=0, help="uneven ground seed (default 0)")


def _terrain(args) -> TerrainConfig:
    return TerrainConfig(
        args.terrain, angle=args.angle, amplitude=args.amplitude, seed=args.terrain_seed
    )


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

    model, terrain = build_model(_terrain(args), args.servo)
    qpos = pose_on_ground(model, terrain, WalkingEngine().standing_pose(), x=args.x)
    out = render_still(model, qpos, Path(args.out), width=args.width, height=args.height)
    print(f"wrote {out}")


# --- reference ---------------------------------------------------------------------------------
def cmd_reference(args) -> None:
    from lorm.reference.motion import load_reference, reference_path
    from lorm.robot.model import robot_checksum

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
        from lorm.evaluation.metrics import compute_metrics
        from lorm.reference.record import evaluate_engine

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


def _metrics_text(m: dict) -> str:
    return "\n".join(f"{k:28s} {v}" for k, v in m.items())


# --- train -------------------------------------------------------------------------------------
def _env_config_from_args(args, base=None):
    from lorm.envs.config import LormConfig, PushConfig, RewardWeights

    cfg = base or LormConfig()
    changes = {}
    for arg, fieldname in (("task", "task"), ("target_speed", "target_speed"), ("symmetry", "symmetry"),
                           ("mirror", "mirror"), ("init", "init"), ("noise", "action_noise_std"),
                           ("l_max", "l_max"), ("servo", "servo"), ("max_episode_steps", "max_episode_steps")):  # fmt: skip
        value = getattr(args, arg, None)
        if value is not None:
            changes[fieldname] = value
    if getattr(args, "terrain", None) is not None:
        changes["terrain"] = _terrain(args)
    if getattr(args, "w_imitation", None) is not None:
        w = args.w_imitation
        changes["rewards"] = dataclasses.replace(
            cfg.rewards if base else RewardWeights(), imitation=w, task=round(1 - w, 10)
        )
    if getattr(args, "command_reference", None) is not None:
        changes["command"] = dataclasses.replace(cfg.command, reference=args.command_reference)
    if getattr(args, "push", None) is not None:
        fx, fy = args.push
        changes["pushes"] = PushConfig(
            force_x=fx, force_y=fy, random=not args.push_fixed, axes=args.push_axes
        )
    return dataclasses.replace(cfg, **changes)


def _read_config_file(path: str) -> dict:
    p = Path(path)
    if not p.exists():
        raise CliError(f"config file {p} not found")
    text = p.read_text()
    import tomllib

    import yaml

    try:
        data = tomllib.loads(text) if p.suffix == ".toml" else yaml.safe_load(text)
    except (tomllib.TOMLDecodeError, yaml.YAMLError) as exc:
        raise CliError(
            f"config file {p} is not valid {'TOML' if p.suffix == '.toml' else 'YAML'}: {exc}"
        ) from exc
    if not isinstance(data, dict):
        raise CliError(f"config file {p} must hold a mapping with 'env' and/or 'train' sections")
    unknown = set(data) - {"env", "train"}
    if unknown:
        raise CliError(f"config file {p} has unknown sections {sorted(unknown)}; valid: env, train")
    return data


def cmd_train(args) -> None:
    from lorm.envs.config import config_from_dict
    from lorm.training import get_preset, train

    if not args.out:
        raise CliError("--out must name a run folder; got an empty name")
    file_cfg = _read_config_file(args.config) if args.config else {}
    saved = _saved_run(Path(args.out)) if args.resume else None
    if saved is not None:  # --resume: the run's own settings; flags may only agree with them
        env_base = config_from_dict(saved["env"])
        if file_cfg.get("env"):
            env_base = config_from_dict({**saved["env"], **file_cfg["env"]})
        train_over = {k: v for k, v in saved["train"].items() if k != "preset"}
        train_over.update(file_cfg.get("train") or {})
        preset_default = saved["train"].get("preset", "fast")
    else:
        # Training defaults to the paper's action noise (sigma = 0.01); the file and flags override.
        env_base = config_from_dict({"action_noise_std": 0.01, **(file_cfg.get("env") or {})})
        train_over = dict(file_cfg.get("train", {}))
        preset_default = "fast"
    env_cfg = _env_config_from_args(args, env_base)
    for arg, name in (("total_steps", "total_steps"), ("seed", "seed"), ("num_envs", "num_envs"),
                      ("nthread", "nthread"), ("checkpoint_every", "checkpoint_every")):  # fmt: skip
        if getattr(args, arg) is not None:
            train_over[name] = getattr(args, arg)
    if isinstance(train_over.get("net_arch"), list):
        train_over["net_arch"] = tuple(train_over["net_arch"])
    preset = args.preset or train_over.pop("preset", preset_default)
    train_over.pop("preset", None)
    try:
        cfg = get_preset(preset, **train_over)
    except TypeError as exc:
        raise CliError(f"bad training option in {args.config}: {exc}") from exc
    out = train(
        env_cfg, cfg, Path(args.out), resume=args.resume, quiet=args.quiet, command=sys.argv,
        clean=args.overwrite,
    )  # fmt: skip
    print(f"policy written to {out}")


def _saved_run(run: Path) -> dict | None:
    path = run / "config.json"
    if not path.is_file():
        return None  # train() reports the missing checkpoint
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise CliError(f"--resume: the run's {path} is corrupt: {exc}") from exc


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

    given = args.command is not None or args.command_schedule is not None
    if trained.task != "command":
        if given:
            raise CliError(
                f"--command and --command-schedule need a commanded policy (task command); "
                f"{args.policy!r} was trained for task {trained.task}"
            )
        return {}
    if args.command is not None and args.command_schedule is not None:
        raise CliError("give --command or --command-schedule, not both")
    if args.command_schedule is not None:
        rows = read_command_schedule(args.command_schedule)
        cmd = dataclasses.replace(trained.command, fixed=None, schedule=rows)
    else:
        values = tuple(args.command) if args.command is not None else DEFAULT_EVAL_COMMAND
        if not all(np.isfinite(values)):
            raise CliError(f"--command: values must be finite numbers; got {list(values)}")
        cmd = dataclasses.replace(trained.command, fixed=values, schedule=())
    return {"command": cmd}


def _robot_changes(args) -> dict:
    """Eval config changes for a robot unlike the model: fixed mass, friction and kp factors."""
    from lorm.envs.config import RandomizationConfig

    terms = {}
    for flag, name in (("mass_scale", "mass_scale"), ("friction", "friction"),
                       ("kp_scale", "kp_scale")):  # fmt: skip
        value = getattr(args, flag, None)
        if value is not None:
            terms[name] = (value, value)
    return {"randomization": RandomizationConfig(**terms)} if terms else {}


def _check_outputs(args) -> None:
    """Refuse output options that cannot be written, before the rollout runs."""
    if getattr(args, "video", None) and Path(args.video).suffix.lower() != ".mp4":
        raise CliError(
            f"--video {args.video!r}: lorm writes H.264 MP4 videos; give a file name ending in .mp4"
        )


def evaluate_policy_cli(args):
    from lorm.evaluation.metrics import compute_metrics
    from lorm.evaluation.runner import evaluation_config, run_episode
    from lorm.policies import load_policy

    policy = load_policy(args.policy)
    trained = policy.env_config
    base = evaluation_config(
        trained, action_noise_std=args.noise or 0.0, **_command_changes(args, trained),
        **_robot_changes(args),
    )  # fmt: skip
    env_cfg = _env_config_from_args(args, base)
    rollout, summary = run_episode(
        policy, env_cfg, steps=args.steps, seed=args.seed, label=policy.name
    )
    metrics = compute_metrics(rollout)
    metrics.update(policy=policy.name, servo=env_cfg.servo, termination=summary["termination"])
    return rollout, metrics, env_cfg


def cmd_eval(args) -> None:
    _check_outputs(args)
    rollout, metrics, env_cfg = evaluate_policy_cli(args)
    _print_json(metrics) if args.json else print(_metrics_text(metrics))
    if not (args.plots or args.video):
        return
    from lorm.robot.model import build_model

    model, terrain = build_model(env_cfg.terrain, env_cfg.servo)
    if args.plots:
        from lorm.viz.plots import write_all_plots

        paths = write_all_plots(rollout, Path(args.plots), terrain_height_fn=terrain.profile)
        print(f"wrote {len(paths)} plots to {args.plots}", file=sys.stderr)
    if args.video:
        from lorm.viz.video import write_video

        write_video(model, rollout.qpos, Path(args.video), fps=1 / rollout.control_dt)
        print(f"wrote {args.video}", file=sys.stderr)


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
        }
    if args.json:
        _print_json(rows)
        return
    if not shipped:
        print("no policies are shipped with this installation")
    for name, row in rows.items():
        print(f"{name:16s} task={row['task']:8s} steps={row['steps']}  {row['description']}")


def cmd_demo(args) -> None:
    from lorm.demo import run_demo

    run_demo(Path(args.out), steps=args.steps, video=not args.no_video, policy=args.policy)


# --- export ------------------------------------------------------------------------------------
def cmd_export(args) -> None:
    """Export SOURCE: a run's checkpoint as a policy file (--out), and/or a policy as an ONNX
    graph for a robot (--onnx)."""
    from lorm.export import export_run, read_run_config

    source = Path(args.source)
    is_run = source.is_dir() and (source / "config.json").is_file()
    if not is_run and (args.out or args.steps is not None or args.best):
        raise CliError(
            f"--out, --steps and --best pick a checkpoint of a training run; {args.source!r} is "
            "not a run folder (it has no config.json)"
        )
    if is_run:
        read_run_config(source)  # a clear error for a damaged run before anything is written
        if not args.out:
            raise CliError("exporting a run needs --out NAME.zip (and optionally --onnx OUT.onnx)")
        out = export_run(
            source, Path(args.out), steps=args.steps, best=args.best,
            seeds=tuple(args.select_seeds), candidates=args.candidates,
            log=lambda line: print(line, file=sys.stderr),
        )  # fmt: skip
        meta = json.loads(out.with_suffix(".json").read_text())
        print(f"wrote {out} and {out.with_suffix('.json').name}: checkpoint "
              f"{meta['selection']['chosen_steps']} ({meta['selection']['rule']})")  # fmt: skip
        source = out
    elif not args.onnx:
        raise CliError("lorm export POLICY needs an output: --onnx OUT.onnx")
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
def cmd_experiment(args) -> None:
    from lorm.experiments import EXPERIMENTS, run_experiment

    if args.action == "list":
        for name, exp in EXPERIMENTS.items():
            runs = len(exp.variants)
            print(f"{name:26s} {exp.paper:28s} {runs} runs x {exp.total_steps / 1e6:g}M steps: "
                  f"{exp.question}")  # fmt: skip
        return
    if args.name is None:
        raise CliError(f"experiment {args.action} needs a NAME; valid: {', '.join(EXPERIMENTS)}")
    train_over = {}
    if args.num_envs is not None:
        train_over["num_envs"] = args.num_envs
    results = run_experiment(
        args.name, Path(args.out), seeds=args.seeds, total_steps=args.total_steps,
        eval_seeds=args.eval_seeds, eval_steps=args.eval_steps, train_overrides=train_over,
        train_only_missing=args.action == "table", quiet=args.quiet,
        log=lambda line: print(line, file=sys.stderr),
    )  # fmt: skip
    print(results["markdown"])
    print(f"results written to {Path(args.out) / args.name}", file=sys.stderr)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lorm",
        description="LORM: a Darwin-OP learns to walk from, then faster than, a reference gait.",
    )
    parser.add_argument("--version", action="version", version=f"lorm {lorm.__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("info", help="robot model figures")
    p.add_argument("--json", action="store_true")
    p.add_argument("--servo", default="webots")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("render-pose", help="render the robot standing on a terrain to a PNG")
    _add_terrain_args(p)
    p.add_argument("--out", required=True)
    p.add_argument("--x", type=float, default=0.0, help="where to stand along the terrain [m]")
    p.add_argument("--width", type=int, default=800)
    p.add_argument("--height", type=int, default=600)
    p.add_argument("--servo", default="webots")
    p.set_defaults(func=cmd_render_pose)

    p = sub.add_parser("reference", help="build, evaluate or plot the reference gait")
    p.add_argument(
        "action", choices=("build", "build-grid", "eval", "plot"),
        help="build: record the 18-phase reference; build-grid: record the commanded reference "
        "grid (task command); eval: the engine open loop; plot: Fig. 5",
    )  # fmt: skip
    _add_terrain_args(p)
    p.add_argument("--steps", type=int, default=1440)
    p.add_argument("--json", action="store_true")
    p.add_argument("--out", help="output file (build: .npz, plot: .png)")
    p.add_argument("--plots", help="folder for plots (eval)")
    p.add_argument("--servo", default="webots")
    p.add_argument(
        "--heading-feedback", action="store_true", help="steer with the engine's turn command"
    )
    p.set_defaults(func=cmd_reference)

    def env_options(p, terrain_default=None):
        p.add_argument("--task", choices=("fast", "track"))
        p.add_argument(
            "--target-speed", type=float, help="[m/s] for task track (paper: 0.313, 0.156)"
        )
        p.add_argument("--symmetry", choices=("none", "reference", "reference+state-action"))
        p.add_argument("--mirror", choices=("joints", "exact"))
        p.add_argument("--init", choices=("rsi", "fsi"))
        p.add_argument("--noise", type=float, help="action noise std [rad]")
        p.add_argument("--l-max", type=float, help="L_max of Eq. 20 [m]")
        p.add_argument("--w-imitation", type=float, help="w_I of Eq. 19 (w_T = 1 - w_I)")
        p.add_argument("--servo", choices=("webots", "pd"))
        p.add_argument("--max-episode-steps", type=int)
        p.add_argument("--push", type=float, nargs=2, metavar=("FX", "FY"), help="push force [N]")
        p.add_argument(
            "--push-fixed", action="store_true", help="push with exactly (FX, FY) instead of random"
        )
        p.add_argument(
            "--push-axes", choices=("one", "both"), default="one",
            help="random pushes along one axis at a time (the paper's, default) or both together",
        )  # fmt: skip
        p.add_argument(
            "--command-reference", choices=COMMAND_REFERENCES,
            help="task command: the engine's cycle for the command (grid) or the paper's one "
            "cycle for every command (fixed)",
        )  # fmt: skip
        p.add_argument("--terrain", default=terrain_default, help=f"terrain: {', '.join(TERRAINS)}")
        p.add_argument("--angle", type=float, default=0.1)
        p.add_argument("--amplitude", type=float, default=0.02)
        p.add_argument("--terrain-seed", type=int, default=0)

    p = sub.add_parser("train", help="train a LORM policy with PPO")
    env_options(p)
    p.add_argument("--preset", choices=("fast", "paper"))
    p.add_argument("--config", help="YAML or TOML file with 'env' and 'train' sections")
    p.add_argument("--total-steps", type=int)
    p.add_argument("--seed", type=int)
    p.add_argument("--num-envs", type=int)
    p.add_argument("--nthread", type=int)
    from lorm.training.train import FIRST_CHECKPOINT

    p.add_argument(
        "--checkpoint-every", type=int,
        help=f"env steps between checkpoints (default 200000; the first comes at "
        f"min({FIRST_CHECKPOINT}, this), each after the PPO update that reaches it); Ctrl-C or "
        "SIGTERM also writes one, after the update in progress",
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
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("eval", help="evaluate a policy with the paper's metrics")
    p.add_argument("policy", help="policy file, run folder or shipped name (see `lorm policies`)")
    env_options(p)
    p.add_argument("--steps", type=int, default=1440)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--command", type=float, nargs=3, metavar=("VX", "VY", "WZ"),
        help="commanded policies: hold v_x [m/s], v_y [m/s] (left +), ω_z [rad/s] (left +); "
        "default 0.3 0 0 (lorm.evaluation.runner.DEFAULT_EVAL_COMMAND)",
    )  # fmt: skip
    p.add_argument(
        "--command-schedule", metavar="FILE",
        help="commanded policies: text file of rows 't vx vy wz' (s, m/s, m/s, rad/s), each "
        "held until the next; e.g. examples/walk-schedule.txt",
    )  # fmt: skip
    p.add_argument("--mass-scale", type=float, help="robot unlike the model: × every link mass")
    p.add_argument("--friction", type=float, help="robot unlike the model: contact friction")
    p.add_argument("--kp-scale", type=float, help="robot unlike the model: × every servo kp")
    p.add_argument("--json", action="store_true")
    p.add_argument("--plots", help="folder for PNG plots")
    p.add_argument("--video", help="MP4 file")
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser("policies", help="list shipped policies")
    p.add_argument("--json", action="store_true", help="with provenance and selection")
    p.add_argument(
        "--refresh-regression", nargs="+", metavar="POLICY",
        help="maintainers: re-record the regression episode of these policies (after a change "
        "that alters trajectories on purpose)",
    )  # fmt: skip
    p.set_defaults(func=cmd_policies)

    from lorm.export import DEFAULT_SELECTION_SEEDS, SELECTION_RULES

    p = sub.add_parser(
        "export",
        help="a run's checkpoint as a policy file (metadata written by code); a policy as ONNX",
    )
    p.add_argument(
        "source",
        help="training run folder (lorm train --out RUN), or with --onnx only a policy file or "
        "shipped name",
    )  # fmt: skip
    p.add_argument("--out", help="policy file to write from a run, NAME.zip (+ NAME.json)")
    p.add_argument(
        "--onnx", metavar="OUT.onnx",
        help="also write an ONNX graph (raw observation -> action), OUT.npz and OUT.json",
    )  # fmt: skip
    p.add_argument("--steps", type=int, help="the checkpoint at these env steps")
    p.add_argument(
        "--best", choices=SELECTION_RULES,
        help="pick the best of the last --candidates checkpoints by this rule, on --select-seeds "
        "(default: the latest checkpoint)",
    )  # fmt: skip
    p.add_argument(
        "--select-seeds", type=int, nargs="+", default=list(DEFAULT_SELECTION_SEEDS),
        help="evaluation seeds that select the checkpoint (report on others; default "
        f"{' '.join(map(str, DEFAULT_SELECTION_SEEDS))})",
    )  # fmt: skip
    p.add_argument(
        "--candidates", type=int, default=4, help="last checkpoints compared (default 4)"
    )
    p.set_defaults(func=cmd_export)

    p = sub.add_parser(
        "experiment",
        help="reproduce a table or figure of the paper: train, evaluate, tabulate (resumable)",
    )
    p.add_argument("action", choices=("list", "run", "table"),
                   help="list the experiments; run (or resume) one; table: tabulate finished runs")  # fmt: skip
    p.add_argument("name", nargs="?", help="experiment name (see `lorm experiment list`)")
    p.add_argument("--out", default="runs/experiments", help="output folder")
    p.add_argument("--seeds", type=int, nargs="+", default=[0], help="training seeds (default 0)")
    p.add_argument("--total-steps", type=int, help="env steps per run (default: the experiment's)")
    p.add_argument("--eval-seeds", type=int, nargs="+", default=[10, 11, 12])
    p.add_argument("--eval-steps", type=int, default=1440)
    p.add_argument("--num-envs", type=int, help="simulations per training run (default 32)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_experiment)

    p = sub.add_parser(
        "demo", help="evaluate the shipped policy against the reference, with plots and video"
    )
    p.add_argument("--out", default="lorm-demo")
    p.add_argument("--steps", type=int, default=1440)
    p.add_argument("--policy", default="fast-plain")
    p.add_argument("--no-video", action="store_true")
    p.set_defaults(func=cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    from lorm.training.train import TrainingInterrupted

    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except (CliError, ValueError, FileNotFoundError, FileExistsError, RuntimeError) as exc:
        print(f"lorm: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lorm: interrupted", file=sys.stderr)
        return 130
    except TrainingInterrupted as exc:
        print(f"lorm: interrupted: {exc}", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `lorm eval ... --json | head`: the reader left, not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
