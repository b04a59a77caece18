"""Running studies: identical bytes across executors, blinding, kill and resume, the kinds."""

from __future__ import annotations

import gzip
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest

from kneestudy.cli import main
from kneestudy.gait import WalkerError
from kneestudy.infra import study_folder as contract
from kneestudy.infra.errors import InputError
from kneestudy.protocols import load_protocol, run_study
from kneestudy.protocols.storage import compacted_job_path, read_job
from kneestudy.protocols.tables import OPEN_STRIDE_COLUMNS, session_columns
from kneestudy.reports.blinding import unseal
from kneestudy.reports.study import load_study
from tests.reports.synthetic import pooled_knee_curves

from .conftest import REPO, TINY_CROSSOVER, TINY_SECRET, write

#: Files compared byte for byte between runs (the manifest differs: times, executor).
COMPARED = (
    "subjects.csv",
    "sessions.csv",
    "strides.parquet",
    "knee_curves.csv",
    "target_knee.csv",
    "sealed/allocation_key.json",
    "sealed/learning_curves.csv",
    "sealed/strides_detail.parquet",
    "sealed/discontinuations.csv",
    "sealed/knee_curves.csv",
)
#: The open files of a blinded crossover, and its sealed ones.
OPEN = (
    "manifest.json",
    "subjects.csv",
    "sessions.csv",
    "strides.parquet",
    "knee_curves.csv",
    "target_knee.csv",
)
SEALED = (
    "sealed/allocation_key.json",
    "sealed/learning_curves.csv",
    "sealed/strides_detail.parquet",
    "sealed/discontinuations.csv",
    "sealed/knee_curves.csv",
)


def same_files(a: Path, b: Path, names=COMPARED) -> list[str]:
    """Names of the files that differ between two study folders."""
    return [name for name in names if (a / name).read_bytes() != (b / name).read_bytes()]


# ------------------------------------------------------------------------------ executors
def test_serial_study_has_every_file_of_the_contract(serial_study):
    for name in (*OPEN, *SEALED):
        assert (serial_study / name).is_file(), name
    assert not (serial_study / "learning_curves.csv").exists()
    assert not (serial_study / "allocation_key.json").exists()
    assert not (serial_study / "jobs").exists()  # the job files are sealed too
    assert len(list((serial_study / "sealed" / "jobs").glob("*.json.gz"))) == 6  # compacted
    manifest = json.loads((serial_study / "manifest.json").read_text())
    assert manifest["protocol"]["kind"] == "blinded_crossover"
    assert manifest["protocol"]["text"] == TINY_CROSSOVER
    assert manifest["finished_at"] is not None
    assert manifest["jobs"] == {"total": 6, "completed": 6, "discontinued": 0}
    assert manifest["executor"] == "serial"
    import hashlib

    key_bytes = (serial_study / "sealed" / "allocation_key.json").read_bytes()
    assert manifest["allocation_key_sha256"] == hashlib.sha256(key_bytes).hexdigest()
    assert manifest["sealed"] == {
        name: hashlib.sha256((serial_study / name).read_bytes()).hexdigest() for name in SEALED
    }
    key = json.loads(key_bytes)
    assert sorted(key) == ["A", "B", "nonce"] and re.fullmatch(r"[0-9a-f]{32}", key["nonce"])
    assert manifest["protocol"]["settings"]["learning"]["gamma"] == 0.7
    sessions = pd.read_csv(serial_study / "sessions.csv")
    assert list(sessions.columns) == list(session_columns("blinded_crossover"))
    assert len(sessions) == 3 * 2
    assert (sessions.period == sessions.session).all()
    assert set(sessions.arm_code) == {"A", "B"}
    assert sessions.discontinued.dtype == bool
    strides = pq.read_table(serial_study / "strides.parquet").to_pandas()
    assert len(strides) == 3 * 2 * 20
    assert list(strides.columns) == list(OPEN_STRIDE_COLUMNS)
    detail = pq.read_table(serial_study / "sealed" / "strides_detail.parquet").to_pandas()
    assert list(detail.columns[:4]) == ["subject_id", "session", "arm_code", "stride"]
    assert {"swe_stiffness_nm_per_rad", "exploring", "state_0", "state_12", "cost"} <= set(
        detail.columns
    )
    keys = ["subject_id", "session", "arm_code", "stride"]
    assert detail[keys].equals(strides[keys])  # row for row the same strides
    curves = pd.read_csv(serial_study / "sealed" / "learning_curves.csv")
    agent = next(code for code, arm in key.items() if arm == "rl")
    assert set(curves.arm_code) == {agent} and len(curves) == 3 * 2  # 20 strides: 2 batches
    # the session outcome is the mean over the last window of non-fallen strides
    first = sessions.iloc[0]
    rows = detail[(detail.subject_id == first.subject_id) & (detail.session == first.session)]
    expected = rows[~rows.fell].knee_rmse_deg.iloc[-10:].mean()
    assert first.knee_rmse_deg == pytest.approx(expected, rel=1e-12)
    knees = pd.read_csv(serial_study / "sealed" / "knee_curves.csv")
    assert len(knees) == 6 * 101 and knees.cycle_pct.max() == 100
    pooled = pd.read_csv(serial_study / "knee_curves.csv")  # per subject, both codes
    assert len(pooled) == 3 * 101 and set(pooled.n_sessions) == {2}
    targets = pd.read_csv(serial_study / "target_knee.csv")
    assert len(targets) == 3 * 101


