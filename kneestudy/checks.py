"""Checks of command-line values made before any walking: seeds, counts and output files.

Each raises :class:`infra.errors.InputError` naming the option, so that a bad value is one line
with exit code 2 before minutes of simulation, never a traceback after them.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from kneestudy.infra.errors import InputError

#: Most strides one ``walk`` or ``train`` call walks (about half an hour of simulation).
MAX_CLI_STRIDES = 100_000


def non_negative(value: int, option: str) -> int:
    """``value`` if it is an integer >= 0 (a seed, a day)."""
    if value < 0:
        raise InputError(f"must be >= 0, got {value}", field=option)
    return value


def stride_count(value: int, option: str, *, minimum: int = 1) -> int:
    """``value`` if it is in ``[minimum, MAX_CLI_STRIDES]``."""
    if not minimum <= value <= MAX_CLI_STRIDES:
        raise InputError(f"must be in [{minimum}, {MAX_CLI_STRIDES}], got {value}", field=option)
    return value


#: The figure formats ``--plot`` writes (matplotlib picks the format from the suffix).
FIGURE_SUFFIXES: tuple[str, ...] = (".png", ".svg", ".pdf")


def output_file(path: str | None, option: str, *, suffixes: Sequence[str] = ()) -> None:
    """``path`` (if given) can be written: a known suffix, an existing writable folder, not a
    folder itself."""
    if path is None:
        return
    target = Path(path)
    if suffixes and target.suffix.lower() not in suffixes:
        names = list(suffixes)
        allowed = names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"
        raise InputError(f"must name a {allowed} file, got {str(path)!r}", field=option)
    if target.is_dir():
        raise InputError(f"is a folder, expected a file: {str(path)!r}", field=option)
    folder = target.resolve().parent
    if not folder.is_dir():
        raise InputError(f"folder {str(target.parent)!r} does not exist", field=option)
    if not os.access(folder, os.W_OK):
        raise InputError(f"folder {str(target.parent)!r} is not writable", field=option)
