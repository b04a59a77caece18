"""Where jobs run: in this process, in a process pool, or on a dask.distributed cluster.

Every executor has the same small interface: :meth:`Executor.submit` a job (with the results
of the jobs it needs) and get a future; :meth:`Executor.wait` for at least one of several
futures; :meth:`Executor.close`. ``capacity`` is how many jobs to keep in flight. Jobs are pure
and pin BLAS to one thread (:func:`protocols.jobs.run_job`), so which executor ran a job never
changes its result; the runner writes every result itself, so workers need no access to the
study folder.

* ``serial``: one job at a time in this process (a job runs when it is waited for).
* ``process`` (default): a ``ProcessPoolExecutor`` of ``spawn``-ed workers, one per core.
  A worker exits when the runner that started it dies, so a killed run leaves no orphans
  computing.
* ``dask``: ``dask.distributed``; ``scheduler`` is the address of a running scheduler
  (``tcp://host:8786``), otherwise a ``LocalCluster`` of ``workers`` single-threaded worker
  processes. Needs the ``dask`` extra (``pip install 'kneestudy[dask]'``); remote workers need
  kneestudy installed. A scheduler runs whatever any client that reaches it submits, on every
  worker, and sees the jobs, which carry a blinded study's arm allocation: giving an address
  means trusting everyone who can reach it. Across machines use a ``tls://`` scheduler with
  certificates (:class:`TlsFiles`, or dask's own ``distributed.comm.tls`` configuration), which
  encrypts the traffic and admits only holders of a certificate the CA signed. The local
  cluster listens on 127.0.0.1 only.
"""

from __future__ import annotations

import concurrent.futures
import logging
import multiprocessing
import os
import sys
import threading
import time
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from kneestudy.infra.errors import InputError
from kneestudy.infra.yamlfile import read_bytes
from kneestudy.protocols.design import Job
from kneestudy.protocols.jobs import run_job

EXECUTORS: tuple[str, ...] = ("serial", "process", "dask")


