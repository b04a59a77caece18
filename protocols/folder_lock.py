"""A study folder's lock, held for the life of a run, and the check that a folder is not inside
another study's."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from kneestudy.infra import study_folder as contract
from kneestudy.infra.errors import InputError

#: The lock file of a study folder, held (``flock``) for the life of a run.
LOCK_FILE = contract.LOCK_FILE
#: Tries to lock a lock file that another run removes meanwhile.
LOCK_ATTEMPTS = 5


def check_study_folder(out: Path) -> None:
    """Refuse, before any work, a study folder that lies inside another study's folder (its
    files would mix with that study's, sealed ones included).

    Raises:
        InputError: a folder above ``out`` holds a study (a manifest).
    """
    for parent in Path(out).resolve().parents:
        if (parent / contract.MANIFEST).is_file():
            raise InputError(
                f"lies inside the study folder {str(parent)!r}; choose a folder outside it",
                source=str(out),
            )


class FolderLock:
    """An exclusive lock on a study folder for the life of a run (``fcntl.flock``).

    The lock is the kernel's, so it goes with the process that holds it (a killed run frees
    the folder); the file keeps the holder's PID for the message of the next one.

    Args:
        out: the study folder (created if missing).

    Raises:
        InputError: another run holds the folder (the message names its PID), or the folder
            cannot be created.
    """

    def __init__(self, out: Path) -> None:
        self.path = out / LOCK_FILE
        if out.exists() and not out.is_dir():
            raise InputError("exists and is not a folder", source=str(out))
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise InputError(f"cannot be used: {error.strerror}", source=str(out)) from None
        # A finished run removes the file while it still holds the lock; a run that opened the
        # old file meanwhile holds a lock on a removed file, sees that and tries again.
        for _attempt in range(LOCK_ATTEMPTS):
            self._fd = self._open_locked(out)
            if self._fd < 0 or self._is_current():
                break
            os.close(self._fd)
        else:
            raise InputError("cannot be locked: its lock file keeps changing", source=str(out))
        if self._fd >= 0:
            os.ftruncate(self._fd, 0)
            os.pwrite(self._fd, f"{os.getpid()}\n".encode("ascii"), 0)

    def _open_locked(self, out: Path) -> int:
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as error:
            raise InputError(f"cannot be used: {error.strerror}", source=str(out)) from None
        try:
            import fcntl

            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # no flock on this platform: no lock
            pass
        except OSError:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
            os.close(fd)
            raise InputError(
                f"is in use by another kneestudy run (PID {holder}); wait for it to finish or "
                "choose another --out",
                source=str(out),
            ) from None
        return fd

    def _is_current(self) -> bool:
        """Whether the locked file is still the folder's lock file (not one removed since)."""
        try:
            return os.stat(self.path).st_ino == os.fstat(self._fd).st_ino
        except FileNotFoundError:
            return False

    def release(self) -> None:
        """Free the folder and remove the lock file (the lock itself also goes with the
        process's exit; a killed run leaves the file, which the next run takes over)."""
        if self._fd >= 0:
            if self._is_current():
                with contextlib.suppress(OSError):
                    self.path.unlink()
            os.close(self._fd)
            self._fd = -1

    def __enter__(self) -> FolderLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()
