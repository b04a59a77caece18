"""``step_budget``: each subject × budget trains that many strides, then is evaluated.

One job per subject (:func:`step_budget_subject`) trains once, up to the largest budget, and at
each budget walks the learned greedy controller for the evaluation strides on a fresh walker
(:func:`learning.session.train_at_checkpoints`); the naive controller walks the same evaluation
strides on the same gait noise once. A budget's session is exactly the session of a training of
that budget from scratch (training is the same whatever its total; an evaluation leaves the
agent's learning alone; tested byte for byte for the built-in tuners), at the cost of the
largest budget instead of their sum. Its strides carry a ``phase`` column (``train`` or
``eval``), a per-stride condition column of the contract
(:data:`infra.study_folder.STRIDE_CONDITIONS`); each budget's session lists its own training
strides (the first ``budget`` of the one training).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from kneestudy.gait import WalkerError
from kneestudy.infra.errors import InputError
from kneestudy.learning.representation import state_width
from kneestudy.learning.session import Checkpoint, train_at_checkpoints
from kneestudy.protocols.job_results import (
    identified,
    job_result,
    learning_curve_rows,
    not_walked_result,
    session_row,
    target_rows,
)
from kneestudy.protocols.kinds.base import Draft, Fail, ProtocolKind, require_whole_batches
from kneestudy.protocols.plan import AGENT, Job, RunSettings, SubjectPlan, child_seed
from kneestudy.protocols.schema import MAX_STRIDES, StudyProtocol, doc, require_int
from kneestudy.protocols.session_log import SessionLog
from kneestudy.protocols.sessions import (
    SubjectSessions,
    agent_target,
    make_tuner,
    parameter_phases,
    recorder,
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
    """One subject trained once and evaluated at every budget (and naive, for reference).

    Attributes:
        subject: the subject.
        budgets: the budgets in the protocol's order; budget ``i`` is session ``i + 1``.
        eval_strides: evaluation strides per controller.
        settings: learning, outcome and safety blocks.
    """

    subject: SubjectPlan
    budgets: tuple[int, ...]
    eval_strides: int
    settings: RunSettings


# ------------------------------------------------------------------------------- the design
def check(settings: StudyProtocol, fail: Fail) -> None:
    """Every budget is a whole number of learning batches."""
    protocol: StepBudget = settings.protocol  # type: ignore[assignment]
    for index, budget in enumerate(protocol.budgets):
        require_whole_batches(settings, fail, f"budgets[{index}]", budget)


def expand(draft: Draft) -> list[Job]:
    """One job per test subject (``S001``): every budget's session of that subject."""
    protocol: StepBudget = draft.protocol
    evaluations = (len(protocol.budgets) + 1) * protocol.eval_strides
    return [
        Job(
            plan.subject_id,
            "step_budget_subject",
            StepBudgetEntry(plan, tuple(protocol.budgets), protocol.eval_strides, draft.run),
            child_seed(draft.study_seed, AGENT, plan.index, 0),
            planned_strides=max(protocol.budgets) + evaluations,
        )
        for plan in draft.tests
    ]


