"""``lorm export SOURCE``: a run's checkpoint as a policy file (``--out``), a policy file written
again with another speed loop, and/or a policy as an ONNX graph for the robot (``--onnx``)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from lorm.cli.common import SEED, CliError, integer, out_file
from lorm.cli.options import add_speed_loop_args


def run(args) -> None:
    """Export SOURCE: a run's checkpoint as a policy file (--out), and/or a policy as an ONNX
    graph for a robot (--onnx)."""
    from lorm.api import onnx_replaces
    from lorm.export import export_run
    from lorm.run_folder import CONFIG, is_run, read_run_config
    from lorm.speed_loop import chosen_loop

    source = Path(args.source)
    out_file("--out", args.out, (".zip",))
    out_file("--onnx", args.onnx, (".onnx",))
    if args.steps is not None and args.best:
        raise CliError("give --steps or --best, not both")
    source_is_run = is_run(source)
    clash = onnx_replaces(args.out or (None if source_is_run else source), args.onnx)
    if clash is not None:
        raise CliError(f"--onnx {args.onnx}: {clash}")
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


def register(sub) -> None:
    """Add ``lorm export`` to the subcommands ``sub``."""
    from lorm.export import DEFAULT_SELECTION_SEEDS, SELECTION_RULES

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
        "--steps", type=integer(1), help="the checkpoint at these env steps (default: the latest)"
    )
    p.add_argument(
        "--best", choices=SELECTION_RULES,
        help="pick the best of the last --candidates checkpoints by this rule, on --select-seeds "
        "(default: the latest checkpoint)",
    )  # fmt: skip
    p.add_argument(
        "--select-seeds", type=SEED, nargs="+", default=list(DEFAULT_SELECTION_SEEDS),
        help="evaluation seeds that select the checkpoint (report on others; default "
        f"{' '.join(map(str, DEFAULT_SELECTION_SEEDS))})",
    )  # fmt: skip
    p.add_argument(
        "--candidates", type=integer(1, 1000), default=4,
        help="last checkpoints compared, in [1, 1000] (default %(default)s)",
    )  # fmt: skip
    add_speed_loop_args(p, "the file --out writes runs its network, wherever it is evaluated, "
                        "viewed or exported to the robot,")  # fmt: skip
    p.set_defaults(func=run)
