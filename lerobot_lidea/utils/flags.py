"""Parse-time checks of numeric command-line options, raising ``ValueError`` that names the flag.

Call them from a config's ``__post_init__`` so that draccus rejects a bad value before the command does
anything (the command wrapper of :mod:`lerobot_lidea.utils.cli` prints the message as the error line).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping


def _number(value: object, flag: str, integer: bool) -> float:
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{flag} must be {kind}, got {value!r}")
    if integer and not isinstance(value, numbers.Integral):
        raise ValueError(f"{flag} must be {kind}, got {value!r}")
    if not math.isfinite(float(value)):
        raise ValueError(f"{flag} must be finite, got {value!r}")
    return float(value)


def check_min(value: object, flag: str, minimum: float, *, integer: bool = True, optional: bool = False):
    """``value >= minimum`` (an integer unless ``integer=False``; None allowed if ``optional``)."""
    if value is None and optional:
        return value
    if _number(value, flag, integer) < minimum:
        raise ValueError(f"{flag} must be >= {minimum:g}, got {value!r}")
    return value


def check_positive(value: object, flag: str, *, integer: bool = False, optional: bool = False):
    """A finite ``value > 0``."""
    if value is None and optional:
        return value
    if _number(value, flag, integer) <= 0:
        raise ValueError(f"{flag} must be > 0, got {value!r}")
    return value


def check_fraction(value: object, flag: str, *, below_one: bool = False):
    """A finite ``value`` in [0, 1] (in [0, 1) with ``below_one``)."""
    number = _number(value, flag, integer=False)
    if not 0.0 <= number <= 1.0 or (below_one and number == 1.0):
        raise ValueError(f"{flag} must be in [0, {'1)' if below_one else '1]'}, got {value!r}")
    return value


def check_minimums(config: object, minimums: Mapping[str, float], optional: tuple[str, ...] = ()) -> None:
    """``check_min`` of every integer field ``name`` of ``config`` against ``minimums[name]`` (flag
    ``--name``); the names in ``optional`` may be None."""
    for name, minimum in minimums.items():
        check_min(getattr(config, name), f"--{name}", minimum, optional=name in optional)
