"""``tuner_comparison``: every subject walks every listed tuner, paired, on the same gait noise.

One job per subject and tuner (:func:`tuner_run`): the tuner trains for ``protocol.strides``
learning strides on a walker with the subject's gait-noise seed, then walks its recommended
setting for ``protocol.eval_strides`` strides on a fresh walker with the subject's evaluation
seed. Every tuner of a subject meets the same gait noise in training and in evaluation, and is
seeded with the same seed (common random numbers), so a paired difference between two tuners
measures the tuners. Each subject's walking order is randomised (a letter per listed tuner, in
``sessions.csv``'s ``sequence``: ``CAB`` = the third listed tuner first) and recorded as
``order``; the virtual subject carries nothing from one tuner to the next, but the order is part
of the design a real study would randomise, and it is analysed as a period effect.

Strides carry ``phase`` (``train`` or ``eval``), as in ``step_budget``.
"""

from __future__ import annotations

import re
import string
from dataclasses import dataclass, field
from typing import Any, Literal

from kneestudy.gait import Walker, WalkerError
from kneestudy.infra.errors import InputError
from kneestudy.learning.representation import state_width
from kneestudy.learning.session import agent_call
from kneestudy.protocols.job_results import session_row, trained_session_result
from kneestudy.protocols.kinds.base import (
    Allocation,
    Draft,
    Fail,
    ProtocolKind,
    require_whole_batches,
)
from kneestudy.protocols.plan import (
    AGENT,
    RANDOMISATION,
    Job,
    RunSettings,
    SubjectPlan,
    child_rng,
    child_seed,
)
from kneestudy.protocols.schema import MAX_STRIDES, StudyProtocol, TunerBlock, doc, require_int
from kneestudy.protocols.session_log import SessionLog
from kneestudy.protocols.sessions import (
    SubjectSessions,
    agent_target,
    make_tuner,
    parameter_phases,
    subject_job,
    train,
)

NAME = "tuner_comparison"
#: Most tuners one comparison lists (one letter each in ``sequence``).
MAX_TUNERS = len(string.ascii_uppercase)
#: A label is a file-safe job-id part.
LABEL_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,39}$")
#: Position of the order draw among the design's randomisation seeds.
ORDER_DRAW = 4


def _default_tuners() -> tuple[TunerBlock, ...]:
    return (TunerBlock(name="naive"), TunerBlock(name="harmonic_q"))


@dataclass(frozen=True, slots=True, kw_only=True)
class TunerComparison:
    """Every subject walks every tuner for the same budget, then the same evaluation strides."""

    kind: Literal["tuner_comparison"] = field(metadata=doc("the protocol kind"))
    tuners: tuple[TunerBlock, ...] = field(
        default_factory=_default_tuners,
        metadata=doc(
            "the tuners compared, each a mapping like the `tuner` block (`name` or "
            "`entry_point`, `params`, `label`); labels must differ",
            allowed=f"2 to {MAX_TUNERS} tuners, labels of letters, digits, `_`, `-`, `.`",
        ),
    )
    reference: str = field(
        default="naive",
        metadata=doc(
            "label of the tuner every other is contrasted with (Holm-adjusted)",
            allowed="one of the tuners' labels",
        ),
    )
    strides: int = field(
        default=1000,
        metadata=doc(
            "learning strides of every tuner (the same budget for each)",
            allowed=f"1 to {MAX_STRIDES}; a multiple of learning.batch_size with harmonic_q",
        ),
    )
    eval_strides: int = field(
        default=100,
        metadata=doc(
            "evaluation strides of each tuner's recommended setting, on a walker whose gait "
            "noise is the same for every tuner; the outcome is their mean knee RMSE",
            allowed=f"1 to {MAX_STRIDES}",
        ),
    )
    order: Literal["random", "listed"] = field(
        default="random",
        metadata=doc("walking order of each subject: `random` (drawn per subject) or `listed`"),
    )

    def __post_init__(self) -> None:
        if not 2 <= len(self.tuners) <= MAX_TUNERS:
            raise InputError(
                f"must list 2 to {MAX_TUNERS} tuners, got {len(self.tuners)}", field="tuners"
            )
        labels = [block.display for block in self.tuners]
        for index, label in enumerate(labels):
            if not LABEL_PATTERN.match(label):
                raise InputError(
                    f"label {label!r} must be 1-40 letters, digits, '_', '-' or '.'",
                    field=f"tuners[{index}].label",
                )
            if label in labels[:index]:
                raise InputError(
                    f"repeats the label {label!r}; give each tuner its own `label`",
                    field=f"tuners[{index}]",
                )
        if self.reference not in labels:
            raise InputError(
                f"must be one of the tuners' labels ({', '.join(labels)}), got {self.reference!r}",
                field="reference",
            )
        require_int(self, "strides", 1, MAX_STRIDES)
        require_int(self, "eval_strides", 1, MAX_STRIDES)

    @property
    def labels(self) -> tuple[str, ...]:
        """The tuners' labels, in the listed order."""
        return tuple(block.display for block in self.tuners)


