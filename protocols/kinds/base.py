"""The interface of a protocol kind: :class:`ProtocolKind`, and the defaults most kinds use.

A kind is one module of :mod:`protocols.kinds` that builds one ``ProtocolKind``: the dataclass
of its ``protocol:`` block, the checks that span blocks, how a design randomises its subjects
and which jobs it has, the job functions, and the tables it adds to the study folder. Its
columns are the contract's (:mod:`infra.study_folder`, by the kind's name), so that reports
read them without importing ``protocols``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from kneestudy.infra import study_folder as contract
from kneestudy.infra.errors import InputError
from kneestudy.protocols.plan import Job, Role, RunSettings, SubjectPlan
from kneestudy.protocols.schema import StudyProtocol
from kneestudy.protocols.sessions import JobFunction

#: ``fail(message, field_path)``: the ``InputError`` about a field path, located at its line in
#: the protocol file, for the caller to raise (``raise fail("must be ...", "protocol.days")``).
Fail = Callable[[str, str], InputError]


@dataclass(frozen=True, slots=True)
class Allocation:
    """What a design draws before its jobs, one entry per cohort subject (cohort order).

    Attributes:
        roles: each subject's role (``test`` or ``pretrain_pool``).
        sequences: each subject's arm-code sequence (``ABBA``; empty where not randomised).
        key: the sealed ``{"A": "rl" | "naive", "B": ...}`` of a blinded kind, else ``None``
            (set by :func:`protocols.design.expand` from the allocation secret).
        nonce: the allocation secret, 32 hex digits, written beside the key (see
            :class:`protocols.design.Design`).
    """

    roles: tuple[Role, ...]
    sequences: tuple[str, ...]
    key: dict[str, str] | None = None
    nonce: str = ""


@dataclass(frozen=True, slots=True)
class CohortSize:
    """A cohort size that a kind's block fixes.

    Attributes:
        n: the number of subjects.
        formula: how the block gives it, as messages name it
            (``protocol.test_subjects + protocol.pretrain.pool_size``).
    """

    n: int
    formula: str


@dataclass(frozen=True, slots=True)
class ExtraTable:
    """A table only one kind writes: the rows its jobs return under ``result_key``.

    Attributes:
        result_key: the key of the job results that holds the rows.
        table: the contract's table (file and columns).
        once: the table is the same in every job that returns it (the reference ranges of a
            validation study): the first such job's rows, in design order, are written.
    """

    result_key: str
    table: contract.Table
    once: bool = False


@dataclass(frozen=True, slots=True)
class Draft:
    """The design before its jobs: what a kind's ``expand`` builds the jobs from.

    Attributes:
        protocol: the kind's ``protocol:`` block.
        plans: every cohort subject's plan, in cohort order (pool subjects included).
        allocation: what the kind's ``allocate`` drew.
        run: the learning, outcome and safety blocks every job needs.
        study_seed: ``study.seed``, the root of every job's seed.
    """

    protocol: Any
    plans: tuple[SubjectPlan, ...]
    allocation: Allocation
    run: RunSettings
    study_seed: int

    @property
    def tests(self) -> tuple[SubjectPlan, ...]:
        """The test subjects' plans, in cohort order."""
        return tuple(plan for plan in self.plans if plan.role == "test")


def every_subject_tested(protocol: Any, n_subjects: int, study_seed: int) -> Allocation:
    """The allocation of a kind that draws nothing: every subject a test subject."""
    return Allocation(roles=("test",) * n_subjects, sequences=("",) * n_subjects)


def no_cohort_size(protocol: Any) -> CohortSize | None:
    """For kinds whose block does not fix the cohort size (``cohort.n`` gives it)."""
    return None


def no_description(protocol: Any, plans: Sequence[SubjectPlan]) -> tuple[str, ...]:
    """For kinds with nothing to add to ``kneestudy validate``'s description."""
    return ()


def fewer_than_two_subjects(protocol: Any, plans: Sequence[SubjectPlan]) -> tuple[str, ...]:
    """The warning every kind shares: paired analyses and t intervals need 2 test subjects."""
    n = sum(plan.role == "test" for plan in plans)
    if n >= 2:
        return ()
    return (
        f"{n} test subject(s): the report's paired analyses, t intervals and mixed models need "
        "at least 2 and will read 'not estimable'",
    )


def the_tuner_block(settings: StudyProtocol) -> tuple[tuple[str, Any], ...]:
    """For kinds that run the protocol's one ``tuner`` block."""
    return (("tuner", settings.tuner),)


def require_saving_tuner(cls: type, block: Any, settings: StudyProtocol, fail: Fail) -> None:
    """A ``ProtocolKind.check_tuner``: the tuner must save and reload (pretraining).

    Raises:
        InputError: the tuner cannot be saved and reloaded.
    """
    if block.is_harmonic_q:
        return
    if not (getattr(cls, "supports_saving", False) and callable(getattr(cls, "load", None))):
        raise fail(
            f"tuner {block.display!r} cannot be saved and reloaded, which a {settings.kind} "
            "needs for its pretrained runs",
            "tuner",
        )


def any_tuner(cls: type, block: Any, settings: StudyProtocol, fail: Fail) -> None:
    """A ``ProtocolKind.check_tuner`` for kinds that run any tuner."""


