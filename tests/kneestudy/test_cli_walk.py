"""Tests of ``kneestudy walk``: JSON summary, model export, errors."""

from __future__ import annotations

import json

import mujoco
import pytest

from kneestudy.cli import main
from kneestudy.cohort import CohortSpec, generate

JSON_KEYS = {
    "strides", "falls", "stride_time_s", "speed_m_s", "cadence_steps_min", "grf_peak_bw",
    "healthy_knee", "prosthetic_knee", "healthy_knee_corr_normative", "strides_per_s",
    "toe_off_pct", "double_support_pct", "swing_foot_scuff_fraction", "min_toe_clearance_mm",
    "prosthetic_foot", "healthy_foot",
}  # fmt: skip
KNEE_KEYS = {
    "stance_peak_deg", "stance_peak_pct", "stance_flexion_deg", "swing_peak_deg",
    "swing_peak_pct", "heel_strike_deg", "rmse_vs_normative_deg",
}  # fmt: skip
FOOT_KEYS = {
    "stance_pct", "grf_heel_transient_bw", "grf_loading_peak_bw", "grf_loading_peak_pct",
    "grf_pushoff_peak_bw", "grf_pushoff_peak_pct", "grf_valley_bw",
}  # fmt: skip


def test_json_summary_has_every_documented_key(capsys):
    assert main(["walk", "--strides", "4", "--seed", "1", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert set(summary) >= JSON_KEYS
    assert summary["strides"] == 4
    assert set(summary["healthy_knee"]) == KNEE_KEYS == set(summary["prosthetic_knee"])
    assert set(summary["healthy_foot"]) == FOOT_KEYS == set(summary["prosthetic_foot"])
    assert set(summary["stride_time_s"]) == {"mean", "cv"}
    assert 0.5 < summary["stride_time_s"]["mean"] < 2.0


def test_cohort_member_plot_and_xml(tmp_path, capsys):
    cohort_file = tmp_path / "cohort.csv"
    generate(CohortSpec(), 3, seed=4).to_csv(cohort_file)
    xml, png = tmp_path / "walker.xml", tmp_path / "walk.png"
    args = ["walk", "--cohort", str(cohort_file), "--subject", "S002", "--strides", "3"]
    assert main([*args, "--plot", str(png), "--save-xml", str(xml)]) == 0
    assert "subject S002" in capsys.readouterr().out
    assert png.stat().st_size > 10_000
    model = mujoco.MjModel.from_xml_path(str(xml))
    assert model.nu == 5 and model.njnt == 9


@pytest.mark.parametrize(("suffix", "magic"), [(".svg", b"<?xml"), (".pdf", b"%PDF")])
def test_the_plot_is_written_as_vector_graphics(tmp_path, suffix, magic):
    figure = tmp_path / f"walk{suffix}"
    assert main(["walk", "--strides", "2", "--seed", "0", "--plot", str(figure)]) == 0
    assert figure.read_bytes().startswith(magic)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--strides", "0"], "--strides must be in [1, 100000], got 0"),
        (["--strides", "1000000000"], "--strides must be in [1, 100000], got 1000000000"),
        (["--seed", "-1"], "--seed must be >= 0, got -1"),
        (["--day", "-1"], "--day must be >= 0, got -1"),
        (["--plot", "walk.txt"], "--plot must name a .png, .svg or .pdf file"),
        (["--height", "3.1"], "height_m must be in [1.0, 2.5]"),
        (["--cohort", "missing.csv", "--subject", "S001"], "missing.csv: no such file"),
        (["--cohort", "x.csv", "--height", "1.7"], "not both"),
        (["--subject", "S001"], "--cohort and --subject go together"),
        (["--plot", "no/such/folder/walk.png"], "--plot folder 'no/such/folder' does not exist"),
        (["--save-xml", "no/such/folder/walker.xml"], "--save-xml folder 'no/such/folder'"),
        (["--save-xml", "walker.txt"], "--save-xml must name a .xml file"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args, message, capsys):
    assert main(["walk", *args]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1


def test_unknown_subject_is_named(tmp_path, capsys):
    cohort_file = tmp_path / "cohort.csv"
    generate(CohortSpec(), 2, seed=4).to_csv(cohort_file)
    assert main(["walk", "--cohort", str(cohort_file), "--subject", "S009"]) == 2
    assert "no subject 'S009' in the cohort (ids: S001, S002)" in capsys.readouterr().err


def test_walking_in_pieces_for_the_progress_line_walks_the_same_strides():
    import numpy as np

    from kneestudy.cohort import Subject
    from kneestudy.commands.walk import PROGRESS_EVERY, _walk_with_progress
    from kneestudy.gait import Walker

    subject = Subject.from_anthropometry(1.75, 75.0, "male")
    n = PROGRESS_EVERY + 3
    whole = Walker(subject, seed=4).walk(n)
    pieces = _walk_with_progress(Walker(subject, seed=4), n)
    assert len(pieces) == n
    for one, other in zip(whole, pieces, strict=True):
        np.testing.assert_array_equal(one.prosthetic_knee_deg, other.prosthetic_knee_deg)
