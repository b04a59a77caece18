"""Run a study: expand the design, run its jobs on an executor, write the study folder.

:func:`run_study` is the whole of ``kneestudy run`` below the command line. It writes
``manifest.json`` (with ``finished_at: null``), ``subjects.csv`` and the sealed key first, then
runs the jobs not yet finished, writing each result as it arrives, then applies the study's
stopping rule for harm (``infra.stopping``), assembles the tables and completes the manifest
(with the SHA-256 of every sealed file and open table). A blinded crossover's job files are
sealed too (``sealed/jobs/``, padded to one size): each holds its arm's whole record. A
job that needs another's result (the pretrained runs need the pretraining) starts when that
result is in. Progress goes to a callback, one :class:`Progress` per finished job.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from kneestudy.infra import stopping
from kneestudy.protocols import folder_lock, inputs, manifest, storage
from kneestudy.protocols.design import Design, Job, expand
from kneestudy.protocols.executors import (
    Executor,
    NoWorkerError,
    TlsFiles,
    check_tls,
    make_executor,
)
from kneestudy.protocols.validation import LoadedProtocol, load_protocol


class StudyError(RuntimeError):
    """A job raised an error (a bug, not a discontinuation); the finished jobs are kept.

    Attributes:
        job_id: the failed job.
    """

    def __init__(self, message: str, job_id: str) -> None:
        super().__init__(message)
        self.job_id = job_id


@dataclass(frozen=True, slots=True)
class Progress:
    """Where a run stands, after a job finished (or at the start, ``job_id`` empty).

    Attributes:
        jobs_done: jobs finished, including those found done when resuming.
        jobs_total: jobs of the design.
        planned_done: planned strides of the finished jobs.
        planned_total: planned strides of all jobs.
        planned_this_run: planned strides of the jobs finished in this run.
        walked: strides walked by the jobs finished in this run.
        elapsed_s: wall time of this run so far, s.
        job_id: the job that just finished.
        discontinued: whether it was discontinued, and ``reason`` why.
        reason: the discontinuation reason.
        blinded: the study is blinded; a display must not show ``job_id``, since the order in
            which a crossover's jobs finish tells the agent's slower ones from the naive.
    """

    jobs_done: int
    jobs_total: int
    planned_done: int
    planned_total: int
    planned_this_run: int
    walked: int
    elapsed_s: float
    job_id: str = ""
    discontinued: bool = False
    reason: str = ""
    blinded: bool = False

    @property
    def strides_per_s(self) -> float:
        """Strides walked per second in this run."""
        return self.walked / self.elapsed_s if self.elapsed_s > 0 else 0.0

    @property
    def eta_s(self) -> float | None:
        """Seconds left at this run's pace (``None`` before the first job)."""
        if self.elapsed_s <= 0 or self.planned_this_run <= 0:
            return None
        remaining = self.planned_total - self.planned_done
        return remaining * self.elapsed_s / self.planned_this_run


@dataclass(frozen=True, slots=True)
class StudyResult:
    """What a run did.

    Attributes:
        out: the study folder.
        design: the study's design.
        jobs_run: jobs run now (the others were finished before).
        discontinued: jobs recorded as discontinuations, over the whole study.
        walked: strides walked now.
        elapsed_s: wall time, s.
        executor: executor name; ``workers`` its capacity.
        workers: jobs it ran at once.
    """

    out: Path
    design: Design
    jobs_run: int
    discontinued: int
    walked: int
    elapsed_s: float
    executor: str
    workers: int


