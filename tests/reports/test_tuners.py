"""The tuner-comparison report on a synthetic folder: its primary paired contrasts and its mixed
model (sensitivity) with their Holm adjustments match independent scipy/statsmodels fits, and the
ranking, convergence and ceiling recover the known model. The primary's size is checked in
``tests/reports/test_size.py``."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import scipy.stats
import statsmodels.formula.api as smf
from statsmodels.stats.multitest import multipletests

from kneestudy.reports.kinds import tuner_comparison as tuners
from kneestudy.reports.populations import outcome_sessions
from kneestudy.reports.study import load_study
from tests.reports.synthetic import TUNER_EFFECTS_DEG


@pytest.fixture(scope="module")
def study(studies):
    return load_study(studies["tuner_comparison"].path)


@pytest.fixture(scope="module")
def rows(study):
    return outcome_sessions(study.test_sessions)


def test_the_mixed_model_and_holm_match_an_independent_fit(rows):
    result = tuners.tuner_mixedlm(rows, "naive")
    data = rows[["subject_id", "tuner", "knee_rmse_deg"]].copy()
    data["tuner"] = pd.Categorical(data["tuner"], ["naive", "harmonic_q", "cmaes", "best_fixed"])
    fit = smf.mixedlm("knee_rmse_deg ~ tuner", data, groups=data["subject_id"]).fit(reml=True)
    others = ["harmonic_q", "cmaes", "best_fixed"]
    holm = multipletests([fit.pvalues[f"tuner[T.{t}]"] for t in others], method="holm")[1]
    by_name = {e.name: e for e in result.estimates}
    for tuner, p_holm in zip(others, holm, strict=True):
        estimate = by_name[f"tuner_{tuner}_vs_naive_mixedlm"]
        assert estimate.estimate == pytest.approx(fit.fe_params[f"tuner[T.{tuner}]"], abs=1e-8)
        low, high = fit.conf_int().loc[f"tuner[T.{tuner}]"]
        assert (estimate.ci_low, estimate.ci_high) == pytest.approx((low, high), abs=1e-8)
        assert estimate.p_value == pytest.approx(p_holm, rel=1e-8)
        # the known effects are recovered within their CIs' width
        assert abs(estimate.estimate - TUNER_EFFECTS_DEG[tuner]) < 0.3
    contrasts = result.tables["tuner_contrasts"]
    assert (contrasts.p_holm >= contrasts.p_unadjusted - 1e-15).all()


def test_the_primary_paired_contrasts_are_holm_adjusted_paired_t_tests(rows):
    result = tuners.paired_contrasts(rows, "naive")
    assert result.title.startswith("Primary analysis: paired t-tests")
    wide = rows.pivot_table(index="subject_id", columns="tuner", values="knee_rmse_deg")
    others = ["harmonic_q", "cmaes", "best_fixed"]
    tests = [scipy.stats.ttest_rel(wide[t], wide["naive"]) for t in others]
    holm = multipletests([t.pvalue for t in tests], method="holm")[1]
    for tuner, test, p_holm in zip(others, tests, holm, strict=True):
        estimate = result[f"tuner_{tuner}_vs_naive"]
        ci = test.confidence_interval()
        assert estimate.estimate == pytest.approx((wide[tuner] - wide["naive"]).mean())
        assert (estimate.ci_low, estimate.ci_high) == pytest.approx((ci.low, ci.high))
        assert estimate.p_value == pytest.approx(p_holm, rel=1e-10)
        assert estimate.n == len(wide)
        assert estimate.ci_low < TUNER_EFFECTS_DEG[tuner] < estimate.ci_high
    table = result.tables["tuner_paired_contrasts"]
    assert list(table.columns) == [
        "contrast", "n", "estimate_deg", "ci_low_deg", "ci_high_deg", "p_unadjusted", "p_holm",
    ]  # fmt: skip
    assert (table.p_holm >= table.p_unadjusted - 1e-15).all()


def test_two_subjects_give_a_t_on_one_df_and_a_flagged_mixed_model(rows):
    """A 2-subject comparison: the mixed model's Wald interval was 0.04 deg wide at p < 0.001;
    the primary's t on 1 df is honest about two subjects."""
    two = rows[rows["subject_id"].isin(sorted(rows["subject_id"].unique())[:2])]
    primary = tuners.paired_contrasts(two, "naive")["tuner_harmonic_q_vs_naive"]
    wide = two.pivot_table(index="subject_id", columns="tuner", values="knee_rmse_deg")
    d = (wide["harmonic_q"] - wide["naive"]).to_numpy()
    half = scipy.stats.t.ppf(0.975, 1) * d.std(ddof=1) / np.sqrt(2)
    assert primary.n == 2
    assert (primary.ci_low, primary.ci_high) == pytest.approx((d.mean() - half, d.mean() + half))
    mixed = tuners.tuner_mixedlm(two, "naive")
    assert mixed.title.startswith("Sensitivity:")
    assert "Wald z" in mixed.estimates[0].method


def test_the_ranking_orders_the_known_effects(rows):
    ranked = tuners.ranking(rows, "naive").tables["tuner_ranking"]
    assert list(ranked.tuner) == ["best_fixed", "harmonic_q", "cmaes", "naive"]
    paired = ranked.set_index("tuner").paired_diff_deg
    assert paired["harmonic_q"] == pytest.approx(-0.8, abs=0.2)
    assert np.isnan(paired["naive"])


def test_convergence_is_faster_for_the_faster_tuner(rows, study):
    result = tuners.convergence(rows, study.learning_curves, "naive")
    medians = {e.contrast: e.estimate for e in result.estimates}
    # 90% of the gain at tau ln 10: 345 strides (harmonic_q, tau 300), 173 (cmaes, tau 150);
    # batches of 100 strides round up.
    assert medians["cmaes"] < medians["harmonic_q"]
    assert 100 <= medians["best_fixed"] <= 200
    times = result.tables["convergence_times"]
    assert set(times.columns) >= {"subject_id", "tuner", "strides", "converged"}


def test_the_ceiling_fraction_is_the_gain_ratio(rows):
    fractions = tuners.ceiling_fractions(rows).set_index("tuner")
    assert fractions.loc["harmonic_q", "fraction_median"] == pytest.approx(0.8, abs=0.25)
    assert fractions.loc["cmaes", "fraction_median"] == pytest.approx(0.5, abs=0.25)


def test_the_report_has_its_tables_and_figures(reports_written):
    folder = reports_written["tuner_comparison"]
    for name in (
        "tuner_ranking",
        "tuner_paired_contrasts",
        "tuner_contrasts",
        "ceiling_fractions",
        "tuner_learning_curves",
    ):
        assert (folder / "tables" / f"{name}.csv").exists()
    for name in ("tuner_ranking", "tuner_learning_curves", "tuner_convergence"):
        assert (folder / "figures" / f"{name}.png").exists()
    analyses = json.loads((folder / "results.json").read_text())["analyses"]
    names = [a["name"] for a in analyses]
    assert {"fall_rate_ratio_cmaes", "km_median_harmonic_q", "rmse_best_fixed"} <= set(names)
    # the primary comes before its sensitivity analysis, and the report says why
    assert names.index("tuner_cmaes_vs_naive") < names.index("tuner_cmaes_vs_naive_mixedlm")
    text = (folder / "report.md").read_text(encoding="utf-8")
    assert "The primary results are the paired t-tests" in text
    assert "tuner_<tuner>_vs_naive" in text