@dataclass(frozen=True, slots=True)
class TunerEntry:
    """One subject with one tuner.

    Attributes:
        subject: the subject.
        session: 1-based position of the tuner in the listed order.
        order: 1-based position in this subject's walking order.
        block: the tuner's block.
        strides: learning strides.
        eval_strides: evaluation strides.
        settings: learning, outcome and safety blocks.
    """

    subject: SubjectPlan
    session: int
    order: int
    block: TunerBlock
    strides: int
    eval_strides: int
    settings: RunSettings


# ------------------------------------------------------------------------------- the design
def check(settings: StudyProtocol, fail: Fail) -> None:
    """The budget is a whole number of learning batches where a listed tuner learns in batches
    (``harmonic_q``: one weight update per ``learning.batch_size`` strides). For the ask/tell
    tuners ``batch_size`` only sets how often they log, and a shorter last entry is fine."""
    protocol: TunerComparison = settings.protocol  # type: ignore[assignment]
    batched = ("harmonic_q", None)
    if any(b.entry_point is None and b.name in batched for b in protocol.tuners):
        require_whole_batches(settings, fail, "strides", protocol.strides)


def tuner_blocks(settings: StudyProtocol) -> tuple[tuple[str, Any], ...]:
    """Every listed tuner, at its field path."""
    protocol: TunerComparison = settings.protocol  # type: ignore[assignment]
    return tuple((f"protocol.tuners[{i}]", block) for i, block in enumerate(protocol.tuners))


def allocate(protocol: TunerComparison, n_subjects: int, study_seed: int) -> Allocation:
    """Each subject's walking order as letters (``A`` = the first listed tuner)."""
    letters = string.ascii_uppercase[: len(protocol.tuners)]
    if protocol.order == "listed":
        return Allocation(roles=("test",) * n_subjects, sequences=(letters,) * n_subjects)
    rng = child_rng(study_seed, RANDOMISATION, ORDER_DRAW)
    sequences = tuple(
        "".join(letters[int(i)] for i in rng.permutation(len(letters))) for _ in range(n_subjects)
    )
    return Allocation(roles=("test",) * n_subjects, sequences=sequences)


def expand(draft: Draft) -> list[Job]:
    """One job per test subject and tuner (``S001-cmaes``), in walking order."""
    protocol: TunerComparison = draft.protocol
    letters = string.ascii_uppercase
    jobs = []
    for plan in draft.tests:
        for letter in plan.sequence:
            position = letters.index(letter)
            block = protocol.tuners[position]
            entry = TunerEntry(
                plan,
                position + 1,
                plan.sequence.index(letter) + 1,
                block,
                protocol.strides,
                protocol.eval_strides,
                draft.run,
            )
            jobs.append(
                Job(
                    f"{plan.subject_id}-{block.display}",
                    "tuner_run",
                    entry,
                    child_seed(draft.study_seed, AGENT, plan.index, 0),
                    planned_strides=protocol.strides + protocol.eval_strides,
                )
            )
    return jobs


