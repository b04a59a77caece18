"""A job's result as plain data: the rows and columns of the study folder's tables.

A job returns JSON-ready plain data (dicts, lists, str, int, float, bool), so any executor can
run it and the result does not depend on where it ran. Every job returns a dict with the keys

* ``sessions``: rows of ``sessions.csv``;
* ``strides``: columns of ``strides.parquet`` (``{name: [values]}``);
* ``learning_curves``, ``knee_curves``, ``targets``: rows of those tables;
* ``strides_walked``, ``discontinued`` (bool) and ``reason``;

and a kind may add its own keys: the pretraining job of ``pretrained_vs_scratch`` adds
``pretraining`` (rows of ``pretraining.csv``, a table of the kind's
:attr:`~protocols.kinds.ProtocolKind.extra_tables`) and ``agent`` (the pretrained agent's files,
base64). Rows carry arm *codes* only: the arm an entry stands for never leaves the job.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from kneestudy.gait.cycle import CYCLE_POINTS
from kneestudy.protocols.plan import SubjectPlan

if TYPE_CHECKING:
    from kneestudy.protocols.session_log import SessionLog


def job_result(
    *,
    sessions: list[dict[str, Any]],
    strides: list[dict[str, list[Any]]],
    learning_curves: list[dict[str, Any]],
    knee_curves: list[dict[str, Any]],
    targets: list[dict[str, Any]],
    reason: str,
) -> dict[str, Any]:
    """A job's result from its tables' rows (``strides``: one column block per session)."""
    columns = merge_columns(strides)
    walked = len(next(iter(columns.values()))) if columns else 0
    return {
        "sessions": sessions,
        "strides": columns,
        "learning_curves": learning_curves,
        "knee_curves": knee_curves,
        "targets": targets,
        "strides_walked": walked,
        "discontinued": bool(reason),
        "reason": reason,
    }


def merge_columns(parts: Sequence[dict[str, list[Any]]]) -> dict[str, list[Any]]:
    """Column blocks ``{name: [values]}`` joined end to end, name by name."""
    merged: dict[str, list[Any]] = {}
    for part in parts:
        for name, values in part.items():
            merged.setdefault(name, []).extend(values)
    return merged


def session_row(
    plan: SubjectPlan,
    *,
    session: int,
    period: int,
    arm_code: str,
    log: SessionLog | None,
    outcome: Mapping[str, float] | None,
    reason: str,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """A row of ``sessions.csv``: the common columns, then the kind's (``extra``)."""
    row: dict[str, Any] = {
        "subject_id": plan.subject_id,
        "session": session,
        "period": period,
        "sequence": plan.sequence,
        "arm_code": arm_code,
        "strides": 0 if log is None else len(log),
        "falls": 0 if log is None else int(sum(log.fell)),
        "knee_rmse_deg": math.nan if outcome is None else outcome["knee_rmse_deg"],
        "speed_m_s": math.nan if outcome is None else outcome["speed_m_s"],
        "discontinued": bool(reason),
        "discontinuation_reason": reason,
    }
    if extra:
        row.update(extra)
    return row


def identified(rows: list[dict[str, Any]], identity: Mapping[str, Any]) -> list[dict[str, Any]]:
    """``rows``, each prefixed with the session's ``identity`` columns."""
    return [{**identity, **row} for row in rows]


def target_rows(subject_id: str, target_deg: np.ndarray | None) -> list[dict[str, Any]]:
    """Rows of ``target_knee.csv`` for one subject (NaN without a target)."""
    values = np.full(CYCLE_POINTS, np.nan) if target_deg is None else target_deg
    return [
        {"subject_id": subject_id, "cycle_pct": pct, "knee_deg": float(values[pct])}
        for pct in range(CYCLE_POINTS)
    ]


def not_walked_result(
    plan: SubjectPlan,
    *,
    sessions: Sequence[int],
    arm_code: str,
    reason: str,
    target: np.ndarray | None = None,
    extra: Mapping[str, Any] | None = None,
    crossover: bool = False,
) -> dict[str, Any]:
    """The result of a job that could not walk: one discontinued row per session, no data.

    ``crossover`` sessions are also their periods; other kinds have one period.
    """
    rows = [
        session_row(
            plan,
            session=session,
            period=session if crossover else 1,
            arm_code=arm_code,
            log=None,
            outcome=None,
            reason=reason,
            extra=extra,
        )
        for session in sessions
    ]
    return job_result(
        sessions=rows,
        strides=[],
        learning_curves=[],
        knee_curves=[],
        targets=target_rows(plan.subject_id, target),
        reason=reason,
    )


def learning_curve_rows(
    iterations: Sequence[Mapping[str, Any]],
    log: SessionLog,
    *,
    batch_size: int,
    first_bellman_error: float,
    start: int = 0,
) -> list[dict[str, Any]]:
    """Rows of ``learning_curves.csv`` for one session's iterations.

    ``mean_rmse_deg`` is recomputed from the session's strides (neither fallen nor stalled), so
    both tables use one RMSE definition; iteration ``i`` covers the session's strides
    ``start + (i-1) K_b ..``.
    """
    rows = []
    for i, iteration in enumerate(iterations, start=1):
        lo, hi = start + (i - 1) * batch_size, start + i * batch_size
        rmse = [
            row["knee_rmse_deg"]
            for row, excluded in zip(log.rows[lo:hi], log.excluded[lo:hi], strict=True)
            if not excluded and math.isfinite(row["knee_rmse_deg"])
        ]
        be = float(iteration["bellman_error"])
        rows.append(
            {
                "iteration": i,
                "strides_seen": int(iteration["strides_seen"]),
                "bellman_error": be,
                "bellman_error_normalised": be / first_bellman_error
                if first_bellman_error
                else math.nan,
                "delta_be_pct": float(iteration.get("delta_be_pct", math.nan)),
                "delta_be_paper_pct": float(iteration.get("delta_be_paper_pct", math.nan)),
                "trust_radius": float(iteration.get("trust_radius", math.inf)),
                "mean_rmse_deg": float(np.mean(rmse)) if rmse else math.nan,
            }
        )
    return rows


def trained_session_result(
    plan: SubjectPlan,
    *,
    row: dict[str, Any],
    log: SessionLog,
    identity: Mapping[str, Any],
    iterations: Sequence[Mapping[str, Any]],
    batch_size: int,
    knee_curves: list[dict[str, Any]],
    target: np.ndarray,
    reason: str,
) -> dict[str, Any]:
    """The result of a job that trained one session: its row, strides and learning curve."""
    first_be = float(iterations[0]["bellman_error"]) if iterations else math.nan
    return job_result(
        sessions=[row],
        strides=[log.columns(identity)],
        learning_curves=identified(
            learning_curve_rows(
                iterations, log, batch_size=batch_size, first_bellman_error=first_be
            ),
            identity,
        ),
        knee_curves=identified(knee_curves, identity),
        targets=target_rows(plan.subject_id, target),
        reason=reason,
    )
