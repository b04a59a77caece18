"""Tests of reports/adverse_events.py: exact Poisson rates, the clustered fall-rate ratio."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import scipy.stats
import statsmodels.api as sm
import statsmodels.formula.api as smf

from kneestudy.reports.adverse_events import fall_rate_ratio, fall_rates, falls_by_subject

RATIO = 2.0


def sessions_with_ratio(seed: int, ratio: float = RATIO, n_subjects: int = 40) -> pd.DataFrame:
    """Subjects have gamma frailties (mean 0.5 % of strides); arm B falls ``ratio`` times more."""
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n_subjects):
        frailty = rng.gamma(2.0, 0.005 / 2.0)
        for session in range(1, 7):
            arm = "AB"[session % 2]
            strides = 500
            rate = frailty * (ratio if arm == "B" else 1.0)
            rows.append(
                {
                    "subject_id": f"S{i:03d}",
                    "session": session,
                    "arm": arm,
                    "strides": strides,
                    "falls": int(rng.poisson(rate * strides)),
                }
            )
    return pd.DataFrame(rows)


def test_the_rate_ratio_matches_an_independent_gee_and_covers_the_truth():
    sessions = sessions_with_ratio(1)
    result = fall_rate_ratio(sessions, "arm", treatment="B", reference="A")
    frame = sessions.assign(treated=(sessions["arm"] == "B").astype(float))
    independent = smf.gee(
        "falls ~ treated",
        "subject_id",
        frame,
        family=sm.families.Poisson(),
        cov_struct=sm.cov_struct.Exchangeable(),
        offset=np.log(frame["strides"]),
    ).fit()
    assert result.ratio == pytest.approx(np.exp(independent.params["treated"]), rel=1e-9)
    low, high = np.exp(independent.conf_int().loc["treated"])
    assert (result.ci_low, result.ci_high) == pytest.approx((low, high), rel=1e-9)
    assert result.ci_low < RATIO < result.ci_high
    assert result.p_value < 0.01 and result.n_subjects == 40 and result.reason == ""


def test_no_difference_gives_a_ratio_near_one():
    result = fall_rate_ratio(sessions_with_ratio(2, ratio=1.0), "arm", treatment="B", reference="A")
    assert result.ci_low < 1.0 < result.ci_high


def test_per_arm_rates_have_exact_garwood_intervals():
    sessions = sessions_with_ratio(3)
    rates = fall_rates(sessions, "arm").set_index("arm")
    for arm, row in rates.iterrows():
        falls, strides = int(row["falls"]), int(row["strides"])
        low = scipy.stats.chi2.ppf(0.025, 2 * falls) / 2 if falls else 0.0
        high = scipy.stats.chi2.ppf(0.975, 2 * falls + 2) / 2
        scale = 1000 / strides
        assert row["falls_per_1000_strides"] == pytest.approx(falls * scale)
        assert (row["ci_low"], row["ci_high"]) == pytest.approx((low * scale, high * scale))
        assert arm in ("A", "B")


@pytest.mark.parametrize(
    ("falls_a", "falls_b", "reason"),
    [(0, 0, "no falls in either arm"), (3, 0, "no falls under B")],
)
def test_a_ratio_without_events_is_not_estimable_with_a_reason(falls_a, falls_b, reason):
    sessions = pd.DataFrame(
        {
            "subject_id": ["S1", "S1", "S2", "S2"],
            "arm": ["A", "B", "A", "B"],
            "strides": [100, 100, 100, 100],
            "falls": [falls_a, falls_b, 0, 0],
        }
    )
    result = fall_rate_ratio(sessions, "arm", treatment="B", reference="A")
    assert np.isnan(result.ratio) and reason in result.reason


def test_falls_by_subject_is_one_row_per_subject():
    table = falls_by_subject(sessions_with_ratio(4, n_subjects=5), "arm")
    assert list(table.columns) == ["subject_id", "falls_A", "falls_B", "strides_A", "strides_B"]
    assert len(table) == 5 and (table["strides_A"] == 1500).all()


def test_the_falls_figure_draws_each_arm_and_each_subject():
    from kneestudy.reports.figures import plot_fall_rates

    sessions = sessions_with_ratio(5, n_subjects=6)
    ax = plot_fall_rates(fall_rates(sessions, "arm"), falls_by_subject(sessions, "arm"))
    assert len(ax.lines) >= 6  # one grey line per subject (plus the error bars' own)
    labels = [text.get_text() for text in ax.get_legend().get_texts()]
    assert len(labels) == 2 and labels[0].startswith("arm A:")
