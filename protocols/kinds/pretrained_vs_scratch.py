"""``pretrained_vs_scratch``: each test subject trains once from a pretrained agent and once
from scratch.

The cohort is split at random into the test subjects and a disjoint pretraining pool. One job
pretrains an agent on the pool (:func:`pretrain`, whose log is the kind's own table
``pretraining.csv``); every test subject's two runs (:func:`pretrained_run`) follow, the
pretrained one after the pretraining.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from kneestudy.gait import Walker, WalkerError
from kneestudy.infra import study_folder as contract
from kneestudy.infra.errors import InputError
from kneestudy.infra.validators import require_positive
from kneestudy.learning.representation import state_width
from kneestudy.protocols.job_results import (
    job_result,
    session_row,
    target_rows,
    trained_session_result,
)
from kneestudy.protocols.kinds.base import (
    Allocation,
    CohortSize,
    Draft,
    ExtraTable,
    Fail,
    ProtocolKind,
    require_saving_tuner,
    require_whole_batches,
    require_window,
)
from kneestudy.protocols.outcomes import convergence
from kneestudy.protocols.plan import (
    AGENT,
    RANDOMISATION,
    Job,
    Role,
    RunSettings,
    SubjectPlan,
    child_rng,
    child_seed,
)
from kneestudy.protocols.schema import MAX_STRIDES, MAX_SUBJECTS, StudyProtocol, doc, require_int
from kneestudy.protocols.session_log import SessionLog
from kneestudy.protocols.sessions import (
    SubjectSessions,
    agent_target,
    load_agent,
    make_tuner,
    open_subject,
    parameter_phases,
    save_agent,
    subject_job,
    train,
)

NAME = "pretrained_vs_scratch"
#: Position key of the pretraining agent's seed.
POOL = 1_000_000
#: The job results' key of the rows of ``pretraining.csv``.
PRETRAINING = "pretraining"


@dataclass(frozen=True, slots=True, kw_only=True)
class PretrainBlock:
    """The pool an agent is pretrained on before it meets a test subject."""

    pool_size: int = field(
        default=12,
        metadata=doc(
            "subjects in the pretraining pool, disjoint from the test subjects",
            allowed=f"1 to {MAX_SUBJECTS}",
        ),
    )
    strides_per_subject: int = field(
        default=1000,
        metadata=doc(
            "pretraining strides per pool subject; the agent visits the pool round-robin, one "
            "learning batch per subject in turn",
            allowed="a multiple of learning.batch_size",
        ),
    )

    trust: Literal["reset", "keep"] = field(
        default="reset",
        metadata=doc(
            "what a test subject's pretrained run inherits of the pool's safe-exploration "
            "evidence: `reset` starts the trust box over at its initial radius (trust is "
            "earned per person; the weights and the data carry over), `keep` explores the box "
            "the pool earned (harmonic_q; other tuners have no trust box)",
            allowed="reset, keep",
        ),
    )
    credit_strides: int = field(
        default=0,
        metadata=doc(
            "with `trust: reset`, the fall-free strides of evidence each pretrained test run "
            "starts with, at most what the pool earned: the pool's record transferred at a "
            "discount (with the default safety rule 300 strides start the box at radius 0.40 "
            "instead of 0.25); scratch runs start with none",
            allowed=f"0 to {MAX_STRIDES}; 0 with trust: keep",
        ),
    )

    def __post_init__(self) -> None:
        require_int(self, "pool_size", 1, MAX_SUBJECTS)
        require_int(self, "strides_per_subject", 1, MAX_STRIDES)
        require_int(self, "credit_strides", 0, MAX_STRIDES)
        if self.trust == "keep" and self.credit_strides:
            raise InputError(
                "must be 0 with trust: keep (the kept box is the pool's whole evidence), "
                f"got {self.credit_strides}",
                field="credit_strides",
            )


@dataclass(frozen=True, slots=True, kw_only=True)
class ConvergenceBlock:
    """The stride at which a learning run counts as converged."""

    metric: Literal["knee_rmse_deg"] = field(
        default="knee_rmse_deg", metadata=doc("the per-stride metric")
    )
    window: int = field(
        default=50,
        metadata=doc(
            "strides of the rolling mean; the run's plateau is the mean over its last `window` "
            "strides that neither fell nor stalled",
            allowed="1 to budget_strides",
        ),
    )
    tolerance: float = field(
        default=0.05,
        metadata=doc(
            "relative band around the plateau: the run has converged at the first stride from "
            "which the rolling mean stays within `tolerance × plateau`; if that happens only "
            "inside the final window, the run is censored at the budget",
            allowed="> 0",
        ),
    )

    def __post_init__(self) -> None:
        require_int(self, "window", 1, MAX_STRIDES)
        require_positive(self, "tolerance", "a relative tolerance")


@dataclass(frozen=True, slots=True, kw_only=True)
class PretrainedVsScratch:
    """Each test subject trains once from pretrained weights and once from scratch."""

    kind: Literal["pretrained_vs_scratch"] = field(metadata=doc("the protocol kind"))
    test_subjects: int = field(
        default=12, metadata=doc("subjects tested", allowed=f"1 to {MAX_SUBJECTS}")
    )
    budget_strides: int = field(
        default=1000,
        metadata=doc(
            "training strides of each test run (the clinical limit; 1000 strides ≈ 17 min)",
            allowed="a multiple of learning.batch_size, >= outcome.window_strides",
        ),
    )
    pretrain: PretrainBlock = field(
        default_factory=PretrainBlock, metadata=doc("the pretraining pool")
    )
    convergence: ConvergenceBlock = field(
        default_factory=ConvergenceBlock, metadata=doc("the convergence criterion")
    )

    def __post_init__(self) -> None:
        require_int(self, "test_subjects", 1, MAX_SUBJECTS)
        require_int(self, "budget_strides", 1, MAX_STRIDES)


@dataclass(frozen=True, slots=True)
class PretrainEntry:
    """Pretraining one agent on a pool of subjects, round-robin by learning batch."""

    pool: tuple[SubjectPlan, ...]
    strides_per_subject: int
    settings: RunSettings


@dataclass(frozen=True, slots=True)
class PretrainedRunEntry:
    """One test subject trained from pretrained weights or from scratch."""

    subject: SubjectPlan
    session: int
    init: Literal["pretrained", "scratch"]
    budget_strides: int
    convergence: ConvergenceBlock
    settings: RunSettings
    trust: Literal["reset", "keep"] = "reset"
    credit_strides: int = 0


# ------------------------------------------------------------------------------- the design
def check(settings: StudyProtocol, fail: Fail) -> None:
    """Runs and pool visits are whole learning batches; a run holds the outcome window and the
    convergence window."""
    protocol: PretrainedVsScratch = settings.protocol  # type: ignore[assignment]
    require_whole_batches(settings, fail, "budget_strides", protocol.budget_strides)
    require_window(settings, fail, "budget_strides", protocol.budget_strides)
    require_whole_batches(
        settings, fail, "pretrain.strides_per_subject", protocol.pretrain.strides_per_subject
    )
    if protocol.convergence.window > protocol.budget_strides:
        raise fail(
            f"must be <= protocol.budget_strides ({protocol.budget_strides}), "
            f"got {protocol.convergence.window}",
            "protocol.convergence.window",
        )


def cohort_size(protocol: PretrainedVsScratch) -> CohortSize:
    """The test subjects and the pool."""
    return CohortSize(
        protocol.test_subjects + protocol.pretrain.pool_size,
        "protocol.test_subjects + protocol.pretrain.pool_size",
    )


def allocate(protocol: PretrainedVsScratch, n_subjects: int, study_seed: int) -> Allocation:
    """A random split: the first ``test_subjects`` of a permutation are tested, the rest pool."""
    roles: list[Role] = ["test"] * n_subjects
    order = child_rng(study_seed, RANDOMISATION, 2).permutation(n_subjects)
    for index in order[protocol.test_subjects :]:
        roles[int(index)] = "pretrain_pool"
    return Allocation(roles=tuple(roles), sequences=("",) * n_subjects)


def expand(draft: Draft) -> list[Job]:
    """The pretraining, then each test subject's pretrained and scratch run."""
    protocol: PretrainedVsScratch = draft.protocol
    seed, run = draft.study_seed, draft.run
    pool = tuple(plan for plan in draft.plans if plan.role == "pretrain_pool")
    pretraining = protocol.pretrain
    jobs = [
        Job(
            "pretrain",
            "pretrain",
            PretrainEntry(pool, pretraining.strides_per_subject, run),
            child_seed(seed, AGENT, POOL, 0),
            planned_strides=len(pool) * pretraining.strides_per_subject,
        )
    ]
    for plan in draft.tests:
        for session, init in enumerate(("pretrained", "scratch"), start=1):
            entry = PretrainedRunEntry(
                plan,
                session,
                init,  # type: ignore[arg-type]
                protocol.budget_strides,
                protocol.convergence,
                run,
                pretraining.trust,
                pretraining.credit_strides,
            )
            jobs.append(
                Job(
                    f"{plan.subject_id}-{init}",
                    "pretrained_run",
                    entry,
                    child_seed(seed, AGENT, plan.index, 0),
                    needs=("pretrain",) if init == "pretrained" else (),
                    planned_strides=protocol.budget_strides,
                )
            )
    return jobs


