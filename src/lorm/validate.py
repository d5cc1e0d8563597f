"""The checks every config class uses on its fields: each raises ``ValueError`` naming the field
as the user wrote it, the value and what is valid (never ``TypeError``; ``True`` is no number).

Config classes call these in ``__post_init__``, so a value is checked once, where it enters, from
Python, ``gym.make`` keyword arguments, a TOML/YAML file or a flag of the command line alike.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping


def is_number(value) -> bool:
    """A real number (int, float, numpy scalar), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def is_finite(value) -> bool:
    """A real number (not a bool) that is finite as a float (a huge int is not)."""
    if not is_number(value):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def is_integer(value) -> bool:
    """An integer (int, numpy integer), not a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _interval(lo, hi, lo_open, hi_open) -> str:
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def number(
    name: str, value, lo: float = -math.inf, hi: float = math.inf, *, lo_open: bool = False,
    hi_open: bool = False, unit: str = "",
) -> None:  # fmt: skip
    """``value`` is a finite real number in the interval from ``lo`` to ``hi`` (closed unless
    ``lo_open`` / ``hi_open``)."""
    where = _interval(lo, hi, lo_open, hi_open) + (f" {unit}" if unit else "")
    if not is_number(value):
        raise ValueError(f"{name} must be a number in {where}; got {value!r}")
    v = float(value) if is_finite(value) else math.inf
    ok = math.isfinite(v) and (lo < v if lo_open else lo <= v) and (v < hi if hi_open else v <= hi)
    if not ok:
        raise ValueError(f"{name} must be a finite number in {where}; got {value!r}")


def integer(name: str, value, lo: int | None = None, hi: int | None = None) -> None:
    """``value`` is an integer with ``lo <= value <= hi`` (either bound may be None)."""
    if lo is not None and hi is not None:
        where = f" in [{lo}, {hi}]"
    elif lo is not None:
        where = f" >= {lo}"
    elif hi is not None:
        where = f" <= {hi}"
    else:
        where = ""
    if not is_integer(value) or (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ValueError(f"{name} must be an integer{where}; got {value!r}")


def choice(name: str, value, valid) -> None:
    """``value`` is one of the strings ``valid``."""
    if not isinstance(value, str) or value not in tuple(valid):
        raise ValueError(f"{name} must be one of {', '.join(valid)}; got {value!r}")


def flag(name: str, value) -> None:
    """``value`` is ``True`` or ``False``."""
    if not isinstance(value, bool):
        raise ValueError(f"{name} must be true or false; got {value!r}")


def check_keys(what: str, keys, valid) -> None:
    """Every key names a field: the error lists the unknown ones and the valid ones."""
    bad = [k for k in keys if k not in valid]
    if bad:
        raise ValueError(
            f"unknown {what} keys {sorted(map(str, bad))}; valid keys: {sorted(valid)}"
        )


def nested(name: str, value, cls):
    """A nested config given as an instance of ``cls`` or as a mapping of its fields (a TOML table,
    a YAML or JSON mapping, a dict of ``gym.make`` keyword arguments)."""
    if isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        check_keys(name, value, {f.name for f in dataclasses.fields(cls)})
        return cls(**{str(k): v for k, v in value.items()})
    raise ValueError(
        f"{name} must be a {cls.__name__} or a table of its fields; got {type(value).__name__} "
        f"{value!r}"
    )
