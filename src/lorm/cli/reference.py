"""``lorm reference build | build-grid | eval | plot``: record the 18-phase reference (and the
commanded grid), evaluate the traditional engine open loop, plot Fig. 5."""

from __future__ import annotations

import sys
from pathlib import Path

from lorm.cli.common import (
    CONTROL_STEPS,
    STEPS,
    CliError,
    option_name,
    out_dir,
    out_file,
    print_json,
    servo_option,
)
from lorm.cli.options import add_terrain_args, terrain_from_args
from lorm.evaluation.text import format_metrics
from lorm.experiments.runner import EVAL_STEPS


def run(args) -> None:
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

        def progress(i: int, n: int) -> None:  # a counter only on a terminal
            if sys.stderr.isatty():
                print(f"cycle {i}/{n}", end="\r", file=sys.stderr)

        grid = record_reference_grid(args.servo, progress=progress)
        out = grid.save(Path(args.out) if args.out else grid_path(args.servo))
        print(f"wrote {out} ({grid.states.shape[0] * grid.states.shape[1] * grid.states.shape[2]} "
              f"cycles, robot checksum {grid.metadata['robot_checksum']})")  # fmt: skip
    elif args.action == "eval":
        from lorm.evaluation.engine import evaluate_engine
        from lorm.evaluation.metrics import compute_metrics

        rollout = evaluate_engine(
            terrain_from_args(args),
            steps=args.steps,
            servo=args.servo,
            heading_feedback=args.heading_feedback,
        )
        metrics = compute_metrics(rollout)
        metrics["policy"] = "reference"
        metrics["servo"] = args.servo
        print_json(metrics) if args.json else print(format_metrics(metrics))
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
            raise CliError(f"{option_name(name)} has no effect on lorm reference {args.action}")
    suffix = {"build": ".npz", "build-grid": ".npz", "plot": ".png"}.get(args.action)
    if suffix:
        out_file("--out", args.out, (suffix,))
    out_dir("--plots", args.plots)


def register(sub) -> None:
    """Add ``lorm reference`` to the subcommands ``sub``."""
    p = sub.add_parser("reference", help="build, evaluate or plot the reference gait")
    p.add_argument(
        "action", choices=("build", "build-grid", "eval", "plot"),
        help="build: record the 18-phase reference; build-grid: record the commanded reference "
        "grid (task command); eval: the engine open loop; plot: Fig. 5",
    )  # fmt: skip
    add_terrain_args(p)
    p.add_argument(
        "--steps",
        type=STEPS,
        default=EVAL_STEPS,
        help=f"eval: {CONTROL_STEPS} (default %(default)s)",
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
    p.set_defaults(func=run)
