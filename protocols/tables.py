"""The study folder's tables as bytes: their columns, the CSV and Parquet writers, the pooled
knee curve and the subjects file.

Columns and types are the contract of :mod:`infra.study_folder`; :func:`protocols.storage.assemble`
writes these bytes into the folder. The same rows give the same bytes: fixed columns, floats as
``repr``, NaN empty, Parquet with zstd.
"""

from __future__ import annotations

import csv
import io
import math
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from kneestudy.gait.cycle import CYCLE_POINTS
from kneestudy.infra import study_folder as contract
from kneestudy.learning.representation import state_width
from kneestudy.protocols.design import Design
from kneestudy.protocols.kinds import KINDS
from kneestudy.protocols.sessions import parameter_phases

SESSION_COLUMNS = contract.names(contract.SESSIONS.columns)
LEARNING_CURVE_COLUMNS = contract.names(contract.LEARNING_CURVES.columns)
KNEE_CURVE_COLUMNS = contract.names(contract.KNEE_CURVES.columns)
POOLED_KNEE_CURVE_COLUMNS = contract.names(contract.POOLED_KNEE_CURVES.columns)
TARGET_COLUMNS = contract.names(contract.TARGET.columns)
DISCONTINUATION_COLUMNS = contract.names(contract.DISCONTINUATIONS.columns)
#: The columns of a sealed study's open ``strides.parquet`` (both arms have them alike); every
#: other per-stride column goes to ``sealed/strides_detail.parquet``.
OPEN_STRIDE_COLUMNS = contract.OPEN_STRIDE_COLUMNS
#: The columns that join the sealed per-stride detail to the open strides.
STRIDE_KEYS = contract.STRIDE_KEYS
#: The open ``discontinuation_reason`` of a sealed study (the reasons differ by arm: only the
#: agent's weights can diverge); the reasons themselves are in ``sealed/discontinuations.csv``.
SEALED_REASON = contract.SEALED_REASON
SEALED_NOT_WALKED = contract.SEALED_NOT_WALKED
#: The types of the per-stride columns every kind has (the contract's); a kind adds those of its
#: condition columns, and every other column (impedances, ``state_*``) is a float.
_STRIDE_DTYPES = {
    **contract.dtypes(contract.STRIDES.columns),
    **contract.dtypes(contract.STRIDES.optional),
}


def subjects_csv(design: Design) -> bytes:
    """The cohort as ``Cohort.to_csv`` writes it, plus ``role`` when there is a pretrain pool."""
    with tempfile.TemporaryDirectory(prefix="kneestudy-") as folder:
        path = Path(folder) / contract.SUBJECTS.file
        design.cohort.to_csv(path)
        text = path.read_text(encoding="utf-8")
    if all(plan.role == "test" for plan in design.subjects):
        return text.encode("utf-8")
    roles = iter(plan.role for plan in design.subjects)
    lines, header_done = [], False
    for line in text.splitlines():
        if line.startswith("#") or not line:
            lines.append(line)
        elif not header_done:
            lines.append(line + ",role")
            header_done = True
        else:
            lines.append(line + "," + next(roles))
    return ("\n".join(lines) + "\n").encode("utf-8")


def pool_knee_curves(rows: Sequence[Mapping[str, Any]], subject_id: str) -> list[dict[str, Any]]:
    """One subject's knee curve over the strides of all its sessions, both arm codes together.

    The mean and SD (ddof 1) are those of all the pooled strides, from each session's mean, SD
    and stride count: ``Σ (n_s - 1) sd_s² + Σ n_s (m_s - m)²`` over ``N - 1``. The result is a
    symmetric function of the sessions, so it says nothing of which code is which.

    Args:
        rows: ``knee_curves.csv`` rows (per session, 101 per session with outcome strides).
        subject_id: the subject.

    Returns:
        101 rows with the columns of :data:`POOLED_KNEE_CURVE_COLUMNS`, or none when no session
        of the subject has outcome strides.
    """
    own = [row for row in rows if row["subject_id"] == subject_id and row["n_strides"] > 0]
    sessions = sorted({row["session"] for row in own})
    if not sessions:
        return []
    at = {(row["session"], row["cycle_pct"]): row for row in own}
    counts = np.array([at[(s, 0)]["n_strides"] for s in sessions], dtype=float)
    means = np.array([[at[(s, c)]["knee_mean_deg"] for c in range(CYCLE_POINTS)] for s in sessions])
    sds = np.array([[at[(s, c)]["knee_sd_deg"] for c in range(CYCLE_POINTS)] for s in sessions])
    total = counts.sum()
    mean = counts @ means / total
    # A one-stride session has no SD (NaN) and adds nothing within itself.
    within = (counts - 1.0) @ np.where(counts[:, None] > 1.0, sds, 0.0) ** 2
    between = counts @ (means - mean) ** 2
    sd = np.sqrt((within + between) / (total - 1.0)) if total > 1 else np.full(CYCLE_POINTS, np.nan)
    return [
        {
            "subject_id": subject_id,
            "cycle_pct": cycle,
            "knee_mean_deg": float(mean[cycle]),
            "knee_sd_deg": float(sd[cycle]),
            "n_strides": int(total),
            "n_sessions": len(sessions),
        }
        for cycle in range(CYCLE_POINTS)
    ]


