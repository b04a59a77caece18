"""Crossover analyses: recover the known arm effect; equal independent scipy/statsmodels fits.

The primary's size under a true null is checked in ``tests/reports/test_size.py``."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd
import pytest
import scipy.stats
import statsmodels.api as sm
from statsmodels.stats.power import TTestPower

from kneestudy.infra.crossover import period_balanced
from kneestudy.reports.kinds import blinded_crossover as crossover
from kneestudy.reports.populations import outcome_sessions
from kneestudy.reports.study import load_study
from tests.reports.conftest import read_sessions


@pytest.fixture(scope="module")
def fitted(crossover_study):
    study = load_study(crossover_study.path)
    rows = outcome_sessions(study.test_sessions).assign(arm=lambda t: t["arm_code"])
    results, differences = crossover.analyse(rows, reference="A", treatment="B", seed=5)
    return {e.name: e for r in results for e in r.estimates}, differences


@pytest.fixture(scope="module")
def crossover_study(crossover):
    return crossover


@pytest.fixture(scope="module")
def observed(crossover_study) -> pd.DataFrame:
    sessions = read_sessions(crossover_study)
    return sessions[~sessions["discontinued"] & sessions["knee_rmse_deg"].notna()]


@pytest.fixture(scope="module")
def diffs(observed) -> np.ndarray:
    wide = observed.pivot_table(index="subject_id", columns="arm_code", values="knee_rmse_deg")
    wide = wide.dropna()
    return (wide["B"] - wide["A"]).to_numpy()


@pytest.mark.parametrize("name", ["arm_effect", "arm_effect_mixedlm", "paired_t", "wilcoxon"])
def test_each_arm_effect_ci_covers_the_known_effect(fitted, crossover_study, name):
    estimate = fitted[0][name]
    truth = crossover_study.truth["b_minus_a_deg"]
    assert estimate.contrast == "B - A"
    assert estimate.ci_low < truth < estimate.ci_high
    assert estimate.p_value < 0.001


def test_the_primary_is_the_ols_intercept_of_differences_on_sum_coded_sequence(fitted):
    """An independent fit: statsmodels OLS of each subject's difference on its sequence with
    sum-to-zero coding; the intercept is the mean of the sequences' mean differences."""
    import statsmodels.formula.api as smf

    estimate, table = fitted[0]["arm_effect"], fitted[1]
    assert table["sequence"].value_counts().to_dict() == {"AB": 11, "BA": 12} or len(table) == 23
    fit = smf.ols("difference ~ C(sequence, Sum)", table).fit()
    low, high = fit.conf_int().iloc[0]
    assert estimate.estimate == pytest.approx(fit.params.iloc[0], abs=1e-10)
    assert (estimate.ci_low, estimate.ci_high) == pytest.approx((low, high), abs=1e-10)
    assert estimate.p_value == pytest.approx(fit.pvalues.iloc[0], rel=1e-8)
    assert fit.df_resid == len(table) - 2 and estimate.n == len(table)
    assert f"{len(table) - 2} df" in estimate.method
    by_sequence = table.groupby("sequence")["difference"].mean()
    assert estimate.estimate == pytest.approx(by_sequence.mean())


def test_with_one_sequence_the_primary_is_the_paired_t_test():
    d = np.random.default_rng(4).normal(0.5, 1.0, 6)
    table = pd.DataFrame({"difference": d, "sequence": "ABBA"})
    result = crossover.arm_effect(table, contrast="B - A")
    test = scipy.stats.ttest_1samp(d, 0.0)
    (estimate,) = result.estimates
    assert estimate.p_value == pytest.approx(test.pvalue, rel=1e-10)
    ci = test.confidence_interval()
    assert (estimate.ci_low, estimate.ci_high) == pytest.approx((ci.low, ci.high))
    assert any("one sequence" in note for note in result.notes)


def test_the_primary_is_not_estimable_without_a_degree_of_freedom():
    # Each subject in its own sequence, and period 1 is A for both: no balance, no df.
    table = pd.DataFrame({"difference": [0.2, 0.5], "sequence": ["ABBA", "ABAB"]})
    (estimate,) = crossover.arm_effect(table, contrast="B - A").estimates
    assert math.isnan(estimate.estimate) and "more subjects than sequences" in estimate.reason
    flat = pd.DataFrame(
        {"difference": [0.25, 0.25, 0.25, 0.5, 0.5], "sequence": ["AB", "AB", "AB", "BA", "BA"]}
    )
    (estimate,) = crossover.arm_effect(flat, contrast="B - A").estimates
    assert "no spread within sequences" in estimate.reason


