"""The walker_validation kind: its block and its credibility plan are checked before anything
runs, and a tiny study writes the features, curves and reference ranges its report reads, with
the plan in its manifest and at the head of its report."""

from __future__ import annotations

import csv
import json
from importlib import resources
from pathlib import Path

import pandas as pd
import pytest

from kneestudy.cli import main
from kneestudy.gait.references import reference_ranges
from kneestudy.infra.errors import InputError
from kneestudy.protocols import load_protocol, run_study
from kneestudy.protocols.kinds.walker_validation_plan import MODEL_RISKS, acceptance_of, model_risk
from kneestudy.reports import write_report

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
  credibility:
    context_of_use: a tiny test of the kind
    question_of_interest: does the report open with the plan?
    model_influence: low
    decision_consequence: low
    model_risk: low
  acceptance:
    - rows: all
      rule: median_inside
    - rows: published
      rule: fraction_inside
      threshold: 0.5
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


PLAN = TINY[TINY.index("  credibility:") :]


@pytest.mark.parametrize(("old", "new", "message"), [
    (PLAN, "", r"yaml:8: protocol.credibility is missing: a walker_validation protocol states "
     r"its credibility plan before the run \(ASME V&V 40\)"),
    ("    model_risk: low\n", "", r"yaml:\d+: protocol.credibility.model_risk is missing from "
     "the credibility plan"),
    ("    context_of_use: a tiny test of the kind\n", "", "credibility.context_of_use is missing"),
    ("model_risk: low", "model_risk: medium", r"yaml:\d+: protocol.credibility.model_risk must "
     r"be 'low' \(model_influence low with decision_consequence low\), got 'medium'"),
    ("model_risk: low", "model_risk: tiny", "model_risk must be one of low, low-medium"),
    ("model_influence: low", "model_influence: huge", "model_influence must be 'low' or"),
    (PLAN[PLAN.index("  acceptance:") :], "", r"protocol.acceptance is missing: the credibility "
     "plan sets each reference row's acceptance rule before the run"),
    ("rows: all", "rows: speed_m_s", r"protocol.acceptance sets no rule for 15 reference "
     r"row\(s\): cadence_steps_min/healthy"),
    ("rows: all", "rows: scuff/healthy", r"acceptance\[0\].rows names 'scuff/healthy', which is "
     "no row"),
    ("rows: all", "rows: walking_joy", r"acceptance\[0\].rows must be all, published, "
     "assumption, a feature"),
    ("rows: all", "rows: published", r"acceptance\[1\].rows repeats 'published'; name each "
     "set of rows once"),
    ("threshold: 0.5", "threshold: 80", r"acceptance\[1\].threshold must be a fraction in "
     r"\(0, 1\]"),
    ("threshold: 0.5", "threshold: null", r"acceptance\[1\].threshold must be a fraction"),
    ("rule: median_inside", "rule: median_inside\n      threshold: 0.5",
     r"acceptance\[0\].threshold applies to fraction_inside only"),
    ("rule: median_inside", "rule: mean_inside", r"acceptance\[0\].rule must be "
     "'median_inside' or 'fraction_inside' or 'p5_p95_inside'"),
])  # fmt: skip
def test_a_protocol_without_a_full_credibility_plan_is_refused(tmp_path, old, new, message):
    assert old in TINY
    with pytest.raises(InputError, match=message) as error:
        load_protocol(_protocol(tmp_path, TINY.replace(old, new, 1)))
    assert "\n" not in str(error.value)


def test_kneestudy_validate_refuses_a_protocol_without_a_plan_in_one_line(tmp_path, capsys):
    path = _protocol(tmp_path, TINY.replace(PLAN, ""))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith(f"kneestudy validate: error: {path}:8: protocol.credibility is missing")


def test_the_model_risk_is_the_sum_of_influence_and_consequence():
    assert model_risk("low", "low") == "low"
    assert model_risk("medium", "low") == model_risk("low", "medium") == "low-medium"
    assert model_risk("medium", "medium") == "medium"
    assert model_risk("high", "medium") == "medium-high"
    assert model_risk("high", "high") == "high"
    assert len(MODEL_RISKS) == 5


def test_the_shipped_protocol_states_its_plan_and_a_rule_for_every_row():
    protocol = load_protocol("walker_validation").settings.protocol
    plan = protocol.credibility
    assert "test bed for comparing prosthetic-knee tuners in silico" in " ".join(
        plan.context_of_use.split()
    )
    assert "without more falls" in plan.question_of_interest
    assert (plan.model_influence, plan.decision_consequence) == ("medium", "low")
    assert plan.model_risk == "low-medium" and plan.rationale
    rules = {
        (r.feature, r.population): (acceptance_of(protocol.acceptance, r), r.kind)
        for r in reference_ranges()
    }
    for (feature, population), (entry, kind) in rules.items():
        if kind == "assumption" or (feature, population) in {
            ("speed_m_s", "healthy"),  # a range of group means, not of people
            ("stance_asymmetry_pct", "prosthetic"),  # sign-only ranges
            ("grf_peak_asymmetry_bw", "prosthetic"),
        }:
            assert entry.rule == "median_inside", feature
        else:  # published ranges of prosthesis users
            assert population == "prosthetic"
            assert (entry.rule, entry.threshold) == ("fraction_inside", 0.8), feature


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
    shipped = (
        resources.files("kneestudy.gait").joinpath("data/reference_ranges.csv").read_text("utf-8")
    )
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
    # The report opens its section with the plan the manifest keeps, then the verdicts.
    manifest = json.loads((tiny_study / "manifest.json").read_text(encoding="utf-8"))
    block = manifest["protocol"]["settings"]["protocol"]
    assert block["credibility"]["model_risk"] == "low"
    assert block["acceptance"][1] == {
        "rows": "published",
        "rule": "fraction_inside",
        "threshold": 0.5,
    }
    plan = report.index("## Credibility plan")
    assert (
        plan < report.index("## Verdict per reference row") < report.index("## Credibility summary")
    )
    assert "Context of use: a tiny test of the kind" in report
    assert "fraction_inside >= 0.5" in report
    assert "Verification (calculation)" in report
    assert "gait_noise x2" in report
    assert "## Fixed knee settings" in report
    assert "largest change of the knee RMSE per phase: knee_swe: knee stiff_swe" in report
    results = json.loads((tiny_study / "report" / "results.json").read_text(encoding="utf-8"))
    names = {analysis["name"] for analysis in results["analyses"]}
    assert {"knee_setting_stiff_swe", "sensitivity_gait_noise_x2"} <= names
