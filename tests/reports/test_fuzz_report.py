"""Fuzzing ``kneestudy report`` on damaged study folders (``tests/reports/damage.py``): every
case is a report or a one-line refusal with exit 2, never a traceback, a hang or a blow-up; a
folder whose signed tables changed is never reported without a word (refused, or with
``--accept-modified`` named on the report's first line). The fast set runs by default, the full
set is slow-marked, with another seed."""

from __future__ import annotations

import hashlib
import json
import random
import shutil
import signal
from pathlib import Path

import pytest

from kneestudy.infra import study_folder as contract
from kneestudy.reports.writer import STRICT_ENV
from tests.fuzzing import Outcome, bounded_memory, check, full_set, run_cli
from tests.reports.damage import damage, resign
from tests.reports.synthetic import write_study

N_CASES = 40
N_CASES_FULL = full_set(100)
#: CPU seconds one report may take (the slowest clean synthetic report takes about 3.5 s).
REPORT_TIMEOUT_S = 30.0
KINDS = tuple(contract.KINDS)

needs_timers = pytest.mark.skipif(not hasattr(signal, "setitimer"), reason="needs POSIX timers")


@pytest.fixture(scope="module")
def signed(tmp_path_factory) -> dict[str, Path]:
    """One finished synthetic study folder per kind, its open tables signed as a run signs them."""
    root = tmp_path_factory.mktemp("fuzz-bases")
    folders = {kind: write_study(root / kind, kind, seed=5).path for kind in KINDS}
    for folder in folders.values():
        resign(folder)
    return folders


def _sha256(path: Path) -> str | None:
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None


def _changed(folder: Path, recorded: dict[str, str]) -> list[str]:
    return [name for name, sha in recorded.items() if _sha256(folder / name) != sha]


def _cases(signed: dict[str, Path], tmp_path: Path, n_cases: int, seed: int) -> list[Outcome]:
    rng = random.Random(seed)
    outcomes, silent = [], []
    with bounded_memory():
        for k in range(n_cases):
            kind = rng.choice(KINDS)
            folder = tmp_path / f"case{k}"
            shutil.copytree(signed[kind], folder)
            manifest = json.loads((folder / contract.MANIFEST).read_text(encoding="utf-8"))
            flags = rng.choice([[], [], ["--accept-modified"]])
            if kind == "blinded_crossover" and rng.random() < 0.3:
                flags = ["--unblind"]
            what = damage(folder, rng)
            code, err = run_cli(["report", str(folder), *flags], timeout_s=REPORT_TIMEOUT_S)
            label = (kind, *flags, *(f"{name}:{file}" for name, file in what.applied))
            outcomes.append(Outcome(label, code, err))
            manifest_intact = all(file != contract.MANIFEST for _, file in what.applied)
            if code == 0 and manifest_intact and not what.resigned:
                opened = _changed(folder, manifest["open_sha256"])
                sealed = _changed(folder, manifest.get("sealed") or {})
                report = (folder / "report" / "report.md").read_text(encoding="utf-8")
                first = report.splitlines()[2] if report.count("\n") > 2 else ""
                if flags == ["--unblind"] and (opened or sealed):
                    silent.append((label, "unblinded a damaged folder"))
                elif opened and not (flags and first.startswith("Modified study folder: ")):
                    silent.append((label, f"reported changed {opened} without a word"))
            shutil.rmtree(folder)
    assert not silent, silent[:5]
    return outcomes


@pytest.fixture
def lenient(monkeypatch: pytest.MonkeyPatch) -> None:
    """Report parts that fail on odd data become "Not estimable" notes, as for a user."""
    monkeypatch.delenv(STRICT_ENV)


@needs_timers
@pytest.mark.usefixtures("lenient")
def test_damaged_folders_are_reported_or_refused_in_one_line(signed, tmp_path):
    counts = check(_cases(signed, tmp_path, N_CASES, seed=20261224))
    assert counts["2"] >= N_CASES // 2  # most damage is refused


@needs_timers
@pytest.mark.slow
@pytest.mark.usefixtures("lenient")
def test_the_full_set_of_damaged_folders(signed, tmp_path):
    counts = check(_cases(signed, tmp_path, N_CASES_FULL, seed=20261225))
    assert counts["2"] >= N_CASES_FULL // 2


def _one_arm_only(signed: dict[str, Path], tmp_path: Path) -> Path:
    """The blinded crossover with every session of arm A gone, as if the run had written it."""
    folder = tmp_path / "one-arm"
    shutil.copytree(signed["blinded_crossover"], folder)
    sessions = folder / "sessions.csv"
    lines = sessions.read_text(encoding="utf-8").splitlines(keepends=True)
    column = lines[0].rstrip("\n").split(",").index("arm_code")
    kept = [line for line in lines[1:] if line.rstrip("\n").split(",")[column] != "A"]
    sessions.write_text(lines[0] + "".join(kept), encoding="utf-8")
    resign(folder)
    return folder


@pytest.mark.usefixtures("lenient")
def test_an_analysis_that_fails_on_odd_data_is_not_estimable(signed, tmp_path, capsys):
    folder = _one_arm_only(signed, tmp_path)
    assert run_cli(["report", str(folder)])[0] == 0
    report = (folder / "report" / "report.md").read_text(encoding="utf-8")
    assert "Not estimable: the blinded_crossover analyses could not be computed" in report
    assert "## Adverse events" in report  # the parts after it are there
    results = json.loads((folder / "report" / "results.json").read_text(encoding="utf-8"))
    assert [entry["part"] for entry in results["not_estimable"]] == [
        "the blinded_crossover analyses"
    ]


def test_strict_reports_raise_instead(signed, tmp_path):
    from kneestudy.reports import write_report

    with pytest.raises(Exception, match="level 'A' not found"):
        write_report(_one_arm_only(signed, tmp_path))