def test_a_period_balanced_design_has_the_paired_t_test_as_its_primary():
    # The quickstart's design: 4 subjects in 4 sequences, every day 2 A and 2 B sessions.
    d = np.array([0.1, 0.3, 0.05, 0.2])
    sequences = ["ABBA", "BAAB", "ABAB", "BABA"]
    assert period_balanced(sequences)
    assert not period_balanced(["ABBA", "ABAB"]) and not period_balanced(["ABBA"])
    assert not period_balanced(["AB", "BAB"])
    table = pd.DataFrame({"difference": d, "sequence": sequences})
    (estimate,) = crossover.arm_effect(table, contrast="B - A").estimates
    test = scipy.stats.ttest_1samp(d, 0.0)
    assert estimate.p_value == pytest.approx(test.pvalue, rel=1e-10)
    assert "n - 1 = 3 df" in estimate.method and "period" in estimate.method


def _quickstart_like(rng: np.random.Generator) -> pd.DataFrame:
    """4 subjects × 4 days, ABBA/BAAB, with almost no between-subject spread of the effect:
    the design on which the mixed model's fit lay on the boundary (the quickstart)."""
    rows = []
    for k in range(4):
        sequence = "ABBA" if k % 2 == 0 else "BAAB"
        level, effect = 10 + rng.normal(0, 2), 0.3 + rng.normal(0, 0.02)
        for period, arm in enumerate(sequence, start=1):
            y = level + effect * (arm == "B") + 0.1 * period + rng.normal(0, 0.1)
            rows.append(
                {"subject_id": f"S{k}", "arm": arm, "period": period, "sequence": sequence,
                 "knee_rmse_deg": y}
            )  # fmt: skip
    return pd.DataFrame(rows)


def test_a_boundary_mixed_model_is_flagged_and_never_the_primary():
    rows = _quickstart_like(np.random.default_rng(5))
    results, _ = crossover.analyse(rows, reference="A", treatment="B", seed=1)
    assert results[0].title.startswith("Primary analysis: t-test of per-subject differences")
    assert results[1].title.startswith("Sensitivity: linear mixed model")
    notes = " ".join(results[1].notes)
    assert "sensitivity only" in notes and "boundary" in notes
    primary = results[0]["arm_effect"]
    # ABBA/BAAB in equal numbers balance every period: the paired t-test, n - 1 df.
    assert "n - 1 = 3 df" in primary.method and np.isfinite(primary.p_value)


def test_mixedlm_equals_statsmodels_on_an_explicit_design_matrix(fitted, observed):
    data = observed.reset_index(drop=True)
    exog = np.column_stack(
        [
            np.ones(len(data)),
            (data["arm_code"] == "B").to_numpy(float),
            (data["period"] == 2).to_numpy(float),
            (data["sequence"] == "BA").to_numpy(float),
        ]
    )
    fit = sm.MixedLM(data["knee_rmse_deg"].to_numpy(), exog, groups=data["subject_id"]).fit(
        reml=True
    )
    estimate = fitted[0]["arm_effect_mixedlm"]
    low, high = fit.conf_int()[1]
    assert estimate.estimate == pytest.approx(fit.fe_params[1], abs=1e-6)
    assert (estimate.ci_low, estimate.ci_high) == pytest.approx((low, high), abs=1e-6)
    assert estimate.p_value == pytest.approx(fit.pvalues[1], rel=1e-4)
    assert estimate.n == data["subject_id"].nunique() == 24


def _four_period_crossover(
    n_subjects: int, *, slope_sd_deg: float, effect_deg: float, rng: np.random.Generator
) -> pd.DataFrame:
    """ABAB/BABA sessions whose arm effect varies between subjects with SD ``slope_sd_deg``."""
    rows = []
    for k in range(n_subjects):
        sequence = "ABAB" if k % 2 == 0 else "BABA"
        intercept = 10.0 + rng.normal(0.0, 2.0)
        effect = effect_deg + rng.normal(0.0, slope_sd_deg)
        for period, arm in enumerate(sequence, start=1):
            y = intercept + effect * (arm == "B") + 0.3 * period + rng.normal(0.0, 1.0)
            rows.append(
                {"subject_id": f"S{k:02d}", "arm": arm, "period": period,
                 "sequence": sequence, "knee_rmse_deg": y}
            )  # fmt: skip
    return pd.DataFrame(rows)


