"""Tests of ``kneestudy cohort``, in process and as ``python -m kneestudy``."""

from __future__ import annotations

import subprocess
import sys

import pytest

from kneestudy.cli import main
from kneestudy.cohort import Cohort, CohortSpec, generate


def test_writes_the_cohort_and_prints_the_summary(tmp_path, capsys):
    out = tmp_path / "cohort.csv"
    assert main(["cohort", "--n", "40", "--seed", "7", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    cohort = Cohort.from_csv(out)
    assert cohort == generate(CohortSpec(), 40, seed=7)
    assert printed == cohort.summary() + f"\nWrote 40 subjects to {out}\n"
    screening = cohort.screening
    assert printed.startswith(
        f"Screened {screening.screened}, excluded {screening.n_excluded}, enrolled 40 (seed 7)\n"
    )
    assert "excluded, BMI outside [18.5, 40] kg/m²:" in printed
    for row in ("female", "male", "all"):
        assert f"\n  {row} " in printed
    assert "height (m)" in printed and " ± " in printed


def test_spec_file_and_yaml_output(tmp_path, capsys):
    spec = tmp_path / "spec.yaml"
    spec.write_text("male_fraction: 0.0\n", encoding="utf-8")
    out = tmp_path / "cohort.yaml"
    assert main(["cohort", "--n", "5", "--seed", "1", "--spec", str(spec), "--out", str(out)]) == 0
    assert {s.sex for s in Cohort.from_yaml(out)} == {"female"}
    assert "\n  male " not in capsys.readouterr().out


def test_help_describes_every_option(capsys):
    assert main(["cohort", "--help"]) == 0
    text = capsys.readouterr().out
    for option in ("--n N", "--seed S", "--spec FILE.yaml", "--out FILE.csv"):
        assert option in text
    assert main(["--help"]) == 0
    assert "cohort" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("arguments", "expected"),
    [
        (
            ["--n", "0", "--seed", "1"],
            "kneestudy cohort: error: argument --n: must be an integer in [1, 100000], got '0' "
            "(see 'kneestudy cohort --help')",
        ),
        (
            ["--n", "ten", "--seed", "1"],
            "kneestudy cohort: error: argument --n: must be an integer in [1, 100000], got 'ten' "
            "(see 'kneestudy cohort --help')",
        ),
        (
            ["--n", "100000000", "--seed", "1"],
            "kneestudy cohort: error: argument --n: must be an integer in [1, 100000], got "
            "'100000000' (see 'kneestudy cohort --help')",
        ),
        (
            ["--seed", "1"],
            "kneestudy cohort: error: the following arguments are required: --n "
            "(see 'kneestudy cohort --help')",
        ),
        (
            ["--n", "3", "--seed", "1", "--spec", "{tmp}/nope.yaml"],
            "kneestudy cohort: error: {tmp}/nope.yaml: file not found",
        ),
    ],
    ids=["n-zero", "n-text", "n-huge", "n-missing", "spec-missing"],
)
def test_bad_arguments_exit_2_with_one_line(tmp_path, capsys, arguments, expected):
    arguments = [a.format(tmp=tmp_path) for a in arguments]
    code = main(["cohort", *arguments, "--out", str(tmp_path / "c.csv")])
    captured = capsys.readouterr()
    assert code == 2
    assert captured.err == expected.format(tmp=tmp_path) + "\n"
    assert captured.out == ""
    assert not (tmp_path / "c.csv").exists()


def test_unwritable_output(tmp_path, capsys):
    assert main(["cohort", "--n", "2", "--seed", "1", "--out", str(tmp_path / "no/c.csv")]) == 2
    assert capsys.readouterr().err == (
        f"kneestudy cohort: error: {tmp_path}/no/c.csv: folder '{tmp_path}/no' does not exist\n"
    )
    assert main(["cohort", "--n", "2", "--seed", "1", "--out", str(tmp_path / "c.txt")]) == 2
    assert capsys.readouterr().err.endswith(
        "has suffix '.txt'; expected one of .csv, .yaml, .yml\n"
    )


@pytest.mark.parametrize(
    ("spec_text", "expected"),
    [
        (
            "age:\n  sd_y: -3\n",
            "spec.yaml:2: age.sd_y must be >= 0 (a standard deviation), got -3.0",
        ),
        (
            "male_fraction: 0.5\nbody:\n  male: {height_sd_m: [\n",
            "spec.yaml:4: invalid YAML: expected the node content, but found '<stream end>'",
        ),
        ("segment: {}\n", "spec.yaml:1: segment is not a known field; did you mean 'segments'?"),
    ],
    ids=["negative-sd", "yaml-syntax", "unknown-field"],
)
def test_module_entry_point_exits_2_with_one_line_never_a_traceback(tmp_path, spec_text, expected):
    (tmp_path / "spec.yaml").write_text(spec_text, encoding="utf-8")
    arguments = ["cohort", "--n", "3", "--seed", "1", "--spec", "spec.yaml", "--out", "c.csv"]
    result = subprocess.run(
        [sys.executable, "-m", "kneestudy", *arguments],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 2
    assert result.stdout == ""
    assert result.stderr.count("\n") == 1
    assert result.stderr.startswith(f"kneestudy cohort: error: {expected}")
    assert "Traceback" not in result.stderr