def describe(protocol: TunerComparison, plans: Any) -> tuple[str, ...]:
    """The tuners, their letters and the reference."""
    letters = string.ascii_uppercase
    listed = ", ".join(f"{letters[i]} = {label}" for i, label in enumerate(protocol.labels))
    return (
        f"Tuners: {listed}; reference {protocol.reference}",
        f"Each tuner: {protocol.strides} learning strides, then {protocol.eval_strides} "
        "evaluation strides on the same gait noise for every tuner",
    )


# ---------------------------------------------------------------------------------- the job
def _tuner_name(block: TunerBlock) -> str:
    return block.entry_point if block.entry_point is not None else (block.name or "harmonic_q")


@subject_job
def tuner_run(entry: TunerEntry, seed: int) -> dict[str, Any]:
    """Train one tuner, then evaluate its recommended setting; record both."""
    plan, settings = entry.subject, entry.settings
    learning, outcome = settings.learning, settings.outcome
    condition: dict[str, Any] = {
        "tuner": entry.block.display,
        "tuner_name": _tuner_name(entry.block),
        "order": entry.order,
        "train_strides": entry.strides,
        "eval_strides": entry.eval_strides,
    }
    missing = {
        **condition,
        "train_falls": 0,
        "eval_falls": 0,
        "iterations": 0,
        "tuner_converged": False,
    }
    subject = SubjectSessions(plan, (entry.session,), missing=missing)
    target, walker = subject.open_walking(outcome.target)
    tuner = make_tuner(
        settings,
        seed=seed,
        target_deg=agent_target(outcome.target, target),
        block=entry.block,
    )
    phases = parameter_phases(learning.phases)
    width = state_width([learning.representation], learning.n_harmonics)
    log = SessionLog(target, phases, width)
    iterations, reason = train(
        tuner, walker, entry.strides, log, settings, extra={"phase": "train"}
    )
    trained = len(log)
    train_falls = int(sum(log.fell))
    evaluated = None
    if not reason:
        try:
            eval_walker = Walker(plan.subject, seed=plan.eval_seed)
        except WalkerError as error:
            reason = f"cannot walk for the evaluation: {error}"
        else:
            walked: list[Any] = []
            reason = agent_call(
                lambda: walked.extend(tuner.evaluate(eval_walker, entry.eval_strides))
            )
            for stride in walked:
                log.add_agent_row(stride, {"phase": "eval"})
            if not reason:
                evaluated = log.outcome(entry.eval_strides, start=trained)
    diagnostics = tuner.diagnostics()
    identity = {
        "subject_id": plan.subject_id,
        "session": entry.session,
        "arm_code": "",
        "tuner": entry.block.display,
    }
    row = session_row(
        plan,
        session=entry.session,
        period=entry.order,
        arm_code="",
        log=log,
        outcome=evaluated,
        reason=reason,
        extra={
            **condition,
            "train_falls": train_falls,
            "eval_falls": int(sum(log.fell[trained:])),
            "iterations": len(iterations),
            "tuner_converged": bool(diagnostics.converged),
        },
    )
    return trained_session_result(
        plan,
        row=row,
        log=log,
        identity=identity,
        iterations=iterations,
        batch_size=learning.batch_size,
        knee_curves=log.knee_curve(entry.eval_strides, start=trained) if evaluated else [],
        target=target,
        reason=reason,
    )


KIND = ProtocolKind(
    name=NAME,
    schema=TunerComparison,
    check=check,
    expand=expand,
    jobs={"tuner_run": tuner_run},
    allocate=allocate,
    describe=describe,
    tuner_blocks=tuner_blocks,
)
