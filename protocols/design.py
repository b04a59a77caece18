"""Expand a validated protocol into its design: subjects, randomisation, seeds and jobs.

Seeds: the cohort is drawn with ``study.seed`` itself (so ``kneestudy cohort --seed`` gives the
same subjects); every other seed is the first 64-bit word of
``numpy.random.SeedSequence(study.seed, spawn_key=(purpose, *position))``, keyed by what it
is for and by its position in the design, never by run order. So a design, and every job's
result, depends only on the protocol, not on the executor, the worker count or the order the
jobs run in. Purposes:

======================  =======================================  ============================
purpose                 position                                 seeds
======================  =======================================  ============================
``RANDOMISATION`` (1)   0: crossover sequences, 1: the sealed     the design's random draws
                        key, 2: the test / pretrain-pool split,
                        3: the sealed key's nonce
``WALKER`` (2)          subject index in the cohort              the subject's gait noise
``TARGET`` (3)          subject index                            the contralateral target walk
``EVALUATION`` (4)      subject index                            ``step_budget`` evaluations
``AGENT`` (5)           (subject index, run) or (``POOL``, 0)    agent exploration
======================  =======================================  ============================

Paired conditions of one subject deliberately share seeds (common random numbers): both arms of
a crossover walk with the subject's gait noise (``day`` = session makes the days differ); the
pretrained and the scratch run, every step budget, and every representation share the gait noise
*and* the agent's exploration seed, so a paired difference measures the condition, not the noise.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from cohort import Cohort, Subject, generate
from cohort.screening import Screening
from infra.errors import InputError
from learning.seeds import seed_word
from protocols.schema import (
    BlindedCrossover,
    ConvergenceBlock,
    LearningBlock,
    OutcomeBlock,
    PretrainedVsScratch,
    RepresentationComparison,
    SafetyBlock,
    StepBudget,
)
from protocols.validation import LoadedProtocol

RANDOMISATION, WALKER, TARGET, EVALUATION, AGENT = 1, 2, 3, 4, 5
#: Position key of the pretraining agent's seed.
POOL = 1_000_000

#: The codes arms are stored under.
ARM_CODES: tuple[str, str] = ("A", "B")
Arm = Literal["rl", "naive"]
Role = Literal["test", "pretrain_pool"]


def child_seed(study_seed: int, purpose: int, *position: int) -> int:
    """The seed for ``purpose`` at ``position``: the 64-bit word
    (:func:`learning.seeds.seed_word`) of a ``SeedSequence`` child."""
    return seed_word(np.random.SeedSequence(study_seed, spawn_key=(purpose, *position)))


def child_rng(study_seed: int, purpose: int, *position: int) -> np.random.Generator:
    """A generator for ``purpose`` at ``position`` (see :func:`child_seed`)."""
    return np.random.default_rng(np.random.SeedSequence(study_seed, spawn_key=(purpose, *position)))


# ------------------------------------------------------------------------------ design entries
@dataclass(frozen=True, slots=True)
class SubjectPlan:
    """One subject of the design and its seeds.

    Attributes:
        subject: the cohort member.
        index: 0-based position in the cohort.
        role: ``test`` or ``pretrain_pool``.
        walker_seed: seed of the subject's gait noise (``gait.Walker(seed=...)``).
        target_seed: seed of the walk that measures a contralateral target.
        eval_seed: seed of the walker of ``step_budget`` evaluations.
        sequence: the crossover arm-code sequence (``ABBA``); empty otherwise.
    """

    subject: Subject
    index: int
    role: Role
    walker_seed: int
    target_seed: int
    eval_seed: int
    sequence: str = ""

    @property
    def subject_id(self) -> str:
        """The subject's identifier, e.g. ``S001``."""
        return self.subject.subject_id


@dataclass(frozen=True, slots=True)
class RunSettings:
    """The protocol blocks every job needs."""

    learning: LearningBlock
    outcome: OutcomeBlock
    safety: SafetyBlock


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