def sealed_reason(reason: str) -> str:
    """The open ``discontinuation_reason`` of a sealed study: whether, not why."""
    if not reason:
        return ""
    return SEALED_NOT_WALKED if reason.startswith("not walked") else SEALED_REASON


def session_columns(kind: str) -> tuple[str, ...]:
    """The columns of ``sessions.csv`` for protocol ``kind``."""
    return (*SESSION_COLUMNS, *contract.names(KINDS[kind].session_conditions))


def stride_columns(design: Design) -> tuple[str, ...]:
    """The columns of ``strides.parquet`` for a design (fixed by the protocol, not the data)."""
    settings = design.loaded.settings
    learning = settings.learning
    kind = KINDS[design.kind]
    representations: Sequence[str] = kind.state_representations or (learning.representation,)
    parameters = [
        f"{phase}_{name}"
        for phase in parameter_phases(learning.phases)
        for name in ("stiffness_nm_per_rad", "equilibrium_deg", "damping_nms_per_rad")
    ]
    conditions = contract.names(kind.stride_conditions)
    width = state_width(representations, learning.n_harmonics)
    return (
        *contract.names(contract.STRIDES.columns),
        "cost",
        "speed_m_s",
        "duration_s",
        *parameters,
        "exploring",
        *conditions,
        *(f"state_{i}" for i in range(width)),
    )


def stride_table(
    design: Design, ordered: Sequence[Mapping[str, Any]], order: Mapping[str, int]
) -> Any:
    """Every per-stride column as a ``pyarrow.Table``, sorted by subject, session and stride."""
    import pyarrow as pa

    names = stride_columns(design)
    dtypes = {**_STRIDE_DTYPES, **contract.dtypes(KINDS[design.kind].stride_conditions)}
    columns: dict[str, list[Any]] = {name: [] for name in names}
    for result in ordered:
        block = result["strides"]
        if not block:
            continue
        for name in names:
            columns[name].extend(block[name])
    n = len(columns["subject_id"])
    if n:
        keys = (
            np.asarray(columns["stride"]),
            np.asarray(columns["session"]),
            np.asarray([order[s] for s in columns["subject_id"]]),
        )
        permutation = np.lexsort(keys)
        columns = {name: [values[i] for i in permutation] for name, values in columns.items()}
    arrow = {"str": pa.string(), "bool": pa.bool_(), "int": pa.int64(), "float": pa.float64()}
    arrays = {
        name: pa.array(columns[name], type=arrow[dtypes.get(name, "float")]) for name in names
    }
    return pa.table(arrays)


def parquet_bytes(table: Any) -> bytes:
    """A ``pyarrow.Table`` as Parquet bytes (zstd)."""
    import pyarrow.parquet as pq

    buffer = io.BytesIO()
    pq.write_table(table, buffer, compression="zstd")
    return buffer.getvalue()


def csv_bytes(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> bytes:
    """Rows as CSV bytes: fixed columns, floats as ``repr``, NaN empty, ``true``/``false``."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(row.get(name)) for name in columns])
    return buffer.getvalue().encode("utf-8")


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if isinstance(value, float | np.floating):
        return "" if math.isnan(value) else repr(float(value))
    return str(value)
