"""``representation_comparison``: each subject trains with each state representation.

One job per subject and representation (:func:`representation_run`), all on the subject's gait
noise and exploration seed; it records Bellman-error curves, the held-out ΔBE% and the paper's
eq. (18) (Table II) beside the tracking outcome. Every run's ``state_*`` columns are padded to
the widest representation, so that all share one ``strides.parquet``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

from kneestudy.learning.representation import state_width
from kneestudy.protocols.job_results import session_row, trained_session_result
from kneestudy.protocols.kinds.base import (
    Draft,
    Fail,
    ProtocolKind,
    require_harmonic_q,
    require_whole_batches,
    require_window,
)
from kneestudy.protocols.plan import AGENT, Job, RunSettings, SubjectPlan, child_seed
from kneestudy.protocols.schema import (
    MAX_STRIDES,
    REPRESENTATIONS,
    StudyProtocol,
    doc,
    require_int,
    require_items,
)
from kneestudy.protocols.session_log import SessionLog
from kneestudy.protocols.sessions import (
    SubjectSessions,
    agent_target,
    make_agent,
    parameter_phases,
    subject_job,
    train,
)

NAME = "representation_comparison"
#: The representations whose widest state every run's ``state_*`` columns are padded to.
PADDED = REPRESENTATIONS
#: The Bellman-error columns of a session that was not walked.
_BE_MISSING: dict[str, Any] = {
    "delta_be_pct": math.nan,
    "be_heldout": math.nan,
    "be_no_control_heldout": math.nan,
    "delta_be_paper_pct": math.nan,
    "be_initial": math.nan,
    "be_final": math.nan,
    "iterations": 0,
    "iterations_to_convergence": math.nan,
}


@dataclass(frozen=True, slots=True, kw_only=True)
class RepresentationComparison:
    """Each subject trains with each state representation on the same gait noise."""

    kind: Literal["representation_comparison"] = field(metadata=doc("the protocol kind"))
    representations: tuple[str, ...] = field(
        default=("fourier", "time"),
        metadata=doc(
            "representations compared (`learning.representation` is ignored)",
            allowed="a list of distinct fourier, time",
        ),
    )
    strides: int = field(
        default=4000,
        metadata=doc(
            "training strides of each run (the paper: about 40 iterations of 100)",
            allowed="a multiple of learning.batch_size, >= outcome.window_strides",
        ),
    )

    def __post_init__(self) -> None:
        require_items(self, "representations", REPRESENTATIONS)
        require_int(self, "strides", 1, MAX_STRIDES)


@dataclass(frozen=True, slots=True)
class RepresentationEntry:
    """One subject trained with one state representation."""

    subject: SubjectPlan
    session: int
    representation: str
    strides: int
    settings: RunSettings


# ------------------------------------------------------------------------------- the design
def check(settings: StudyProtocol, fail: Fail) -> None:
    """A run is a whole number of learning batches and holds an outcome window."""
    protocol: RepresentationComparison = settings.protocol  # type: ignore[assignment]
    require_harmonic_q(settings, fail, "it compares the agent's state representations")
    require_whole_batches(settings, fail, "strides", protocol.strides)
    require_window(settings, fail, "strides", protocol.strides)


def expand(draft: Draft) -> list[Job]:
    """One job per test subject and representation (``S001-fourier``)."""
    protocol: RepresentationComparison = draft.protocol
    jobs = []
    for plan in draft.tests:
        for session, representation in enumerate(protocol.representations, start=1):
            entry = RepresentationEntry(plan, session, representation, protocol.strides, draft.run)
            jobs.append(
                Job(
                    f"{plan.subject_id}-{representation}",
                    "representation_run",
                    entry,
                    child_seed(draft.study_seed, AGENT, plan.index, 0),
                    planned_strides=protocol.strides,
                )
            )
    return jobs


# ---------------------------------------------------------------------------------- the job
@subject_job
def representation_run(entry: RepresentationEntry, seed: int) -> dict[str, Any]:
    """Train one representation; record BE curves, ΔBE% (Table II) and the tracking outcome."""
    plan, settings = entry.subject, entry.settings
    learning, outcome = settings.learning, settings.outcome
    condition: dict[str, Any] = {"representation": entry.representation}
    subject = SubjectSessions(plan, (entry.session,), missing={**condition, **_BE_MISSING})
    target, walker = subject.open_walking(outcome.target)
    agent = make_agent(
        settings,
        seed=seed,
        target_deg=agent_target(outcome.target, target),
        representation=entry.representation,
    )
    phases = parameter_phases(learning.phases)
    # Every representation's rows have the same columns: pad to the widest.
    width = state_width(PADDED, learning.n_harmonics)
    log = SessionLog(target, phases, width)
    iterations, reason = train(agent, walker, entry.strides, log, settings)
    identity = {
        "subject_id": plan.subject_id,
        "session": entry.session,
        "arm_code": "",
        "representation": entry.representation,
    }
    to_convergence = getattr(agent, "iterations_to_convergence_", None)
    be = {
        "delta_be_pct": _optional_float(getattr(agent, "delta_be_pct_", None)),
        "be_heldout": _optional_float(getattr(agent, "be_heldout_", None)),
        "be_no_control_heldout": _optional_float(getattr(agent, "be_no_control_heldout_", None)),
        "delta_be_paper_pct": _optional_float(getattr(agent, "delta_be_paper_pct_", None)),
        "be_initial": _optional_float(getattr(agent, "be_initial_", None)),
        "be_final": _optional_float(getattr(agent, "be_final_", None)),
        "iterations": len(iterations),
        "iterations_to_convergence": _optional_float(to_convergence),
    }
    row = session_row(
        plan,
        session=entry.session,
        period=1,
        arm_code="",
        log=log,
        outcome=log.outcome(outcome.window_strides),
        reason=reason,
        extra={**condition, **be},
    )
    return trained_session_result(
        plan,
        row=row,
        log=log,
        identity=identity,
        iterations=iterations,
        batch_size=learning.batch_size,
        knee_curves=log.knee_curve(outcome.window_strides),
        target=target,
        reason=reason,
    )


def _optional_float(value: Any) -> float:
    return math.nan if value is None else float(value)


KIND = ProtocolKind(
    name=NAME,
    schema=RepresentationComparison,
    check=check,
    expand=expand,
    jobs={"representation_run": representation_run},
    state_representations=PADDED,
)