def test_with_two_sessions_per_arm_the_mixedlm_has_a_random_arm_slope():
    data = _four_period_crossover(12, slope_sd_deg=1.0, effect_deg=-1.0,
                                  rng=np.random.default_rng(2))  # fmt: skip
    result = crossover.arm_effect_mixedlm(data, reference="A", treatment="B")
    (estimate,) = result.estimates
    assert "random intercept and arm slope per subject" in estimate.method
    treated = (data["arm"] == "B").to_numpy(float)
    exog = np.column_stack(
        [np.ones(len(data)), treated]
        + [(data["period"] == p).to_numpy(float) for p in (2, 3, 4)]
        + [(data["sequence"] == "BABA").to_numpy(float)]
    )
    exog_re = np.column_stack([np.ones(len(data)), treated])
    fit = sm.MixedLM(
        data["knee_rmse_deg"].to_numpy(), exog, groups=data["subject_id"], exog_re=exog_re
    ).fit(reml=True)
    assert estimate.estimate == pytest.approx(fit.fe_params[1], abs=1e-5)
    assert (estimate.ci_low, estimate.ci_high) == pytest.approx(tuple(fit.conf_int()[1]), abs=1e-4)


def test_with_one_session_per_arm_the_mixedlm_has_a_random_intercept_only(fitted):
    assert "random intercept per subject" in fitted[0]["arm_effect_mixedlm"].method


@pytest.mark.slow
def test_the_mixed_model_keeps_about_its_size_with_a_random_arm_slope():
    """No mean effect, the effect's SD between subjects equal to the residual SD: the mixed
    model (the sensitivity analysis) rejects about 5% of 300 studies of 12 subjects; a
    random-intercept model, which reads the spread of the effect as residual noise, rejects far
    more (it can fail)."""
    rng = np.random.default_rng(7)
    primary = intercept_only = 0
    for _ in range(300):
        data = _four_period_crossover(12, slope_sd_deg=1.0, effect_deg=0.0, rng=rng)
        result = crossover.arm_effect_mixedlm(data, reference="A", treatment="B")
        primary += result.estimates[0].p_value < 0.05
        fit = sm.MixedLM.from_formula(
            "knee_rmse_deg ~ C(arm) + C(period) + C(sequence)", data, groups=data["subject_id"]
        ).fit(reml=True)
        intercept_only += fit.pvalues["C(arm)[T.B]"] < 0.05
    assert primary / 300 <= 0.08  # 5% + 2.4 Monte-Carlo SEs
    assert intercept_only / 300 >= 0.09


def test_paired_t_equals_scipy_ttest_rel(fitted, observed):
    wide = observed.pivot_table(index="subject_id", columns="arm_code", values="knee_rmse_deg")
    wide = wide.dropna()
    test = scipy.stats.ttest_rel(wide["B"], wide["A"])
    ci = test.confidence_interval()
    estimate = fitted[0]["paired_t"]
    assert estimate.n == 23  # one subject discontinued period 2
    assert estimate.estimate == pytest.approx((wide["B"] - wide["A"]).mean())
    assert estimate.p_value == pytest.approx(test.pvalue)
    assert (estimate.ci_low, estimate.ci_high) == pytest.approx((ci.low, ci.high))


def _inverted_signed_rank_interval(d: np.ndarray) -> tuple[float, float]:
    """Brute force: test every interval between Walsh averages, keep the unrejected ones."""
    walsh = sorted({(a + b) / 2 for a, b in itertools.combinations_with_replacement(d, 2)})
    points = [walsh[0] - 100, *((a + b) / 2 for a, b in itertools.pairwise(walsh)), walsh[-1] + 100]
    kept = [k for k, p in enumerate(points) if scipy.stats.wilcoxon(d - p).pvalue >= 0.05]
    low = -math.inf if kept[0] == 0 else walsh[kept[0] - 1]
    high = math.inf if kept[-1] == len(points) - 1 else walsh[kept[-1]]
    return low, high


