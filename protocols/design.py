"""Expand a validated protocol into its design: subjects, randomisation, seeds and jobs.

:func:`expand` is the same for every kind: it draws or reads the cohort, lets the kind allocate
its subjects (roles, crossover sequences: ``ProtocolKind.allocate``), gives every subject its
seeds (:mod:`protocols.plan` documents them) and asks the kind for its jobs
(``ProtocolKind.expand``). So a design, and every job's result, depends only on the protocol
(and, for a blinded kind, its allocation secret), not on the executor, the worker count or the
order the jobs run in.

A blinded kind's key (which code is the agent) is drawn from an **allocation secret**, 128
random bits, not from the study seed: the seed is open (the protocol text is in
``manifest.json``), and a key drawn from it could be recomputed by anyone who reads the folder.
The secret is drawn from the operating system's entropy for a new study and sealed beside the
key (``sealed/allocation_key.json``'s ``nonce``); a resumed run reads it back, and a study is
reproduced byte for byte by passing it again (``kneestudy run --allocation-secret``), as a
trial's randomisation list is kept by its unblinded statistician.
"""

from __future__ import annotations

import dataclasses
import json
import re
import secrets
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kneestudy.cohort import Cohort, generate
from kneestudy.cohort.screening import Screening
from kneestudy.infra.errors import CombinedInputError, InputError
from kneestudy.protocols.kinds import KINDS, CohortSize, Draft
from kneestudy.protocols.plan import (
    EVALUATION,
    RUN_ORDER,
    TARGET,
    WALKER,
    Job,
    RunSettings,
    SubjectPlan,
    child_seed,
)
from kneestudy.protocols.validation import LoadedProtocol


