"""The written report: files, self-contained HTML, results.json, blinding and unblinding."""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.image import imread

from kneestudy.cli import main
from kneestudy.infra import study_folder as contract
from kneestudy.infra.errors import InputError
from kneestudy.reports import write_report
from kneestudy.reports.results import ESTIMATE_KEYS
from tests.reports.conftest import swap_key
from tests.reports.synthetic import write_study

#: The generic checks run over every kind the study-folder contract knows.
KINDS = tuple(contract.KINDS)
#: The kinds that compare conditions on the knee outcome and report falls by arm; a
#: walker_validation study judges the walker instead (its falls are one of its measures).
COMPARISONS = tuple(kind for kind in KINDS if kind != "walker_validation")
CHROMIUM = Path("/usr/bin/chromium")
_HEX = re.compile(r"[0-9a-f]{64}")


def _strict_json(path: Path) -> dict:
    def refuse(constant: str) -> None:
        raise AssertionError(f"{path} holds {constant}")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)


@pytest.mark.parametrize("kind", KINDS)
def test_every_output_exists(reports_written, kind):
    folder = reports_written[kind]
    for name in ("report.html", "report.md", "results.json"):
        assert (folder / name).stat().st_size > 0
    pngs = sorted((folder / "figures").glob("*.png"))
    names = {p.stem for p in pngs}
    assert "consort" in names
    if kind in COMPARISONS:
        assert {"knee_trajectory", "subject_outcomes"} <= names
    for png in pngs:
        image = imread(png)
        assert image.shape[0] > 100 and image.shape[1] > 100
        assert np.std(image[..., :3]) > 0.01, f"{png.name} is blank"
    tables = {p.stem for p in (folder / "tables").glob("*.csv")}
    assert {"consort", "table1", "adverse_events", "analyses"} <= tables


@pytest.mark.parametrize("kind", KINDS)
def test_html_is_one_self_contained_file(reports_written, kind):
    folder = reports_written[kind]
    text = (folder / "report.html").read_text(encoding="utf-8")
    assert 'src="http' not in text and "<link" not in text and "url(" not in text
    assert "<style>" in text
    sources = re.findall(r'<img [^>]*src="([^"]+)"', text)
    assert len(sources) == len(list((folder / "figures").glob("*.png")))
    assert all(s.startswith("data:image/png;base64,") for s in sources)
    assert re.findall(r'(?:src|href)="(?!data:)', text) == []


@pytest.mark.parametrize("kind", KINDS)
def test_results_json_lists_every_analysis(reports_written, kind):
    results = _strict_json(reports_written[kind] / "results.json")
    assert set(results) == {"analyses", "blinded"}
    assert results["blinded"] is (kind == "blinded_crossover")
    names = [a["name"] for a in results["analyses"]]
    assert len(names) == len(set(names)) > 1
    for analysis in results["analyses"]:
        assert list(analysis) == list(ESTIMATE_KEYS)
        assert analysis["protocol"] == kind
        assert all(
            analysis[k] is None or isinstance(analysis[k], float | int)
            for k in ("ci_low", "ci_high", "p_value")
        )


def test_blinded_crossover_results_names_and_contrast(reports_written):
    results = _strict_json(reports_written["blinded_crossover"] / "results.json")
    names = [a["name"] for a in results["analyses"]]
    assert names[:4] == ["arm_effect", "arm_effect_mixedlm", "paired_t", "wilcoxon"]
    text = (reports_written["blinded_crossover"] / "report.md").read_text(encoding="utf-8")
    assert "The primary result is the t-test of the per-subject differences" in text
    *outcome, safety = results["analyses"]
    assert {a["contrast"] for a in outcome} == {"B - A"}
    assert outcome[-1]["p_value"] is None  # power: NaN written as null
    # Safety comes last: the fall-rate ratio of the codes, clustered by subject.
    assert safety["name"] == "fall_rate_ratio" and safety["contrast"] == "B / A"
    assert "Poisson GEE" in safety["method"]


@pytest.mark.parametrize("kind", COMPARISONS)
def test_every_report_analyses_falls(reports_written, kind):
    folder = reports_written[kind]
    rates = pd.read_csv(folder / "tables" / "adverse_events_rates.csv")
    assert {"falls_per_1000_strides", "ci_low", "ci_high"} <= set(rates.columns)
    assert (rates["ci_low"] <= rates["falls_per_1000_strides"]).all()
    assert (folder / "tables" / "adverse_events_by_subject.csv").is_file()
    assert (folder / "figures" / "adverse_events_falls.png").stat().st_size > 5_000
    text = (folder / "report.md").read_text(encoding="utf-8")
    assert "Falls per 1000 strides by arm" in text