def test_wilcoxon_equals_scipy_and_hodges_lehmann_walsh_averages(fitted, diffs):
    estimate = fitted[0]["wilcoxon"]
    assert estimate.p_value == pytest.approx(scipy.stats.wilcoxon(diffs).pvalue)
    walsh = [(a + b) / 2 for a, b in itertools.combinations_with_replacement(diffs, 2)]
    assert estimate.estimate == pytest.approx(float(np.median(walsh)))
    assert (estimate.ci_low, estimate.ci_high) == _inverted_signed_rank_interval(diffs)


@pytest.mark.parametrize("n", [4, 5, 6, 9])
def test_hodges_lehmann_interval_is_unbounded_only_when_no_shift_is_rejected(n):
    d = np.random.default_rng(n).normal(1.0, 1.0, n)
    low, high = crossover.hodges_lehmann_interval(d)
    assert (low, high) == _inverted_signed_rank_interval(d)
    assert math.isinf(low) == (n <= 5) and math.isinf(high) == (n <= 5)


def test_dz_and_power_equal_direct_computations(fitted, diffs, crossover_study):
    dz, power = fitted[0]["effect_size_dz"], fitted[0]["power_n_subjects"]
    assert dz.estimate == pytest.approx(diffs.mean() / diffs.std(ddof=1))
    assert dz.ci_low < crossover_study.truth["dz_b_minus_a"] < dz.ci_high
    needed = TTestPower().solve_power(effect_size=abs(dz.estimate), alpha=0.05, power=0.8)
    assert power.estimate == math.ceil(needed)
    assert math.isnan(power.p_value) and math.isnan(power.ci_low)


def test_per_subject_differences_table(fitted, diffs):
    table = fitted[1]
    assert list(table.columns) == ["subject_id", "sequence", "A", "B", "difference"]
    assert sorted(table["difference"]) == pytest.approx(sorted(diffs))


def test_relabelled_arms_flip_every_estimate(crossover_study, fitted):
    study = load_study(crossover_study.path)
    key = crossover_study.key
    rows = outcome_sessions(study.test_sessions)
    rows = rows.assign(arm=rows["arm_code"].map(key))
    results, _ = crossover.analyse(rows, reference="naive", treatment="rl", seed=5)
    sign = 1.0 if key["B"] == "rl" else -1.0
    for result in results:
        for e in result.estimates:
            blinded = fitted[0][e.name]
            assert e.contrast == "rl - naive"
            if e.name in ("power_n_subjects", "power_at_mcid", "n_for_mcid"):  # sign-free
                assert e.estimate == blinded.estimate
                continue
            assert e.estimate == pytest.approx(sign * blinded.estimate, abs=1e-6)
            assert sorted((e.ci_low, e.ci_high)) == pytest.approx(
                sorted((sign * blinded.ci_low, sign * blinded.ci_high)), abs=1e-6
            )
    rl_minus_naive = results[0]["arm_effect"]
    assert (
        rl_minus_naive.ci_low < crossover_study.truth["rl_minus_naive_deg"] < rl_minus_naive.ci_high
    )


def test_results_object_exports(fitted):
    result = crossover.paired_t(fitted[1], contrast="B - A")
    frame = result.to_frame()
    assert list(frame.columns) == [
        "name", "protocol", "estimand", "contrast", "estimate", "ci_low", "ci_high",
        "p_value", "method", "n", "reason",
    ]  # fmt: skip
    assert result.to_dict()["estimates"][0]["name"] == "paired_t"
    assert "paired_t: B - A = " in result.summary()


def test_four_period_sequences(tmp_path):
    from tests.reports.synthetic import TAU_RL_DEG, write_study

    study = write_study(tmp_path / "abba", "blinded_crossover", seed=4, sequences=("ABBA", "BAAB"))
    rows = outcome_sessions(load_study(study.path).test_sessions).assign(
        arm=lambda t: t["arm_code"]
    )
    assert set(rows["period"]) == {1, 2, 3, 4}
    results, differences = crossover.analyse(rows, reference="A", treatment="B", seed=1)
    mixed = results[1]["arm_effect_mixedlm"]
    assert "C(period)" in mixed.method and mixed.ci_low < -TAU_RL_DEG < mixed.ci_high
    primary = results[0]["arm_effect"]
    assert primary.ci_low < -TAU_RL_DEG < primary.ci_high
    assert len(differences) == 24  # the subject who stopped in period 2 has both arms


