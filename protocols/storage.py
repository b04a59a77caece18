"""The study folder: atomic job files, resume, the manifest and the final tables.

Layout and columns are the contract of :mod:`infra.study_folder` (``protocols/STUDY_FOLDER.md``
is generated from it). Every file is written to
a temporary name in its folder and renamed into place (``os.replace``), so a reader or a killed
run never sees half a file; a kill loses at most the jobs in flight.

A job file ``jobs/<job_id>.json`` holds ``{"format", "job_id", "nonfinite", "result_sha256",
"result"}`` (and the study's identity): the result as canonical, strict JSON (sorted keys,
shortest float text, so it reads back to the same floats; each NaN or infinity as ``null``, its
place and kind listed in ``nonfinite``) and the SHA-256 of exactly those bytes and that list. A
file whose hash does not match is treated as unfinished and its job runs again.

Tables are assembled from the job results in design order, rows sorted by subject (cohort
order), session and stride, and written with fixed columns and number formats, so the same
results give the same bytes whatever executor produced them.

A blinded crossover writes everything that could tell the arms apart into ``sealed/``: the key,
the learning curves, the per-stride detail (cost, exploration, impedances, states), the
discontinuation reasons and the job files. The open files hold only what both arms have alike;
the manifest records the SHA-256 of each sealed table (``sealed``) so that unblinding can check
them.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import os
import re
import zlib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from kneestudy.gait.cycle import CYCLE_POINTS
from kneestudy.infra import jsontext
from kneestudy.infra import study_folder as contract
from kneestudy.infra.errors import InputError
from kneestudy.protocols.design import SECRET_PATTERN, Design
from kneestudy.protocols.kinds import KINDS
from kneestudy.protocols.tables import (
    DISCONTINUATION_COLUMNS,
    KNEE_CURVE_COLUMNS,
    LEARNING_CURVE_COLUMNS,
    OPEN_STRIDE_COLUMNS,
    POOLED_KNEE_CURVE_COLUMNS,
    STRIDE_KEYS,
    TARGET_COLUMNS,
    csv_bytes,
    parquet_bytes,
    pool_knee_curves,
    sealed_reason,
    session_columns,
    stride_columns,
    stride_table,
    subjects_csv,
)

JOB_FORMAT = 3
JOBS_DIR = contract.JOBS_DIR
MANIFEST = contract.MANIFEST
#: The sealed folder of a blinded crossover (relative to the study folder).
SEALED_DIR = contract.SEALED_DIR
#: The sealed files, as the manifest's ``sealed`` names them (relative, ``/``-separated).
ALLOCATION_KEY = contract.SEALED_FILES["key"]
SEALED_LEARNING_CURVES = contract.SEALED_FILES["learning_curves"]
SEALED_STRIDES = contract.SEALED_FILES["strides_detail"]
SEALED_DISCONTINUATIONS = contract.SEALED_FILES["discontinuations"]
SEALED_KNEE_CURVES = contract.SEALED_FILES["knee_curves"]
#: The suffix a finished study's job files take (:func:`compact_jobs`).
COMPACT_SUFFIX = ".gz"
#: Largest job file read back, bytes (a compacted file that inflates past it is corrupt).
MAX_JOB_BYTES = 1 << 30
#: Permissions of ``sealed/``: its owner only (the key and the arm-revealing tables).
SEALED_MODE = 0o700
# The tables' columns, in file order, from the contract (infra.study_folder).
# ---------------------------------------------------------------------------- atomic writing
#: The name :func:`write_atomic` gives its temporary file: ``.<name>.tmp-<pid>``.
_TEMPORARY_NAME = re.compile(r"\..+\.tmp-[0-9]+")


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file and a rename (never half a file)."""
    temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(temporary, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temporary, path)


def canonical_json(data: Any) -> bytes:
    """Plain data as canonical, strict JSON bytes: sorted keys, no spaces, floats as ``repr``.

    Raises:
        ValueError: ``data`` holds a NaN or an infinity (see
            :func:`infra.jsontext.split_nonfinite`).
    """
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


# --------------------------------------------------------------------------------- job files
def is_sealed(kind: str) -> bool:
    """Whether a study of protocol ``kind`` seals its arm-revealing outputs (``sealed/``)."""
    return KINDS[kind].sealed


def jobs_folder(out: Path, *, sealed: bool = False) -> Path:
    """The job files' folder: ``jobs/``, or ``sealed/jobs/`` in a sealed study (a job's result
    holds every table's rows, the arm-revealing ones too)."""
    return out / SEALED_DIR / JOBS_DIR if sealed else out / JOBS_DIR


