"""Running one job: its kind's job function on ``(design entry, seed)``, BLAS pinned.

A job is a pure function ``(design entry, seed) -> plain data`` of its kind's module
(:mod:`protocols.kinds`), named by :attr:`protocols.plan.Job.function`; it builds its own
walkers and agent from its entry, never reads global state, and returns the plain data of
:mod:`protocols.job_results`, so any executor can run it and the result does not depend on where it
ran.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from kneestudy.protocols.kinds import job_function
from kneestudy.protocols.plan import Job


def run_job(job: Job, inputs: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """Run one job: its function on ``(entry, seed)`` and the results of the jobs it needs.

    BLAS runs single-threaded inside a job: OpenBLAS's results change in the last bits with its
    thread count, and the count differs between executors (a dask worker has one thread, this
    process one per core), so pinning it is what makes results byte-identical everywhere.
    Parallelism comes from running jobs side by side.

    Args:
        job: the job.
        inputs: results of ``job.needs``, by job id.

    Returns:
        The job's plain-data result.
    """
    from threadpoolctl import threadpool_limits

    function = job_function(job.function)
    with threadpool_limits(limits=1, user_api="blas"):
        if job.needs:
            needed = (inputs or {}).get(job.needs[0])
            return function(job.entry, job.seed, needed)
        return function(job.entry, job.seed)
