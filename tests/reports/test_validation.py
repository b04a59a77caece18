"""reports.validation: the validation table, the convergence order and the sensitivity signs
are what the synthetic walker-validation folder was built to give."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from reports.study import load_study
from reports.validation import (
    FALL_RATE,
    KNEE_RMSE,
    load_tables,
    observed_order,
    sensitivity_table,
    validation_table,
    verification_table,
)
from tests.reports.synthetic import (
    VALIDATION_BASE,
    VALIDATION_REFERENCES,
    VALIDATION_SLOPES,
    VALIDATION_TIMESTEPS,
)


@pytest.fixture(scope="module")
def folder(studies):
    study = load_study(studies["walker_validation"].path)
    features, curves, references = load_tables(study)
    return study, features, curves, references


def test_the_validation_table_passes_and_fails_what_the_folder_was_built_to(folder):
    _, features, _, references = folder
    table = validation_table(features, references)
    expected = {(f, p): result for f, p, *_, result in VALIDATION_REFERENCES}
    got = dict(
        zip(zip(table["feature"], table["population"], strict=True), table["result"], strict=True)
    )
    assert got == expected
    row = table.set_index("feature").loc["cadence_steps_min"]
    # The nominal walk is at the model's timestep: the first-order shift 0.3 above the finest.
    assert row["cohort_median"] == pytest.approx(
        VALIDATION_BASE["cadence_steps_min"] + 0.3, abs=0.1
    )
    assert row["inside_fraction"] == 0.0
    scuff = table.set_index("feature").loc["scuff"]
    assert scuff["cohort_median"] == pytest.approx(0.2)  # a mean over strides: a fraction
    assert scuff["kind"] == "project criterion"
    assert table.set_index("feature").loc["speed_m_s", "kind"] == "published"


def test_no_subject_value_is_no_data_not_a_pass(folder):
    _, features, _, references = folder
    table = validation_table(features.assign(fell=True), references)
    assert set(table["result"]) == {"no data"}
    assert (table["n_subjects"] == 0).all()


@pytest.mark.parametrize("order", [1.0, 2.0, 0.5])
def test_the_observed_order_of_an_exact_power_law_is_recovered(order):
    h = np.array([0.004, 0.002, 0.001])
    values = 3.0 + 7.0 * h**order
    assert observed_order(values, 2.0) == pytest.approx(order)


def test_no_order_when_the_solutions_do_not_differ():
    assert math.isnan(observed_order([1.0, 1.0, 1.0], 2.0))
    assert math.isnan(observed_order([1.0, 2.0, 2.0], 2.0))


def test_the_first_order_synthetic_series_gives_order_one(folder):
    study, features, _, references = folder
    columns = list(dict.fromkeys(references["feature"]))
    table = verification_table(features, study.test_sessions, columns).set_index("measure")
    assert [c for c in table.columns if c.startswith("dt=")] == [
        f"dt={dt:g}" for dt in VALIDATION_TIMESTEPS
    ]
    for measure in (KNEE_RMSE, "speed_m_s", "cadence_steps_min"):
        assert table.loc[measure, "observed_order"] == pytest.approx(1.0, abs=1e-6)
        assert table.loc[measure, "nominal_minus_finest"] == pytest.approx(0.3)
    assert math.isnan(table.loc[FALL_RATE, "observed_order"])  # no falls at any timestep


def test_a_flag_feature_is_a_fraction_of_strides_in_every_table(folder):
    study, features, _, references = folder
    columns = dict(zip(references["feature"], references["per_subject"], strict=True))
    table = verification_table(features, study.test_sessions, columns).set_index("measure")
    # The scuff flag is 1 on every fifth stride: its per-subject mean is 0.2 (a median: 0).
    assert table.loc["scuff", "dt=0.001"] == pytest.approx(0.2)
    plain = verification_table(features, study.test_sessions, list(columns)).set_index("measure")
    assert plain.loc["scuff", "dt=0.001"] == 0.0


def test_sensitivity_signs_and_sizes_follow_the_synthetic_linear_model(folder):
    study, features, _, references = folder
    columns = list(dict.fromkeys(references["feature"]))
    table = sensitivity_table(features, study.test_sessions, columns)
    assert set(table["parameter"]) == set(VALIDATION_SLOPES)
    for row in table[table["measure"].isin([KNEE_RMSE, "speed_m_s"])].itertuples():
        expected = VALIDATION_SLOPES[row.parameter] * math.log(row.factor)
        assert np.sign(row.delta) == np.sign(expected)
        assert row.delta == pytest.approx(expected, abs=1e-6)
    falls = table[table["measure"] == FALL_RATE]
    assert (falls["delta"] == 0.0).all()


def test_a_protocol_without_timesteps_or_perturbations_has_empty_tables(folder):
    study, features, _, _ = folder
    sessions = study.test_sessions
    nominal = sessions[sessions["group"] == "nominal"]
    assert verification_table(features, nominal, ["speed_m_s"]).empty
    assert sensitivity_table(features, nominal, ["speed_m_s"]).empty


def test_the_report_opens_with_the_credibility_summary(reports_written):
    text = (reports_written["walker_validation"] / "report.md").read_text(encoding="utf-8")
    summary = text.index("## Credibility summary")
    assert summary < text.index("## Validation") < text.index("## Verification")
    assert text.index("## Verification") < text.index("## Sensitivity")
    assert "outside: cadence_steps_min (healthy) 130" in text
    assert "observed order 1" in text
    assert "Tuner:" not in text  # a validation study runs no tuner
    figures = {
        path.stem for path in (reports_written["walker_validation"] / "figures").glob("*.png")
    }
    assert {"validation_knee", "validation_grf", "sensitivity_tornado"} <= figures
    # No per-condition trajectory: a validation study's conditions would crowd it.
    assert not {"knee_trajectory", "adverse_events_falls"} & figures
    tables = reports_written["walker_validation"] / "tables"
    assert set(pd.read_csv(tables / "validation.csv")["result"]) == {"pass", "fail"}


def _cohort_at(references: pd.DataFrame, value_of) -> pd.DataFrame:
    """A nominal walk of 5 subjects x 10 strides whose every feature is ``value_of(row)``."""
    rows = []
    for subject in ("S001", "S002", "S003", "S004", "S005"):
        for stride in range(10):
            row = {"subject_id": subject, "condition": "nominal", "stride": stride}
            row |= {"fell": False, "stalled": False}
            row |= {ref.feature: value_of(ref) for ref in references.itertuples()}
            rows.append(row)
    return pd.DataFrame(rows)


@pytest.fixture(scope="module")
def shipped_references() -> pd.DataFrame:
    path = Path(__file__).resolve().parents[2] / "gait" / "data" / "reference_ranges.csv"
    return pd.read_csv(path, keep_default_na=False).astype({"low": float, "high": float})


def test_an_oracle_cohort_passes_every_shipped_reference(shipped_references):
    # Every feature in the middle of its range (a sign-only range: just inside it). Features
    # shared by two populations take the healthy row's value; both ranges hold it here.
    def middle(ref):
        low, high = ref.low, ref.high
        return low + 0.01 if math.isinf(high) else 0.5 * (low + high)

    first = shipped_references.drop_duplicates("feature")
    table = validation_table(_cohort_at(first, middle), shipped_references)
    assert (table["result"] == "pass").all(), table[table["result"] != "pass"]


def test_a_cohort_that_knows_nothing_fails_nearly_every_reference(shipped_references):
    # Every feature far above its range: nothing of a human walk is in it.
    def far_above(ref):
        return (ref.low if math.isinf(ref.high) else ref.high) + 1000.0

    table = validation_table(_cohort_at(shipped_references, far_above), shipped_references)
    passed = table[table["result"] == "pass"]
    # Only sign-only ranges (>= 0) hold a value far above their lower end.
    assert set(passed["reference"]) <= {">= 0"}
    assert len(passed) <= 2
