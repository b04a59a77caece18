"""The study folder's ``manifest.json``: what ran, with which code, and the open tables' SHA-256.

Written by the runner at the start of a run (``finished_at`` null) and again at its end, when it
also signs every open table (``open_sha256``), through :func:`protocols.storage.write_atomic`.
``protocols/STUDY_FOLDER.md`` documents the fields.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import subprocess
import sys
from collections.abc import Mapping
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

from kneestudy.infra import study_folder as contract
from kneestudy.infra.build import to_plain
from kneestudy.protocols.design import Design
from kneestudy.protocols.inputs import INPUTS, study_inputs
from kneestudy.protocols.storage import ALLOCATION_KEY, MANIFEST, is_sealed, write_atomic

#: Packages whose versions the manifest records (those installed).
VERSIONED_PACKAGES: tuple[str, ...] = (
    "kneestudy",
    "numpy",
    "scipy",
    "mujoco",
    "pandas",
    "pyarrow",
    "pyyaml",
    "statsmodels",
    "matplotlib",
    "cma",
    "gymnasium",
    "bayesian-optimization",
    "scikit-learn",
    "stable-baselines3",
    "torch",
    "dask",
    "distributed",
)


def utc_now() -> str:
    """The current time, ISO 8601 UTC, to the second."""
    return datetime.now(UTC).replace(microsecond=0).isoformat().replace("+00:00", "Z")


def package_versions() -> dict[str, str]:
    """Versions of Python and of the installed :data:`VERSIONED_PACKAGES`."""
    versions = {"python": sys.version.split()[0]}
    for name in VERSIONED_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return versions


def git_commit() -> tuple[str | None, bool | None]:
    """The commit of the source checkout the code runs from, and whether it has changes."""
    here = Path(__file__).resolve().parent

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(
                ["git", *args], cwd=here, capture_output=True, text=True, timeout=10, check=True
            )
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout.strip()

    commit = git("rev-parse", "HEAD")
    if not commit:
        return None, None
    status = git("status", "--porcelain", "--untracked-files=no")
    return commit, None if status is None else bool(status)


def build_manifest(
    design: Design,
    *,
    executor: str,
    workers: int,
    started_at: str,
    finished_at: str | None,
    completed: int,
    discontinued: int,
    previous: Mapping[str, Any] | None = None,
    sealed_files: Mapping[str, str] | None = None,
    stopping: Mapping[str, Any] | None = None,
    open_sha256: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """The manifest as plain data (see STUDY_FOLDER.md).

    ``stopping`` is :meth:`infra.stopping.StoppingOutcome.manifest_entry` once the checks
    ran; before that a study with a stopping rule records the rule with ``fired`` null.
    ``open_sha256`` (:func:`open_hashes`) signs the open tables once they are written.

    A resumed study keeps its first ``started_at`` and lists each resumption in ``resumed_at``.
    ``sealed`` maps each sealed file (the key, and ``sealed_files``: the tables
    :func:`assemble` sealed) to its SHA-256; ``None`` for kinds that seal nothing.
    """
    loaded = design.loaded
    settings = loaded.settings
    commit, dirty = git_commit()
    key = design.allocation_key_bytes()
    sealed = None
    if is_sealed(design.kind):
        sealed = dict(sealed_files or {})
        if key is not None:
            sealed[ALLOCATION_KEY] = hashlib.sha256(key).hexdigest()
        sealed = dict(sorted(sealed.items()))
    resumed = list((previous or {}).get("resumed_at", []))
    first_start = (previous or {}).get("started_at") or started_at
    if previous is not None:
        resumed.append(started_at)
    return {
        "kneestudy_version": package_versions().get("kneestudy", "unknown"),
        "study": to_plain(settings.study),
        "protocol": {
            "kind": settings.kind,
            "path": loaded.path,
            "text": loaded.text,
            "sha256": loaded.sha256,
            "settings": _plain(to_plain(settings)),
            "cohort_spec": None if loaded.cohort_spec is None else loaded.cohort_spec.to_dict(),
        },
        "outcome": to_plain(settings.outcome),
        INPUTS: study_inputs(design),
        "allocation_key_sha256": None if key is None else hashlib.sha256(key).hexdigest(),
        "sealed": sealed,
        "seeds": design.seeds(),
        "versions": package_versions(),
        "git_commit": commit,
        "git_dirty": dirty,
        "executor": executor,
        "workers": workers,
        "started_at": first_start,
        "resumed_at": resumed,
        "finished_at": finished_at,
        "jobs": {"total": len(design.jobs), "completed": completed, "discontinued": discontinued},
        "stopping": stopping if stopping is not None else _unchecked_rule(settings.safety),
        "open_sha256": None if open_sha256 is None else dict(sorted(open_sha256.items())),
    }


def open_hashes(out: Path) -> dict[str, str]:
    """The SHA-256 of every open table the study folder holds (``contract.OPEN_TABLES``)."""
    return {
        name: hashlib.sha256((out / name).read_bytes()).hexdigest()
        for name in contract.OPEN_TABLES
        if (out / name).is_file()
    }


def _unchecked_rule(safety: Any) -> dict[str, Any] | None:
    """The manifest's ``stopping`` before the day-end checks (``None`` without a rule)."""
    if safety.stop_fall_rate_ratio is None:
        return None
    return {
        "rule": "stop_fall_rate_ratio",
        "stop_fall_rate_ratio": safety.stop_fall_rate_ratio,
        "stop_min_falls": safety.stop_min_falls,
        "days_checked": [],
        "fired": None,
        "stopped_after_day": None,
    }


def write_manifest(out: Path, manifest: Mapping[str, Any]) -> None:
    """Write ``manifest.json`` atomically."""
    text = json.dumps(manifest, indent=2, ensure_ascii=False, allow_nan=False) + "\n"
    write_atomic(out / MANIFEST, text.encode("utf-8"))


def _plain(data: Any) -> Any:
    if isinstance(data, tuple | list):
        return [_plain(item) for item in data]
    if isinstance(data, Mapping):
        return {key: _plain(value) for key, value in data.items()}
    if dataclasses.is_dataclass(data) and not isinstance(data, type):
        return _plain(to_plain(data))
    return data
