"""The report checks the open tables against the manifest's ``open_sha256`` before reading any."""

from __future__ import annotations

import hashlib
import json
import re
import shutil
from html import unescape
from pathlib import Path

import pandas as pd
import pytest

from kneestudy.cli import main
from kneestudy.infra import study_folder as contract
from kneestudy.infra.errors import InputError
from kneestudy.reports import write_report
from tests.reports.synthetic import SyntheticStudy, write_study

_HEX = "[0-9a-f]{16}…"


def sign(folder: Path) -> dict[str, str]:
    """Add ``open_sha256`` to the manifest, as the runner finishes it; return the map."""
    signed = {
        name: hashlib.sha256((folder / name).read_bytes()).hexdigest()
        for name in contract.OPEN_TABLES
        if (folder / name).is_file()
    }
    path = folder / contract.MANIFEST
    manifest = json.loads(path.read_text(encoding="utf-8"))
    manifest["open_sha256"] = dict(sorted(signed.items()))
    path.write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    return signed


@pytest.fixture(scope="module")
def signed_studies(tmp_path_factory: pytest.TempPathFactory) -> dict[str, SyntheticStudy]:
    """A blinded crossover and an open-label study whose manifests sign their open tables."""
    root = tmp_path_factory.mktemp("signed")
    studies = {
        kind: write_study(root / kind, kind, seed=seed)
        for kind, seed in (("blinded_crossover", 11), ("step_budget", 13))
    }
    for study in studies.values():
        sign(study.path)
    return studies


@pytest.fixture(params=["blinded_crossover", "step_budget"])
def folder(request, signed_studies, tmp_path) -> Path:
    """A fresh copy of a signed study folder (no report yet)."""
    target = tmp_path / "study"
    shutil.copytree(signed_studies[request.param].path, target)
    return target


@pytest.fixture
def crossover_copy(signed_studies, tmp_path) -> Path:
    """A fresh copy of the signed blinded crossover."""
    target = tmp_path / "crossover"
    shutil.copytree(signed_studies["blinded_crossover"].path, target)
    return target


def _change_one_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    position = data.rindex(b"0")  # a digit of the last row: still a valid table
    data[position] = ord("1")
    path.write_bytes(bytes(data))


def _first_lines(path: Path, n: int) -> list[str]:
    return [line for line in path.read_text(encoding="utf-8").splitlines() if line.strip()][:n]


def test_the_signed_synthetic_manifest_lists_every_open_table(signed_studies):
    manifest = json.loads(
        (signed_studies["step_budget"].path / contract.MANIFEST).read_text(encoding="utf-8")
    )
    assert set(manifest["open_sha256"]) == {"subjects.csv", "sessions.csv", "strides.parquet",
                                            "knee_curves.csv", "target_knee.csv",
                                            "learning_curves.csv"}  # fmt: skip
    crossover = signed_studies["blinded_crossover"].path / contract.MANIFEST
    assert "learning_curves.csv" not in json.loads(crossover.read_text())["open_sha256"]


@pytest.mark.parametrize("kind", ["pretrained_vs_scratch", "walker_validation"])
def test_every_open_table_of_every_kind_is_signed(kind, tmp_path):
    """A kind's own tables (pretraining, gait features, reference ranges) are signed too."""
    folder = write_study(tmp_path / kind, kind, seed=3).path
    tables = {p.name for p in folder.iterdir() if p.suffix in (".csv", ".parquet")}
    assert len(tables) >= 6 and tables <= set(contract.OPEN_TABLES)


def test_an_untouched_signed_folder_is_reported(folder):
    html = write_report(folder)
    markdown = (html.parent / "report.md").read_text(encoding="utf-8")
    assert "Modified study folder" not in markdown
    assert "Modified study folder" not in html.read_text(encoding="utf-8")
    assert "checked against the manifest's open_sha256: knee_curves.csv" in markdown
    assert "each one's SHA-256 is the run's" in markdown
    assert "modified_tables" not in json.loads((html.parent / "results.json").read_text())


def test_one_changed_byte_of_sessions_is_refused(folder):
    sessions = folder / "sessions.csv"
    expected = json.loads((folder / "manifest.json").read_text())["open_sha256"]["sessions.csv"]
    _change_one_byte(sessions)
    with pytest.raises(InputError) as caught:
        write_report(folder)
    message = str(caught.value)
    assert "\n" not in message
    assert re.fullmatch(
        f"{re.escape(str(sessions))}: its SHA-256 differs from the manifest's open_sha256: it "
        f"is {_HEX}, the run wrote {re.escape(expected[:16])}…; the table was altered after "
        "the run or belongs to another study; not reporting \\(--accept-modified reports it "
        "anyway and says so on the report's first line\\)",
        message,
    )
    assert not (folder / "report").exists()  # refused before anything was written


def test_a_refused_folder_keeps_its_earlier_report_untouched(folder):
    earlier = folder / "report"
    earlier.mkdir()
    (earlier / "report.md").write_text("earlier\n", encoding="utf-8")
    _change_one_byte(folder / "sessions.csv")
    with pytest.raises(InputError, match=r"sessions\.csv: its SHA-256 differs"):
        write_report(folder)
    assert sorted(p.name for p in earlier.iterdir()) == ["report.md"]  # no results.json either
    assert (earlier / "report.md").read_text(encoding="utf-8") == "earlier\n"


def test_every_modified_table_is_named(crossover_copy):
    _change_one_byte(crossover_copy / "sessions.csv")
    (crossover_copy / "target_knee.csv").unlink()
    with pytest.raises(InputError) as caught:
        write_report(crossover_copy)
    assert str(caught.value).startswith(f"{crossover_copy / 'sessions.csv'}: its SHA-256 differs")
    assert "(modified too: target_knee.csv); not reporting" in str(caught.value)


