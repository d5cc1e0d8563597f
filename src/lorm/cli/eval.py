"""``lorm eval POLICY``: one evaluation episode of a policy, its metrics, plots, video and rollout."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from lorm.cli.common import (
    CONTROL_STEPS,
    SEED,
    STEPS,
    CliError,
    option_name,
    out_dir,
    out_file,
    print_json,
)
from lorm.cli.options import (
    EVAL_NO_EFFECT,
    add_command_args,
    add_robot_args,
    add_speed_loop_args,
    env_options,
    policy_eval_config,
    speed_loop_arg,
)
from lorm.evaluation.text import format_metrics, units_of
from lorm.experiments.runner import EVAL_STEPS


def _check_outputs(args) -> None:
    """Refuse output and other options that cannot be used, before the rollout runs."""
    for arg, why in EVAL_NO_EFFECT.items():
        if getattr(args, arg, None) is not None:
            raise CliError(f"{option_name(arg)} has no effect on lorm eval: {why}")
    if getattr(args, "video", None) is not None and (
        Path(args.video).suffix.lower() != ".mp4" or Path(args.video).is_dir()
    ):
        raise CliError(
            f"--video {args.video!r}: lorm writes H.264 MP4 videos; give a file name ending in .mp4"
        )
    out_file("--video", getattr(args, "video", None), (".mp4",))
    out_dir("--plots", getattr(args, "plots", None))
    out_file("--save-rollout", getattr(args, "save_rollout", None), (".npz",))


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
              disable=not sys.stderr.isatty(), leave=False, dynamic_ncols=True) as bar:  # fmt: skip
        rollout, summary = run_episode(
            policy, env_cfg, steps=args.steps, seed=args.seed, label=policy.name,
            progress=lambda k: bar.update(1), speed_loop=loop,
        )  # fmt: skip
    metrics = compute_metrics(rollout)
    metrics.update(policy=policy.name, servo=env_cfg.servo, termination=summary["termination"])
    if loop is not None:
        metrics["speed_loop"] = dataclasses.asdict(loop)
    return rollout, metrics, env_cfg


def run(args) -> None:
    _check_outputs(args)
    rollout, metrics, env_cfg = evaluate_policy_cli(args)
    if args.json:
        print_json({**metrics, "units": units_of(metrics)})
    else:
        print(format_metrics(metrics))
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


def register(sub) -> None:
    """Add ``lorm eval`` to the subcommands ``sub``."""
    p = sub.add_parser("eval", help="evaluate a policy with the paper's metrics")
    p.add_argument("policy", help="policy file, run folder or shipped name (see `lorm policies`)")
    env_options(p, None)
    p.add_argument(
        "--steps", type=STEPS, default=EVAL_STEPS, help=f"{CONTROL_STEPS} (default %(default)s)"
    )
    p.add_argument("--seed", type=SEED, default=0, help="episode seed (default %(default)s)")
    add_command_args(p)
    add_speed_loop_args(p)
    add_robot_args(p)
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
    p.set_defaults(func=run)