def job_path(out: Path, job_id: str, *, sealed: bool = False) -> Path:
    """The file a run writes for job ``job_id`` in study folder ``out`` (``<id>.json``)."""
    return jobs_folder(out, sealed=sealed) / f"{job_id}.json"


def compacted_job_path(out: Path, job_id: str, *, sealed: bool = False) -> Path:
    """The file of job ``job_id`` in a finished study (``<id>.json.gz``; :func:`compact_jobs`)."""
    return jobs_folder(out, sealed=sealed) / f"{job_id}.json{COMPACT_SUFFIX}"


def stored_job_path(out: Path, job_id: str, *, sealed: bool = False) -> Path | None:
    """Where job ``job_id``'s file is, plain or compacted (``None``: neither exists)."""
    plain = job_path(out, job_id, sealed=sealed)
    for path in (plain, compacted_job_path(out, job_id, sealed=sealed)):
        if path.is_file():
            return path
    return None


def write_job(
    out: Path,
    job_id: str,
    result: Mapping[str, Any],
    *,
    sealed: bool = False,
    study: Mapping[str, Any] | None = None,
) -> str:
    """Write a finished job's result atomically; return its SHA-256.

    Args:
        out: the study folder.
        job_id: the job.
        result: its result (plain data).
        sealed: the job file goes to ``sealed/jobs/``.
        study: the study it belongs to, ``{"protocol_sha256": ..., "study_seed": ...}``
            (:func:`study_identity`); :func:`read_job` refuses a file of another study.
    """
    strict, nonfinite = jsontext.split_nonfinite(result)
    payload = canonical_json(strict)
    digest = _job_digest(payload, nonfinite)
    header = canonical_json(
        {
            "format": JOB_FORMAT,
            "job_id": job_id,
            **(study or {}),
            "nonfinite": nonfinite,
            "result_sha256": digest,
        }
    )
    # {"format":3,"job_id":...,"nonfinite":[...],...,"result_sha256":...,"result":<payload>}
    text = header[:-1] + b',"result":' + payload + b"}\n"
    write_atomic(job_path(out, job_id, sealed=sealed), text)
    return digest


def study_identity(design: Design) -> dict[str, Any]:
    """What ties a job file to its study: the protocol text's SHA-256, the study seed and (a
    blinded kind) the sealed key file's SHA-256, so that no job walked under another key is
    reused."""
    identity: dict[str, Any] = {
        "protocol_sha256": design.loaded.sha256,
        "study_seed": design.loaded.settings.study.seed,
    }
    key = design.allocation_key_bytes()
    if key is not None:
        identity["allocation_key_sha256"] = hashlib.sha256(key).hexdigest()
    return identity


