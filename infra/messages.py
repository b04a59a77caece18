"""The shared phrasing of validation messages.

Cohort specs, protocols and cohort files report a bad value and an unknown field in the same
words, so every message reads alike wherever the input came from.
"""

from __future__ import annotations

import difflib
from typing import Any


def describe(value: Any) -> str:
    """Return ``value`` as shown in a message: its repr (cut to 40 characters) and its type.

    Args:
        value: the offending value.

    Returns:
        For example ``'abc' (str)`` or ``[1, 2, 3] (list)``.
    """
    text = repr(value)
    if len(text) > 40:
        text = text[:37] + "..."
    return f"{text} ({type(value).__name__})"


def unknown_field_message(key: str, known: list[str]) -> str:
    """Return the message for an unknown field ``key``, with the closest known name if any.

    Args:
        key: the field name that was given.
        known: the field names allowed at that place, in the order to list them.

    Returns:
        For example ``is not a known field; did you mean 'days'? (expected one of: days, arms)``.
    """
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    return f"is not a known field{hint} (expected one of: {', '.join(known)})"


def counted(n: int, noun: str) -> str:
    """``n`` with ``noun`` in the number it takes: ``1 fall``, ``0 falls``, ``3 falls``.

    Args:
        n: the count.
        noun: the singular; the plural adds ``s``.
    """
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


#: Longest part of an exception's text that a message quotes.
QUOTED_CHARS = 200


def describe_exception(error: BaseException, *, typed: bool = True) -> str:
    """``Type: first line of its text``, cut to :data:`QUOTED_CHARS` (without ``Type: `` if not
    ``typed``; the type alone where the text is empty), whatever its ``__str__`` does.

    Args:
        error: the exception (user code's, or a library's).
        typed: prefix the exception's type name.
    """
    try:
        text = str(error)
    except BaseException:  # a hostile __str__: name the type only
        text = ""
    first = text.splitlines()[0] if text.strip() else ""
    if len(first) > QUOTED_CHARS:
        first = first[:QUOTED_CHARS] + "…"
    if not typed:
        return first or type(error).__name__
    return f"{type(error).__name__}: {first}" if first else type(error).__name__