def run_study(
    protocol: LoadedProtocol | str | Path,
    out: str | Path,
    *,
    executor: str = "process",
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: Callable[[Progress], None] | None = None,
    executor_factory: Callable[[], Executor] | None = None,
    allow_large: bool = False,
    tls: TlsFiles | None = None,
    allocation_secret: str | None = None,
    then: Callable[[StudyResult], None] | None = None,
) -> StudyResult:
    """Run (or resume) a study and write its folder.

    Args:
        protocol: a validated protocol, or a protocol file / shipped name.
        out: the study folder (created if needed).
        executor: ``serial``, ``process`` or ``dask``.
        workers: jobs at once (default: one per core; with a dask scheduler, its threads).
        scheduler: a dask scheduler address (``executor="dask"`` only).
        resume: continue a study in ``out``, skipping its finished jobs.
        progress: called after every finished job (and once at the start).
        executor_factory: makes the executor instead of ``executor``/``workers`` (tests).
        allow_large: run a design above ``protocols.design.MAX_PLANNED_STRIDES``.
        tls: the client's certificates for a ``tls://`` dask scheduler.
        allocation_secret: the 32 hex digits a blinded crossover draws its key from, to
            reproduce a study (``None``: a resumed study's sealed one, else a fresh one; see
            :mod:`protocols.design`).
        then: called with the result before the folder's lock is released (the CLI writes
            the report there, so that no ``--resume`` runs while it does); not called when a
            job failed.

    Returns:
        What the run did.

    Raises:
        InputError: an invalid protocol, a design above the size cap (without
            ``allow_large``), an ``out`` that holds another study (or any study without
            ``resume``), or bad executor options.
        StudyError: a job raised an error; finished jobs are kept for ``--resume``.

    Note:
        The ``process`` and ``dask`` executors start worker processes that import the main
        module: call ``run_study`` from a script under ``if __name__ == "__main__":``.
    """
    loaded = protocol if isinstance(protocol, LoadedProtocol) else load_protocol(protocol)
    folder = Path(out)
    folder_lock.check_study_folder(folder)
    if allocation_secret is None and resume:
        allocation_secret = storage.sealed_allocation_secret(folder)
    design = expand(loaded, allocation_secret=allocation_secret)
    design.check_size(allow_large=allow_large)
    check_tls(scheduler, tls)
    with folder_lock.FolderLock(folder):
        result = _run_locked(
            design,
            folder,
            executor=executor,
            workers=workers,
            scheduler=scheduler,
            resume=resume,
            progress=progress,
            executor_factory=executor_factory,
            tls=tls,
        )
        if then is not None:
            then(result)
        return result


def _run_locked(
    design: Design,
    folder: Path,
    *,
    executor: str,
    workers: int | None,
    scheduler: str | None,
    resume: bool,
    progress: Callable[[Progress], None] | None,
    executor_factory: Callable[[], Executor] | None,
    tls: TlsFiles | None,
) -> StudyResult:
    """:func:`run_study` once the folder's lock is held."""
    previous = storage.prepare_folder(folder, design, resume=resume)
    if previous is not None:
        inputs.check_unchanged(previous, design, str(folder))
    sealed = storage.is_sealed(design.kind)
    identity = storage.study_identity(design)
    results = storage.finished_jobs(
        folder, (job.job_id for job in design.jobs), sealed=sealed, study=identity
    )
    started_at = manifest.utc_now()
    start = time.perf_counter()
    pool = (
        executor_factory()
        if executor_factory
        else make_executor(executor, workers=workers, scheduler=scheduler, tls=tls)
    )
    with pool:
        manifest_args: dict[str, Any] = {
            "executor": pool.name,
            "workers": pool.capacity,
            "started_at": started_at,
            "previous": previous,
        }
        storage.write_start_files(folder, design)
        manifest.write_manifest(
            folder,
            manifest.build_manifest(
                design,
                finished_at=None,
                completed=len(results),
                discontinued=_discontinued(results),
                **manifest_args,
            ),
        )
        jobs_run, walked = _run_jobs(design, pool, folder, results, start, progress)
    outcome = _stopping(design, results)
    tables = results
    if outcome is not None and outcome.stopped_after_day is not None:
        day = outcome.stopped_after_day
        tables = {job_id: stopping.apply_stop(result, day) for job_id, result in results.items()}
    sealed_files = storage.assemble(folder, design, tables)
    storage.compact_jobs(folder, sealed=sealed)
    manifest.write_manifest(
        folder,
        manifest.build_manifest(
            design,
            finished_at=manifest.utc_now(),
            completed=len(results),
            discontinued=_discontinued(results),
            sealed_files=sealed_files,
            stopping=None if outcome is None else outcome.manifest_entry(),
            open_sha256=manifest.open_hashes(folder),
            **manifest_args,
        ),
    )
    return StudyResult(
        out=folder,
        design=design,
        jobs_run=jobs_run,
        discontinued=_discontinued(results),
        walked=walked,
        elapsed_s=time.perf_counter() - start,
        executor=pool.name,
        workers=pool.capacity,
    )


