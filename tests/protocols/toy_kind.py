"""A protocol kind from outside the package, to show what adding one takes: ``naive_walk``.

Each test subject walks ``protocol.strides`` strides with the naive (untuned) controller; the
report gives the cohort's mean knee RMSE with its t 95% CI. Its three parts are what any new
kind gives: the contract record (:data:`CONTRACT`), the protocol kind (:data:`KIND`: its block,
design expansion and job function) and the report (:data:`REPORT`). :func:`registered` adds
them to the three registries and takes them out again; nothing else in the package changes.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import pandas as pd
import scipy.stats

from kneestudy.infra import study_folder as contract
from kneestudy.learning.representation import state_width
from kneestudy.protocols import kinds as protocol_kinds
from kneestudy.protocols.job_results import session_row, trained_session_result
from kneestudy.protocols.kinds import Draft, Fail, ProtocolKind, require_window
from kneestudy.protocols.plan import AGENT, Job, RunSettings, SubjectPlan, child_seed
from kneestudy.protocols.schema import MAX_STRIDES, StudyProtocol, doc, require_int
from kneestudy.protocols.session_log import SessionLog
from kneestudy.protocols.sessions import SubjectSessions, parameter_phases, subject_job, walk_naive
from kneestudy.reports import kinds as report_kinds
from kneestudy.reports.render import Heading
from kneestudy.reports.results import AnalysisResult, Estimate
from kneestudy.reports.study import Study
from kneestudy.reports.writer import ReportKind, ReportWriter

NAME = "naive_walk"
JOB = "naive_walk_subject"

CONTRACT = contract.KindContract(
    NAME,
    condition="controller",
    identifying=(),
    session_columns=(contract.Column("controller", "str", "the controller walked (`naive`)"),),
)


@dataclass(frozen=True, slots=True, kw_only=True)
class NaiveWalk:
    """Each subject walks with the naive controller."""

    kind: Literal["naive_walk"] = field(metadata=doc("the protocol kind"))
    strides: int = field(
        default=20,
        metadata=doc("naive strides per subject", allowed=f"1 to {MAX_STRIDES}"),
    )

    def __post_init__(self) -> None:
        require_int(self, "strides", 1, MAX_STRIDES)


@dataclass(frozen=True, slots=True)
class NaiveWalkEntry:
    """One subject's naive walk."""

    subject: SubjectPlan
    strides: int
    settings: RunSettings


def check(settings: StudyProtocol, fail: Fail) -> None:
    """The walk holds an outcome window."""
    require_window(settings, fail, "strides", settings.protocol.strides)


def expand(draft: Draft) -> list[Job]:
    """One job per test subject."""
    return [
        Job(
            plan.subject_id,
            JOB,
            NaiveWalkEntry(plan, draft.protocol.strides, draft.run),
            child_seed(draft.study_seed, AGENT, plan.index, 0),
            planned_strides=draft.protocol.strides,
        )
        for plan in draft.tests
    ]


@subject_job
def naive_walk_subject(entry: NaiveWalkEntry, seed: int) -> dict[str, Any]:
    """Walk the subject's naive strides; one session."""
    del seed  # nothing is drawn: the walker's noise is the subject plan's
    plan, settings = entry.subject, entry.settings
    learning, outcome = settings.learning, settings.outcome
    condition = {"controller": "naive"}
    target, walker = SubjectSessions(plan, (1,), missing=condition).open_walking(outcome.target)
    width = state_width([learning.representation], learning.n_harmonics)
    log = SessionLog(target, parameter_phases(learning.phases), width)
    reason = walk_naive(
        walker, entry.strides, log, settings, representation=learning.representation
    )
    row = session_row(
        plan,
        session=1,
        period=1,
        arm_code="",
        log=log,
        outcome=None if reason else log.outcome(outcome.window_strides),
        reason=reason,
        extra=condition,
    )
    return trained_session_result(
        plan,
        row=row,
        log=log,
        identity={"subject_id": plan.subject_id, "session": 1, "arm_code": ""},
        iterations=[],
        batch_size=learning.batch_size,
        knee_curves=log.knee_curve(outcome.window_strides),
        target=target,
        reason=reason,
    )


KIND = ProtocolKind(
    name=NAME, schema=NaiveWalk, check=check, expand=expand, jobs={JOB: naive_walk_subject}
)


def section(
    study: Study,
    writer: ReportWriter,
    rows: pd.DataFrame,
    *,
    seed: int,
    key: dict[str, str] | None = None,
) -> list[AnalysisResult]:
    """The cohort's mean naive knee RMSE with its t 95% CI."""
    del study, seed, key
    rmse = rows["knee_rmse_deg"].dropna().to_numpy(dtype=float)
    mean = float(np.mean(rmse)) if rmse.size else math.nan
    low, high = (
        scipy.stats.t.interval(0.95, rmse.size - 1, loc=mean, scale=scipy.stats.sem(rmse))
        if rmse.size > 1
        else (math.nan, math.nan)
    )
    result = AnalysisResult(
        "Naive walking",
        (
            Estimate(
                "naive_knee_rmse",
                NAME,
                "mean knee RMSE of the naive controller (deg)",
                "naive",
                mean,
                float(low),
                float(high),
                method="t interval (scipy.stats.t.interval)",
                n=int(rmse.size),
            ),
        ),
        tables={"naive_rmse": rows[["subject_id", "knee_rmse_deg"]].reset_index(drop=True)},
    )
    writer.add(Heading("Results", 2))
    writer.table(result.tables["naive_rmse"], "naive_rmse", "Knee RMSE per subject")
    writer.results([result], "Naive walking")
    return [result]


REPORT = ReportKind(
    name=NAME,
    title="the naive controller alone",
    plan="The mean knee RMSE of the naive controller across subjects, with its t 95% CI.",
    section=section,
    uses_tuner=False,
)


@contextlib.contextmanager
def registered() -> Iterator[None]:
    """The toy kind in the contract, the protocol kinds and the reports, for the block's time."""
    contract.register_kind(CONTRACT)
    try:
        protocol_kinds.register(KIND)
        try:
            report_kinds.register(REPORT)
            try:
                yield
            finally:
                report_kinds.unregister(NAME)
        finally:
            protocol_kinds.unregister(NAME)
    finally:
        contract.unregister_kind(NAME)
