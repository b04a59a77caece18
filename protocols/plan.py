"""The parts of a design that every protocol kind builds from: seeds, subjects, jobs.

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
``RUN_ORDER`` (6)       0                                        a blinded design's job order
======================  =======================================  ============================

Paired conditions of one subject deliberately share seeds (common random numbers): both arms of
a crossover walk with the subject's gait noise (``day`` = session makes the days differ); the
pretrained and the scratch run, every step budget, and every representation share the gait noise
*and* the agent's exploration seed, so a paired difference measures the condition, not the noise.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from kneestudy.cohort import Subject
from kneestudy.learning.seeds import seed_word
from kneestudy.protocols.schema import LearningBlock, OutcomeBlock, SafetyBlock, TunerBlock

RANDOMISATION, WALKER, TARGET, EVALUATION, AGENT, RUN_ORDER = 1, 2, 3, 4, 5, 6

Role = Literal["test", "pretrain_pool"]


def child_seed(study_seed: int, purpose: int, *position: int) -> int:
    """The seed for ``purpose`` at ``position``: the 64-bit word
    (:func:`learning.seeds.seed_word`) of a ``SeedSequence`` child."""
    return seed_word(np.random.SeedSequence(study_seed, spawn_key=(purpose, *position)))


def child_rng(study_seed: int, purpose: int, *position: int) -> np.random.Generator:
    """A generator for ``purpose`` at ``position`` (see :func:`child_seed`)."""
    return np.random.default_rng(np.random.SeedSequence(study_seed, spawn_key=(purpose, *position)))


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
    """The protocol blocks every job needs.

    Attributes:
        tuner: the ``tuner`` block.
        tuner_path: the protocol file's folder, searched first for a tuner's entry point.
    """

    learning: LearningBlock
    outcome: OutcomeBlock
    safety: SafetyBlock
    tuner: TunerBlock = field(default_factory=TunerBlock)
    tuner_path: str = ""


@dataclass(frozen=True, slots=True)
class Job:
    """One independent unit of work.

    Attributes:
        job_id: unique, file-safe, and blind (``S001-A``, ``pretrain``, ``S002-b0250``).
        function: the name of its job function, one of its kind's
            (:attr:`protocols.kinds.ProtocolKind.jobs`).
        entry: its design entry, a frozen dataclass of its kind's module.
        seed: the agent's ``random_state`` (unused by agent-free jobs).
        needs: job ids whose results it takes as input.
        planned_strides: strides it walks if it is not discontinued.
    """

    job_id: str
    function: str
    entry: Any
    seed: int
    needs: tuple[str, ...] = ()
    planned_strides: int = 0
