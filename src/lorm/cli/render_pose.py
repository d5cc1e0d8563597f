"""``lorm render-pose``: the robot standing on a terrain, rendered to a PNG."""

from __future__ import annotations

from pathlib import Path

from lorm.cli.common import integer, out_file, real, servo_option
from lorm.cli.options import add_terrain_args, terrain_from_args
from lorm.terrain import X_MAX, X_MIN


def run(args) -> None:
    from lorm.gait import WalkingEngine
    from lorm.robot.model import build_model, pose_on_ground
    from lorm.viz.video import render_still

    out_file("--out", args.out, (".png",))
    model, terrain = build_model(terrain_from_args(args), args.servo)
    qpos = pose_on_ground(model, terrain, WalkingEngine().standing_pose(), x=args.x)
    out = render_still(model, qpos, Path(args.out), width=args.width, height=args.height)
    print(f"wrote {out}")


def register(sub) -> None:
    """Add ``lorm render-pose`` to the subcommands ``sub``."""
    p = sub.add_parser("render-pose", help="render the robot standing on a terrain to a PNG")
    add_terrain_args(p)
    p.add_argument("--out", required=True, help="PNG file to write")
    p.add_argument(
        "--x", type=real(X_MIN, X_MAX, "m"), default=0.0,
        help=f"where to stand along the terrain [m] in [{X_MIN:g}, {X_MAX:g}] "
        "(default %(default)g)",
    )  # fmt: skip
    p.add_argument(
        "--width", type=integer(16, 4096), default=800,
        help="image width [pixels] in [16, 4096] (default %(default)s)",
    )  # fmt: skip
    p.add_argument(
        "--height", type=integer(16, 4096), default=600,
        help="image height [pixels] in [16, 4096] (default %(default)s)",
    )  # fmt: skip
    servo_option(p)
    p.set_defaults(func=run)