@dataclass(frozen=True, slots=True)
class StepBudgetEntry:
    """One subject trained for one budget, then evaluated greedily (and naive, for reference)."""

    subject: SubjectPlan
    session: int
    budget_strides: int
    eval_strides: int
    settings: RunSettings


@dataclass(frozen=True, slots=True)
class RepresentationEntry:
    """One subject trained with one state representation."""

    subject: SubjectPlan
    session: int
    representation: str
    strides: int
    settings: RunSettings


Entry = (
    CrossoverArmEntry | PretrainEntry | PretrainedRunEntry | StepBudgetEntry | RepresentationEntry
)


@dataclass(frozen=True, slots=True)
class Job:
    """One independent unit of work.

    Attributes:
        job_id: unique, file-safe, and blind (``S001-A``, ``pretrain``, ``S002-b0250``).
        function: the job function in :mod:`protocols.jobs` that runs it.
        entry: its design entry.
        seed: the agent's ``random_state`` (unused by agent-free jobs).
        needs: job ids whose results it takes as input.
        planned_strides: strides it walks if it is not discontinued.
    """

    job_id: str
    function: str
    entry: Entry
    seed: int
    needs: tuple[str, ...] = ()
    planned_strides: int = 0


@dataclass(frozen=True, slots=True)
class Design:
    """The expanded design of a study.

    Attributes:
        loaded: the validated protocol.
        cohort: the cohort as drawn or read (every subject, pool included).
        subjects: the design's subjects, in cohort order.
        allocation_key: ``{"A": "rl" | "naive", "B": ...}`` for crossovers, else ``None``.
        jobs: the jobs, in design order (the order of every output table).
        key_nonce: 32 hex digits written into the key file beside the key (crossovers), so
            that its SHA-256 in the open manifest cannot be matched against the only two
            possible keys; empty otherwise.
    """

    loaded: LoadedProtocol
    cohort: Cohort
    subjects: tuple[SubjectPlan, ...]
    allocation_key: dict[str, str] | None
    jobs: tuple[Job, ...]
    key_nonce: str = ""

    @property
    def kind(self) -> str:
        """The protocol kind."""
        return self.loaded.settings.kind

    def seeds(self) -> dict[str, object]:
        """Every seed of the design as plain data (for the manifest)."""
        study_seed = self.loaded.settings.study.seed
        return {
            "study": study_seed,
            "cohort": study_seed,
            "subjects": {
                plan.subject_id: {
                    "walker": plan.walker_seed,
                    "target": plan.target_seed,
                    "evaluation": plan.eval_seed,
                }
                for plan in self.subjects
            },
            "jobs": {job.job_id: job.seed for job in self.jobs},
        }

    def allocation_key_bytes(self) -> bytes | None:
        """The exact bytes of ``sealed/allocation_key.json`` (``None`` if there is no key):
        ``{"A": ..., "B": ..., "nonce": ...}``."""
        if self.allocation_key is None:
            return None
        sealed = {**self.allocation_key, "nonce": self.key_nonce}
        return (json.dumps(sealed, indent=2, sort_keys=True) + "\n").encode()

    def describe(self) -> str:
        """A text description: subjects, sequences and jobs (what ``kneestudy validate`` prints)."""
        settings = self.loaded.settings
        lines = [
            f"{self.loaded.path}: valid {settings.kind} protocol '{settings.study.name}' "
            f"(seed {settings.study.seed})",
            f"Subjects: {len(self.subjects)}",
        ]
        crossover = settings.kind == "blinded_crossover"
        for plan in self.subjects:
            s = plan.subject
            parts = [
                f"  {plan.subject_id}  {s.sex:<6}  {s.age_y:4.1f} y  {s.height_m:.2f} m  "
                f"{s.mass_kg:5.1f} kg  {s.amputation_side} prosthesis"
            ]
            if plan.role != "test":
                parts.append(f"  {plan.role}")
            if crossover:
                parts.append(f"  sequence {plan.sequence}")
            lines.append("".join(parts))
        if crossover:
            counts = {code: [0] * settings.protocol.days for code in ARM_CODES}
            for plan in self.subjects:
                for day, code in enumerate(plan.sequence):
                    counts[code][day] += 1
            per_day = ", ".join(
                f"day {d + 1}: {counts['A'][d]} A / {counts['B'][d]} B"
                for d in range(settings.protocol.days)
            )
            lines.append(f"Sessions per code and day: {per_day}")
            lines.append("Arm codes A/B; the key is sealed in sealed/allocation_key.json")
        total = sum(job.planned_strides for job in self.jobs)
        lines.append(f"Jobs: {len(self.jobs)}, {total} strides planned")
        for job in self.jobs:
            after = f"  after {', '.join(job.needs)}" if job.needs else ""
            lines.append(f"  {job.job_id:<16} {job.planned_strides:>7} strides{after}")
        return "\n".join(lines)