# --------------------------------------------------------------------------------- the jobs
def pretrain(entry: PretrainEntry, seed: int) -> dict[str, Any]:
    """Pretrain one agent on the pool, round-robin: one learning batch per subject in turn.

    Pool subjects who cannot walk are left out (a ``pretraining.csv`` row says so); a subject
    whose walk triggers the safety rule stops contributing. The result carries the agent.
    """
    settings = entry.settings
    learning, outcome = settings.learning, settings.outcome
    batch = learning.batch_size
    phases = parameter_phases(learning.phases)
    width = state_width([learning.representation], learning.n_harmonics)
    targets: list[dict[str, Any]] = []
    members: list[tuple[SubjectPlan, Walker, SessionLog, np.ndarray]] = []
    log_rows: list[dict[str, Any]] = []
    for plan in entry.pool:
        try:
            target, walker = open_subject(plan, outcome.target)
        except WalkerError as error:
            targets += target_rows(plan.subject_id, None)
            log_rows.append(_pool_row(plan, 0, None, None, f"left out, cannot walk: {error}"))
            continue
        targets += target_rows(plan.subject_id, target)
        members.append((plan, walker, SessionLog(target, phases, width), target))
    if not members:
        return {
            **job_result(
                sessions=[],
                strides=[],
                learning_curves=[],
                knee_curves=[],
                targets=targets,
                reason="no pool subject could walk",
            ),
            PRETRAINING: log_rows,
            "agent": None,
        }
    agent = make_tuner(settings, seed=seed, target_deg=agent_target(outcome.target, members[0][3]))
    active = list(range(len(members)))
    stopped: dict[int, str] = {}
    iteration = 0
    for _round in range(entry.strides_per_subject // batch):
        for m in list(active):
            plan, walker, log, target = members[m]
            if outcome.target != "normative":
                agent.set_params(target_deg=target)
            iterations, reason = train(agent, walker, batch, log, settings)
            for record in iterations:
                iteration += 1
                log_rows.append(_pool_row(plan, iteration, record, log, "", batch))
            if reason:
                log_rows.append(_pool_row(plan, iteration, None, log, f"stopped: {reason}"))
                stopped[m] = reason
                active.remove(m)
        if not active:
            break
    walked = sum(len(member[2]) for member in members)
    reason = (
        ""
        if active
        else "every pool subject stopped: "
        + "; ".join(f"{members[m][0].subject_id}: {why}" for m, why in stopped.items())
    )
    result = job_result(
        sessions=[], strides=[], learning_curves=[], knee_curves=[], targets=targets, reason=reason
    )
    result["strides_walked"] = walked
    result[PRETRAINING] = log_rows
    result["agent"] = save_agent(agent) if walked else None
    return result


def _pool_row(
    plan: SubjectPlan,
    iteration: int,
    record: Mapping[str, Any] | None,
    log: SessionLog | None,
    note: str,
    batch: int = 0,
) -> dict[str, Any]:
    """A row of ``pretraining.csv``: one iteration on one pool subject, or a note about it."""
    recent = []
    if log is not None and record is not None:
        rows, falls = log.rows[-batch:], log.excluded[-batch:]
        recent = [row["knee_rmse_deg"] for row, fell in zip(rows, falls, strict=True) if not fell]
    return {
        "iteration": iteration,
        "subject_id": plan.subject_id,
        "strides_seen": 0 if record is None else int(record["strides_seen"]),
        "bellman_error": math.nan if record is None else float(record["bellman_error"]),
        "subject_strides": 0 if log is None else len(log),
        "subject_falls": 0 if log is None else int(sum(log.fell)),
        "mean_rmse_deg": float(np.nanmean(recent)) if recent else math.nan,
        "note": note,
    }


@subject_job
def pretrained_run(
    entry: PretrainedRunEntry, seed: int, pretrained: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """One test subject trained for the budget from the pretrained agent or from scratch.

    Args:
        entry: the run.
        seed: the agent's exploration seed (the same for both runs of the subject).
        pretrained: the result of the ``pretrain`` job (needed for ``init: pretrained``).
    """
    plan, settings = entry.subject, entry.settings
    learning, outcome = settings.learning, settings.outcome
    condition = {"init": entry.init, "budget_strides": entry.budget_strides}
    subject = SubjectSessions(
        plan,
        (entry.session,),
        missing={**condition, "converged_stride": entry.budget_strides, "converged": False},
    )
    target, walker = subject.open_walking(outcome.target)
    if entry.init == "pretrained":
        files = None if pretrained is None else pretrained.get("agent")
        if not files:
            return subject.not_walked("pretraining failed: no pretrained agent", target)
        # Reseeded from this job's seed: without it every test subject would continue the
        # pretraining's exploration stream and draw the same noise. The scratch run of the
        # subject has the same seed (and walker seed), so the pair shares its random numbers.
        agent = load_agent(files, seed=seed, settings=settings)
        if entry.trust == "reset" and hasattr(agent, "reset_trust"):
            agent.reset_trust(entry.credit_strides)
        if outcome.target != "normative":
            agent.set_params(target_deg=target)
    else:
        agent = make_tuner(settings, seed=seed, target_deg=agent_target(outcome.target, target))
    phases = parameter_phases(learning.phases)
    log = SessionLog(target, phases, state_width([learning.representation], learning.n_harmonics))
    identity = {
        "subject_id": plan.subject_id,
        "session": entry.session,
        "arm_code": "",
        "init": entry.init,
    }
    iterations, reason = train(agent, walker, entry.budget_strides, log, settings)
    rmse = [row["knee_rmse_deg"] for row in log.rows]
    settled = convergence(
        rmse, log.excluded, window=entry.convergence.window, tolerance=entry.convergence.tolerance
    )
    converged_stride = settled.converged_stride if settled.converged else entry.budget_strides
    row = session_row(
        plan,
        session=entry.session,
        period=1,
        arm_code="",
        log=log,
        outcome=log.outcome(outcome.window_strides),
        reason=reason,
        extra={**condition, "converged_stride": converged_stride, "converged": settled.converged},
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


KIND = ProtocolKind(
    name=NAME,
    schema=PretrainedVsScratch,
    check=check,
    expand=expand,
    jobs={"pretrain": pretrain, "pretrained_run": pretrained_run},
    allocate=allocate,
    cohort_size=cohort_size,
    check_tuner=require_saving_tuner,
    extra_tables=(ExtraTable(PRETRAINING, contract.PRETRAINING),),
)