@dataclass(frozen=True, slots=True)
class Design:
    """The expanded design of a study.

    Attributes:
        loaded: the validated protocol.
        cohort: the cohort as drawn or read (every subject, pool included).
        subjects: the design's subjects, in cohort order.
        allocation_key: ``{"A": "rl" | "naive", "B": ...}`` of a sealed kind (crossovers),
            else ``None``.
        jobs: the jobs, in design order (the order of every output table).
        key_nonce: the allocation secret the key was drawn from, 32 hex digits, written into
            the key file beside the key (crossovers): the key cannot be recomputed from the open
            study seed, and the file's SHA-256 in the open manifest cannot be matched against
            the only two possible keys; empty otherwise.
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

    def run_order(self) -> tuple[Job, ...]:
        """The order the runner submits the jobs in (their results do not depend on it).

        A blinded design's jobs run in an order drawn from its allocation secret: in design
        order, the k-th job a live console reports done would be a known subject and code, and
        its time (an agent's jobs are slower) would name the agent's code. Other designs run in
        design order.
        """
        if not self.key_nonce:
            return self.jobs
        rng = np.random.default_rng(child_seed(int(self.key_nonce, 16), RUN_ORDER, 0))
        return tuple(self.jobs[i] for i in rng.permutation(len(self.jobs)))

    def seeds(self) -> dict[str, object]:
        """Every seed of the design as plain data (for the open manifest).

        A blinded design's subject seeds are drawn from its allocation secret and are not
        listed (``"subjects": "sealed"``): the sealed key file's secret gives them back.
        """
        study_seed = self.loaded.settings.study.seed
        subjects: dict[str, object] | str = {
            plan.subject_id: {
                "walker": plan.walker_seed,
                "target": plan.target_seed,
                "evaluation": plan.eval_seed,
            }
            for plan in self.subjects
        }
        return {
            "study": study_seed,
            "cohort": study_seed,
            "subjects": "sealed" if self.key_nonce else subjects,
            "jobs": {job.job_id: job.seed for job in self.jobs},
        }

    def allocation_key_bytes(self) -> bytes | None:
        """The exact bytes of ``sealed/allocation_key.json`` (``None`` if there is no key):
        ``{"A": ..., "B": ..., "nonce": ...}``."""
        if self.allocation_key is None:
            return None
        sealed = {**self.allocation_key, "nonce": self.key_nonce}
        return (json.dumps(sealed, indent=2, sort_keys=True, allow_nan=False) + "\n").encode()

    @property
    def planned_strides(self) -> int:
        """Strides the design plans in all (every job's, warm-ups not counted)."""
        return sum(job.planned_strides for job in self.jobs)

    def estimated_hours(self, workers: int = 1) -> float:
        """Rough wall time on ``workers`` cores at :data:`STRIDES_PER_S_PER_CORE`, hours."""
        return self.planned_strides / (STRIDES_PER_S_PER_CORE * max(workers, 1)) / 3600.0

    def check_size(self, *, allow_large: bool = False) -> None:
        """Refuse a design above :data:`MAX_PLANNED_STRIDES` unless ``allow_large``.

        Raises:
            InputError: the planned strides, the estimated time and how to run it anyway.
        """
        total = self.planned_strides
        if total <= MAX_PLANNED_STRIDES or allow_large:
            return
        raise InputError(
            f"plans {total:,} strides, about {_duration(self.estimated_hours())} on one core "
            f"at {STRIDES_PER_S_PER_CORE} strides/s; above the cap of {MAX_PLANNED_STRIDES:,} "
            "strides. Shrink the design, or pass --allow-large to run it anyway",
            source=str(self.loaded.path),
        )

    def warnings(self) -> tuple[str, ...]:
        """What makes the design too small for its kind's primary analysis (may be empty)."""
        settings = self.loaded.settings
        return KINDS[settings.kind].design_warnings(settings.protocol, self.subjects)

    def describe(self) -> str:
        """A text description: subjects, sequences and jobs (what ``kneestudy validate`` prints)."""
        settings = self.loaded.settings
        lines = [
            f"{self.loaded.path}: valid {settings.kind} protocol '{settings.study.name}' "
            f"(seed {settings.study.seed})",
            f"Subjects: {len(self.subjects)}",
        ]
        for plan in self.subjects:
            s = plan.subject
            parts = [
                f"  {plan.subject_id}  {s.sex:<6}  {s.age_y:4.1f} y  {s.height_m:.2f} m  "
                f"{s.mass_kg:5.1f} kg  {s.amputation_side} prosthesis"
            ]
            if plan.role != "test":
                parts.append(f"  {plan.role}")
            if plan.sequence:
                parts.append(f"  sequence {plan.sequence}")
            lines.append("".join(parts))
        lines += KINDS[settings.kind].describe(settings.protocol, self.subjects)
        lines += [f"Warning: {text}" for text in self.warnings()]
        total = self.planned_strides
        lines.append(
            f"Jobs: {len(self.jobs)}, {total} strides planned (about "
            f"{_duration(self.estimated_hours())} on one core at {STRIDES_PER_S_PER_CORE} "
            "strides/s)"
        )
        if total > MAX_PLANNED_STRIDES:
            lines.append(
                f"Warning: above the cap of {MAX_PLANNED_STRIDES:,} planned strides; "
                "kneestudy run refuses it without --allow-large"
            )
        for job in self.jobs:
            after = f"  after {', '.join(job.needs)}" if job.needs else ""
            lines.append(f"  {job.job_id:<16} {job.planned_strides:>7} strides{after}")
        return "\n".join(lines)


#: Strides per second one core walks in a study, learning included (the quickstart serially on
#: a 2-core machine: 1,600 strides plus warm-ups in about 24 s with the report); for estimates.
STRIDES_PER_S_PER_CORE = 70
#: Most planned strides ``kneestudy run`` starts without ``--allow-large`` (about 20 hours on
#: one core): a typo such as ``strides_per_day: 100000`` should not start a months-long run.
MAX_PLANNED_STRIDES = 5_000_000


def _duration(hours: float) -> str:
    """``hours`` in the largest fitting unit: ``40 s``, ``12 min``, ``3.5 h``, ``41 days``, ``6.2
    years``."""
    if hours < 2.0 / 60.0:
        return f"{hours * 3600:.0f} s"
    if hours < 1.0:
        return f"{hours * 60:.0f} min"
    if hours < 48.0:
        return f"{hours:.1f} h"
    if hours < 24 * 730:
        return f"{hours / 24:.0f} days"
    return f"{hours / 24 / 365.25:.1f} years"


# ---------------------------------------------------------------------------------- expansion
#: An allocation secret: 128 bits as 32 lower-case hex digits.
SECRET_PATTERN = re.compile(r"[0-9a-f]{32}")


def new_allocation_secret() -> str:
    """A fresh allocation secret from the operating system's entropy (32 hex digits)."""
    return secrets.token_hex(16)


def check_allocation_secret(secret: str, field: str = "--allocation-secret") -> str:
    """``secret`` if it is 32 hex digits (lower-cased).

    Raises:
        InputError: it is not.
    """
    text = str(secret).strip().lower()
    if not SECRET_PATTERN.fullmatch(text):
        raise InputError(
            "must be 32 hex digits (the nonce of a study's sealed/allocation_key.json)",
            field=field,
        )
    return text


def expand(loaded: LoadedProtocol, *, allocation_secret: str | None = None) -> Design:
    """Expand a validated protocol into its design.

    Args:
        loaded: from :func:`protocols.validation.load_protocol`.
        allocation_secret: 32 hex digits a blinded kind draws its key from (``None``: a fresh
            one, so the key is unknown to anyone without the sealed key file); ignored by
            open-label kinds.

    Returns:
        The design; the same protocol and allocation secret always give the same design.

    Raises:
        InputError: the cohort cannot be drawn or read, or has the wrong size; a malformed
            ``allocation_secret``.
    """
    settings = loaded.settings
    kind = KINDS[settings.kind]
    protocol = settings.protocol
    cohort = _cohort(loaded, kind.cohort_size(protocol))
    run = RunSettings(
        settings.learning,
        settings.outcome,
        settings.safety,
        settings.tuner,
        str(Path(loaded.base_dir).resolve()),
    )
    seed = settings.study.seed
    allocation = kind.allocate(protocol, len(cohort), seed)
    if kind.draw_key is not None:
        secret = (
            new_allocation_secret()
            if allocation_secret is None
            else check_allocation_secret(allocation_secret)
        )
        key_rng = np.random.default_rng(np.random.SeedSequence(int(secret, 16)))
        allocation = dataclasses.replace(allocation, key=kind.draw_key(key_rng), nonce=secret)
    # A blinded kind's subjects walk on seeds drawn from the allocation secret too: from the open
    # study seed, anyone could re-simulate a subject's naive sessions and find them, bit for
    # bit, in sessions.csv, which would name the naive code.
    subject_root = int(allocation.nonce, 16) if allocation.nonce else seed
    plans = tuple(
        SubjectPlan(
            subject=subject,
            index=index,
            role=allocation.roles[index],
            walker_seed=child_seed(subject_root, WALKER, index),
            target_seed=child_seed(subject_root, TARGET, index),
            eval_seed=child_seed(subject_root, EVALUATION, index),
            sequence=allocation.sequences[index],
        )
        for index, subject in enumerate(cohort)
    )
    jobs = kind.expand(Draft(protocol, plans, allocation, run, seed))
    return Design(loaded, cohort, plans, allocation.key, tuple(jobs), key_nonce=allocation.nonce)


def _cohort(loaded: LoadedProtocol, size: CohortSize | None) -> Cohort:
    """The cohort drawn from the spec or read from the CSV; ``size``: what the kind needs."""
    settings = loaded.settings
    block = settings.cohort
    needed = None if size is None else size.n
    if loaded.cohort_csv is None:
        return generate(loaded.cohort_spec, block.n or needed or 0, seed=settings.study.seed)
    path = loaded.cohort_csv
    try:
        if path.suffix.lower() in (".yaml", ".yml"):
            cohort = Cohort.from_yaml(path)
        else:
            cohort = Cohort.from_csv(path)
    except InputError as error:
        located = [
            InputError(single.message, source=str(path), field=single.field)
            if single.source is None
            else single
            for single in error.errors
        ]
        raise CombinedInputError.of(
            [loaded.error(f"points to {single}", "cohort.csv") for single in located]
        ) from None
    n = block.n if block.n is not None else len(cohort)
    if n > len(cohort):
        raise loaded.error(f"must be <= {len(cohort)}, the subjects in {path}, got {n}", "cohort.n")
    if size is not None and n != size.n:
        raise loaded.error(
            f"must hold {size.formula} = {size.n} subjects (set cohort.n), got {n}",
            "cohort.csv",
        )
    if n == len(cohort):
        return cohort
    return Cohort(cohort[:n], Screening.none(n), seed=cohort.seed, spec=cohort.spec)


def design_order(jobs: Sequence[Job]) -> dict[str, int]:
    """Position of each job id in the design."""
    return {job.job_id: position for position, job in enumerate(jobs)}
