"""Representation comparison: Table II, paired differences and BE curves vs direct scipy."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import scipy.stats

from kneestudy.reports.kinds import representation_comparison as representation
from kneestudy.reports.populations import outcome_sessions
from kneestudy.reports.study import load_study
from tests.reports.conftest import read_sessions


@pytest.fixture(scope="module")
def study(studies):
    return studies["representation_comparison"]


@pytest.fixture(scope="module")
def analysed(study):
    loaded = load_study(study.path)
    return representation.analyse(outcome_sessions(loaded.test_sessions), loaded.learning_curves)


@pytest.fixture(scope="module")
def sessions(study):
    return read_sessions(study)


def _t_interval(values: np.ndarray) -> tuple[float, float]:
    return scipy.stats.t.interval(
        0.95, len(values) - 1, loc=np.mean(values), scale=scipy.stats.sem(values)
    )


@pytest.mark.parametrize("rep", ["fourier", "time"])
@pytest.mark.parametrize(
    ("column", "truth"),
    [("delta_be_pct", "delta_be"), ("iterations_to_convergence", "iterations")],
)
def test_table_two_means_equal_t_intervals_and_cover_truth(
    analysed, sessions, study, rep, column, truth
):
    estimate = analysed[0][f"{column}_{rep}"]
    values = sessions.loc[sessions["representation"] == rep, column].to_numpy(float)
    assert estimate.estimate == pytest.approx(values.mean())
    assert (estimate.ci_low, estimate.ci_high) == pytest.approx(_t_interval(values))
    assert estimate.ci_low < study.truth[f"{truth}_{rep}"] < estimate.ci_high
    table = analysed[0].tables["table_ii"]
    assert len(table) == 8 and set(table["representation"]) == {"fourier", "time"}


@pytest.mark.parametrize(
    ("name", "column", "truth"),
    [
        ("delta_be_pct_difference", "delta_be_pct", "delta_be_difference"),
        ("rmse_difference", "knee_rmse_deg", "rmse_difference"),
    ],
)
def test_paired_differences_equal_ttest_rel_and_cover_truth(
    analysed, sessions, study, name, column, truth
):
    wide = sessions.pivot_table(index="subject_id", columns="representation", values=column)
    test = scipy.stats.ttest_rel(wide["fourier"], wide["time"])
    estimate = analysed[1][name]
    assert estimate.contrast == "fourier - time"
    assert estimate.p_value == pytest.approx(test.pvalue)
    assert (estimate.ci_low, estimate.ci_high) == pytest.approx(tuple(test.confidence_interval()))
    assert estimate.ci_low < study.truth[truth] < estimate.ci_high


def test_be_curves_are_per_iteration_means_with_t_bands(analysed, study):
    curves = analysed[0].tables["be_curves"]
    learning = read_sessions(study)[["subject_id", "session", "representation"]].merge(
        pd.read_csv(study.path / "learning_curves.csv"),
        on=["subject_id", "session", "representation"],
    )
    row = curves[(curves["representation"] == "time") & (curves["iteration"] == 5)].iloc[0]
    values = learning.loc[
        (learning["representation"] == "time") & (learning["iteration"] == 5),
        "bellman_error_normalised",
    ].to_numpy(float)
    assert row["mean"] == pytest.approx(values.mean())
    assert (row["ci_low"], row["ci_high"]) == pytest.approx(_t_interval(values))
    first = curves[curves["iteration"] == 1]
    assert (first["mean"] == 1).all() and (first["ci_low"] == 1).all()
    assert len(curves) == 2 * 20
