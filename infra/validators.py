"""Checks of one field of a config dataclass, for its ``__post_init__``.

Each ``require_*`` reads field ``name`` of ``obj``, returns it as a float when it is acceptable
and otherwise raises :class:`~infra.errors.InputError` naming the field;
:func:`infra.build.build` then completes the error with the full dotted path, the file and the
line.
"""

from __future__ import annotations

import math
from typing import Any

from kneestudy.infra.errors import InputError
from kneestudy.infra.messages import describe


def require_number(obj: Any, name: str) -> float:
    """Return field ``name`` of ``obj`` if it is a finite real number (not a bool).

    Raises:
        InputError: the value is not a finite number.
    """
    value = getattr(obj, name)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"must be a number, got {describe(value)}", field=name)
    try:
        number = float(value)
    except OverflowError:  # an integer beyond the float range
        raise InputError(
            f"must be a finite number, got an integer of {len(str(abs(value)))} digits", field=name
        ) from None
    if not math.isfinite(number):
        raise InputError(f"must be a finite number, got {value!r}", field=name)
    return number


def require_positive(obj: Any, name: str, what: str = "") -> float:
    """Return field ``name`` if it is a number > 0; ``what`` explains it in the message."""
    value = require_number(obj, name)
    if not value > 0:
        raise InputError(f"must be > 0{_aside(what)}, got {value!r}", field=name)
    return value


def require_non_negative(obj: Any, name: str, what: str = "") -> float:
    """Return field ``name`` if it is a number >= 0; ``what`` explains it in the message."""
    value = require_number(obj, name)
    if value < 0:
        raise InputError(f"must be >= 0{_aside(what)}, got {value!r}", field=name)
    return value


def require_fraction(obj: Any, name: str, what: str = "") -> float:
    """Return field ``name`` if it is a number in [0, 1]; ``what`` explains it in the message."""
    value = require_number(obj, name)
    if not 0.0 <= value <= 1.0:
        raise InputError(f"must be a fraction in [0, 1]{_aside(what)}, got {value!r}", field=name)
    return value


def require_between(obj: Any, name: str, low: float, high: float, what: str = "") -> float:
    """Return field ``name`` if it is a number in [low, high]."""
    value = require_number(obj, name)
    if not low <= value <= high:
        raise InputError(f"must be in [{low}, {high}]{_aside(what)}, got {value!r}", field=name)
    return value


def _aside(what: str) -> str:
    return f" ({what})" if what else ""
