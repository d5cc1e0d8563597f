"""The benches' checks of their command-line options, in one place.

A bad option gets one line that names it as written, the value and what is valid, and exit 2
(``argparse``'s ``parser.error``), before any simulation or training starts.
"""

from __future__ import annotations

import argparse
import math


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _shown(value) -> str:
    return " ".join(map(str, value)) if isinstance(value, list | tuple) else str(value)


def at_least(parser: argparse.ArgumentParser, args: argparse.Namespace, **lowest: int) -> None:
    """Each named option (an integer, or a list of them) is at least its lowest value."""
    for name, lo in lowest.items():
        value = getattr(args, name)
        values = value if isinstance(value, list | tuple) else [value]
        if any(v < lo for v in values):
            parser.error(f"{_flag(name)} must be >= {lo}; got {_shown(value)}")


def positive(parser: argparse.ArgumentParser, args: argparse.Namespace, *names: str) -> None:
    """Each named option (a number, or a list of them) is finite and above zero."""
    for name in names:
        value = getattr(args, name)
        values = value if isinstance(value, list | tuple) else [value]
        if not all(math.isfinite(v) and v > 0 for v in values):
            parser.error(f"{_flag(name)} must be > 0; got {_shown(value)}")


def check_timing_args(
    parser: argparse.ArgumentParser, args: argparse.Namespace, counts: tuple[str, ...]
) -> None:
    """The timing benches' counts (each >= 1) and their positive ``--seconds``."""
    at_least(parser, args, **dict.fromkeys(counts, 1))
    positive(parser, args, "seconds")


def policy_option(parser: argparse.ArgumentParser, option: str, name: str, task: str | None = None):
    """The policy an option names (a shipped name, a file or a run folder), loaded; or one line
    saying why it cannot be, or that it was trained for another task than ``task``."""
    from lorm.policies import load_policy

    try:
        policy = load_policy(name)
    except (FileNotFoundError, ValueError) as err:  # the first names the shipped policies
        parser.error(f"{option}: {err}")
    if task is not None and policy.env_config.task != task:
        parser.error(
            f"{option} {name!r}: a policy of task {policy.env_config.task!r}; this bench needs "
            f"task {task!r} (e.g. walk)"
        )
    return policy
