"""``step_budget``: each subject × budget trains that many strides, then is evaluated.

One job per subject and budget (:func:`step_budget_run`) trains from scratch, then walks the
learned greedy controller and the naive controller for the same evaluation strides on the same
gait noise. Its strides carry a ``phase`` column (``train`` or ``eval``), a per-stride condition
column of the contract (:data:`infra.study_folder.STRIDE_CONDITIONS`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

from gait import WalkerError
from infra.errors import InputError
from learning.representation import state_width
from learning.session import train_and_evaluate
from protocols.kinds.base import Draft, Fail, ProtocolKind, require_whole_batches
from protocols.plan import AGENT, Job, RunSettings, SubjectPlan, child_seed
from protocols.results import session_row, trained_session_result
from protocols.schema import MAX_STRIDES, StudyProtocol, doc, require_int
from protocols.sessions import (
    SessionLog,
    SubjectSessions,
    agent_target,
    make_tuner,
    parameter_phases,
    recorder,
    subject_job,
    walk_naive,
)

NAME = "step_budget"


@dataclass(frozen=True, slots=True, kw_only=True)
class StepBudget:
    """Each subject × budget trains that many strides, then is evaluated without exploration."""

    kind: Literal["step_budget"] = field(metadata=doc("the protocol kind"))
    budgets: tuple[int, ...] = field(
        default=(200, 500, 1000, 2000, 4000),
        metadata=doc(
            "training budgets, strides (the defaults are whole batches of the default batch size)",
            allowed="distinct multiples of learning.batch_size",
        ),
    )
    eval_strides: int = field(
        default=100,
        metadata=doc(
            "greedy evaluation strides after training, on a fresh walker whose noise is the "
            "same for every budget and for the naive comparison",
            allowed=f"1 to {MAX_STRIDES}",
        ),
    )

    def __post_init__(self) -> None:
        if not self.budgets:
            raise InputError("must list at least one budget, got []", field="budgets")
        for index, budget in enumerate(self.budgets):
            if not 1 <= budget <= MAX_STRIDES:
                raise InputError(
                    f"must be in [1, {MAX_STRIDES}] strides, got {budget!r}",
                    field=f"budgets[{index}]",
                )
            if budget in self.budgets[:index]:
                raise InputError(f"repeats {budget!r}; list each once", field=f"budgets[{index}]")
        require_int(self, "eval_strides", 1, MAX_STRIDES)


@dataclass(frozen=True, slots=True)
class StepBudgetEntry:
    """One subject trained for one budget, then evaluated greedily (and naive, for reference)."""

    subject: SubjectPlan
    session: int
    budget_strides: int
    eval_strides: int
    settings: RunSettings


# ------------------------------------------------------------------------------- the design
def check(settings: StudyProtocol, fail: Fail) -> None:
    """Every budget is a whole number of learning batches."""
    protocol: StepBudget = settings.protocol  # type: ignore[assignment]
    for index, budget in enumerate(protocol.budgets):
        require_whole_batches(settings, fail, f"budgets[{index}]", budget)


def expand(draft: Draft) -> list[Job]:
    """One job per test subject and budget (``S001-b0250``), budgets in the protocol's order."""
    protocol: StepBudget = draft.protocol
    width = len(str(max(protocol.budgets)))
    jobs = []
    for plan in draft.tests:
        for session, budget in enumerate(protocol.budgets, start=1):
            entry = StepBudgetEntry(plan, session, budget, protocol.eval_strides, draft.run)
            jobs.append(
                Job(
                    f"{plan.subject_id}-b{budget:0{width}d}",
                    "step_budget_run",
                    entry,
                    child_seed(draft.study_seed, AGENT, plan.index, 0),
                    planned_strides=budget + 2 * protocol.eval_strides,
                )
            )
    return jobs


# ---------------------------------------------------------------------------------- the job
@subject_job
def step_budget_run(entry: StepBudgetEntry, seed: int) -> dict[str, Any]:
    """Train for the budget, then evaluate greedily on a fresh walker; the naive controller is
    evaluated on a walker with the same noise seed for ``rmse_naive_deg``.

    The session is :func:`learning.session.train_and_evaluate`'s; the protocol adds its
    discontinuation rule, records every stride (``phase`` ``train`` or ``eval``) and walks the
    naive reference with the naive controller itself
    (:func:`~protocols.sessions.walk_naive`).
    """
    plan, settings = entry.subject, entry.settings
    learning, outcome = settings.learning, settings.outcome
    condition = {"budget_strides": entry.budget_strides, "eval_strides": entry.eval_strides}
    subject = SubjectSessions(
        plan, (entry.session,), missing={**condition, "rmse_naive_deg": math.nan}
    )
    # The walkers are train_and_evaluate's own: the opening gives the target only.
    target = subject.open(outcome.target, walk=False).target_deg
    phases = parameter_phases(learning.phases)
    width = state_width([learning.representation], learning.n_harmonics)
    log = SessionLog(target, phases, width)
    naive = SessionLog(target, phases, width)
    agent = make_tuner(settings, seed=seed, target_deg=agent_target(outcome.target, target))
    try:
        session = train_and_evaluate(
            agent,
            plan.subject,
            strides=entry.budget_strides // learning.batch_size * learning.batch_size,
            eval_strides=entry.eval_strides,
            train_seed=plan.walker_seed,
            eval_seed=plan.eval_seed,
            on_batch=recorder(log, settings, {"phase": "train"}),
            naive=lambda walker, n_strides: walk_naive(
                walker,
                n_strides,
                naive,
                settings,
                representation=learning.representation,
                check_safety=False,
            ),
        )
    except WalkerError as error:
        raise subject.cannot_walk(error) from None
    iterations, reason = session.iterations, session.reason
    trained = len(log)
    for stride in session.learned or ():
        log.add_agent_row(stride, {"phase": "eval"})
    evaluated = None if reason else log.outcome(entry.eval_strides, start=trained)
    rmse_naive = (
        math.nan if session.naive_error else naive.outcome(entry.eval_strides)["knee_rmse_deg"]
    )
    identity = {
        "subject_id": plan.subject_id,
        "session": entry.session,
        "arm_code": "",
        "budget_strides": entry.budget_strides,
    }
    row = session_row(
        plan,
        session=entry.session,
        period=1,
        arm_code="",
        log=log,
        outcome=evaluated,
        reason=reason,
        extra={**condition, "rmse_naive_deg": rmse_naive},
    )
    return trained_session_result(
        plan,
        row=row,
        log=log,
        identity=identity,
        iterations=iterations,
        batch_size=learning.batch_size,
        knee_curves=log.knee_curve(entry.eval_strides, start=trained)
        if evaluated is not None
        else [],
        target=target,
        reason=reason,
    )


KIND = ProtocolKind(
    name=NAME,
    schema=StepBudget,
    check=check,
    expand=expand,
    jobs={"step_budget_run": step_budget_run},
)
