"""Pretrained vs scratch: KM medians, log-rank, RMST and final RMSE against independent fits."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.stats
from statsmodels.duration.survfunc import SurvfuncRight, survdiff

from kneestudy.reports.kinds import pretrained_vs_scratch as survival
from kneestudy.reports.populations import outcome_sessions
from kneestudy.reports.study import load_study
from tests.reports.conftest import read_sessions
from tests.reports.synthetic import BUDGET_STRIDES


@pytest.fixture(scope="module")
def study(studies):
    return studies["pretrained_vs_scratch"]


@pytest.fixture(scope="module")
def result(study):
    return survival.convergence(load_study(study.path).test_sessions, seed=3)


@pytest.fixture(scope="module")
def sessions(study):
    return read_sessions(study)


@pytest.mark.parametrize("init", ["pretrained", "scratch"])
def test_km_median_equals_survfuncright_and_covers_truth(result, sessions, study, init):
    group = sessions[sessions["init"] == init]
    fit = SurvfuncRight(group["converged_stride"], group["converged"].astype(int))
    estimate = result[f"km_median_{init}"]
    assert estimate.estimate == fit.quantile(0.5)
    assert (estimate.ci_low, estimate.ci_high) == pytest.approx(fit.quantile_ci(0.5))
    assert estimate.ci_low <= study.truth[f"median_{init}"] <= estimate.ci_high
    assert estimate.n == 30  # the pretraining pool is not analysed


def test_logrank_is_stratified_by_subject_and_equals_survdiff(result, sessions):
    chi2, p = survdiff(
        sessions["converged_stride"].to_numpy(float),
        sessions["converged"].to_numpy(int),
        (sessions["init"] == "pretrained").to_numpy(int),
        strata=sessions["subject_id"].to_numpy(),
    )
    estimate = result["logrank"]
    assert (estimate.estimate, estimate.p_value) == pytest.approx((chi2, p))
    assert "stratified by subject" in estimate.method
    assert estimate.p_value < 0.01


def _rmst_on_a_grid(time, status) -> float:
    """RMST by evaluating the KM step function on a fine grid (independent of the code)."""
    fit = SurvfuncRight(time, status)
    grid = np.linspace(0, BUDGET_STRIDES, 600 * 64 + 1)
    index = np.searchsorted(fit.surv_times, grid, side="right") - 1
    survival_at = np.where(index >= 0, fit.surv_prob[np.clip(index, 0, None)], 1.0)
    return float(np.sum(survival_at[:-1] * np.diff(grid)))


@pytest.mark.parametrize("init", ["pretrained", "scratch"])
def test_rmst_equals_grid_integral_and_covers_truth(result, sessions, study, init):
    group = sessions[sessions["init"] == init]
    expected = _rmst_on_a_grid(group["converged_stride"], group["converged"].astype(int))
    estimate = result[f"rmst_{init}"]
    assert estimate.estimate == pytest.approx(expected, rel=1e-3)
    assert estimate.ci_low < study.truth[f"rmst_{init}"] < estimate.ci_high


def test_rmst_difference_covers_truth(result, study):
    estimate = result["rmst_difference"]
    assert estimate.estimate == pytest.approx(
        result["rmst_pretrained"].estimate - result["rmst_scratch"].estimate
    )
    assert estimate.ci_low < study.truth["rmst_difference"] < estimate.ci_high < 0


def test_final_rmse_equals_ttest_rel_and_covers_truth(study, sessions):
    rows = outcome_sessions(load_study(study.path).test_sessions)
    estimate = survival.final_rmse(rows)["final_rmse"]
    wide = sessions.pivot_table(index="subject_id", columns="init", values="knee_rmse_deg")
    test = scipy.stats.ttest_rel(wide["pretrained"], wide["scratch"])
    assert estimate.p_value == pytest.approx(test.pvalue)
    assert (estimate.ci_low, estimate.ci_high) == pytest.approx(tuple(test.confidence_interval()))
    assert estimate.ci_low < study.truth["rmse_pretrained_minus_scratch_deg"] < estimate.ci_high


def test_parallel_groups_use_welch_and_an_unstratified_logrank(tmp_path):
    from tests.reports.synthetic import write_study

    study = write_study(tmp_path / "parallel", "pretrained_vs_scratch", seed=8, paired=False)
    loaded = load_study(study.path)
    result = survival.convergence(loaded.test_sessions, seed=1)
    assert "stratified" not in result["logrank"].method
    sessions = read_sessions(study)
    chi2, p = survdiff(
        sessions["converged_stride"].to_numpy(float),
        sessions["converged"].to_numpy(int),
        (sessions["init"] == "pretrained").to_numpy(int),
    )
    assert (result["logrank"].estimate, result["logrank"].p_value) == pytest.approx((chi2, p))
    final = survival.final_rmse(outcome_sessions(loaded.test_sessions))["final_rmse"]
    pre = sessions.loc[sessions["init"] == "pretrained", "knee_rmse_deg"]
    scr = sessions.loc[sessions["init"] == "scratch", "knee_rmse_deg"]
    assert final.p_value == pytest.approx(scipy.stats.ttest_ind(pre, scr, equal_var=False).pvalue)
    assert "Welch" in final.method and final.n == 30