def test_report_restates_design_and_records_its_hash(reports_written, crossover):
    text = (reports_written["blinded_crossover"] / "report.md").read_text(encoding="utf-8")
    manifest = (crossover.path / "manifest.json").read_bytes()
    assert hashlib.sha256(manifest).hexdigest() in text
    assert json.loads(manifest)["protocol"]["sha256"] in text
    assert text.index("## Design") < text.index("## Results")
    body, last = text.rstrip("\n").rsplit("\n", 1)
    assert last.startswith("Report SHA-256 (blinded report;")
    assert last.endswith(hashlib.sha256((body + "\n").encode("utf-8")).hexdigest())
    assert "If A is RL:" in text and "If B is RL:" in text
    seeds = (reports_written["blinded_crossover"] / "tables" / "seeds.csv").read_text(
        encoding="utf-8"
    )
    assert seeds.startswith("scope,id,name,seed\nstudy,,study,11\n")


def test_blinded_outputs_do_not_depend_on_the_key(crossover, reports_written, tmp_path):
    swapped = tmp_path / "swapped"
    swap_key(crossover.path, swapped)
    write_report(swapped)
    original, other = reports_written["blinded_crossover"], swapped / "report"
    assert (original / "results.json").read_bytes() == (other / "results.json").read_bytes()
    for name in ("report.md", "report.html"):
        a = _HEX.sub("<hash>", (original / name).read_text(encoding="utf-8"))
        b = _HEX.sub("<hash>", (other / name).read_text(encoding="utf-8"))
        assert a == b, name
    for png in (original / "figures").glob("*.png"):
        assert png.read_bytes() == (other / "figures" / png.name).read_bytes(), png.name


def test_blinded_outputs_name_no_arm(reports_written):
    folder = reports_written["blinded_crossover"]
    results = (folder / "results.json").read_text(encoding="utf-8").lower()
    assert "rl" not in re.findall(r"[a-z]+", results) and "naive" not in results
    for name in ("report.md", "report.html"):
        text = (folder / name).read_text(encoding="utf-8")
        assert "rl - naive" not in text and "Unblinded" not in text
        assert not re.search(r"(?<!If )\b[AB]\s*(=|:|is)\s*\"?(rl|naive)\b", text, re.I)
        for code in ("A", "B"):  # "if A is RL" only ever comes with its twin
            assert text.count(f"If {code} is RL:") == 1
    assert not (folder / "unblinding_log.txt").exists()


def test_unblinded_report(unblinded, crossover, reports_written):
    results = _strict_json(unblinded / "results.json")
    blinded = _strict_json(reports_written["blinded_crossover"] / "results.json")
    assert results["blinded"] is False
    *outcome, safety = results["analyses"]
    *blinded_outcome, blinded_safety = blinded["analyses"]
    assert {a["contrast"] for a in outcome} == {"rl - naive"}
    sign = 1.0 if crossover.key["B"] == "rl" else -1.0
    for mine, theirs in zip(outcome, blinded_outcome, strict=True):
        assert mine["name"] == theirs["name"]
        if mine["name"] not in ("power_n_subjects", "power_at_mcid", "n_for_mcid"):
            assert mine["estimate"] == pytest.approx(sign * theirs["estimate"], abs=1e-6)
    assert safety["name"] == blinded_safety["name"] == "fall_rate_ratio"
    assert safety["contrast"] == "rl / naive"
    if safety["estimate"] is not None:  # B / A, or its reciprocal when A is the agent
        assert safety["estimate"] == pytest.approx(blinded_safety["estimate"] ** sign, rel=1e-6)
    primary = results["analyses"][0]
    assert primary["ci_low"] < crossover.truth["rl_minus_naive_deg"] < primary["ci_high"]

    text = (unblinded / "report.md").read_text(encoding="utf-8")
    blinded_text = (reports_written["blinded_crossover"] / "report.md").read_text(encoding="utf-8")
    assert _HEX.sub("<h>", text).startswith(_HEX.sub("<h>", blinded_text))  # blinded part unchanged
    log = (unblinded / "unblinding_log.txt").read_text(encoding="utf-8")
    assert re.match(
        r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ unblinded: sealed/allocation_key.json SHA-256 ", log
    )
    assert "equal to the hash the earlier report.md recorded" in log
    assert log.strip() in text and "## Unblinded analysis" in text
    assert (unblinded / "figures" / "knee_trajectory_unblinded.png").stat().st_size > 1000
    # the sealed data, once opened: the RL arm's learning curve, impedances, reasons
    assert (unblinded / "figures" / "learning_curve_unblinded.png").stat().st_size > 1000
    for name in ("learning_curve", "impedances", "discontinuations"):
        assert (unblinded / "tables" / f"{name}_unblinded.csv").is_file(), name
    heading = "Learning and knee impedances (sealed data)"
    assert heading in text and heading not in blinded_text and "repeated falls" in text
    body, last = text.rstrip("\n").rsplit("\n", 1)
    assert last.startswith("Report SHA-256 (unblinded report;")
    assert last.endswith(hashlib.sha256((body + "\n").encode("utf-8")).hexdigest())