@pytest.mark.parametrize("executor", ["process", "dask"])
def test_executors_give_identical_bytes(executor, serial_study, tiny_protocol, tmp_path):
    if executor == "dask":
        pytest.importorskip("distributed")
    out = tmp_path / executor
    result = run_study(
        tiny_protocol, out, executor=executor, workers=2, allocation_secret=TINY_SECRET
    )
    assert result.workers == 2
    assert same_files(serial_study, out) == []
    for job in result.design.jobs:
        assert (
            compacted_job_path(out, job.job_id, sealed=True).read_bytes()
            == compacted_job_path(serial_study, job.job_id, sealed=True).read_bytes()
        )


# ------------------------------------------------------------------------------- blinding
ARM_WORDS = re.compile(rb"(?<![a-z0-9])(rl|naive)(?![a-z0-9])", re.IGNORECASE)


def _open_files(folder: Path) -> list[Path]:
    """Every file of a study folder outside ``sealed/`` (and the report)."""
    return [
        path
        for path in sorted(folder.rglob("*"))
        if path.is_file()
        and not {"sealed", "report"} & set(path.relative_to(folder).parts)
        and path.name != contract.LOCK_FILE  # the run's process id, the same for both arms
    ]


def _texts(path: Path) -> bytes:
    """A file's bytes, or for Parquet its column names, metadata and text cells."""
    if path.suffix != ".parquet":
        return path.read_bytes()
    table = pq.read_table(path)
    texts = [*table.column_names, str(table.schema.metadata or "")]
    for name in table.column_names:
        if str(table.schema.field(name).type) in ("string", "large_string"):
            texts += [str(v) for v in table.column(name).to_pylist()]
    return "\n".join(texts).encode()


def test_only_the_sealed_folder_reveals_which_code_is_the_agent(serial_study):
    key = json.loads((serial_study / "sealed" / "allocation_key.json").read_text())
    assert sorted(key[code] for code in "AB") == ["naive", "rl"]
    names = [path.relative_to(serial_study).as_posix() for path in _open_files(serial_study)]
    assert names == sorted(OPEN)  # nothing else is open: no job file, no learning curve
    for path in _open_files(serial_study):
        data = _texts(path)
        assert not ARM_WORDS.search(data), (path, ARM_WORDS.search(data))
        assert b'"rl"' not in path.read_bytes() and b'"naive"' not in path.read_bytes()
    # every open table has the same columns, the same kinds of values and as many rows for
    # either code: nothing but the outcomes differs between A and B
    same = {"subject_id", "stride", "strides", "discontinued", "discontinuation_reason"}
    for name in ("sessions.csv", "strides.parquet"):  # knee_curves.csv pools both codes
        path = serial_study / name
        if name.endswith(".parquet"):
            table = pq.read_table(path).to_pandas()
        else:
            table = pd.read_csv(path, keep_default_na=False)
        a, b = (table[table.arm_code == code] for code in "AB")
        assert len(a) == len(b) > 0, name
        for column in table.columns:
            if column in ("arm_code", "sequence"):
                continue
            kinds = {
                code: {type(v).__name__ for v in part[column]}
                for code, part in (("A", a), ("B", b))
            }
            assert kinds["A"] == kinds["B"], (name, column, kinds)
            if column in same:
                assert sorted(a[column]) == sorted(b[column]), (name, column)
    strides = pq.read_table(serial_study / "strides.parquet").to_pandas()
    for code, part in strides.groupby("arm_code"):
        assert part.groupby(["subject_id", "session"]).size().eq(20).all(), code
    # the job files hold the arm's whole record: they are sealed with the rest
    assert sorted(p.name for p in (serial_study / "sealed" / "jobs").iterdir()) == [
        f"S00{i}-{c}.json.gz" for i in (1, 2, 3) for c in "AB"
    ]