def default_workers() -> int:
    """One worker per core available to this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


class Executor:
    """Runs jobs; see the module docstring.

    Attributes:
        name: ``serial``, ``process`` or ``dask``.
        capacity: jobs to keep in flight.
    """

    name = "serial"
    capacity = 1

    def submit(self, job: Job, inputs: Mapping[str, Any]) -> Any:
        """Start ``job``; return a future whose ``result()`` is the job's result."""
        raise NotImplementedError

    def wait(self, futures: Sequence[Any]) -> set[Any]:
        """Block until at least one of ``futures`` is done; return those done."""
        raise NotImplementedError

    def close(self, *, cancel: bool = False) -> None:
        """Release the workers (``cancel``: drop jobs not yet started)."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close(cancel=exc[0] is not None)


class SerialExecutor(Executor):
    """One job at a time in this process; a job runs when :meth:`wait` reaches it."""

    name = "serial"
    capacity = 1

    def __init__(self) -> None:
        self._queue: list[tuple[concurrent.futures.Future, Job, Mapping[str, Any]]] = []

    def submit(self, job: Job, inputs: Mapping[str, Any]) -> concurrent.futures.Future:
        future: concurrent.futures.Future = concurrent.futures.Future()
        self._queue.append((future, job, inputs))
        return future

    def wait(self, futures: Sequence[Any]) -> set[Any]:
        done = {f for f in futures if f.done()}
        if done:
            return done
        for index, (future, job, inputs) in enumerate(self._queue):
            if future in futures:
                del self._queue[index]
                try:
                    future.set_result(run_job(job, inputs))
                except Exception as error:  # handed to the runner via the future
                    future.set_exception(error)
                return {future}
        raise RuntimeError("wait() on futures this executor did not submit")


def _watch_parent(parent_pid: int) -> None:
    """In a worker: exit as soon as the runner that started it is gone."""
    while True:
        if os.getppid() != parent_pid:
            os._exit(1)
        time.sleep(1.0)


def _init_worker(parent_pid: int) -> None:
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()


class ProcessExecutor(Executor):
    """A pool of ``workers`` spawned worker processes."""

    name = "process"

    def __init__(self, workers: int) -> None:
        self.capacity = workers
        self._pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(os.getpid(),),
        )

    def submit(self, job: Job, inputs: Mapping[str, Any]) -> concurrent.futures.Future:
        return self._pool.submit(run_job, job, inputs)

    def wait(self, futures: Sequence[Any]) -> set[Any]:
        done, _ = concurrent.futures.wait(futures, return_when=concurrent.futures.FIRST_COMPLETED)
        return set(done)

    def close(self, *, cancel: bool = False) -> None:
        self._pool.shutdown(wait=not cancel, cancel_futures=cancel)


#: Seconds a dask run waits for a live worker (at the start, and whenever every worker is gone)
#: before it says so and stops.
WORKER_WAIT_S = 60.0
#: Seconds between checks for live workers while jobs are in flight.
WORKER_POLL_S = 5.0


class NoWorkerError(RuntimeError):
    """No dask worker has been alive for :data:`WORKER_WAIT_S` while jobs wait."""


@dataclass(frozen=True, slots=True)
class TlsFiles:
    """The client's TLS files for a ``tls://`` dask scheduler (PEM).

    Attributes:
        ca_file: the certificate authority that signed the scheduler's and workers' certificates.
        cert_file: this client's certificate (it may hold the private key too).
        key_file: this client's private key, if not in ``cert_file``.
    """

    ca_file: Path
    cert_file: Path
    key_file: Path | None = None

    def check(self) -> None:
        """Refuse, before any work, a file that is missing, unreadable or not a regular file.

        Raises:
            InputError: naming the option and the file.
        """
        options = (
            ("--tls-ca-file", self.ca_file),
            ("--tls-cert", self.cert_file),
            ("--tls-key", self.key_file),
        )
        for option, path in options:
            if path is None:
                continue
            try:
                read_bytes(path)
            except InputError as error:
                raise InputError(str(error), field=option) from None

    def security(self) -> Any:
        """The ``distributed.Security`` of a client that requires encryption."""
        from distributed.security import Security

        return Security(
            tls_ca_file=str(self.ca_file),
            tls_client_cert=str(self.cert_file),
            tls_client_key=None if self.key_file is None else str(self.key_file),
            require_encryption=True,
        )


class DaskExecutor(Executor):
    """Jobs on a ``dask.distributed`` cluster: a scheduler's, or a fresh ``LocalCluster``."""

    name = "dask"

    def __init__(
        self,
        workers: int | None,
        scheduler: str | None,
        *,
        worker_wait_s: float = WORKER_WAIT_S,
        tls: TlsFiles | None = None,
    ) -> None:
        self.worker_wait_s = worker_wait_s
        try:
            import distributed
        except ImportError:
            raise InputError(
                "needs dask.distributed; install the extra: pip install 'kneestudy[dask]'",
                field="--executor dask",
            ) from None
        self._distributed = distributed
        self._cluster = None
        if scheduler:
            # Without TlsFiles, dask's configuration (distributed.comm.tls) still applies.
            security = None if tls is None else tls.security()
            if security is None and scheduler.startswith("tls://") and not _tls_configured():
                raise InputError(
                    f"{scheduler!r} is a tls:// scheduler: give the client's certificates "
                    "(--tls-ca-file, --tls-cert) or dask's distributed.comm.tls configuration",
                    field="--scheduler",
                )
            try:
                self._client = distributed.Client(scheduler, timeout="10s", security=security)
            except (OSError, TimeoutError, ValueError) as error:
                raise InputError(
                    f"cannot reach the dask scheduler {scheduler!r}: {error}", field="--scheduler"
                ) from None
            if not self._client.nthreads():  # say so before the wait, not after it
                print(
                    f"waiting up to {self.worker_wait_s:g} s for a worker of the dask scheduler "
                    f"{scheduler} (start one with 'dask worker {scheduler}')",
                    file=sys.stderr,
                    flush=True,
                )
            try:
                self._client.wait_for_workers(1, timeout=self.worker_wait_s)
            except TimeoutError:
                self._client.close()
                raise InputError(
                    f"the dask scheduler {scheduler!r} has no worker (waited "
                    f"{self.worker_wait_s:g} s); start one with 'dask worker {scheduler}'",
                    field="--scheduler",
                ) from None
            threads = sum(self._client.nthreads().values())
            self.capacity = workers or max(1, threads)
        else:
            n = workers or default_workers()
            self._cluster = distributed.LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
            self._client = distributed.Client(self._cluster)
            self.capacity = n

    @property
    def address(self) -> str:
        """The scheduler's address."""
        return str(self._client.scheduler.address)

    def submit(self, job: Job, inputs: Mapping[str, Any]) -> Any:
        key = f"kneestudy-{job.job_id}-{uuid.uuid4().hex[:8]}"
        return self._client.submit(run_job, job, inputs, pure=False, key=key)

    def wait(self, futures: Sequence[Any]) -> set[Any]:
        """The finished futures; raises :class:`NoWorkerError` once no worker has been alive
        for ``worker_wait_s`` (a cluster whose workers all died waits for nothing)."""
        alone_since = None
        while True:
            try:
                done, _ = self._distributed.wait(
                    list(futures), timeout=WORKER_POLL_S, return_when="FIRST_COMPLETED"
                )
                return set(done)
            except TimeoutError:
                pass
            if self._client.nthreads():
                alone_since = None
                continue
            now = time.monotonic()
            alone_since = alone_since or now
            if now - alone_since >= self.worker_wait_s:
                raise NoWorkerError(
                    f"no dask worker has been alive for {self.worker_wait_s:g} s on {self.address}"
                )

    def close(self, *, cancel: bool = False) -> None:
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def _tls_configured() -> bool:
    """Whether dask's configuration gives this client a TLS context."""
    from distributed.security import Security

    return Security().get_connection_args("client").get("ssl_context") is not None


def make_executor(
    name: str,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    tls: TlsFiles | None = None,
) -> Executor:
    """The executor ``name`` with ``workers`` workers (default: one per core).

    Raises:
        InputError: an unknown name, ``workers < 1``, ``scheduler`` without dask, TLS files
            without a ``tls://`` scheduler, dask not installed or its scheduler unreachable.
    """
    if name not in EXECUTORS:
        raise InputError(f"must be one of {', '.join(EXECUTORS)}, got {name!r}", field="--executor")
    if workers is not None and workers < 1:
        raise InputError(f"must be >= 1, got {workers}", field="--workers")
    if scheduler and name != "dask":
        raise InputError(f"needs --executor dask, got --executor {name}", field="--scheduler")
    check_tls(scheduler, tls)
    if name == "serial":
        return SerialExecutor()
    if name == "process":
        return ProcessExecutor(workers or default_workers())
    return DaskExecutor(workers, scheduler, tls=tls)


def check_tls(scheduler: str | None, tls: TlsFiles | None) -> None:
    """Refuse TLS files without a ``tls://`` scheduler, or unreadable ones.

    Raises:
        InputError: one line naming the option.
    """
    if tls is None:
        return
    if not scheduler:
        raise InputError("needs --scheduler tls://HOST:PORT", field="--tls-ca-file")
    if not scheduler.startswith("tls://"):
        raise InputError(
            f"needs a tls:// scheduler address, got {scheduler!r}", field="--tls-ca-file"
        )
    tls.check()