def test_tampered_key_is_refused(crossover, tmp_path, capsys):
    folder = tmp_path / "tampered"
    shutil.copytree(crossover.path, folder, ignore=shutil.ignore_patterns("report"))
    key = folder / "sealed" / "allocation_key.json"
    key.write_text(key.read_text(encoding="utf-8").replace('"rl"', '"RL" '), encoding="utf-8")
    with pytest.raises(InputError) as caught:
        write_report(folder, unblind=True)
    assert re.fullmatch(
        f"{re.escape(str(key))}: has SHA-256 [0-9a-f]{{16}}…, but manifest.json "
        "allocation_key_sha256 is [0-9a-f]{16}…: the key was altered or belongs to another "
        "study; not unblinding",
        str(caught.value),
    )
    assert not (folder / "report").exists()  # refused before writing anything
    assert main(["report", str(folder), "--unblind"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "the key was altered" in err


@pytest.mark.parametrize(
    "name", ["learning_curves.csv", "strides_detail.parquet", "discontinuations.csv"]
)
def test_a_tampered_sealed_file_is_refused(crossover, tmp_path, capsys, name):
    folder = tmp_path / "tampered"
    shutil.copytree(crossover.path, folder, ignore=shutil.ignore_patterns("report"))
    path = folder / "sealed" / name
    path.write_bytes(path.read_bytes() + b"\n")  # one byte more: a different SHA-256
    with pytest.raises(InputError) as caught:
        write_report(folder, unblind=True)
    assert re.fullmatch(
        f"{re.escape(str(path))}: has SHA-256 [0-9a-f]{{16}}…, but manifest.json "
        f"sealed\\['sealed/{re.escape(name)}'\\] is [0-9a-f]{{16}}…: the sealed file was altered "
        "or belongs to another study; not unblinding",
        str(caught.value),
    )
    assert not (folder / "report").exists()  # refused before writing anything
    assert main(["report", str(folder), "--unblind"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "the sealed file was altered" in err
    assert main(["report", str(folder)]) == 0  # the blinded report reads no sealed file


def test_a_missing_sealed_file_is_refused(crossover, tmp_path):
    folder = tmp_path / "missing"
    shutil.copytree(crossover.path, folder, ignore=shutil.ignore_patterns("report"))
    (folder / "sealed" / "learning_curves.csv").unlink()
    with pytest.raises(InputError, match=r"learning_curves\.csv: is missing; unblinding needs"):
        write_report(folder, unblind=True)


def test_unblinding_an_open_label_study_is_refused(studies):
    with pytest.raises(InputError, match="only blinded_crossover studies are unblinded"):
        write_report(studies["step_budget"].path, unblind=True)


def test_cli_writes_the_report(studies, capsys):
    path = studies["representation_comparison"].path
    assert main(["report", str(path)]) == 0
    assert capsys.readouterr().out == (
        f"Wrote {path / 'report' / 'report.html'} (and report.md, results.json, figures/, "
        "tables/ beside it)\n"
    )


def test_vector_figures_are_written_beside_the_pngs_reproducibly(studies, tmp_path):
    import shutil

    path = tmp_path / "study"
    shutil.copytree(studies["representation_comparison"].path, path)
    assert main(["report", str(path), "--vector-figures", "svg", "pdf"]) == 0
    folder = path / "report" / "figures"
    pngs = sorted(p.stem for p in folder.glob("*.png"))
    assert pngs and sorted(p.stem for p in folder.glob("*.svg")) == pngs
    assert sorted(p.stem for p in folder.glob("*.pdf")) == pngs
    svg = folder / f"{pngs[0]}.svg"
    assert svg.read_bytes().lstrip().startswith(b"<?xml") and b"<svg" in svg.read_bytes()
    assert (folder / f"{pngs[0]}.pdf").read_bytes().startswith(b"%PDF")
    first = {p.name: p.read_bytes() for p in folder.iterdir()}
    assert main(["report", str(path), "--vector-figures", "svg", "pdf"]) == 0
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == first  # same bytes again
    assert main(["report", str(path)]) == 0  # a plain report leaves no stale vector figure
    assert not list(folder.glob("*.svg")) and not list(folder.glob("*.pdf"))


def test_an_unknown_vector_format_is_refused_before_any_work(studies, capsys):
    path = studies["representation_comparison"].path
    before = sorted((path / "report").rglob("*")) if (path / "report").exists() else []
    assert main(["report", str(path), "--vector-figures", "eps"]) == 2
    assert "invalid choice: 'eps'" in capsys.readouterr().err
    after = sorted((path / "report").rglob("*")) if (path / "report").exists() else []
    assert after == before


@pytest.mark.skipif(not CHROMIUM.exists(), reason="headless Chromium is not installed")
def test_html_renders_in_headless_chromium(reports_written, tmp_path):
    shot = tmp_path / "shot.png"
    html = reports_written["blinded_crossover"] / "report.html"
    subprocess.run(
        [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", f"--screenshot={shot}",
         "--window-size=1200,2400", html.as_uri()],
        check=True, capture_output=True, timeout=60,
    )  # fmt: skip
    image = imread(shot)
    assert np.std(image[..., :3]) > 0.02 and (image[..., :3] < 0.5).mean() > 0.005


def test_cells_use_two_decimals_one_minus_sign_and_inf():
    from kneestudy.reports.render import cell

    assert [cell(-0.27512), cell(12.0), cell(float("inf")), cell(-float("inf"))] == [
        "-0.28",
        "12.00",
        "inf",
        "-inf",
    ]
    assert cell(8.2e-22) == "8.2e-22" and cell(-0.001) == "-0.001" and cell(-0.0) == "0.00"
    assert cell(float("nan")) == "" and cell(3) == "3"


def test_an_empty_table_reads_none():
    import pandas as pd

    from kneestudy.reports.render import Table, to_markdown

    text = to_markdown([Table(pd.DataFrame(columns=["subject_id", "reason"]), "stopped")])
    assert "| none |  |" in text


def test_a_blinded_report_written_after_unblinding_says_so(unblinded, tmp_path):
    import shutil

    from kneestudy.reports import write_report

    folder = tmp_path / "study"
    shutil.copytree(unblinded.parent, folder)  # holds report/unblinding_log.txt
    write_report(folder)
    text = (folder / "report" / "report.md").read_text(encoding="utf-8")
    assert "this study was unblinded before this report was written" in text


def test_a_blinded_manifests_sealed_subject_seeds_are_one_row():
    """A blinded crossover's subject seeds come from its sealed secret: the open manifest says
    ``"sealed"`` and the seeds table restates that."""
    from kneestudy.reports.report import _seed_table

    table = _seed_table({"study": 1, "cohort": 1, "subjects": "sealed", "jobs": {"S001-A": 5}})
    assert table.values.tolist() == [
        ["study", "", "study", 1],
        ["cohort", "", "cohort", 1],
        ["subject", "", "every subject's", "sealed"],
        ["job", "S001-A", "job", 5],
    ]


def test_library_warnings_are_report_notes_not_terminal_noise(tmp_path, capsys):
    """The synthetic validation study's nearly identical paired changes make scipy warn of
    precision loss: the warning goes to the report, once per message with its count."""
    folder = write_study(tmp_path / "v", "walker_validation", seed=5).path
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning that escaped would fail the report
        assert main(["report", str(folder)]) == 0
    assert capsys.readouterr().err == ""
    text = (folder / "report" / "report.md").read_text(encoding="utf-8")
    notes = text.split("## Library warnings", 1)[1]
    assert re.search(r"- RuntimeWarning: Precision loss occurred .* \(\d+×\)", notes)
