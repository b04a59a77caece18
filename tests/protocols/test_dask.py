"""The dask executor says so when no worker is alive, instead of waiting silently."""

from __future__ import annotations

import shutil
import subprocess
import time

import pytest

from kneestudy.infra.errors import InputError

distributed = pytest.importorskip("distributed")

from kneestudy.protocols import executors  # noqa: E402


@pytest.fixture
def empty_scheduler():
    """A dask scheduler with no worker."""
    cluster = distributed.LocalCluster(n_workers=0, dashboard_address=None, processes=False)
    yield cluster.scheduler_address
    cluster.close()


def test_a_scheduler_without_workers_is_refused_after_the_wait(
    empty_scheduler, monkeypatch, capsys
):
    # The wait is bounded by what is asked of dask, not by a clock: the executor must hand
    # ``worker_wait_s`` to dask's wait as its timeout (an unbounded wait fails here at once).
    timeouts = []
    real_wait = distributed.Client.wait_for_workers

    def wait_for_workers(self, n_workers, timeout=None):
        timeouts.append(timeout)
        assert timeout is not None, "the executor waits for a worker without a timeout"
        return real_wait(self, n_workers, timeout=timeout)

    monkeypatch.setattr(distributed.Client, "wait_for_workers", wait_for_workers)
    with pytest.raises(InputError, match="has no worker \\(waited 1 s\\); start one with"):
        executors.DaskExecutor(None, empty_scheduler, worker_wait_s=1.0)
    assert timeouts == [1.0]
    # the wait is announced before it starts, not only when it has run out
    assert f"waiting up to 1 s for a worker of the dask scheduler {empty_scheduler}" in (
        capsys.readouterr().err
    )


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


# ------------------------------------------------------------------------------------ TLS
def _openssl(*args: str, cwd) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True)


@pytest.fixture(scope="module")
def certificates(tmp_path_factory):
    """A test CA and one certificate it signed for the scheduler, worker and client (PEM)."""
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed")
    folder = tmp_path_factory.mktemp("tls")
    _openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out",
             "ca.pem", "-days", "2", "-subj", "/CN=kneestudy test CA", cwd=folder)  # fmt: skip
    _openssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", "node.key", "-out", "node.csr",
             "-subj", "/CN=localhost", cwd=folder)  # fmt: skip
    (folder / "san.ext").write_text("subjectAltName=IP:127.0.0.1,DNS:localhost\n")
    _openssl("x509", "-req", "-in", "node.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
             "-CAcreateserial", "-out", "node.pem", "-days", "2", "-extfile", "san.ext",
             cwd=folder)  # fmt: skip
    return folder


@pytest.fixture
def tls_scheduler(certificates):
    """A ``tls://`` local cluster that requires encryption, with one in-process worker."""
    from distributed.security import Security

    ca, cert, key = (str(certificates / name) for name in ("ca.pem", "node.pem", "node.key"))
    security = Security(
        tls_ca_file=ca,
        tls_scheduler_cert=cert,
        tls_scheduler_key=key,
        tls_worker_cert=cert,
        tls_worker_key=key,
        tls_client_cert=cert,
        tls_client_key=key,
        require_encryption=True,
    )
    cluster = distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        protocol="tls://",
        security=security,
        dashboard_address=None,
    )
    yield cluster.scheduler_address
    cluster.close()


def test_a_study_runs_on_a_tls_scheduler_with_the_client_s_certificates(
    tls_scheduler, certificates, tiny_protocol, serial_study, tmp_path
):
    from kneestudy.protocols.runner import run_study

    from .conftest import TINY_SECRET
    from .test_runner import same_files

    assert tls_scheduler.startswith("tls://")
    tls = executors.TlsFiles(
        certificates / "ca.pem", certificates / "node.pem", certificates / "node.key"
    )
    run_study(
        tiny_protocol,
        tmp_path / "s",
        executor="dask",
        scheduler=tls_scheduler,
        tls=tls,
        allocation_secret=TINY_SECRET,
    )
    assert same_files(serial_study, tmp_path / "s") == []


def test_a_tls_scheduler_without_the_client_s_certificates_is_one_line(
    tls_scheduler, certificates, tmp_path
):
    with pytest.raises(InputError, match="is a tls:// scheduler: give the client's certificates"):
        executors.DaskExecutor(None, tls_scheduler, worker_wait_s=1.0)
    # Certificates that the scheduler's CA did not sign are refused in the handshake.
    _openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "other.key", "-out",
             "other.pem", "-days", "2", "-subj", "/CN=other", cwd=tmp_path)  # fmt: skip
    stranger = executors.TlsFiles(tmp_path / "other.pem", tmp_path / "other.pem",
                                  tmp_path / "other.key")  # fmt: skip
    with pytest.raises(InputError, match="cannot reach the dask scheduler"):
        executors.DaskExecutor(None, tls_scheduler, worker_wait_s=1.0, tls=stranger)


def test_tls_files_need_a_tls_scheduler_and_readable_files(certificates, tmp_path):
    tls = executors.TlsFiles(certificates / "ca.pem", certificates / "node.pem")
    with pytest.raises(InputError, match="needs --scheduler tls://HOST:PORT"):
        executors.check_tls(None, tls)
    with pytest.raises(InputError, match="needs a tls:// scheduler address, got 'tcp://h:1'"):
        executors.check_tls("tcp://h:1", tls)
    missing = executors.TlsFiles(certificates / "ca.pem", tmp_path / "gone.pem")
    with pytest.raises(InputError, match=r"^--tls-cert .*gone\.pem: file not found$"):
        executors.check_tls("tls://h:1", missing)
