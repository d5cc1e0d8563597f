"""``lorm demo``: the shipped policy against the reference gait, with plots and video
(:mod:`lorm.demo`)."""

from __future__ import annotations

from pathlib import Path

from lorm.cli.common import CONTROL_STEPS, STEPS, CliError, out_dir
from lorm.experiments.runner import EVAL_STEPS


def run(args) -> None:
    from lorm.demo import DEFAULT_POLICY, run_demo
    from lorm.policies import resolve_policy_path

    out_dir("--out", args.out)
    if args.policy is not None:
        try:  # a policy asked for by name must exist
            resolve_policy_path(args.policy)
        except (FileNotFoundError, ValueError) as exc:
            raise CliError(f"--policy: {exc}") from None
    run_demo(
        Path(args.out), steps=args.steps, video=not args.no_video,
        policy=args.policy or DEFAULT_POLICY,
    )  # fmt: skip


def register(sub) -> None:
    """Add ``lorm demo`` to the subcommands ``sub``."""
    from lorm.demo import DEFAULT_POLICY

    p = sub.add_parser(
        "demo", help="evaluate the shipped policy against the reference, with plots and video"
    )
    p.add_argument("--out", default="lorm-demo", help="output folder (default %(default)s)")
    p.add_argument(
        "--steps", type=STEPS, default=EVAL_STEPS, help=f"{CONTROL_STEPS} (default %(default)s)"
    )
    p.add_argument(
        "--policy",
        help=f"policy file or shipped name, on its own ground (default {DEFAULT_POLICY})",
    )
    p.add_argument("--no-video", action="store_true", help="plots and metrics only")
    p.set_defaults(func=run)
