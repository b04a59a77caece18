"""Adverse events: falls by arm (or condition), as counts, rates with exact CIs and a rate ratio.

Falls are the safety outcome of every kind. Subjects differ in how often they fall whatever the
controller (some fall on about 1 % of their naive strides), so the comparison of arms is a rate
ratio from a model that accounts for subjects: a Poisson GEE (statsmodels) of each session's falls
with ``log(strides)`` as offset, the arm as the only covariate, sessions clustered by subject with
an exchangeable working correlation and robust (sandwich) standard errors. Per-arm rates come with
exact Poisson CIs (``statsmodels.stats.rates.confint_poisson``, ``"exact-c"``: Garwood).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = ["RateRatio", "fall_rate_ratio", "fall_rates", "falls_by_arm", "falls_by_subject"]

#: Falls are reported per this many strides.
PER_STRIDES = 1000
ALPHA = 0.05


def falls_by_arm(sessions: pd.DataFrame, arm: str) -> pd.DataFrame:
    """Return falls per arm: counts, rate per 1000 strides, sessions and subjects with a fall.

    Args:
        sessions: the test subjects' sessions (all of them: discontinued ones too).
        arm: the column naming each session's arm or condition.

    Returns:
        One row per arm: ``sessions, subjects, strides, falls, falls_per_1000_strides,
        sessions_with_fall, subjects_with_fall, discontinued_sessions``.
    """
    rows = []
    for level, group in sessions.groupby(arm, sort=True):
        fell = group[group["falls"] > 0]
        strides = int(group["strides"].sum())
        falls = int(group["falls"].sum())
        rows.append(
            {
                "arm": level,
                "sessions": len(group),
                "subjects": group["subject_id"].nunique(),
                "strides": strides,
                "falls": falls,
                "falls_per_1000_strides": 1000.0 * falls / strides if strides else float("nan"),
                "sessions_with_fall": len(fell),
                "subjects_with_fall": fell["subject_id"].nunique(),
                "discontinued_sessions": int(group["discontinued"].sum()),
            }
        )
    return pd.DataFrame(rows)


def fall_rates(sessions: pd.DataFrame, arm: str) -> pd.DataFrame:
    """Falls per :data:`PER_STRIDES` strides per arm, with exact Poisson 95 % CIs.

    Args:
        sessions: sessions with ``subject_id``, ``strides``, ``falls`` and the ``arm`` column.
        arm: the column naming each session's arm or condition.

    Returns:
        One row per arm: ``arm, strides, falls, falls_per_1000_strides, ci_low, ci_high``
        (the CI of the rate, same unit; NaN without strides).
    """
    from statsmodels.stats.rates import confint_poisson

    rows = []
    for level, group in sessions.groupby(arm, sort=True):
        strides, falls = int(group["strides"].sum()), int(group["falls"].sum())
        if strides > 0:
            low, high = confint_poisson(falls, strides / PER_STRIDES, method="exact-c", alpha=ALPHA)
            rate = PER_STRIDES * falls / strides
        else:
            rate = low = high = float("nan")
        rows.append(
            {
                "arm": level,
                "strides": strides,
                "falls": falls,
                f"falls_per_{PER_STRIDES}_strides": rate,
                "ci_low": float(low),
                "ci_high": float(high),
            }
        )
    return pd.DataFrame(rows)


def falls_by_subject(sessions: pd.DataFrame, arm: str) -> pd.DataFrame:
    """Falls and strides of each subject under each arm (a wide table, one row per subject)."""
    totals = sessions.groupby(["subject_id", arm], sort=True)[["falls", "strides"]].sum()
    wide = totals.unstack(arm)
    wide.columns = [f"{measure}_{level}" for measure, level in wide.columns]
    return wide.reset_index()


@dataclass(frozen=True, slots=True)
class RateRatio:
    """The fall-rate ratio of one arm against a reference arm.

    Attributes:
        treatment: the arm in the numerator.
        reference: the arm in the denominator.
        ratio: the rate ratio (NaN when not estimable).
        ci_low: lower 95 % bound (NaN when not estimable).
        ci_high: upper 95 % bound.
        p_value: Wald test of ratio = 1 (robust standard errors).
        n_subjects: subjects in the model.
        method: how it was estimated.
        reason: why it is not estimable, or "".
    """

    treatment: str
    reference: str
    ratio: float
    ci_low: float
    ci_high: float
    p_value: float
    n_subjects: int
    method: str
    reason: str = ""


def fall_rate_ratio(
    sessions: pd.DataFrame, arm: str, *, treatment: str, reference: str
) -> RateRatio:
    """The fall-rate ratio ``treatment / reference`` from a Poisson GEE clustered by subject.

    Model: ``falls ~ [arm == treatment]`` with offset ``log(strides)``, Poisson family, sessions
    grouped by ``subject_id`` with an exchangeable working correlation; the ratio is ``exp`` of
    the arm coefficient, its CI ``exp`` of the robust Wald interval. Sessions with no strides
    are left out. Not estimable (NaN with a ``reason``) when an arm has no strides, when there
    are no falls at all, or when one arm has none (the ratio would be 0 or infinite).

    Args:
        sessions: sessions with ``subject_id``, ``strides``, ``falls`` and the ``arm`` column.
        arm: the column naming each session's arm.
        treatment: the arm in the numerator (e.g. the agent's code).
        reference: the arm in the denominator (e.g. naive).
    """
    method = (
        "Poisson GEE of falls per session, offset log(strides), exchangeable correlation "
        "within subject, robust SEs (statsmodels)"
    )
    rows = sessions[sessions[arm].isin([treatment, reference]) & (sessions["strides"] > 0)]
    n_subjects = int(rows["subject_id"].nunique())

    def missing(reason: str) -> RateRatio:
        nan = float("nan")
        return RateRatio(treatment, reference, nan, nan, nan, nan, n_subjects, method, reason)

    falls = rows.groupby(arm)["falls"].sum()
    if set(falls.index) != {treatment, reference}:
        return missing("an arm has no strides")
    if falls.sum() == 0:
        return missing("no falls in either arm")
    if (falls == 0).any():
        return missing(f"no falls under {falls.idxmin()}: the ratio is 0 or unbounded")
    import statsmodels.api as sm

    exog = sm.add_constant(
        (rows[arm] == treatment).astype(np.float64).to_numpy(), has_constant="add"
    )
    model = sm.GEE(
        rows["falls"].to_numpy(np.float64),
        exog,
        groups=rows["subject_id"].to_numpy(),
        family=sm.families.Poisson(),
        cov_struct=sm.cov_struct.Exchangeable(),
        offset=np.log(rows["strides"].to_numpy(np.float64)),
    )
    fit = model.fit()
    low, high = fit.conf_int(alpha=ALPHA)[1]
    return RateRatio(
        treatment,
        reference,
        float(np.exp(fit.params[1])),
        float(np.exp(low)),
        float(np.exp(high)),
        float(fit.pvalues[1]),
        n_subjects,
        method,
    )