def sealed_allocation_secret(out: Path) -> str | None:
    """The allocation secret sealed in a study folder's key file (``None``: no readable key).

    A resumed blinded study draws its key from it again (:func:`protocols.design.expand`).
    """
    try:
        document = json.loads((out / ALLOCATION_KEY).read_bytes())
        secret = str(document["nonce"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return secret if SECRET_PATTERN.fullmatch(secret) else None


def read_job(
    out: Path,
    job_id: str,
    *,
    sealed: bool = False,
    study: Mapping[str, Any] | None = None,
) -> dict[str, Any] | None:
    """A finished job's result, or ``None`` if its file is missing, unreadable, corrupt, of an
    older format, or (``study``) of another study's protocol or seed."""
    try:
        path = stored_job_path(out, job_id, sealed=sealed)
        if path is None:
            return None
        data = _decompressed(path) if path.suffix == COMPACT_SUFFIX else path.read_bytes()
        if data is None:
            return None
        document = json.loads(data, parse_constant=jsontext.refuse_constant)
        result = document["result"]
        if document.get("format") != JOB_FORMAT or document.get("job_id") != job_id:
            return None
        if study is not None and any(document.get(k) != v for k, v in study.items()):
            return None
        nonfinite = document["nonfinite"]
        if _job_digest(canonical_json(result), nonfinite) != document["result_sha256"]:
            return None
        return jsontext.restore_nonfinite(result, nonfinite)
    except (OSError, ValueError, KeyError, TypeError, IndexError, RecursionError):
        return None


def _decompressed(path: Path) -> bytes | None:
    """A compacted job file's JSON (``None`` if corrupt or larger than :data:`MAX_JOB_BYTES`)."""
    try:
        with gzip.open(path, "rb") as handle:
            data = handle.read(MAX_JOB_BYTES + 1)
    except (OSError, EOFError, zlib.error):
        return None
    return data if len(data) <= MAX_JOB_BYTES else None


def _job_digest(payload: bytes, nonfinite: list[list[Any]]) -> str:
    """SHA-256 of a job's strict result bytes and of where its non-finite numbers were."""
    return hashlib.sha256(payload + b"\n" + canonical_json(nonfinite)).hexdigest()


def finished_jobs(
    out: Path,
    job_ids: Iterable[str],
    *,
    sealed: bool = False,
    study: Mapping[str, Any] | None = None,
) -> dict[str, dict[str, Any]]:
    """The results of the jobs in ``job_ids`` that have a valid file of this ``study``."""
    found = {}
    for job_id in job_ids:
        result = read_job(out, job_id, sealed=sealed, study=study)
        if result is not None:
            found[job_id] = result
    return found


def prepare_folder(out: Path, design: Design, *, resume: bool) -> dict[str, Any] | None:
    """Make the study folder ready; return the existing manifest when resuming.

    Raises:
        InputError: ``out`` holds a study and ``resume`` is false; or it holds a study of a
            different protocol text (hash) and ``resume`` is true; or it cannot be created.
    """
    manifest_path = out / MANIFEST
    previous = None
    if manifest_path.exists():
        if not resume:
            raise InputError(
                "already holds a study (manifest.json); pass --resume to continue it, or "
                "choose another --out",
                source=str(out),
            )
        try:
            previous = json.loads(manifest_path.read_text(encoding="utf-8"))
            old_hash = previous["protocol"]["sha256"]
        except (OSError, ValueError, KeyError, TypeError):
            raise InputError(
                "has an unreadable manifest.json; cannot resume", source=str(out)
            ) from None
        if old_hash != design.loaded.sha256:
            raise InputError(
                f"was run with a different protocol text (SHA-256 {old_hash[:12]}…, now "
                f"{design.loaded.sha256[:12]}…); refusing to resume. Restore the protocol "
                "file or choose another --out",
                source=str(out),
            )
        key = design.allocation_key_bytes()
        old_key = previous.get("allocation_key_sha256")
        if key is not None and old_key != hashlib.sha256(key).hexdigest():
            raise InputError(
                "has no sealed allocation key matching its manifest (sealed/allocation_key.json "
                "missing, altered or of another study, or another --allocation-secret); refusing "
                "to resume under another key",
                source=str(out),
            )
    elif out.exists() and not out.is_dir():
        raise InputError("exists and is not a folder", source=str(out))
    jobs = jobs_folder(out, sealed=is_sealed(design.kind))
    try:
        jobs.mkdir(parents=True, exist_ok=True)
        if is_sealed(design.kind):
            make_sealed_folder(out)
    except OSError as error:
        raise InputError(f"cannot be created: {error.strerror}", source=str(out)) from None
    if previous is not None:
        # A killed run's half-written files (write_atomic's names); only in a study folder
        # this project wrote, so a file it did not create is never deleted.
        for folder in {out, jobs, out / SEALED_DIR}:
            for leftover in folder.glob(".*.tmp-*"):
                if _TEMPORARY_NAME.fullmatch(leftover.name):
                    leftover.unlink(missing_ok=True)
    return previous


# ------------------------------------------------------------------------ files at the start
def write_start_files(out: Path, design: Design) -> None:
    """``subjects.csv`` and (crossovers) ``sealed/allocation_key.json``: known before any job
    runs."""
    write_atomic(out / contract.SUBJECTS.file, subjects_csv(design))
    key = design.allocation_key_bytes()
    if key is not None:
        make_sealed_folder(out)
        write_atomic(out / ALLOCATION_KEY, key)


# ----------------------------------------------------------------------------- final tables
def assemble(out: Path, design: Design, results: Mapping[str, Mapping[str, Any]]) -> dict[str, str]:
    """Write every table of the study folder from the finished jobs' results.

    In a sealed study (:func:`is_sealed`) the learning curves, the per-stride detail and the
    discontinuation reasons go to ``sealed/``; the open ``sessions.csv`` says only that a
    session was discontinued (:data:`protocols.tables.SEALED_REASON`) and the open
    ``strides.parquet`` has the :data:`protocols.tables.OPEN_STRIDE_COLUMNS`.

    Args:
        out: the study folder.
        design: the study's design.
        results: every job's result, by job id.

    Returns:
        The SHA-256 of each sealed table written, by its path relative to ``out`` (empty for a
        study that seals nothing).
    """
    kind = design.kind
    sealed = is_sealed(kind)
    order = {plan.subject_id: plan.index for plan in design.subjects}
    ordered = [results[job.job_id] for job in design.jobs]
    hashes: dict[str, str] = {}

    def write(name: str, data: bytes) -> None:
        write_atomic(out / name, data)
        if name.startswith(f"{SEALED_DIR}/"):
            hashes[name] = hashlib.sha256(data).hexdigest()

    def sort_rows(rows: list[dict[str, Any]], *keys: str) -> list[dict[str, Any]]:
        return sorted(rows, key=lambda r: (order[r["subject_id"]], *(r[k] for k in keys)))

    sessions = sort_rows([row for r in ordered for row in r["sessions"]], "session")
    if sealed:
        make_sealed_folder(out)
        stopped = [row for row in sessions if row["discontinuation_reason"]]
        write(SEALED_DISCONTINUATIONS, csv_bytes(stopped, DISCONTINUATION_COLUMNS))
        sessions = [
            {**row, "discontinuation_reason": sealed_reason(row["discontinuation_reason"])}
            for row in sessions
        ]
    write(contract.SESSIONS.file, csv_bytes(sessions, session_columns(kind)))

    identifying = KINDS[kind].identifying
    curves = sort_rows(
        [row for r in ordered for row in r["learning_curves"]], "session", "iteration"
    )
    write(
        SEALED_LEARNING_CURVES if sealed else contract.LEARNING_CURVES.file,
        csv_bytes(curves, (*LEARNING_CURVE_COLUMNS, *identifying)),
    )
    knees = sort_rows([row for r in ordered for row in r["knee_curves"]], "session", "cycle_pct")
    knee_columns = (*KNEE_CURVE_COLUMNS, *identifying)
    if sealed:
        write(SEALED_KNEE_CURVES, csv_bytes(knees, knee_columns))
        by_subject: dict[str, list[dict[str, Any]]] = {}
        for row in knees:
            by_subject.setdefault(row["subject_id"], []).append(row)
        pooled = [
            row
            for plan in design.subjects
            for row in pool_knee_curves(by_subject.get(plan.subject_id, []), plan.subject_id)
        ]
        write(contract.POOLED_KNEE_CURVES.file, csv_bytes(pooled, POOLED_KNEE_CURVE_COLUMNS))
    else:
        write(contract.KNEE_CURVES.file, csv_bytes(knees, knee_columns))

    targets: dict[str, list[dict[str, Any]]] = {}
    for r in ordered:
        for row in r["targets"]:
            rows = targets.setdefault(row["subject_id"], [])
            if len(rows) < CYCLE_POINTS:  # one curve per subject, however many jobs hold it
                rows.append(row)
    target_rows = [row for plan in design.subjects for row in targets.get(plan.subject_id, [])]
    write(contract.TARGET.file, csv_bytes(target_rows, TARGET_COLUMNS))

    for extra in KINDS[kind].extra_tables:
        parts = [r.get(extra.result_key, []) for r in ordered]
        if extra.once:
            parts = [next((part for part in parts if part), [])]
        extra_rows = [row for part in parts for row in part]
        write(extra.table.file, csv_bytes(extra_rows, contract.names(extra.table.columns)))

    columns = stride_columns(design)
    strides = stride_table(design, ordered, order)
    if sealed:
        detail = [name for name in columns if name not in OPEN_STRIDE_COLUMNS]
        write(contract.STRIDES.file, parquet_bytes(strides.select(list(OPEN_STRIDE_COLUMNS))))
        write(SEALED_STRIDES, parquet_bytes(strides.select([*STRIDE_KEYS, *detail])))
    else:
        write(contract.STRIDES.file, parquet_bytes(strides))
    return hashes


def make_sealed_folder(out: Path) -> Path:
    """``out/sealed/`` (and ``sealed/jobs/``), readable by its owner only."""
    folder = out / SEALED_DIR
    for path in (folder, folder / JOBS_DIR):
        path.mkdir(exist_ok=True)
        path.chmod(SEALED_MODE)
    return folder


def compact_jobs(out: Path, *, sealed: bool = False) -> None:
    """Compress every job file of a finished study (``<id>.json`` → ``<id>.json.gz``).

    Once the tables are written the job files serve only a later ``--resume`` (which reads
    either form), so they are kept, compressed (gzip, no name or time in its header: the same
    bytes every run), in a quarter to a third of the space.

    In a sealed study every file is then padded with NUL bytes, which gzip readers skip, to the
    largest one's size: a job file holds its arm's whole result, and the agent's learning curves
    and states make an RL job's file larger than a naive one's, which would tell the arms apart
    by file size alone.
    """
    folder = jobs_folder(out, sealed=sealed)
    for path in sorted(folder.glob("*.json")):
        compacted = path.with_name(path.name + COMPACT_SUFFIX)
        write_atomic(compacted, gzip.compress(path.read_bytes(), compresslevel=6, mtime=0))
        path.unlink()
    if not sealed:
        return
    paths = sorted(folder.glob(f"*.json{COMPACT_SUFFIX}"))
    sizes = {path: path.stat().st_size for path in paths}
    largest = max(sizes.values(), default=0)
    for path, size in sizes.items():
        if size < largest:
            write_atomic(path, path.read_bytes() + b"\0" * (largest - size))