def _stopping(
    design: Design, results: dict[str, dict[str, Any]]
) -> stopping.StoppingOutcome | None:
    """The day-end checks of the study's stopping rule (``None`` without one)."""
    settings = design.loaded.settings
    threshold = settings.safety.stop_fall_rate_ratio
    if threshold is None or design.allocation_key is None:
        return None
    return stopping.check_days(
        (row for result in results.values() for row in result["sessions"]),
        design.allocation_key,
        days=settings.protocol.days,
        threshold=threshold,
        min_falls=settings.safety.stop_min_falls,
    )


def _discontinued(results: dict[str, dict[str, Any]]) -> int:
    return sum(1 for result in results.values() if result.get("discontinued"))


def _run_jobs(
    design: Design,
    pool: Executor,
    folder: Path,
    results: dict[str, dict[str, Any]],
    start: float,
    progress: Callable[[Progress], None] | None,
) -> tuple[int, int]:
    """Run the unfinished jobs, dependencies first; return (jobs run, strides walked)."""
    sealed = storage.is_sealed(design.kind)
    planned_total = sum(job.planned_strides for job in design.jobs)
    pending: list[Job] = [job for job in design.run_order() if job.job_id not in results]
    planned_done = planned_total - sum(job.planned_strides for job in pending)
    in_flight: dict[Any, Job] = {}
    jobs_run = walked = planned_this_run = 0

    def report(job: Job | None = None, result: dict[str, Any] | None = None) -> None:
        if progress is None:
            return
        progress(
            Progress(
                jobs_done=len(results),
                jobs_total=len(design.jobs),
                planned_done=planned_done,
                planned_total=planned_total,
                planned_this_run=planned_this_run,
                walked=walked,
                elapsed_s=time.perf_counter() - start,
                job_id="" if job is None else job.job_id,
                discontinued=bool(result and result.get("discontinued")),
                # A sealed study's reasons differ by arm (only an agent diverges): the display
                # gets none. Its jobs' finishing order differs by arm too (the agent's are
                # slower): ``blinded`` tells the display to name no job.
                reason="" if result is None or sealed else str(result.get("reason", "")),
                blinded=sealed,
            )
        )

    report()
    while pending or in_flight:
        ready = [job for job in pending if all(need in results for need in job.needs)]
        for job in ready[: max(0, pool.capacity - len(in_flight))]:
            pending.remove(job)
            inputs = {need: results[need] for need in job.needs}
            in_flight[pool.submit(job, inputs)] = job
        if not in_flight:  # cannot happen: every need is a job of the design
            raise StudyError("jobs wait for results that no job produces", pending[0].job_id)
        try:
            finished = pool.wait(list(in_flight))
        except NoWorkerError as error:
            waiting = len(in_flight) + len(pending)
            raise StudyError(
                f"{error} while {waiting} job{'s' if waiting != 1 else ''} wait "
                f"({len(in_flight)} submitted); the {len(results)} finished jobs are kept in "
                f"{storage.jobs_folder(folder, sealed=sealed)} (start a worker, then rerun "
                "with --resume)",
                "",
            ) from None
        for future in finished:
            job = in_flight.pop(future)
            try:
                result = future.result()
            except Exception as error:
                raise StudyError(
                    f"job {job.job_id} failed: {type(error).__name__}: {error}; the "
                    f"{len(results)} finished jobs are kept in "
                    f"{storage.jobs_folder(folder, sealed=sealed)} "
                    "(rerun with --resume)",
                    job.job_id,
                ) from error
            storage.write_job(
                folder, job.job_id, result, sealed=sealed, study=storage.study_identity(design)
            )
            results[job.job_id] = result
            jobs_run += 1
            walked += int(result.get("strides_walked", 0))
            planned_done += job.planned_strides
            planned_this_run += job.planned_strides
            report(job, result)
    return jobs_run, walked