def test_an_informed_analyst_finds_no_arm_signal_outside_the_outcomes(serial_study, capsys):
    """The channels that told the arms apart on main (the stride-to-stride spread in the open
    strides and knee curves, the job files' sizes, the console's reasons) are closed; the
    open tables are signed."""
    strides = pq.read_table(serial_study / "strides.parquet").to_pandas()
    assert list(strides.columns) == ["subject_id", "session", "arm_code", "stride"]
    knees = pd.read_csv(serial_study / "knee_curves.csv")
    assert tuple(knees.columns) == contract.names(contract.POOLED_KNEE_CURVES.columns)
    assert knees.groupby("subject_id").size().to_dict() == {"S001": 101, "S002": 101, "S003": 101}
    sealed_knees = pd.read_csv(serial_study / "sealed" / "knee_curves.csv")
    assert sealed_knees["knee_sd_deg"].notna().all()
    assert set(sealed_knees["arm_code"]) == {"A", "B"}
    # The open curve is that of all the subject's strides, both codes (an independent pooling).
    pd.testing.assert_frame_equal(knees, pooled_knee_curves(sealed_knees), rtol=1e-12)
    sizes = {p.stat().st_size for p in (serial_study / "sealed" / "jobs").glob("*.json.gz")}
    assert len(sizes) == 1
    assert read_job(serial_study, "S001-A", sealed=True) is not None  # padding reads back
    for folder in (serial_study / "sealed", serial_study / "sealed" / "jobs"):
        assert folder.stat().st_mode & 0o777 == 0o700
    manifest = json.loads((serial_study / "manifest.json").read_text())
    import hashlib

    assert manifest["open_sha256"] == {
        name: hashlib.sha256((serial_study / name).read_bytes()).hexdigest()
        for name in ("knee_curves.csv", "sessions.csv", "strides.parquet", "subjects.csv",
                     "target_knee.csv")
    }  # fmt: skip


def test_unblinding_refuses_an_altered_open_table(serial_study, tmp_path):
    folder = tmp_path / "study"
    shutil.copytree(serial_study, folder)
    sessions = (folder / "sessions.csv").read_text()
    (folder / "sessions.csv").write_text(sessions.replace(",A,", ",B,", 1))
    with pytest.raises(InputError, match="altered after the run"):
        unseal(load_study(folder))


def test_the_console_shows_no_sealed_reason(monkeypatch, tmp_path, capsys):
    from kneestudy.progress import ProgressDisplay
    from kneestudy.protocols.runner import Progress

    display = ProgressDisplay(tty=False)
    display(Progress(1, 2, 10, 20, 10, 10, 1.0, job_id="S001-A", discontinued=True, reason=""))
    assert "S001-A done (discontinued);" in capsys.readouterr().err


def test_the_console_names_no_job_of_a_blinded_study(tiny_protocol, tmp_path, capsys):
    """The order in which a crossover's jobs finish tells the agent's (slower) from the naive
    ones: a blinded run's console says only how many are done."""
    from kneestudy.progress import ProgressDisplay
    from kneestudy.protocols import run_study

    run_study(tiny_protocol, tmp_path / "s", executor="serial", progress=ProgressDisplay(tty=False))
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == "6 jobs, 120 strides"
    assert [line.split(";")[0] for line in lines[1:]] == [
        f"[{k}/6] a job done" for k in range(1, 7)
    ]
    assert not any("S00" in line for line in lines)


