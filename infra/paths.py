"""A path a user names, checked before any work: text the file system can hold.

A NUL character, a lone surrogate (text that no file system encoding can write), a name longer
than the file system allows (``NAME_MAX``, 255 bytes on common file systems) or a path longer
than ``PATH_MAX`` makes the operating system raise at the first ``open`` or ``stat``; here it
is one :class:`~infra.errors.InputError` instead, before anything is read or walked.
"""

from __future__ import annotations

import os
from pathlib import Path

from kneestudy.infra.errors import InputError

#: The limits where ``os.pathconf`` cannot tell them (Linux's NAME_MAX and PATH_MAX), bytes.
NAME_MAX_BYTES = 255
PATH_MAX_BYTES = 4096


def _limit(path: Path, name: str, default: int) -> int:
    """``os.pathconf`` of the nearest existing folder above ``path`` (``default``: unknown)."""
    folder = path if path.is_absolute() else Path.cwd() / path
    while not os.path.isdir(folder) and folder != folder.parent:  # isdir: False on any OSError
        folder = folder.parent
    try:
        return int(os.pathconf(folder, name))
    except (OSError, ValueError, AttributeError):  # no pathconf here, or no such limit
        return default


def check_path(path: str | os.PathLike[str], field: str) -> Path:
    """Return ``path`` as a ``Path`` if the file system can hold its text.

    Args:
        path: the path as the user gave it.
        field: what named it, for the message (``--out``, ``protocol``).

    Raises:
        InputError: a NUL character, a lone surrogate, a name over ``NAME_MAX`` bytes or a
            path over ``PATH_MAX`` bytes (the limits of the file system it would be on).
    """
    text = os.fspath(path)
    if "\x00" in text:
        raise InputError("must not contain a NUL character", field=field)
    try:
        encoded = os.fsencode(text)
    except UnicodeEncodeError:
        raise InputError(
            f"is not valid text for a file name (a lone surrogate?), got {text!r}", field=field
        ) from None
    target = Path(text)
    name_max = _limit(target, "PC_NAME_MAX", NAME_MAX_BYTES)
    for part in encoded.split(b"/"):
        if len(part) > name_max:
            shown = os.fsdecode(part[:24])
            raise InputError(
                f"has a name of {len(part)} bytes ({shown}…); the file system allows {name_max}",
                field=field,
            )
    path_max = _limit(target, "PC_PATH_MAX", PATH_MAX_BYTES)
    if len(encoded) > path_max:
        raise InputError(
            f"is {len(encoded)} bytes long; the file system allows {path_max}", field=field
        )
    return target