# ---------------------------------------------------------------------------------- the job
def step_budget_subject(entry: StepBudgetEntry, seed: int) -> dict[str, Any]:
    """Train once up to the largest budget, evaluating greedily at every budget on a fresh
    walker; the naive controller is evaluated once on a walker with the same noise seed for
    ``rmse_naive_deg``.

    The training is :func:`learning.session.train_at_checkpoints`'; the protocol adds its
    discontinuation rule, records every stride (``phase`` ``train`` or ``eval``) and walks the
    naive reference with the naive controller itself (:func:`~protocols.sessions.walk_naive`).
    A discontinuation during training ends every budget from the one it falls in on.
    """
    plan, settings = entry.subject, entry.settings
    learning, outcome = settings.learning, settings.outcome
    sessions = tuple(range(1, len(entry.budgets) + 1))
    # The walkers are train_at_checkpoints' own: the opening gives the target only.
    target = SubjectSessions(plan, sessions).target(outcome.target)
    phases = parameter_phases(learning.phases)
    width = state_width([learning.representation], learning.n_harmonics)
    log = SessionLog(target, phases, width)
    naive = SessionLog(target, phases, width)
    agent = make_tuner(settings, seed=seed, target_deg=agent_target(outcome.target, target))
    try:
        checkpoints, _, naive_error = train_at_checkpoints(
            agent,
            plan.subject,
            checkpoints=[b // learning.batch_size * learning.batch_size for b in entry.budgets],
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
        return _not_walked(entry, f"cannot walk: {error}")
    rmse_naive = math.nan if naive_error else naive.outcome(entry.eval_strides)["knee_rmse_deg"]
    rows, strides, curves, knees = [], [], [], []
    for session, budget, checkpoint in zip(sessions, entry.budgets, checkpoints, strict=True):
        session_log = log.head(checkpoint.strides_walked)
        trained = len(session_log)
        for stride in checkpoint.learned or ():
            session_log.add_agent_row(stride, {"phase": "eval"})
        reason = checkpoint.reason
        evaluated = None if reason else session_log.outcome(entry.eval_strides, start=trained)
        identity = {
            "subject_id": plan.subject_id,
            "session": session,
            "arm_code": "",
            "budget_strides": budget,
        }
        condition = {"budget_strides": budget, "eval_strides": entry.eval_strides}
        rows.append(
            session_row(
                plan,
                session=session,
                period=1,
                arm_code="",
                log=session_log,
                outcome=evaluated,
                reason=reason,
                extra={**condition, "rmse_naive_deg": rmse_naive},
            )
        )
        strides.append(session_log.columns(identity))
        iterations = checkpoint.iterations
        first_be = float(iterations[0]["bellman_error"]) if iterations else math.nan
        curves += identified(
            learning_curve_rows(
                iterations,
                session_log,
                batch_size=learning.batch_size,
                first_bellman_error=first_be,
            ),
            identity,
        )
        if evaluated is not None:
            knees += identified(session_log.knee_curve(entry.eval_strides, start=trained), identity)
    result = job_result(
        sessions=rows,
        strides=strides,
        learning_curves=curves,
        knee_curves=knees,
        targets=target_rows(plan.subject_id, target),
        reason=_first_stop(checkpoints),
    )
    # The tables list each budget's training strides again; the job walked them once.
    result["strides_walked"] = (
        max(c.strides_walked for c in checkpoints)
        + sum(len(c.learned or ()) for c in checkpoints)
        + len(naive)
    )
    return result


def _first_stop(checkpoints: Sequence[Checkpoint]) -> str:
    """The job's reason: the first discontinuation, by budget (``""``: none)."""
    by_budget = sorted(checkpoints, key=lambda checkpoint: checkpoint.strides)
    return next((c.reason for c in by_budget if c.reason), "")


def _not_walked(entry: StepBudgetEntry, reason: str) -> dict[str, Any]:
    """One discontinued row per budget: the subject cannot walk (no target rows either)."""
    parts = [
        not_walked_result(
            entry.subject,
            sessions=(session,),
            arm_code="",
            reason=reason,
            extra={
                "budget_strides": budget,
                "eval_strides": entry.eval_strides,
                "rmse_naive_deg": math.nan,
            },
        )
        for session, budget in enumerate(entry.budgets, start=1)
    ]
    return job_result(
        sessions=[row for part in parts for row in part["sessions"]],
        strides=[],
        learning_curves=[],
        knee_curves=[],
        targets=[],
        reason=reason,
    )


KIND = ProtocolKind(
    name=NAME,
    schema=StepBudget,
    check=check,
    expand=expand,
    jobs={"step_budget_subject": step_budget_subject},
)
