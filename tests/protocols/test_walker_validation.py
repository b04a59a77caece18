"""The walker_validation kind: its block is checked before anything runs, and a tiny study
writes the features, curves and reference ranges its report reads."""

from __future__ import annotations

import csv
import json
from importlib import resources
from pathlib import Path

import pandas as pd
import pytest

from infra.errors import InputError
from protocols import load_protocol, run_study
from reports import write_report

TINY = """\
study:
  name: tiny-validation
  seed: 5
cohort:
  n: 2
outcome:
  window_strides: 8
protocol:
  kind: walker_validation
  strides: 12
  timesteps_s: [0.0005]
  sensitivity:
    - parameter: gait_noise
      factors: [2.0]
  knee_settings:
    - label: stiff_swe
      phase: swe
      stiffness_factor: 2.0
      equilibrium_deg: 0
"""


def _protocol(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "validation.yaml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize(("old", "new", "message"), [
    ("timesteps_s: [0.0005]", "timesteps_s: [0.003]", r"yaml:11: protocol.timesteps_s\[0\]"),
    ("timesteps_s: [0.0005]", "timesteps_s: [0.001]", "the model's own timestep"),
    ("timesteps_s: [0.0005]", "timesteps_s: [0.0005, 0.0005]", "repeats 0.0005"),
    ("timesteps_s: [0.0005]", "timesteps_s: [fast]", r"timesteps_s\[0\] must be a number"),
    ("factors: [2.0]", "factors: [1]", "differ from 1"),
    ("factors: [2.0]", "factors: [20]", r"must lie in \[0.1, 10.0\]"),
    ("gait_noise", "contact_friction", "must be one of contact_stiffness"),
    ("strides: 12", "strides: 4", r"must be >= outcome.window_strides \(8\)"),
    ("stiffness_factor: 2.0", "stiffness_factor: 3", r"stiffness_factor must lie in \[0.5, 2\]"),
    ("equilibrium_deg: 0", "equilibrium_deg: 30", r"must lie in \[0, 20\] deg for swe"),
    ("phase: swe", "phase: toe", "phase must be 'stf' or 'ste' or 'swf' or 'swe'"),
    ("label: stiff_swe", "label: 'a b'", "must be 1-40 letters"),
])  # fmt: skip
def test_a_bad_block_is_one_line_naming_the_field(tmp_path, old, new, message):
    assert old in TINY
    with pytest.raises(InputError, match=message) as error:
        load_protocol(_protocol(tmp_path, TINY.replace(old, new)))
    assert "\n" not in str(error.value)


def test_a_parameter_listed_twice_is_refused(tmp_path):
    text = TINY.replace(
        "  knee_settings:", "    - parameter: gait_noise\n      factors: [0.5]\n  knee_settings:"
    )
    with pytest.raises(InputError, match="lists 'gait_noise' twice"):
        load_protocol(_protocol(tmp_path, text))


@pytest.fixture(scope="module")
def tiny_study(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("validation")
    out = folder / "study"
    run_study(_protocol(folder, TINY), out, executor="serial")
    write_report(out)
    return out


def test_every_subject_walks_every_condition_on_one_seed(tiny_study):
    sessions = pd.read_csv(tiny_study / "sessions.csv", keep_default_na=False)
    conditions = ["nominal", "timestep 0.0005 s", "gait_noise x2", "knee stiff_swe"]
    assert list(sessions["condition"]) == conditions * 2
    groups = ["nominal", "verification", "sensitivity", "knee_setting"]
    assert list(sessions["group"]) == groups * 2
    assert (sessions["strides"] == 12).all()
    features = pd.read_csv(tiny_study / "gait_features.csv")
    assert len(features) == 2 * 4 * 12
    walked = features[~features["fell"]]
    assert walked["stride_time_s"].between(0.7, 1.5).all()
    # Common random numbers: the same stride-time draws, so the nominal and the noisier walk
    # differ, but a second run of the study gives the same bytes (checked elsewhere for all
    # kinds); here, the noisier walk's stride times spread more.
    spread = walked.groupby("condition")["stride_time_s"].std()
    assert spread["gait_noise x2"] > spread["nominal"]


def test_a_knee_setting_walks_its_impedance_and_only_there(tiny_study):
    strides = pd.read_parquet(tiny_study / "strides.parquet")
    swe = strides.groupby(["subject_id", "condition"])[
        ["swe_stiffness_nm_per_rad", "swe_equilibrium_deg"]
    ].mean()
    for subject in ("S001", "S002"):
        naive = swe.loc[(subject, "nominal")]
        stiff = swe.loc[(subject, "knee stiff_swe")]
        assert stiff["swe_stiffness_nm_per_rad"] == pytest.approx(
            2.0 * naive["swe_stiffness_nm_per_rad"]
        )
        assert stiff["swe_equilibrium_deg"] == 0.0
        assert swe.loc[(subject, "gait_noise x2")].equals(naive)


def test_the_folder_keeps_the_reference_ranges_it_was_judged_by(tiny_study):
    shipped = resources.files("gait").joinpath("data/reference_ranges.csv").read_text("utf-8")
    expected = list(csv.DictReader(shipped.splitlines()))
    written = list(
        csv.DictReader((tiny_study / "reference_ranges.csv").read_text("utf-8").splitlines())
    )
    assert [r["feature"] for r in written] == [r["feature"] for r in expected]
    assert [r["source"] for r in written] == [r["source"] for r in expected]


def test_the_curves_and_the_report(tiny_study):
    curves = pd.read_csv(tiny_study / "gait_curves.csv")
    assert len(curves) == 2 * 4 * 101
    assert curves["prosthetic_knee_deg"].max() > 40.0  # a swing
    report = (tiny_study / "report" / "report.md").read_text(encoding="utf-8")
    assert "## Credibility summary" in report
    assert "Verification (calculation)" in report
    assert "gait_noise x2" in report
    assert "## Fixed knee settings" in report
    assert "largest change of the knee RMSE per phase: knee_swe: knee stiff_swe" in report
    results = json.loads((tiny_study / "report" / "results.json").read_text(encoding="utf-8"))
    names = {analysis["name"] for analysis in results["analyses"]}
    assert {"knee_setting_stiff_swe", "sensitivity_gait_noise_x2"} <= names
