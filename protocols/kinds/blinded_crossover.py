"""``blinded_crossover``: daily sessions of each subject, half with the agent and half naive.

The arms are stored under the codes A/B; the code → arm key, drawn with the design, is written
only to ``sealed/allocation_key.json`` (the kind is sealed in the contract,
:data:`infra.study_folder.SEALED_KINDS`). One job per subject and arm code walks all of that
arm's days (:func:`crossover_arm`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from kneestudy.gait import WalkerError
from kneestudy.infra.crossover import primary_groups
from kneestudy.infra.errors import InputError
from kneestudy.learning.representation import state_width
from kneestudy.protocols.job_results import (
    identified,
    job_result,
    learning_curve_rows,
    session_row,
    target_rows,
)
from kneestudy.protocols.kinds.base import (
    Allocation,
    Draft,
    Fail,
    ProtocolKind,
    require_whole_batches,
    require_window,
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
from kneestudy.protocols.schema import MAX_DAYS, MAX_STRIDES, StudyProtocol, doc, require_int
from kneestudy.protocols.session_log import SessionLog
from kneestudy.protocols.sessions import (
    SubjectSessions,
    agent_target,
    make_tuner,
    parameter_phases,
    subject_job,
    subject_walker,
    train,
    walk_naive,
)

NAME = "blinded_crossover"

#: Above this many distinct mirror-image pairs (``C(days, days/2) / 2``; 6435 at 16 days) the
#: ``random_balanced`` design draws its pairs at random instead of enumerating them all (26
#: days have 5.2 million: enumerating them took 57 s and 1.5 GB).
MAX_ENUMERATED_PAIRS = 10_000

#: The codes arms are stored under.
ARM_CODES: tuple[str, str] = ("A", "B")
Arm = Literal["rl", "naive"]


@dataclass(frozen=True, slots=True, kw_only=True)
class BlindedCrossover:
    """Daily sessions, half with the agent adapting and half naive, under arm codes A/B.

    The agent of a subject continues from its previous agent day. The code → arm key is
    written only to ``sealed/allocation_key.json``.
    """

    kind: Literal["blinded_crossover"] = field(metadata=doc("the protocol kind"))
    days: int = field(
        default=4,
        metadata=doc(
            "sessions per subject, one a day; half in each arm", allowed=f"even, 2 to {MAX_DAYS}"
        ),
    )
    strides_per_day: int = field(
        default=500,
        metadata=doc(
            "strides per session",
            allowed="a multiple of learning.batch_size, >= outcome.window_strides",
        ),
    )
    design: Literal["abab", "random_balanced"] = field(
        default="random_balanced",
        metadata=doc(
            "sequence design: `abab` (alternating; half the subjects start with each code) or "
            "`random_balanced` (random orders with days/2 sessions per code, each order used "
            "with its mirror image so that every day has as many A as B sessions, ±1)"
        ),
    )

    def __post_init__(self) -> None:
        days = self.days
        if isinstance(days, bool) or not isinstance(days, int) or days < 2 or days % 2:
            raise InputError(f"must be an even integer >= 2, got {days!r}", field="days")
        require_int(self, "days", 2, MAX_DAYS)
        require_int(self, "strides_per_day", 1, MAX_STRIDES)


@dataclass(frozen=True, slots=True)
class CrossoverArmEntry:
    """All sessions of one subject in one arm of a blinded crossover.

    Attributes:
        subject: the subject.
        arm_code: the code the sessions are stored under (``A``/``B``).
        arm: what the code stands for; never written to an output.
        sessions: the 1-based sessions (days) of this arm, in order.
        strides_per_session: strides per session.
        settings: learning, outcome and safety blocks.
    """

    subject: SubjectPlan
    arm_code: str
    arm: Arm
    sessions: tuple[int, ...]
    strides_per_session: int
    settings: RunSettings


# ------------------------------------------------------------------------------- the design
def check(settings: StudyProtocol, fail: Fail) -> None:
    """A day is a whole number of learning batches and holds an outcome window."""
    protocol: BlindedCrossover = settings.protocol  # type: ignore[assignment]
    require_whole_batches(settings, fail, "strides_per_day", protocol.strides_per_day)
    require_window(settings, fail, "strides_per_day", protocol.strides_per_day)


def allocate(protocol: BlindedCrossover, n_subjects: int, study_seed: int) -> Allocation:
    """Every subject's balanced sequence of arm codes (open: ``sessions.csv`` shows them).

    Which code is the agent is not drawn here: the key comes from the study's allocation
    secret (``draw_key``), which the open folder does not hold.
    """
    sequences = crossover_sequences(
        n_subjects, protocol.days, protocol.design, child_rng(study_seed, RANDOMISATION, 0)
    )
    return Allocation(roles=("test",) * n_subjects, sequences=tuple(sequences))


def expand(draft: Draft) -> list[Job]:
    """One job per test subject and arm code (``S001-A``), in subject order."""
    protocol: BlindedCrossover = draft.protocol
    key = draft.allocation.key
    assert key is not None
    jobs: list[Job] = []
    for plan in draft.tests:
        for code in ARM_CODES:
            sessions = tuple(d + 1 for d, c in enumerate(plan.sequence) if c == code)
            entry = CrossoverArmEntry(
                plan,
                code,
                key[code],  # type: ignore[arg-type]
                sessions,
                protocol.strides_per_day,
                draft.run,
            )
            jobs.append(
                Job(
                    f"{plan.subject_id}-{code}",
                    "crossover_arm",
                    entry,
                    child_seed(draft.study_seed, AGENT, plan.index, 0),
                    planned_strides=len(sessions) * protocol.strides_per_day,
                )
            )
    return jobs


def describe(protocol: BlindedCrossover, plans: Sequence[SubjectPlan]) -> tuple[str, ...]:
    """How many sessions of each code every day has, and where the key is."""
    counts = {code: [0] * protocol.days for code in ARM_CODES}
    for plan in plans:
        for day, code in enumerate(plan.sequence):
            counts[code][day] += 1
    per_day = ", ".join(
        f"day {d + 1}: {counts['A'][d]} A / {counts['B'][d]} B" for d in range(protocol.days)
    )
    return (
        f"Sessions per code and day: {per_day}",
        "Arm codes A/B; the key is sealed in sealed/allocation_key.json",
    )


def design_warnings(protocol: BlindedCrossover, plans: Sequence[SubjectPlan]) -> tuple[str, ...]:
    """Where the primary analysis has no degree of freedom: one difference B - A per complete
    subject, tested with ``n - 1`` degrees of freedom where the sequences balance every period
    and with ``n - S`` otherwise (``n`` test subjects in ``S`` distinct sequences;
    :func:`infra.crossover.primary_groups`, the report's rule)."""
    tests = [plan for plan in plans if plan.role == "test"]
    groups = len(set(primary_groups([plan.sequence for plan in tests])))
    n = len(tests)
    if n >= 2 and n - groups >= 1:
        return ()
    return (
        f"{n} test subject(s) over {protocol.days} days leave the primary analysis "
        f"{max(n - groups, 0)} degree(s) of freedom; it needs at least 1 and will read "
        "'not estimable' (add subjects)",
    )


def crossover_sequences(
    n_subjects: int, days: int, design: str, rng: np.random.Generator
) -> list[str]:
    """Arm-code sequences for a crossover, balanced across subjects.

    Each sequence has ``days / 2`` sessions of each code. Sequences are dealt in mirror-image
    pairs (``AABB``/``BBAA``), so every complete pair puts one A and one B on each day: each day
    has as many A as B sessions (one more of either with an odd number of subjects). ``abab``
    deals only ``ABAB...``/``BABA...``; ``random_balanced`` cycles through every distinct
    sequence's pair in a random order (above :data:`MAX_ENUMERATED_PAIRS` pairs, distinct pairs
    drawn at random). Pairs are then dealt to subjects in a random order.

    Args:
        n_subjects: number of subjects.
        days: sessions per subject (even).
        design: ``abab`` or ``random_balanced``.
        rng: the randomisation generator.

    Returns:
        One sequence per subject, in subject order.
    """
    half = days // 2
    if design == "abab":
        pairs = [("AB" * half, "BA" * half)]
    elif math.comb(days, half) // 2 > MAX_ENUMERATED_PAIRS:
        return _sampled_sequences(n_subjects, days, rng)
    else:
        pairs = []
        for positions in itertools.combinations(range(days), half):
            sequence = "".join("A" if d in positions else "B" for d in range(days))
            mirror = sequence.translate(str.maketrans("AB", "BA"))
            if sequence < mirror:
                pairs.append((sequence, mirror))
    slots: list[str] = []
    while len(slots) < n_subjects:
        for p in rng.permutation(len(pairs)):
            first, second = pairs[int(p)]
            if rng.random() < 0.5:
                first, second = second, first
            slots += [first, second]
    slots = slots[: max(n_subjects, 0)]
    return [slots[int(i)] for i in rng.permutation(len(slots))]


def _sampled_sequences(n_subjects: int, days: int, rng: np.random.Generator) -> list[str]:
    """``random_balanced`` when its distinct pairs are too many to enumerate: distinct pairs
    drawn at random (a random arrangement of ``days / 2`` A's and its mirror image), dealt like
    the enumerated ones (each pair's order by a coin, then the subjects' order at random)."""
    half = days // 2
    seen: set[str] = set()
    slots: list[str] = []
    while len(slots) < n_subjects:
        sequence = "".join(rng.permutation(list("A" * half + "B" * half)))
        mirror = sequence.translate(str.maketrans("AB", "BA"))
        first, second = min(sequence, mirror), max(sequence, mirror)
        if first in seen:
            continue
        seen.add(first)
        if rng.random() < 0.5:
            first, second = second, first
        slots += [first, second]
    slots = slots[: max(n_subjects, 0)]
    return [slots[int(i)] for i in rng.permutation(len(slots))]


def allocation_key(rng: np.random.Generator) -> dict[str, str]:
    """The sealed key: which code is the agent (``rl``) and which the naive controller."""
    if rng.random() < 0.5:
        return {"A": "rl", "B": "naive"}
    return {"A": "naive", "B": "rl"}


# ---------------------------------------------------------------------------------- the job
@subject_job
def crossover_arm(entry: CrossoverArmEntry, seed: int) -> dict[str, Any]:
    """All sessions of one subject in one crossover arm.

    The agent arm keeps one agent across its days, each day continuing where the last one
    stopped; the naive arm walks with the naive controller. Each day is a fresh walker on the
    subject's gait noise with ``day`` = session. After a discontinuation the arm's later
    sessions are recorded as not walked.
    """
    plan, settings = entry.subject, entry.settings
    learning, outcome = settings.learning, settings.outcome
    phases = parameter_phases(learning.phases)
    width = state_width([learning.representation], learning.n_harmonics)
    sessions, strides, curves_rows, knee_rows = [], [], [], []
    subject = SubjectSessions(plan, entry.sessions, arm_code=entry.arm_code, periods=True)
    target = subject.target(outcome.target)
    agent = None
    if entry.arm == "rl":
        agent = make_tuner(settings, seed=seed, target_deg=agent_target(outcome.target, target))
    first_be = math.nan
    stopped = ""

    def not_walked(session: int, reason: str) -> None:
        sessions.append(
            session_row(
                plan,
                session=session,
                period=session,
                arm_code=entry.arm_code,
                log=None,
                outcome=None,
                reason=reason,
            )
        )

    for session in entry.sessions:
        identity = {"subject_id": plan.subject_id, "session": session, "arm_code": entry.arm_code}
        if stopped:
            not_walked(session, f"not walked: {stopped}")
            continue
        log = SessionLog(target, phases, width)
        try:
            walker = subject_walker(plan, day=session)
        except WalkerError as error:
            stopped = f"cannot walk on day {session}: {error}"
            not_walked(session, stopped)
            continue
        if agent is not None:
            iterations, reason = train(agent, walker, entry.strides_per_session, log, settings)
            if iterations and not math.isfinite(first_be):
                first_be = float(iterations[0]["bellman_error"])
            curves_rows += identified(
                learning_curve_rows(
                    iterations, log, batch_size=learning.batch_size, first_bellman_error=first_be
                ),
                identity,
            )
        else:
            reason = walk_naive(
                walker,
                entry.strides_per_session,
                log,
                settings,
                representation=learning.representation,
            )
        if reason:
            stopped = f"day {session}: {reason}"
        sessions.append(
            session_row(
                plan,
                session=session,
                period=session,
                arm_code=entry.arm_code,
                log=log,
                outcome=log.outcome(outcome.window_strides),
                reason=reason,
            )
        )
        strides.append(log.columns(identity))
        knee_rows += identified(log.knee_curve(outcome.window_strides), identity)
    return job_result(
        sessions=sessions,
        strides=strides,
        learning_curves=curves_rows,
        knee_curves=knee_rows,
        targets=target_rows(plan.subject_id, target),
        reason=stopped,
    )


KIND = ProtocolKind(
    name=NAME,
    schema=BlindedCrossover,
    check=check,
    expand=expand,
    jobs={"crossover_arm": crossover_arm},
    allocate=allocate,
    draw_key=allocation_key,
    describe=describe,
    design_warnings=design_warnings,
)
