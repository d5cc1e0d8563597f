"""The ``lorm`` command line: one module per command, each with its parser and its handler.

| command | module | what it does |
|---|---|---|
| ``lorm info`` | :mod:`lorm.cli.info` | the robot model's figures |
| ``lorm render-pose`` | :mod:`lorm.cli.render_pose` | the robot standing on a terrain, as a PNG |
| ``lorm reference`` | :mod:`lorm.cli.reference` | record, evaluate or plot the reference gait |
| ``lorm train`` | :mod:`lorm.cli.train` | PPO training into a run folder |
| ``lorm eval`` | :mod:`lorm.cli.eval` | a policy's metrics, plots, video |
| ``lorm view`` | :mod:`lorm.cli.view` | a policy live in the browser, or a rollout replayed |
| ``lorm policies`` | :mod:`lorm.cli.policies` | the shipped policies |
| ``lorm export`` | :mod:`lorm.cli.export` | a checkpoint as a policy file; a policy as ONNX |
| ``lorm experiment`` | :mod:`lorm.cli.experiment` | the paper's experiments |
| ``lorm demo`` | :mod:`lorm.cli.demo` | the shipped policy against the reference |
| ``lorm robot`` | :mod:`lorm.hardware.cli` | the policy on the Darwin-OP (when installed) |

Each command module has ``register(subparsers)``, which adds its parser with ``func`` set to its
handler; the argument groups several commands share are in :mod:`lorm.cli.options`, the one-line
error and the checked argparse types in :mod:`lorm.cli.common`. This module only builds the
parser from :data:`COMMANDS` and dispatches (:func:`main`).
"""

from __future__ import annotations

import argparse
import importlib
import sys

import lorm  # sets MUJOCO_GL before mujoco is imported
from lorm.cli.common import CliError, Parser, one_line
from lorm.cli.config_file import read_config_file
from lorm.cli.options import policy_eval_config, read_command_schedule, speed_loop_arg
from lorm.cli.train import train_configs

__all__ = [
    "COMMANDS",
    "CliError",
    "build_parser",
    "main",
    "policy_eval_config",
    "read_command_schedule",
    "read_config_file",
    "speed_loop_arg",
    "train_configs",
]

# The command modules, in the order of ``lorm --help``. An optional one (its package may be
# missing from an installation) is added only when it can be imported.
COMMANDS = (
    "lorm.cli.info", "lorm.cli.render_pose", "lorm.cli.reference", "lorm.cli.train",
    "lorm.cli.eval", "lorm.cli.view", "lorm.cli.policies", "lorm.cli.export",
    "lorm.cli.experiment", "lorm.cli.demo",
)  # fmt: skip
OPTIONAL_COMMANDS = ("lorm.hardware.cli",)  # lorm robot run | check | sim


def command_modules() -> list:
    """The modules of :data:`COMMANDS`, then those of :data:`OPTIONAL_COMMANDS` that exist."""
    modules = [importlib.import_module(name) for name in COMMANDS]
    for name in OPTIONAL_COMMANDS:
        try:
            modules.append(importlib.import_module(name))
        except ModuleNotFoundError as exc:  # only the module itself may be missing, not a bug
            if exc.name is None or not name.startswith(exc.name):
                raise
    return modules


def build_parser() -> argparse.ArgumentParser:
    """``lorm``'s parser: every command of :func:`command_modules`, each by its ``register``."""
    parser = Parser(
        prog="lorm",
        description="LORM: a Darwin-OP learns to walk from, then faster than, a reference gait.",
    )
    parser.add_argument("--version", action="version", version=f"lorm {lorm.__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in command_modules():
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line. An expected failure (a bad option or file, a missing, unreadable or
    corrupt file, a full disk, permissions) is one line on stderr and exit code 2; anything else
    is a bug in lorm and prints its traceback with a request to report it."""
    from lorm.training.train import TrainingInterrupted

    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # a bad option (one line, see Parser), --help or --version
        return exc.code if isinstance(exc.code, int) else 2
    try:
        args.func(args)
    except (CliError, ValueError, OSError, RuntimeError) as exc:
        if isinstance(exc, BrokenPipeError):
            return _reader_left()
        print(f"lorm: error: {one_line(exc)}", file=sys.stderr)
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