# ---------------------------------------------------------------------------------- expansion
def expand(loaded: LoadedProtocol) -> Design:
    """Expand a validated protocol into its design.

    Args:
        loaded: from :func:`protocols.validation.load_protocol`.

    Returns:
        The design; the same protocol always gives the same design.

    Raises:
        InputError: the cohort cannot be drawn or read, or has the wrong size.
    """
    settings = loaded.settings
    cohort = _cohort(loaded)
    protocol = settings.protocol
    run = RunSettings(settings.learning, settings.outcome, settings.safety)
    seed = settings.study.seed
    roles: list[Role] = ["test"] * len(cohort)
    if isinstance(protocol, PretrainedVsScratch):
        order = child_rng(seed, RANDOMISATION, 2).permutation(len(cohort))
        for index in order[protocol.test_subjects :]:
            roles[int(index)] = "pretrain_pool"
    sequences = [""] * len(cohort)
    key: dict[str, str] | None = None
    nonce = ""
    if isinstance(protocol, BlindedCrossover):
        sequences = crossover_sequences(
            len(cohort), protocol.days, protocol.design, child_rng(seed, RANDOMISATION, 0)
        )
        key = allocation_key(child_rng(seed, RANDOMISATION, 1))
        nonce = child_rng(seed, RANDOMISATION, 3).bytes(16).hex()
    plans = tuple(
        SubjectPlan(
            subject=subject,
            index=index,
            role=roles[index],
            walker_seed=child_seed(seed, WALKER, index),
            target_seed=child_seed(seed, TARGET, index),
            eval_seed=child_seed(seed, EVALUATION, index),
            sequence=sequences[index],
        )
        for index, subject in enumerate(cohort)
    )
    tests = [plan for plan in plans if plan.role == "test"]
    jobs: list[Job] = []
    if isinstance(protocol, BlindedCrossover):
        assert key is not None
        for plan in tests:
            for code in ARM_CODES:
                sessions = tuple(d + 1 for d, c in enumerate(plan.sequence) if c == code)
                entry = CrossoverArmEntry(
                    plan,
                    code,
                    key[code],
                    sessions,
                    protocol.strides_per_day,
                    run,  # type: ignore[arg-type]
                )
                jobs.append(
                    Job(
                        f"{plan.subject_id}-{code}",
                        "crossover_arm",
                        entry,
                        child_seed(seed, AGENT, plan.index, 0),
                        planned_strides=len(sessions) * protocol.strides_per_day,
                    )
                )
    elif isinstance(protocol, PretrainedVsScratch):
        pool = tuple(plan for plan in plans if plan.role == "pretrain_pool")
        pretrain = protocol.pretrain
        jobs.append(
            Job(
                "pretrain",
                "pretrain",
                PretrainEntry(pool, pretrain.strides_per_subject, run),
                child_seed(seed, AGENT, POOL, 0),
                planned_strides=len(pool) * pretrain.strides_per_subject,
            )
        )
        for plan in tests:
            for session, init in enumerate(("pretrained", "scratch"), start=1):
                entry = PretrainedRunEntry(
                    plan, session, init, protocol.budget_strides, protocol.convergence, run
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
    elif isinstance(protocol, StepBudget):
        width = len(str(max(protocol.budgets)))
        for plan in tests:
            for session, budget in enumerate(protocol.budgets, start=1):
                entry = StepBudgetEntry(plan, session, budget, protocol.eval_strides, run)
                jobs.append(
                    Job(
                        f"{plan.subject_id}-b{budget:0{width}d}",
                        "step_budget_run",
                        entry,
                        child_seed(seed, AGENT, plan.index, 0),
                        planned_strides=budget + 2 * protocol.eval_strides,
                    )
                )
    elif isinstance(protocol, RepresentationComparison):
        for plan in tests:
            for session, representation in enumerate(protocol.representations, start=1):
                entry = RepresentationEntry(plan, session, representation, protocol.strides, run)
                jobs.append(
                    Job(
                        f"{plan.subject_id}-{representation}",
                        "representation_run",
                        entry,
                        child_seed(seed, AGENT, plan.index, 0),
                        planned_strides=protocol.strides,
                    )
                )
    return Design(loaded, cohort, plans, key, tuple(jobs), key_nonce=nonce)


def crossover_sequences(
    n_subjects: int, days: int, design: str, rng: np.random.Generator
) -> list[str]:
    """Arm-code sequences for a crossover, balanced across subjects.

    Each sequence has ``days / 2`` sessions of each code. Sequences are dealt in mirror-image
    pairs (``AABB``/``BBAA``), so every complete pair puts one A and one B on each day: each day
    has as many A as B sessions (one more of either with an odd number of subjects). ``abab``
    deals only ``ABAB...``/``BABA...``; ``random_balanced`` cycles through every distinct
    sequence's pair in a random order. Pairs are then dealt to subjects in a random order.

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


def allocation_key(rng: np.random.Generator) -> dict[str, str]:
    """The sealed key: which code is the agent (``rl``) and which the naive controller."""
    if rng.random() < 0.5:
        return {"A": "rl", "B": "naive"}
    return {"A": "naive", "B": "rl"}


def _cohort(loaded: LoadedProtocol) -> Cohort:
    settings = loaded.settings
    block = settings.cohort
    protocol = settings.protocol
    needed: int | None = None
    if isinstance(protocol, PretrainedVsScratch):
        needed = protocol.test_subjects + protocol.pretrain.pool_size
    if loaded.cohort_csv is None:
        return generate(loaded.cohort_spec, block.n or needed or 0, seed=settings.study.seed)
    path = loaded.cohort_csv
    try:
        if path.suffix.lower() in (".yaml", ".yml"):
            cohort = Cohort.from_yaml(path)
        else:
            cohort = Cohort.from_csv(path)
    except InputError as error:
        if error.source is None:
            error = InputError(error.message, source=str(path), field=error.field)
        raise error from None
    n = block.n if block.n is not None else len(cohort)
    if n > len(cohort):
        raise loaded.error(f"must be <= {len(cohort)}, the subjects in {path}, got {n}", "cohort.n")
    if needed is not None and n != needed:
        raise loaded.error(
            f"must hold protocol.test_subjects + protocol.pretrain.pool_size = {needed} "
            f"subjects (set cohort.n), got {n}",
            "cohort.csv",
        )
    if n == len(cohort):
        return cohort
    return Cohort(cohort[:n], Screening.none(n), seed=cohort.seed, spec=cohort.spec)


def design_order(jobs: Sequence[Job]) -> dict[str, int]:
    """Position of each job id in the design."""
    return {job.job_id: position for position, job in enumerate(jobs)}
