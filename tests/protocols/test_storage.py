"""Study-folder storage: job files with hashes, CSV formats, the generated field reference."""

from __future__ import annotations

import gzip
import json
import math

import pytest

from kneestudy.infra import study_folder
from kneestudy.protocols import docs
from kneestudy.protocols.storage import (
    canonical_json,
    compact_jobs,
    compacted_job_path,
    job_path,
    read_job,
    stored_job_path,
    write_job,
)
from kneestudy.protocols.tables import csv_bytes


def test_job_files_round_trip_exactly_and_detect_corruption(tmp_path):
    (tmp_path / "jobs").mkdir()
    result = {
        "sessions": [{"x": 0.1 + 0.2, "nan": math.nan, "b": True}],
        "strides": {"s": [1e-300]},
    }
    digest = write_job(tmp_path, "S001-A", result)
    assert len(digest) == 64
    back = read_job(tmp_path, "S001-A")
    assert back["sessions"][0]["x"] == 0.1 + 0.2
    assert math.isnan(back["sessions"][0]["nan"])
    assert back["strides"]["s"] == [1e-300]
    path = job_path(tmp_path, "S001-A")
    assert not list((tmp_path / "jobs").glob(".*tmp*"))  # the temporary file was renamed
    path.write_bytes(path.read_bytes().replace(b"true", b"false"))
    assert read_job(tmp_path, "S001-A") is None
    path.write_bytes(b'{"format": 1, "job_id": "S001-A", "res')  # a torn file
    assert read_job(tmp_path, "S001-A") is None
    assert read_job(tmp_path, "S009-B") is None


def test_job_files_are_strict_json_and_restore_every_non_finite_number(tmp_path):
    (tmp_path / "jobs").mkdir()
    result = {
        "sessions": [{"rmse": math.nan, "peak": math.inf, "low": -math.inf, "none": None}],
        "curve": [1.0, math.nan, (2.0, math.inf)],
    }
    write_job(tmp_path, "S001-A", result)
    text = job_path(tmp_path, "S001-A").read_text()
    json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in a job file"))
    back = read_job(tmp_path, "S001-A")
    row = back["sessions"][0]
    assert math.isnan(row["rmse"]) and row["peak"] == math.inf and row["low"] == -math.inf
    assert row["none"] is None  # a null that was a null stays one
    assert back["curve"][0] == 1.0 and math.isnan(back["curve"][1])
    assert back["curve"][2] == [2.0, math.inf]


@pytest.mark.parametrize(
    "damage",
    [
        (b'"nonfinite":[', b'"nonfinite":[["sessions",0,"none","nan"],'),  # lands on a real null
        (b'"nonfinite":[', b'"nonfinite":[["sessions",9,"x","nan"],'),  # no such place
        (b'"nonfinite":[', b'"nonfinite":[["sessions",0,"rmse","zero"],'),  # unknown kind
        (b'"result":{', b'"result":{"extra":NaN,'),  # a NaN token
    ],
)
def test_a_job_file_with_a_bad_non_finite_record_is_not_used(tmp_path, damage):
    (tmp_path / "jobs").mkdir()
    write_job(tmp_path, "S001-A", {"sessions": [{"rmse": math.nan, "none": None}]})
    path = job_path(tmp_path, "S001-A")
    data = path.read_bytes()
    assert damage[0] in data
    path.write_bytes(data.replace(damage[0], damage[1], 1))
    assert read_job(tmp_path, "S001-A") is None


def test_canonical_json_refuses_a_non_finite_number():
    with pytest.raises(ValueError):
        canonical_json({"x": math.nan})


def test_csv_cells_follow_the_contract():
    rows = [{"a": 0.1, "b": True, "c": math.nan, "d": "x,y", "e": 3}]
    assert csv_bytes(rows, ["a", "b", "c", "d", "e", "missing"]) == (
        b'a,b,c,d,e,missing\n0.1,true,,"x,y",3,\n'
    )


def test_the_readme_field_reference_matches_the_schema():
    text = docs.README.read_text(encoding="utf-8")
    assert docs.with_reference(text) == text, "run: python -m kneestudy.protocols.docs"