# --------------------------------------------------------------------------- kill, resume
def test_a_killed_run_resumes_to_the_same_files(tiny_protocol, serial_study, tmp_path):
    out = tmp_path / "killed"
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH", "")]))
    command = [sys.executable, "-m", "kneestudy", "run", str(tiny_protocol), "--out", str(out)]
    command += ["--allocation-secret", TINY_SECRET]
    runner = subprocess.Popen(
        [*command, "--workers", "2"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 180
        while not list((out / "sealed" / "jobs").glob("*.json")):
            assert runner.poll() is None, "the run ended before any job finished"
            assert time.monotonic() < deadline, "no job finished in time"
            time.sleep(0.02)
        workers = _children(runner.pid)
        runner.send_signal(signal.SIGKILL)
        runner.wait(timeout=30)
        _wait_gone(workers, timeout_s=15)  # workers notice the runner is gone and exit
    finally:
        if runner.poll() is None:
            runner.kill()
    manifest = json.loads((out / "manifest.json").read_text())
    done = len(list((out / "sealed" / "jobs").glob("*.json")))
    assert manifest["finished_at"] is None
    assert 1 <= done < 6, done
    assert not (out / "sessions.csv").exists()
    assert main(
        ["run", str(tiny_protocol), "--out", str(out), "--resume", "--executor", "serial"]
    ) in (0, 1)
    assert same_files(serial_study, out) == []
    resumed = json.loads((out / "manifest.json").read_text())
    assert resumed["finished_at"] is not None and len(resumed["resumed_at"]) == 1
    reference = json.loads((serial_study / "manifest.json").read_text())
    assert resumed["sealed"] == reference["sealed"] and len(resumed["sealed"]) == 5


def _children(pid: int) -> list[int]:
    try:
        import psutil
    except ImportError:
        return []
    return [child.pid for child in psutil.Process(pid).children(recursive=True)]


def _wait_gone(pids: list[int], *, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    for pid in pids:
        while _alive(pid):
            if time.monotonic() > deadline:
                os.kill(pid, signal.SIGKILL)
                pytest.fail(f"worker {pid} outlived its runner")
            time.sleep(0.1)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().split()[2] != "Z"
    except OSError:
        return False


def test_resume_reruns_missing_and_corrupt_jobs_only(serial_study, tiny_protocol, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(serial_study, out)
    (out / "sessions.csv").unlink()
    compacted_job_path(out, "S001-A", sealed=True).unlink()
    corrupt = compacted_job_path(out, "S002-B", sealed=True)
    text = gzip.decompress(corrupt.read_bytes())
    corrupt.write_bytes(gzip.compress(text.replace(b'"falls":0', b'"falls":9', 1)))
    assert read_job(out, "S002-B", sealed=True) is None
    untouched = compacted_job_path(out, "S003-A", sealed=True).stat().st_mtime_ns
    result = run_study(tiny_protocol, out, executor="serial", resume=True)
    assert result.jobs_run == 2
    assert compacted_job_path(out, "S003-A", sealed=True).stat().st_mtime_ns == untouched
    assert same_files(serial_study, out) == []


def test_resume_refuses_a_changed_protocol_and_run_refuses_a_used_folder(
    serial_study, tmp_path, capsys
):
    out = tmp_path / "copy"
    shutil.copytree(serial_study, out)
    changed = write(tmp_path, TINY_CROSSOVER + "# a comment\n", "changed.yaml")
    assert main(["run", str(changed), "--out", str(out), "--resume"]) == 2
    message = capsys.readouterr().err
    assert message.startswith(f"kneestudy run: error: {out}: was run with a different protocol")
    assert "refusing to resume" in message and message.count("\n") == 1
    assert main(["run", str(changed), "--out", str(out)]) == 2
    assert "already holds a study (manifest.json); pass --resume" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("arguments", "expected"),
    [
        (["--executor", "serial", "--scheduler", "tcp://x:1"], "--scheduler needs --executor dask"),
        (["--workers", "0"], "argument --workers: must be an integer >= 1, got '0'"),
        (["--executor", "threads"], "argument --executor: invalid choice: 'threads'"),
    ],
)
def test_bad_run_options_are_one_line_and_exit_2(
    tiny_protocol, tmp_path, capsys, arguments, expected
):
    code = main(["run", str(tiny_protocol), "--out", str(tmp_path / "o"), *arguments])
    assert code == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") == 1


# -------------------------------------------------------------------------- discontinuation
def test_a_subject_who_cannot_walk_is_a_discontinuation(tiny_protocol, tmp_path, monkeypatch):
    from kneestudy.protocols import sessions as protocol_sessions

    real_walker = protocol_sessions.Walker

    def walker(subject, **kwargs):
        if subject.subject_id == "S002":
            raise WalkerError("subject S002 could not start walking (test)", 0.0)
        return real_walker(subject, **kwargs)

    monkeypatch.setattr(protocol_sessions, "Walker", walker)
    out = tmp_path / "study"
    result = run_study(tiny_protocol, out, executor="serial")
    assert result.discontinued == 2
    sessions = pd.read_csv(out / "sessions.csv", keep_default_na=False)
    s2 = sessions[sessions.subject_id == "S002"]
    assert s2.discontinued.all() and (s2.strides == 0).all()
    assert (s2.discontinuation_reason == "discontinued (reason sealed)").all()  # open: whether
    reasons = pd.read_csv(out / "sealed" / "discontinuations.csv", keep_default_na=False)
    assert reasons.subject_id.tolist() == ["S002", "S002"]  # sealed: why
    for session, reason in zip(reasons.session, reasons.discontinuation_reason, strict=True):
        # one session per arm in this protocol: each is the arm's first, where it stopped
        assert (
            reason == f"cannot walk on day {session}: subject S002 could not start walking (test)"
        )
    others = sessions[sessions.subject_id != "S002"]
    assert not others.discontinued.any() and (others.strides == 20).all()
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["jobs"]["discontinued"] == 2


def test_repeated_falls_stop_a_session():
    import numpy as np

    from kneestudy.cohort import Subject
    from kneestudy.gait import naive_knee
    from kneestudy.protocols.session_log import SessionLog

    log = SessionLog(np.zeros(101), ("swe",), 3)
    knee = naive_knee(Subject.from_anthropometry(1.75, 75.0, "male"))
    for fell in [False, True, True, True, False]:
        log.add(
            curve_deg=np.zeros(101),
            fell=fell,
            diverged=False,
            speed_m_s=1.0,
            duration_s=1.0,
            knee=knee,
            exploring=False,
            state=[0.0],
            cost=0.0,
        )
    assert log.stop_reason(3, 1) == "3 consecutive falls"
    assert log.stop_reason(4, 1) == ""
    assert log.rows[1]["knee_rmse_deg"] != log.rows[1]["knee_rmse_deg"]  # NaN for a fall
    assert log.rows[0]["state_1"] != log.rows[0]["state_1"]  # padded with NaN
    log.add(
        curve_deg=np.zeros(101),
        fell=True,
        diverged=True,
        speed_m_s=1.0,
        duration_s=float("nan"),
        knee=knee,
        exploring=False,
        state=None,
        cost=0.0,
    )
    assert log.stop_reason(10, 1) == "the simulation diverged 1 time(s)"


def test_fallen_strides_have_no_speed_and_stalls_stay_out_of_outcomes():
    """A fall has no speed or duration; a stall (0.03 m/s) is no fall but no outcome either."""
    import numpy as np

    from kneestudy.cohort import Subject
    from kneestudy.gait import naive_knee
    from kneestudy.gait.metrics import STALL_SPEED_M_S
    from kneestudy.protocols.session_log import SessionLog

    log = SessionLog(np.zeros(101), ("swe",), 1)
    knee = naive_knee(Subject.from_anthropometry(1.75, 75.0, "male"))
    strides = [(1.0, 1.2, False), (2.0, 1.65, True), (3.0, 1.1, False), (9.0, 0.03, False)]
    for offset_deg, speed_m_s, fell in strides:
        log.add(
            curve_deg=np.full(101, offset_deg),
            fell=fell,
            diverged=False,
            speed_m_s=speed_m_s,
            duration_s=0.015 if fell else 1.0,
            knee=knee,
            exploring=False,
            state=None,
            cost=0.0,
        )
    fall, stall = log.rows[1], log.rows[3]
    assert np.isnan(fall["speed_m_s"]) and np.isnan(fall["duration_s"]) and fall["fell"]
    assert not fall["stalled"]
    assert stall["stalled"] and not stall["fell"] and np.isnan(stall["knee_rmse_deg"])
    assert stall["speed_m_s"] == 0.03 < STALL_SPEED_M_S
    # The two-stride window reaches back past the stall and the fall: strides 0 and 2.
    assert log.outcome(2) == {"knee_rmse_deg": 2.0, "speed_m_s": 1.15}
    curve = log.knee_curve(2)
    assert curve[0]["knee_mean_deg"] == 2.0 and curve[0]["n_strides"] == 2
    assert log.stop_reason(2, 1) == ""  # a stall is not a fall


# ------------------------------------------------------------------------ the other kinds
PVS = """\
study: {name: pvs, seed: 11}
cohort: {n: 4}
learning: {batch_size: 10, target_samples: 100}
outcome: {window_strides: 10}
protocol:
  kind: pretrained_vs_scratch
  test_subjects: 2
  budget_strides: 20
  pretrain: {pool_size: 2, strides_per_subject: 10}
  convergence: {window: 5}
"""
STEP = """\
study: {name: step, seed: 12}
cohort: {n: 2}
learning: {batch_size: 10, target_samples: 100}
outcome: {window_strides: 10}
protocol: {kind: step_budget, budgets: [10, 20], eval_strides: 10}
"""
REPRESENTATIONS = """\
study: {name: reps, seed: 13}
cohort: {n: 2}
learning: {batch_size: 10, target_samples: 100}
outcome: {window_strides: 10}
protocol: {kind: representation_comparison, representations: [fourier, time], strides: 20}
"""


@pytest.mark.parametrize(
    ("text", "kind", "rows", "conditions"),
    [
        (PVS, "pretrained_vs_scratch", 4, {"init": {"pretrained", "scratch"}}),
        (STEP, "step_budget", 4, {"budget_strides": {10, 20}}),
        (REPRESENTATIONS, "representation_comparison", 4, {"representation": {"fourier", "time"}}),
    ],
)
def test_each_kind_writes_its_condition_columns(tmp_path, text, kind, rows, conditions):
    out = tmp_path / "study"
    run_study(load_protocol(write(tmp_path, text)), out, executor="serial")
    sessions = pd.read_csv(out / "sessions.csv", keep_default_na=False)
    assert list(sessions.columns) == list(session_columns(kind))
    assert len(sessions) == rows
    assert (sessions.period == 1).all() and (sessions.arm_code == "").all()
    strides = pq.read_table(out / "strides.parquet").to_pandas()
    curves = pd.read_csv(out / "learning_curves.csv")
    assert not (out / "sealed").exists() and (out / "jobs").is_dir()  # open-label: nothing sealed
    assert {"exploring", "cost", "state_0"} <= set(strides.columns)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["sealed"] is None and manifest["allocation_key_sha256"] is None
    for column, values in conditions.items():
        assert set(sessions[column]) == values
        assert set(strides[column]) == values
        assert set(curves[column]) == values
    assert (curves.groupby(["subject_id", "session"]).iteration.min() == 1).all()
    # The round trip: the reports' reader accepts what the runner wrote, typed by the contract.
    study = load_study(out)
    assert study.kind == kind and len(study.sessions) == rows
    expected = contract.names((*contract.SESSIONS.columns, *contract.SESSION_CONDITIONS[kind]))
    assert tuple(study.sessions.columns) == expected
    assert tuple(study.learning_curves.columns[: len(contract.LEARNING_CURVES.columns)]) == (
        contract.names(contract.LEARNING_CURVES.columns)
    )
    if kind == "pretrained_vs_scratch":
        subjects = pd.read_csv(out / "subjects.csv", comment="#")
        assert sorted(subjects.role) == ["pretrain_pool"] * 2 + ["test"] * 2
        assert set(sessions.subject_id) == set(subjects[subjects.role == "test"].subject_id)
        assert sessions.converged.dtype == bool
        assert (sessions.converged_stride <= 20).all()
        pool = pd.read_csv(out / "pretraining.csv", keep_default_na=False)
        assert set(pool.subject_id) == set(subjects[subjects.role == "pretrain_pool"].subject_id)
        learned = pool[pool.note == ""]
        assert (learned.iteration > 0).all() and learned.bellman_error.notna().all()
    if kind == "step_budget":
        assert set(strides.phase) == {"train", "eval"}
        assert sessions.rmse_naive_deg.notna().all()
        assert (sessions.eval_strides == 10).all()
        evaluation = strides[strides.phase == "eval"]
        assert not evaluation.exploring.any()
    if kind == "representation_comparison":
        widths = strides.filter(like="state_").notna().sum(axis=1)
        by_rep = dict(zip(strides.representation, widths, strict=True))
        assert by_rep["fourier"] == 13 or strides[strides.representation == "fourier"].fell.all()
        assert sessions.iterations.eq(2).all()


# ---------------------------------------------------------------------------- quickstart
def test_the_quickstart_runs_end_to_end(tmp_path, capsys):
    out = tmp_path / "study"
    code = main(["run", "quickstart", "--out", str(out)])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    assert "Study 'quickstart' (blinded_crossover): 8 jobs" in printed.out
    assert (out / "report" / "report.html").is_file()
    sessions = pd.read_csv(out / "sessions.csv")
    assert len(sessions) == 16
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["protocol"]["path"] == "protocols/library/quickstart.yaml"
    assert manifest["executor"] == "process" and manifest["finished_at"]


def test_a_protocol_file_that_vanished_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="no such file, and not a shipped protocol"):
        run_study(tmp_path / "nope.yaml", tmp_path / "out")


def test_after_a_discontinuation_the_arm_s_later_sessions_are_not_walked(tmp_path, monkeypatch):
    from kneestudy.protocols import expand
    from kneestudy.protocols import sessions as protocol_sessions
    from kneestudy.protocols.jobs import run_job

    real_walker = protocol_sessions.Walker

    def walker(subject, **kwargs):
        if kwargs.get("day", 0) >= 2:
            raise WalkerError("fell during warm-up (test)", 0.0)
        return real_walker(subject, **kwargs)

    monkeypatch.setattr(protocol_sessions, "Walker", walker)
    text = TINY_CROSSOVER.replace("  days: 2\n", "  days: 4\n").replace("  n: 3\n", "  n: 1\n")
    design = expand(load_protocol(write(tmp_path, text)))
    for job in design.jobs:
        result = run_job(job)
        rows = result["sessions"]
        assert [r["session"] for r in rows] == list(job.entry.sessions)
        first_bad = next(r for r in rows if r["session"] >= 2)
        assert first_bad["discontinuation_reason"] == (
            f"cannot walk on day {first_bad['session']}: fell during warm-up (test)"
        )
        for row in rows:
            if row["session"] > first_bad["session"]:
                assert row["discontinuation_reason"] == (
                    f"not walked: {first_bad['discontinuation_reason']}"
                )
                assert row["strides"] == 0
        assert result["discontinued"]


def test_a_real_blinded_crossover_round_trips_through_the_reports_reader(serial_study):
    study = load_study(serial_study)
    assert study.kind == "blinded_crossover" and not study.unsealed
    assert tuple(study.strides.columns) == contract.OPEN_STRIDE_COLUMNS
    assert study.learning_curves.empty  # sealed until unblinding
    _, unsealed = unseal(study)
    assert unsealed.unsealed and not unsealed.learning_curves.empty
    assert {"cost", "exploring", "state_0"} <= set(unsealed.strides.columns)


TWO_SUBJECTS = TINY_CROSSOVER.replace("  n: 3\n", "  n: 2\n")


def test_a_two_subject_crossover_reports_what_it_cannot_estimate(tmp_path, capsys):
    """2 subjects in AB and BA: the primary (paired t, 1 df) is estimated, the mixed model is
    singular on 2 subjects and reads "not estimable"; a report, and exit 0."""
    out = tmp_path / "study"
    assert main(["run", str(write(tmp_path, TWO_SUBJECTS)), "--out", str(out)]) == 0
    assert "report failed" not in capsys.readouterr().err
    results = json.loads((out / "report" / "results.json").read_text(encoding="utf-8"))
    primary, mixed = results["analyses"][:2]
    assert primary["name"] == "arm_effect" and primary["estimate"] is not None
    assert "n - 1 = 1 df" in primary["method"]
    assert mixed["name"] == "arm_effect_mixedlm" and mixed["estimate"] is None
    assert all(a["reason"] is None for a in results["analyses"] if a["estimate"] is not None)
    text = (out / "report" / "report.md").read_text(encoding="utf-8")
    assert "not estimable (the model cannot be fitted on 2 subjects" in text


def test_job_files_of_another_study_are_not_reused(serial_study, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(serial_study, out)
    (out / "manifest.json").unlink()  # what tied the folder to its protocol
    other = write(tmp_path, TINY_CROSSOVER.replace("seed: 7", "seed: 8"), "other.yaml")
    result = run_study(other, out, executor="serial")
    assert result.jobs_run == len(result.design.jobs)  # every old job file refused


def test_job_files_walked_under_another_key_are_not_reused(serial_study, tiny_protocol, tmp_path):
    """Same protocol and seed, another allocation secret: no job of the old key is reused."""
    out = tmp_path / "copy"
    shutil.copytree(serial_study, out)
    (out / "manifest.json").unlink()
    other_secret = "f" * 32
    result = run_study(tiny_protocol, out, executor="serial", allocation_secret=other_secret)
    assert result.jobs_run == len(result.design.jobs)
    key = json.loads((out / "sealed" / "allocation_key.json").read_text())
    assert key["nonce"] == other_secret


def test_a_run_seals_a_fresh_secret_that_alone_gives_the_key_back(tiny_protocol, tmp_path):
    from kneestudy.protocols import expand, load_protocol

    out = tmp_path / "study"
    run_study(tiny_protocol, out, executor="serial")
    sealed = json.loads((out / "sealed" / "allocation_key.json").read_text())
    assert sealed["nonce"] != TINY_SECRET and re.fullmatch(r"[0-9a-f]{32}", sealed["nonce"])
    # the open manifest's protocol text and seed do not give the key; the sealed secret does
    manifest = json.loads((out / "manifest.json").read_text())
    recovered = write(tmp_path, manifest["protocol"]["text"], "recovered.yaml")
    again = expand(load_protocol(recovered), allocation_secret=sealed["nonce"])
    assert again.allocation_key == {code: sealed[code] for code in "AB"}


def test_resume_without_the_sealed_key_is_refused(serial_study, tiny_protocol, tmp_path, capsys):
    out = tmp_path / "copy"
    shutil.copytree(serial_study, out)
    (out / "sealed" / "allocation_key.json").unlink()
    (out / "sessions.csv").unlink()
    assert main(["run", str(tiny_protocol), "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "has no sealed allocation key matching its manifest" in err and err.count("\n") == 1
    other = tmp_path / "other"
    shutil.copytree(serial_study, other)
    resumed = ["run", str(tiny_protocol), "--out", str(other), "--resume"]
    assert main([*resumed, "--allocation-secret", "f" * 32]) == 2
    assert "or another --allocation-secret" in capsys.readouterr().err
    code = main(
        ["run", str(tiny_protocol), "--out", str(tmp_path / "o"), "--allocation-secret", "x"]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert "--allocation-secret must be 32 hex digits" in err and err.count("\n") == 1


# ------------------------------------------------------------------------- the stopping rule
STOPPING = "safety:\n  stop_fall_rate_ratio: 3.0\n  stop_min_falls: 2\n"


def test_a_stopping_rule_that_does_not_fire_changes_no_table(tmp_path, serial_study):
    path = write(tmp_path, TINY_CROSSOVER + STOPPING)
    out = tmp_path / "study"
    run_study(path, out, executor="serial", allocation_secret=TINY_SECRET)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["stopping"]["fired"] is False
    assert manifest["stopping"]["days_checked"] == [1, 2]
    assert same_files(out, serial_study, names=COMPARED[1:4]) == []
    assert json.loads((serial_study / "manifest.json").read_text())["stopping"] is None


def test_a_fired_stopping_rule_keeps_only_the_days_before_it(tmp_path, monkeypatch, capsys):
    from kneestudy.infra import stopping

    def fires_after_day_one(sessions, key, *, days, threshold, min_falls):
        check = stopping.DayCheck(1, 5, 60, 0, 60, math.inf, True)
        return stopping.StoppingOutcome(threshold, min_falls, (check,), 1)

    monkeypatch.setattr("kneestudy.protocols.runner.stopping.check_days", fires_after_day_one)
    path = write(tmp_path, TINY_CROSSOVER + STOPPING)
    out = tmp_path / "study"
    run_study(path, out, executor="serial")
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["stopping"]["fired"] is True and manifest["stopping"]["stopped_after_day"] == 1
    sessions = pd.read_csv(out / "sessions.csv", keep_default_na=False, na_values=[""])
    day2 = sessions[sessions["session"] == 2]
    assert len(day2) == 3 and day2["discontinued"].all()
    assert (day2["strides"] == 0).all() and day2["knee_rmse_deg"].isna().all()
    assert not sessions.loc[sessions["session"] == 1, "discontinued"].any()
    assert set(pq.read_table(out / "strides.parquet")["session"].to_pylist()) == {1}
    assert set(pd.read_csv(out / "sealed" / "knee_curves.csv")["session"]) == {1}
    assert set(pd.read_csv(out / "knee_curves.csv")["n_sessions"]) == {1}
    reasons = pd.read_csv(out / "sealed" / "discontinuations.csv")
    assert reasons["discontinuation_reason"].str.contains("study stopped after day 1").all()
    from kneestudy.commands.run import say_if_stopped
    from kneestudy.reports import write_report

    write_report(out)
    assert "It fired at the end of day 1 of 2" in (out / "report" / "report.md").read_text()
    say_if_stopped(out)
    assert "fired after day 1: the later days' sessions were not walked" in capsys.readouterr().out


def test_a_stopping_rule_is_refused_where_there_are_no_arms(tmp_path, capsys):
    text = TINY_CROSSOVER.replace(
        "  kind: blinded_crossover\n  days: 2\n  strides_per_day: 20\n  design: random_balanced\n",
        "  kind: step_budget\n  budgets: [10, 20]\n  eval_strides: 10\n",
    )
    path = write(tmp_path, text + STOPPING)
    assert main(["validate", str(path)]) == 2
    assert "safety.stop_fall_rate_ratio" in capsys.readouterr().err
