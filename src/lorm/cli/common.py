"""What every ``lorm`` command shares: the one-line error, argparse types that check ranges, output
file checks, and printing.

A user error (a bad option, file or combination) raises :class:`CliError`; :func:`lorm.cli.main`
prints it as one line, ``lorm: error: ...``, and exits with code 2, before any work starts.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from lorm import validate
from lorm.robot.constants import CONTROL_DT
from lorm.robot.servo import SERVO_MODELS

SERVOS = tuple(SERVO_MODELS)
CONTROL_STEPS = f"control steps of {CONTROL_DT * 1000:g} ms"  # the unit of every --steps


class CliError(Exception):
    """A user error reported as one line and exit code 2."""


class Parser(argparse.ArgumentParser):
    """argparse with its errors on one line, ``lorm: error: ...`` like every other error (the
    usage is one ``--help`` away)."""

    def error(self, message: str):
        self.exit(2, f"lorm: error: {one_line(message)} (see {self.prog} --help)\n")


def one_line(text) -> str:
    return " ".join(str(text).split())


def integer(lo: int, hi: int | None = None):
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


def real(lo: float = -np.inf, hi: float = np.inf, unit: str = ""):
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


def out_file(flag: str, value, suffixes: tuple[str, ...]) -> None:
    """An output file option: a name (not empty, not a folder) with one of ``suffixes``, in a
    folder that exists or can be made."""
    if value is None:
        return
    if not value or Path(value).suffix.lower() not in suffixes or Path(value).is_dir():
        raise CliError(f"{flag} {value!r}: give a file name ending in {' or '.join(suffixes)}")
    writable(flag, Path(value).parent)


def out_dir(flag: str, value) -> None:
    """An output folder option: a name that is not empty nor an existing file, and can be made."""
    if value is not None and (not value or Path(value).is_file()):
        raise CliError(f"{flag} {value!r}: give a folder name (it is made if missing)")
    if value is not None:
        writable(flag, Path(value))


def writable(flag: str, folder: Path) -> None:
    """``folder`` exists and is writable, or its nearest existing ancestor is a writable folder."""
    import os

    path = folder.absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    if not path.is_dir() or not os.access(path, os.W_OK | os.X_OK):
        raise CliError(f"{flag}: cannot write in {folder} ({path} is not a writable folder)")


def option_name(arg: str) -> str:
    return "--" + arg.replace("_", "-")


def print_json(obj) -> None:
    print(json.dumps(obj, indent=2))


def servo_option(p, default: str | None = "webots", given: str | None = None) -> None:
    given = given or f"default {default}"  # what an absent --servo means
    p.add_argument(
        "--servo", choices=SERVOS, default=default,
        help=f"servo model: {', '.join(SERVOS)} ({given})",
    )  # fmt: skip


STEPS = integer(1, 10**7)  # an episode's length [control steps]
SEED = integer(0)  # a random seed