@dataclass(frozen=True, slots=True)
class ProtocolKind:
    """One protocol kind: its block, its design, its jobs and its tables.

    Attributes:
        name: the ``protocol.kind`` that selects it, one of the contract's kinds.
        schema: the frozen dataclass of its ``protocol:`` block (checks its own fields).
        check: ``check(settings, fail)``: the checks that span blocks (a session must be a
            whole number of learning batches, ...); raises ``fail(message, field_path)``.
        expand: ``expand(draft)``: the jobs of the design (:class:`Draft`), in the order of
            every output table.
        jobs: its job functions by the name a :class:`~protocols.plan.Job` gives
            (``Job.function``); unique across kinds.
        allocate: ``allocate(protocol, n_subjects, study_seed)``: roles and crossover
            sequences.
        draw_key: ``draw_key(rng)``: the sealed key of a blinded kind, drawn from the study's
            allocation secret (:func:`protocols.design.expand`), never from the study seed;
            ``None`` for open-label kinds.
        cohort_size: ``cohort_size(protocol)``: the cohort size its block fixes, if any.
        describe: ``describe(protocol, plans)``: lines it adds to the design's description.
        design_warnings: ``design_warnings(protocol, plans)``: what makes the design too small
            for its primary analysis (``kneestudy validate`` prints each as a warning).
        extra_tables: tables only this kind writes (``pretraining.csv``).
        state_representations: the representations whose widest state pads ``state_*`` in
            ``strides.parquet``; ``None``: the ``learning.representation``.
        tuner_blocks: ``tuner_blocks(settings)``: the ``(field path, TunerBlock)`` pairs of
            the tuners it runs, checked before anything runs (default: the ``tuner`` block).
        check_tuner: ``check_tuner(cls, block, settings, fail)``: what the kind needs of a
            resolved tuner class beyond the interface (that it saves, ...).
    """

    name: str
    schema: type
    check: Callable[[StudyProtocol, Fail], None]
    expand: Callable[[Draft], list[Job]]
    jobs: Mapping[str, JobFunction]
    allocate: Callable[[Any, int, int], Allocation] = every_subject_tested
    draw_key: Callable[[np.random.Generator], dict[str, str]] | None = None
    cohort_size: Callable[[Any], CohortSize | None] = no_cohort_size
    describe: Callable[[Any, Sequence[SubjectPlan]], tuple[str, ...]] = no_description
    design_warnings: Callable[[Any, Sequence[SubjectPlan]], tuple[str, ...]] = (
        fewer_than_two_subjects
    )
    extra_tables: tuple[ExtraTable, ...] = ()
    state_representations: tuple[str, ...] | None = None
    tuner_blocks: Callable[[StudyProtocol], tuple[tuple[str, Any], ...]] = the_tuner_block
    check_tuner: Callable[[type, Any, StudyProtocol, Fail], None] = any_tuner

    @property
    def contract(self) -> contract.KindContract:
        """Its record in the study-folder contract (columns, sealing, its own tables)."""
        return contract.CONTRACTS[self.name]

    @property
    def sealed(self) -> bool:
        """Whether its arm-revealing outputs go to ``sealed/`` (its contract says)."""
        return self.contract.sealed

    @property
    def session_conditions(self) -> tuple[contract.Column, ...]:
        """The columns ``sessions.csv`` adds for it (its contract's, in file order)."""
        return self.contract.session_columns

    @property
    def identifying(self) -> tuple[str, ...]:
        """Its condition columns that identify a session in the per-stride and per-iteration
        tables (its contract's)."""
        return self.contract.identifying

    @property
    def stride_conditions(self) -> tuple[contract.Column, ...]:
        """Its condition columns of ``strides.parquet``: the identifying ones, then those of
        the strides only (``phase``)."""
        typed = {column.name: column for column in self.session_conditions}
        return (
            *(typed[name] for name in self.identifying),
            *self.contract.stride_columns,
        )


# ------------------------------------------------------------------ checks across the blocks
def require_whole_batches(settings: StudyProtocol, fail: Fail, name: str, value: int) -> None:
    """``protocol.<name>`` must be a whole number of learning batches.

    Raises:
        InputError: it is not.
    """
    batch = settings.learning.batch_size
    if value % batch:
        raise fail(
            f"must be a multiple of learning.batch_size ({batch}), got {value}", f"protocol.{name}"
        )


def require_window(settings: StudyProtocol, fail: Fail, name: str, value: int) -> None:
    """``protocol.<name>`` must hold an outcome window of strides.

    Raises:
        InputError: it does not.
    """
    window = settings.outcome.window_strides
    if value < window:
        raise fail(f"must be >= outcome.window_strides ({window}), got {value}", f"protocol.{name}")


def require_harmonic_q(settings: StudyProtocol, fail: Fail, why: str) -> None:
    """The ``tuner`` block must be the paper's agent (``harmonic_q``).

    Raises:
        InputError: another tuner is named.
    """
    if not settings.tuner.is_harmonic_q:
        raise fail(
            f"must be harmonic_q for a {settings.kind} ({why}), got {settings.tuner.display!r}",
            "tuner",
        )
