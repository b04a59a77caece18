"""JSON read from files a user can edit: strict, with bounded integers and nesting.

``json.loads`` accepts ``NaN`` and ``Infinity`` (and reads ``1e400`` as one), converts integers
of any length (and raises a
plain ``ValueError`` past Python's digit limit) and recurses once per nesting level (a deep
array raises ``RecursionError``). :func:`loads` refuses each of these with a
``json.JSONDecodeError`` (a ``ValueError``) saying what and where, so that a caller that handles
malformed JSON handles these too.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from typing import Any

__all__ = [
    "MAX_INT_DIGITS",
    "MAX_NESTING",
    "loads",
    "refuse_constant",
    "restore_nonfinite",
    "split_nonfinite",
]

#: Longest integer accepted, decimal digits (beyond 64 bits no field takes one).
MAX_INT_DIGITS = 20
#: Deepest nesting of arrays and objects accepted.
MAX_NESTING = 64


def _integer(text: str) -> int:
    digits = text.lstrip("-").lstrip("0")
    if len(digits) > MAX_INT_DIGITS:
        raise ValueError(f"an integer of {len(digits)} digits (at most {MAX_INT_DIGITS})")
    return int(text)


def _float(text: str) -> float:
    value = float(text)
    if value in (float("inf"), float("-inf")):
        raise ValueError(f"a number beyond the float range ({text[:24]})")
    return value


def refuse_constant(name: str) -> Any:
    """``json.loads``'s ``parse_constant`` hook that refuses ``NaN`` and ``Infinity`` tokens."""
    raise ValueError(f"{name} (not a JSON number)")


def _depth(text: str) -> int:
    """Deepest bracket nesting outside strings."""
    depth = deepest = 0
    in_string = escaped = False
    for char in text:
        if in_string:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == '"':
                in_string = False
        elif char == '"':
            in_string = True
        elif char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


def loads(text: str | bytes) -> Any:
    """Parse strict JSON text.

    Raises:
        json.JSONDecodeError: malformed JSON, a ``NaN``/``Infinity`` token, a number beyond the
            float range, an integer of more than :data:`MAX_INT_DIGITS` digits, or nesting
            deeper than :data:`MAX_NESTING`.
        UnicodeDecodeError: ``bytes`` that are not UTF-8.
    """
    if isinstance(text, bytes):
        text = text.decode("utf-8")
    if _depth(text) > MAX_NESTING:
        raise json.JSONDecodeError(f"nests deeper than {MAX_NESTING} levels", text, 0)
    try:
        return json.loads(
            text, parse_int=_integer, parse_float=_float, parse_constant=refuse_constant
        )
    except json.JSONDecodeError:
        raise
    except ValueError as error:
        raise json.JSONDecodeError(f"holds {error}", text, 0) from None


#: How a non-finite float is recorded in a ``nonfinite`` list (job files, agent files).
_NONFINITE_NAMES = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}


def split_nonfinite(data: Any) -> tuple[Any, list[list[Any]]]:
    """``data`` with every NaN and infinity replaced by ``None``, and where each was.

    Returns:
        The strict copy, and one ``[*path, kind]`` per replaced float: ``path`` the keys and
        list indices that reach it, ``kind`` one of ``"nan"``, ``"inf"``, ``"-inf"``.
    """
    found: list[list[Any]] = []

    def walk(value: Any, path: list[Any]) -> Any:
        if isinstance(value, float) and not math.isfinite(value):
            found.append([*path, "nan" if value != value else ("inf" if value > 0 else "-inf")])
            return None
        if isinstance(value, dict):
            return {key: walk(item, [*path, key]) for key, item in value.items()}
        if isinstance(value, list | tuple):
            return [walk(item, [*path, i]) for i, item in enumerate(value)]
        return value

    return walk(data, []), found


def restore_nonfinite(data: Any, nonfinite: Iterable[Sequence[Any]]) -> Any:
    """Put back, in place, the floats :func:`split_nonfinite` replaced; return ``data``.

    Raises:
        ValueError: a path does not lead to a ``None`` or names an unknown kind.
    """
    for entry in nonfinite:
        *path, kind = entry
        if not path or kind not in _NONFINITE_NAMES:
            raise ValueError(f"bad nonfinite entry {entry!r}")
        parent = data
        for key in path[:-1]:
            parent = parent[key]
        if parent[path[-1]] is not None:
            raise ValueError(f"nonfinite entry {entry!r} does not lead to null")
        parent[path[-1]] = _NONFINITE_NAMES[kind]
    return data