def test_power_at_the_mcid_is_the_noncentral_t_power():
    import math

    import scipy.stats

    rng = np.random.default_rng(3)
    d = rng.normal(-0.3, 1.5, 12)
    at_mcid, needed = crossover.mcid_power(d, contrast="B - A", mcid_deg=1.0)
    n, effect = len(d), 1.0 / np.std(d, ddof=1)
    critical = scipy.stats.t.ppf(0.975, n - 1)
    nct = scipy.stats.nct(n - 1, effect * math.sqrt(n))
    expected = nct.sf(critical) + nct.cdf(-critical)
    assert at_mcid.estimate == pytest.approx(expected, rel=1e-6)

    # the smallest n with 80% power, and n - 1 short of it
    def power(m: int) -> float:
        c = scipy.stats.t.ppf(0.975, m - 1)
        dist = scipy.stats.nct(m - 1, effect * math.sqrt(m))
        return dist.sf(c) + dist.cdf(-c)

    assert power(int(needed.estimate)) >= 0.8 > power(int(needed.estimate) - 1)
    flat = crossover.mcid_power(np.zeros(5), contrast="B - A", mcid_deg=1.0)
    assert all(e.reason and math.isnan(e.estimate) for e in flat)


def test_with_sequences_the_mcid_power_is_the_primary_s():
    rng = np.random.default_rng(5)
    d = rng.normal(-0.3, 1.5, 9)
    sequences = np.array(["AB", "BA"] * 4 + ["AB"])
    at_mcid, needed = crossover.mcid_power(d, contrast="B - A", mcid_deg=1.0, sequences=sequences)
    sd = crossover.within_sequence_sd(d, sequences)
    residual = d - pd.Series(d).groupby(sequences).transform("mean").to_numpy()
    assert sd == pytest.approx(np.sqrt((residual**2).sum() / 7))
    assert at_mcid.estimate == pytest.approx(crossover.sequence_t_power(1.0 / sd, [5, 4]))
    n = int(needed.estimate)

    def power(m: int) -> float:
        return crossover.sequence_t_power(1.0 / sd, crossover.balanced_counts(m, 2))

    assert power(n) >= 0.8 > power(n - 1)
    # noncentral t on n - 2 df with noncentrality effect · sqrt(n) for equal groups
    critical = scipy.stats.t.ppf(0.975, 10)
    nct = scipy.stats.nct(10, 0.9 * math.sqrt(12))
    assert crossover.sequence_t_power(0.9, [6, 6]) == pytest.approx(
        nct.sf(critical) + nct.cdf(-critical)
    )


def test_the_report_gives_pre_specified_and_post_hoc_power(reports_written):
    import json

    folder = reports_written["blinded_crossover"]
    analyses = {a["name"]: a for a in json.loads((folder / "results.json").read_text())["analyses"]}
    assert analyses["power_at_mcid"]["estimand"].startswith("power to detect the pre-specified")
    assert "MCID of 2 deg" in analyses["n_for_mcid"]["estimand"]
    assert analyses["power_n_subjects"]["estimand"].startswith("post hoc:")


def test_subjects_needed_for_a_large_effect_is_a_small_count_not_nan():
    """statsmodels' root finder returns NaN where the answer is 2-4 subjects (the quickstart
    printed an empty 'subjects needed' at power 1.00)."""
    d = np.array([0.10, 0.12, 0.11, 0.13])  # SD 0.013 deg: the 2 deg MCID is 150 SDs
    at_mcid, needed = crossover.mcid_power(d, contrast="B - A", mcid_deg=2.0)
    assert at_mcid.estimate > 0.99 and needed.estimate == 2 and not needed.reason
    # the quickstart's 2 deg MCID over an SD of 0.28 deg: 3 subjects (n = 2 gives 0.4)
    assert crossover.subjects_for_power(2.0 / 0.28) == 3
    assert crossover.paired_t_power(2.0 / 0.28, 2) < 0.8 <= crossover.paired_t_power(2.0 / 0.28, 3)
    # counting agrees with statsmodels where its root finder works
    for effect, expected in ((2.0, 5), (1.0, 10), (0.2, 199)):
        assert crossover.subjects_for_power(effect) == expected
    assert crossover.subjects_for_power(0.5) == 34  # the textbook paired-t figure
    assert crossover.subjects_for_power(-0.5) == 34
    assert np.isnan(crossover.subjects_for_power(0.0))
