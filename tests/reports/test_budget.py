"""Step budget: two-stage slope (primary), mixed model on log2(budget), Holm comparisons and
plateau fit vs direct fits. The primary's size is checked in ``tests/reports/test_size.py``."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize
import scipy.stats
import statsmodels.api as sm
from statsmodels.stats.multitest import multipletests

from kneestudy.reports.kinds import step_budget as budget
from kneestudy.reports.populations import outcome_sessions
from kneestudy.reports.study import load_study
from tests.reports.conftest import read_sessions
from tests.reports.synthetic import BUDGETS


@pytest.fixture(scope="module")
def study(studies):
    return studies["step_budget"]


@pytest.fixture(scope="module")
def results(study):
    rows = outcome_sessions(load_study(study.path).test_sessions)
    return {e.name: e for r in budget.analyse(rows) for e in r.estimates}


@pytest.fixture(scope="module")
def sessions(study):
    return read_sessions(study)


def test_the_primary_is_the_t_test_of_per_subject_ols_slopes(results, sessions, study):
    slopes = [
        np.polyfit(np.log2(group["budget_strides"].to_numpy(float)), group["knee_rmse_deg"], 1)[0]
        for _, group in sessions.groupby("subject_id", sort=False)
    ]
    test = scipy.stats.ttest_1samp(slopes, 0.0)
    estimate = results["rmse_log2_budget"]
    assert estimate.estimate == pytest.approx(np.mean(slopes), abs=1e-10)
    assert estimate.p_value == pytest.approx(test.pvalue, rel=1e-8)
    ci = test.confidence_interval()
    assert (estimate.ci_low, estimate.ci_high) == pytest.approx((ci.low, ci.high), abs=1e-10)
    assert estimate.n == 16 and "two-stage" in estimate.method
    assert estimate.ci_low < study.truth["slope_per_doubling_deg"] < estimate.ci_high < 0


def test_a_subject_with_one_budget_has_no_slope(sessions):
    rows = sessions[~((sessions["subject_id"] == sessions["subject_id"].iloc[0])
                      & (sessions["budget_strides"] != 25))]  # fmt: skip
    result = budget.log2_budget_two_stage(rows)
    assert result.estimates[0].n == 15
    assert result.notes == ("1 subject(s) with fewer than 2 budgets have no slope",)
    assert len(result.tables["budget_subject_slopes"]) == 15


def test_log2_slope_equals_mixedlm_with_explicit_exog_and_covers_truth(results, sessions, study):
    exog = sm.add_constant(np.log2(sessions["budget_strides"].to_numpy(float)))
    fit = sm.MixedLM(
        sessions["knee_rmse_deg"], exog, groups=sessions["subject_id"], exog_re=exog
    ).fit(reml=True)
    estimate = results["rmse_log2_budget_mixedlm"]
    assert "random intercept and log2-budget slope per subject" in estimate.method
    assert estimate.estimate == pytest.approx(fit.fe_params.iloc[1], abs=1e-6)
    assert (estimate.ci_low, estimate.ci_high) == pytest.approx(
        tuple(fit.conf_int().iloc[1]), abs=1e-6
    )
    # The known slope: the least-squares projection of the model's mean curve on log2(budget).
    assert estimate.ci_low < study.truth["slope_per_doubling_deg"] < estimate.ci_high < 0


def test_each_budget_vs_largest_is_holm_adjusted_and_covers_truth(results, sessions, study):
    wide = sessions.pivot_table(
        index="subject_id", columns="budget_strides", values="knee_rmse_deg"
    )
    largest = BUDGETS[-1]
    tests = [scipy.stats.ttest_rel(wide[b], wide[largest]) for b in BUDGETS[:-1]]
    holm = multipletests([t.pvalue for t in tests], method="holm")[1]
    for b, test, p in zip(BUDGETS[:-1], tests, holm, strict=True):
        name = f"budget_{b}_vs_{largest}"
        estimate = results[name]
        assert estimate.p_value == pytest.approx(p)
        assert (estimate.ci_low, estimate.ci_high) == pytest.approx(
            tuple(test.confidence_interval())
        )
        assert estimate.ci_low < study.truth[name] < estimate.ci_high


def test_plateau_fit_equals_curve_fit_and_covers_truth(results, sessions, study):
    improvement = sessions["rmse_naive_deg"] - sessions["knee_rmse_deg"]
    (delta_max, tau), _ = scipy.optimize.curve_fit(
        lambda b, d, t: d * (1 - np.exp(-b / t)),
        sessions["budget_strides"].to_numpy(float),
        improvement.to_numpy(float),
        p0=(2.0, 100.0),
    )
    plateau, b90 = results["plateau_improvement"], results["budget_90pct"]
    assert plateau.estimate == pytest.approx(delta_max, rel=1e-5)
    assert b90.estimate == pytest.approx(tau * np.log(10), rel=1e-5)
    assert plateau.ci_low < study.truth["delta_max_deg"] < plateau.ci_high
    assert b90.ci_low < study.truth["budget_90pct"] < b90.ci_high
    assert results["smallest_budget_90pct"].estimate == study.truth["smallest_budget_90pct"]


@pytest.mark.slow
def test_the_budget_test_keeps_its_size_when_learning_differs_between_subjects():
    """No budget effect on average, a per-subject slope SD equal to the residual SD: the
    model rejects about 5% of 200 studies of 12 subjects x 5 budgets; a random-intercept model,
    which reads the slopes' spread as residual noise, rejects far more (it can fail)."""
    import pandas as pd
    import statsmodels.formula.api as smf

    rng = np.random.default_rng(3)
    budgets = np.array([250, 500, 1000, 2000, 4000])
    centred = np.log2(budgets) - np.log2(budgets).mean()
    primary = intercept_only = 0
    for _ in range(200):
        rows = [
            {"subject_id": f"S{k:02d}", "budget_strides": int(b), "knee_rmse_deg": y}
            for k in range(12)
            for u, slope in [(rng.normal(0, 2.0), rng.normal(0, 0.5))]
            for b, c in zip(budgets, centred, strict=True)
            for y in [10.0 + u + slope * c + rng.normal(0, 0.5)]
        ]
        data = pd.DataFrame(rows)
        primary += budget.log2_budget_mixedlm(data).estimates[0].p_value < 0.05
        data = data.assign(log2_budget=np.log2(data["budget_strides"]))
        fit = smf.mixedlm("knee_rmse_deg ~ log2_budget", data, groups=data["subject_id"]).fit()
        intercept_only += fit.pvalues["log2_budget"] < 0.05
    assert primary / 200 <= 0.085  # 5% + 2.3 Monte-Carlo SEs
    assert intercept_only / 200 >= 0.15
