"""What a study's jobs depend on besides its protocol text, and the check that a resume finds it
unchanged.

The manifest's ``inputs`` records, when a run starts:

* ``subjects_sha256``: the SHA-256 of ``subjects.csv`` as the design writes it, so an edited
  cohort spec or a swapped cohort file (both named by the protocol, not part of its text)
  shows as another cohort;
* ``tuner_modules_sha256``: for each user tuner (an ``entry_point``), the SHA-256 of the source
  file of the module that defines its class (only that file: a module it imports in turn is
  not covered);
* ``kneestudy_version``: the version of this package.

``--resume`` refuses a folder whose recorded inputs differ from the design's now, with one line
naming every input that changed; a study could otherwise mix jobs walked on two cohorts or by two
versions of a tuner. A manifest from before this check (no ``inputs``) is resumed unchecked.
"""

from __future__ import annotations

import hashlib
import inspect
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

from kneestudy.infra.errors import InputError
from kneestudy.protocols.design import Design
from kneestudy.protocols.kinds import KINDS
from kneestudy.protocols.tables import subjects_csv

#: The manifest's key of the inputs.
INPUTS = "inputs"


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def kneestudy_version() -> str:
    """The installed version of this package (``unknown`` outside an install)."""
    try:
        return metadata.version("kneestudy")
    except metadata.PackageNotFoundError:
        return "unknown"


def tuner_module_hashes(design: Design) -> dict[str, str]:
    """``{entry point: SHA-256 of its class's source file}`` of the design's user tuners."""
    from kneestudy.learning.tuners import resolve_tuner

    settings = design.loaded.settings
    hashes: dict[str, str] = {}
    for _path, block in KINDS[settings.kind].tuner_blocks(settings):
        if block.entry_point is None or block.entry_point in hashes:
            continue
        cls = resolve_tuner(None, block.entry_point, search_path=design.loaded.base_dir)
        try:
            source = inspect.getsourcefile(cls)
            data = Path(source).read_bytes() if source else b""
        except (OSError, TypeError):
            data = b""  # no readable source (a compiled module): nothing to compare
        hashes[block.entry_point] = _sha256(data)
    return dict(sorted(hashes.items()))


def study_inputs(design: Design) -> dict[str, Any]:
    """The manifest's ``inputs`` of ``design`` (see the module docstring)."""
    return {
        "subjects_sha256": _sha256(subjects_csv(design)),
        "tuner_modules_sha256": tuner_module_hashes(design),
        "kneestudy_version": kneestudy_version(),
    }


def check_unchanged(previous: Mapping[str, Any], design: Design, source: str) -> None:
    """Refuse to resume a study whose recorded inputs differ from ``design``'s now.

    Args:
        previous: the folder's manifest (plain data).
        design: the design about to resume.
        source: the study folder, for the message.

    Raises:
        InputError: the cohort, a user tuner's module or the package version changed (one
            line naming each that changed, with both hashes or versions).
    """
    recorded = previous.get(INPUTS)
    if not isinstance(recorded, Mapping):
        return
    now = study_inputs(design)
    changes = []
    old, new = recorded.get("subjects_sha256"), now["subjects_sha256"]
    if old != new:
        changes.append(
            f"was run with another cohort (subjects.csv SHA-256 {str(old)[:12]}…, now "
            f"{new[:12]}…): the cohort spec or cohort file the protocol names changed"
        )
    modules = recorded.get("tuner_modules_sha256") or {}
    for entry_point, digest in now["tuner_modules_sha256"].items():
        if modules.get(entry_point, digest) != digest:
            changes.append(
                f"was run with another version of the module of tuner {entry_point!r} "
                f"(SHA-256 {str(modules[entry_point])[:12]}…, now {digest[:12]}…)"
            )
    old, new = recorded.get("kneestudy_version"), now["kneestudy_version"]
    if old != new:
        changes.append(
            f"was run with kneestudy {old}, now {new}: its finished jobs may differ from what "
            "this version walks"
        )
    if changes:
        raise InputError(
            f"{'; '.join(changes)}; refusing to resume. Restore it or choose another --out",
            source=source,
        )
