"""The dask executor says so when no worker is alive, instead of waiting silently."""

from __future__ import annotations

import time

import pytest

from infra.errors import InputError

distributed = pytest.importorskip("distributed")

from protocols import executors  # noqa: E402


@pytest.fixture
def empty_scheduler():
    """A dask scheduler with no worker."""
    cluster = distributed.LocalCluster(n_workers=0, dashboard_address=None, processes=False)
    yield cluster.scheduler_address
    cluster.close()


def test_a_scheduler_without_workers_is_refused_after_the_wait(empty_scheduler):
    start = time.monotonic()
    with pytest.raises(InputError, match="has no worker \\(waited 1 s\\); start one with"):
        executors.DaskExecutor(None, empty_scheduler, worker_wait_s=1.0)
    assert time.monotonic() - start < 30


def test_jobs_waiting_on_no_live_worker_stop_with_a_message(empty_scheduler, monkeypatch):
    monkeypatch.setattr(executors, "WORKER_POLL_S", 0.2)
    monkeypatch.setattr(
        distributed.Client, "wait_for_workers", lambda self, n, timeout=None: None
    )  # let the executor start on the empty scheduler, as if its workers had died since
    pool = executors.DaskExecutor(None, empty_scheduler, worker_wait_s=1.0)
    try:
        future = pool._client.submit(time.sleep, 0, pure=False)
        with pytest.raises(executors.NoWorkerError, match="no dask worker has been alive"):
            pool.wait([future])
    finally:
        pool.close()