def test_a_deleted_listed_table_is_refused(crossover_copy):
    path = crossover_copy / "knee_curves.csv"
    path.unlink()
    with pytest.raises(InputError) as caught:
        write_report(crossover_copy)
    assert re.fullmatch(
        f"{re.escape(str(path))}: is missing, but the manifest's open_sha256 lists it \\(the run "
        f"wrote it with SHA-256 {_HEX}\\); not reporting .*",
        str(caught.value),
    )
    assert not (crossover_copy / "report").exists()


def test_accept_modified_reports_and_says_so_first(folder):
    sessions = folder / "sessions.csv"
    expected = json.loads((folder / "manifest.json").read_text())["open_sha256"]["sessions.csv"]
    _change_one_byte(sessions)
    actual = hashlib.sha256(sessions.read_bytes()).hexdigest()
    html = write_report(folder, accept_modified=True)
    notice = (
        f"Modified study folder: sessions.csv differs from the file the run wrote (SHA-256 "
        f"{actual}; the run wrote {expected}); these results are not the run's."
    )
    title, first = _first_lines(html.parent / "report.md", 2)
    assert title.startswith("# Study report: ") and first == notice
    page = html.read_text(encoding="utf-8")
    body = page[page.index("<body>") :]
    opening = re.match(r"<body>\n<h1>[^<]*</h1>\n<p>([^<]*)</p>", body)
    assert opening is not None and unescape(opening.group(1)) == notice
    markdown = (html.parent / "report.md").read_text(encoding="utf-8")
    assert "sessions.csv differs (see the report's first line)" in markdown
    results = json.loads((html.parent / "results.json").read_text(encoding="utf-8"))
    assert results["modified_tables"] == ["sessions.csv"]


def test_the_cli_refuses_a_tampered_folder_in_one_line(crossover_copy, capsys):
    _change_one_byte(crossover_copy / "sessions.csv")
    assert main(["report", str(crossover_copy)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and "Traceback" not in captured.err
    assert captured.err.startswith(
        f"kneestudy report: error: {crossover_copy / 'sessions.csv'}: its SHA-256 differs"
    )
    assert not (crossover_copy / "report").exists()
    assert main(["report", str(crossover_copy), "--accept-modified"]) == 0
    report = crossover_copy / "report" / "report.md"
    assert _first_lines(report, 2)[1].startswith("Modified study folder: sessions.csv differs")


def test_unblinding_refuses_a_tampered_folder_even_when_modified_is_accepted(
    crossover_copy, capsys
):
    sessions = crossover_copy / "sessions.csv"
    _change_one_byte(sessions)
    with pytest.raises(InputError) as caught:
        write_report(crossover_copy, unblind=True, accept_modified=True)
    assert str(caught.value) == (
        f"{sessions}: differs from the file this study's run wrote (its SHA-256 is not the "
        "manifest's open_sha256): the open table was altered after the run or belongs to "
        "another study; not unblinding"
    )
    assert not (crossover_copy / "report").exists()
    assert main(["report", str(crossover_copy), "--unblind", "--accept-modified"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not unblinding" in err and "Traceback" not in err
    assert not (crossover_copy / "report").exists()


def test_an_open_sha256_naming_another_file_is_refused(crossover_copy):
    path = crossover_copy / "manifest.json"
    manifest = json.loads(path.read_text(encoding="utf-8"))
    manifest["open_sha256"]["../elsewhere.csv"] = "0" * 64
    path.write_text(json.dumps(manifest), encoding="utf-8")
    message = "names '../elsewhere.csv' in open_sha256, which is not an open table; not reporting"
    with pytest.raises(InputError, match=re.escape(message)):
        write_report(crossover_copy, accept_modified=True)


def test_a_manifest_without_open_sha256_is_reported_as_before(crossover_copy):
    path = crossover_copy / "manifest.json"
    manifest = json.loads(path.read_text(encoding="utf-8"))
    del manifest["open_sha256"]
    path.write_text(json.dumps(manifest), encoding="utf-8")
    _change_one_byte(crossover_copy / "sessions.csv")  # nothing to check it against
    markdown = (write_report(crossover_copy).parent / "report.md").read_text(encoding="utf-8")
    assert "Modified study folder" not in markdown and "open_sha256" not in markdown


def test_a_missing_sessions_column_is_one_line(crossover_copy, capsys):
    """Unsigned (or accepted as modified), the load itself refuses a broken schema."""
    sessions = crossover_copy / "sessions.csv"
    table = pd.read_csv(sessions, dtype=str, keep_default_na=False)
    table.drop(columns=["knee_rmse_deg"]).to_csv(sessions, index=False)
    with pytest.raises(InputError, match=r"sessions\.csv: its SHA-256 differs"):
        write_report(crossover_copy)  # signed: the hash check comes first
    assert main(["report", str(crossover_copy), "--accept-modified"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"{sessions}: misses column(s) knee_rmse_deg; expected at least" in err
    assert not (crossover_copy / "report").exists()


def test_power_refuses_a_pilot_whose_open_tables_were_modified(crossover_copy, capsys):
    sessions = crossover_copy / "sessions.csv"
    sessions.write_bytes(sessions.read_bytes().replace(b"\n", b"\r\n", 1))
    assert main(["power", str(crossover_copy), "--n", "4", "--reps", "5"]) == 2
    err = capsys.readouterr().err
    assert "sessions.csv: its SHA-256 differs from the manifest's open_sha256" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (crossover_copy / "power").exists()