def test_study_folder_md_is_generated_from_the_contract():
    text = docs.STUDY_FOLDER.read_text(encoding="utf-8")
    assert text == study_folder.markdown(), "run: python -m kneestudy.protocols.docs"


@pytest.mark.parametrize(
    "path",
    [
        "study.seed",
        "cohort.overrides",
        "learning.batch_size",
        "outcome.window_strides",
        "safety.max_consecutive_falls",
        "protocol.days",
        "protocol.pretrain.pool_size",
        "protocol.convergence.tolerance",
        "protocol.budgets",
        "protocol.representations",
    ],
)
def test_the_reference_documents_every_field(path):
    assert f"| `{path}` |" in docs.reference()


def test_the_manifest_records_the_statistics_and_plotting_versions():
    from kneestudy.protocols.manifest import package_versions

    versions = package_versions()
    assert {"python", "kneestudy", "numpy", "statsmodels", "matplotlib", "cma"} <= set(versions)


def test_a_study_folder_is_locked_for_the_life_of_a_run(tmp_path, tiny_protocol, capsys):
    import os

    from kneestudy.cli import main
    from kneestudy.protocols.folder_lock import FolderLock

    out = tmp_path / "study"
    with FolderLock(out) as lock:
        assert lock.path.read_text().strip() == str(os.getpid())
        assert main(["run", str(tiny_protocol), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert f"is in use by another kneestudy run (PID {os.getpid()})" in err
        assert err.count("\n") == 1
    assert not (out / "manifest.json").exists()
    assert not lock.path.exists()  # released: the file is gone
    with FolderLock(out):  # and the folder can be taken again
        pass
    assert main(["run", str(tiny_protocol), "--out", str(out)]) == 0
    assert not (out / contract_lock()).exists()  # a finished run leaves no lock file


def test_the_report_is_written_while_the_run_still_holds_the_folder(
    tmp_path, tiny_protocol, monkeypatch
):
    """A ``--resume`` started while the report is being written is refused, not run beside it."""
    from kneestudy.cli import main
    from kneestudy.commands import run as run_command
    from kneestudy.infra.errors import InputError
    from kneestudy.protocols.folder_lock import FolderLock

    out = tmp_path / "study"
    seen: list[str] = []
    write_report = run_command.write_study_report

    def report_while_checking_the_lock(folder):
        with pytest.raises(InputError, match="is in use by another kneestudy run"):
            FolderLock(folder)
        seen.append("locked")
        return write_report(folder)

    monkeypatch.setattr(run_command, "write_study_report", report_while_checking_the_lock)
    assert main(["run", str(tiny_protocol), "--out", str(out)]) == 0
    assert seen == ["locked"]
    assert (out / "report").is_dir() and not (out / contract_lock()).exists()


def contract_lock() -> str:
    from kneestudy.infra.study_folder import LOCK_FILE

    return LOCK_FILE


def test_a_lock_file_removed_under_a_waiting_run_is_taken_over(tmp_path):
    from kneestudy.protocols.folder_lock import FolderLock

    out = tmp_path / "study"
    first = FolderLock(out)
    stale = first.path
    first.release()
    # A killed run leaves its file; the next run takes the lock on the same path.
    stale.write_text("12345\n")
    with FolderLock(out) as second:
        assert second.path.read_text().strip() != "12345"


def test_job_files_belong_to_their_study(tmp_path):
    (tmp_path / "jobs").mkdir()
    mine = {"protocol_sha256": "a" * 64, "study_seed": 1}
    write_job(tmp_path, "S001-A", {"x": 1}, study=mine)
    assert read_job(tmp_path, "S001-A", study=mine) == {"x": 1}
    assert read_job(tmp_path, "S001-A", study={**mine, "study_seed": 2}) is None
    assert read_job(tmp_path, "S001-A", study={**mine, "protocol_sha256": "b" * 64}) is None


def test_a_study_folder_inside_another_study_is_refused_before_any_work(
    tmp_path, tiny_protocol, capsys
):
    from kneestudy.cli import main

    outer = tmp_path / "study"
    assert main(["run", str(tiny_protocol), "--out", str(outer)]) == 0
    sealed_before = sorted(p.name for p in outer.rglob("*"))
    capsys.readouterr()
    assert main(["run", str(tiny_protocol), "--out", str(outer / "sealed" / "x")]) == 2
    err = capsys.readouterr().err
    assert "lies inside the study folder" in err and err.count("\n") == 1
    assert sorted(p.name for p in outer.rglob("*")) == sealed_before


def test_an_empty_out_is_refused(tiny_protocol, capsys):
    from kneestudy.cli import main

    assert main(["run", str(tiny_protocol), "--out", ""]) == 2
    err = capsys.readouterr().err
    assert "--out: must name a folder, got ''" in err and err.count("\n") == 1


def test_a_run_deletes_no_file_it_did_not_create(tmp_path, tiny_protocol):
    """A new --out keeps every file in it; a resumed study loses only its own half-written
    temporary files (``.<name>.tmp-<pid>``)."""
    from kneestudy.protocols.runner import run_study

    out = tmp_path / "study"
    out.mkdir()
    theirs = [out / ".notes.tmp-draft", out / ".data.csv.tmp-1"]
    for path in theirs:
        path.write_text("a user's file\n")
    run_study(tiny_protocol, out, executor="serial")
    assert all(path.read_text() == "a user's file\n" for path in theirs)
    leftover = out / ".sessions.csv.tmp-4242"
    leftover.write_text("half a file")
    run_study(tiny_protocol, out, executor="serial", resume=True)
    assert not leftover.exists()
    assert (out / ".notes.tmp-draft").exists()


def test_a_finished_studys_job_files_are_compacted_and_read_back(tmp_path):
    (tmp_path / "jobs").mkdir()
    results = {f"S00{i}-A": {"rows": list(range(10 * i)), "x": 0.1 + 0.2} for i in (1, 2, 3)}
    for job_id, result in results.items():
        write_job(tmp_path, job_id, result)
    plain = {job_id: job_path(tmp_path, job_id).read_bytes() for job_id in results}
    compact_jobs(tmp_path)
    assert sorted(p.name for p in (tmp_path / "jobs").iterdir()) == [
        f"{job_id}.json.gz" for job_id in results
    ]
    for job_id, result in results.items():
        path = compacted_job_path(tmp_path, job_id)
        assert gzip.decompress(path.read_bytes()) == plain[job_id]
        assert stored_job_path(tmp_path, job_id) == path and read_job(tmp_path, job_id) == result
    again = tmp_path / "again"
    (again / "jobs").mkdir(parents=True)
    for job_id, result in results.items():
        write_job(again, job_id, result)
    compact_jobs(again)  # the same bytes every time: no name or time in the gzip header
    assert all(
        compacted_job_path(again, j).read_bytes() == compacted_job_path(tmp_path, j).read_bytes()
        for j in results
    )


def test_sealed_compacted_job_files_are_one_size(tmp_path):
    (tmp_path / "sealed" / "jobs").mkdir(parents=True)
    results = {"S001-A": {"agent": list(range(500))}, "S001-B": {"naive": []}}
    for job_id, result in results.items():
        write_job(tmp_path, job_id, result, sealed=True)
    compact_jobs(tmp_path, sealed=True)
    paths = sorted((tmp_path / "sealed" / "jobs").glob("*.json.gz"))
    assert len(paths) == 2 and len({p.stat().st_size for p in paths}) == 1
    assert all(read_job(tmp_path, j, sealed=True) == r for j, r in results.items())


def test_a_corrupt_or_inflating_compacted_job_file_is_rerun(tmp_path, monkeypatch):
    (tmp_path / "jobs").mkdir()
    write_job(tmp_path, "S001-A", {"rows": [0] * 1000})
    compact_jobs(tmp_path)
    path = compacted_job_path(tmp_path, "S001-A")
    data = path.read_bytes()
    with monkeypatch.context() as patch:
        patch.setattr("kneestudy.protocols.storage.MAX_JOB_BYTES", 100)
        assert read_job(tmp_path, "S001-A") is None  # inflates past the cap, as a gzip bomb
    path.write_bytes(data[: len(data) // 2])
    assert read_job(tmp_path, "S001-A") is None
    path.write_bytes(b"not gzip at all")
    assert read_job(tmp_path, "S001-A") is None
