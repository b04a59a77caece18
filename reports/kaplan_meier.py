"""Kaplan–Meier summaries of strides to convergence, right-censored at the budget.

statsmodels' ``SurvfuncRight`` fits the curve; this module gives its median with the 95% CI as
a report :class:`~reports.results.Estimate` and its step curve as a table, for every kind that
reports time to convergence (``pretrained_vs_scratch``, ``tuner_comparison``).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from statsmodels.duration.survfunc import SurvfuncRight

from kneestudy.reports.results import Estimate

ALPHA = 0.05

#: How :func:`km_median` estimates, in a report's method column.
KM_MEDIAN_METHOD = "Kaplan–Meier (statsmodels SurvfuncRight); cloglog 95% CI of the median"


def km_median(
    strides: pd.Series, converged: pd.Series, *, horizon: float = math.inf
) -> tuple[SurvfuncRight, float, float, float]:
    """The Kaplan–Meier fit of strides to convergence and its median with the 95 % CI.

    Args:
        strides: each subject's strides to convergence, or to censoring (strides).
        converged: whether each subject converged (``False``: censored at ``strides``).
        horizon: the budget (strides); a median at or beyond it is not reached.

    Returns:
        ``(fit, median, ci_low, ci_high)``; ``median`` is NaN when the curve does not reach
        one half before ``horizon`` (the CI bounds may then be infinite).
    """
    fit = SurvfuncRight(strides.to_numpy(float), converged.to_numpy(int))
    median = float(fit.quantile(0.5))
    low, high = (float(v) for v in fit.quantile_ci(0.5, alpha=ALPHA))
    if not math.isfinite(median) or median >= horizon:
        median = math.nan
    return fit, median, low, high


def km_table(fit: SurvfuncRight, n: int, **labels: str) -> pd.DataFrame:
    """A Kaplan–Meier fit as the step curve the reports tabulate and plot.

    Args:
        fit: the fit (statsmodels ``SurvfuncRight``) of ``n`` subjects' strides to convergence.
        n: the subjects at risk at stride 0.
        labels: leading columns naming the curve (``init="scratch"``, ``tuner="cmaes"``).

    Returns:
        Columns ``*labels, strides, not_converged, se, n_at_risk``, starting at ``(0, 1)``.
    """
    return pd.DataFrame(
        {
            **labels,
            "strides": np.concatenate([[0.0], fit.surv_times]),
            "not_converged": np.concatenate([[1.0], fit.surv_prob]),
            "se": np.concatenate([[0.0], fit.surv_prob_se]),
            "n_at_risk": np.concatenate([[n], fit.n_risk]),
        }
    )


def km_median_estimate(
    group: pd.DataFrame,
    *,
    strides: str,
    converged: str,
    name: str,
    protocol: str,
    estimand: str,
    contrast: str,
    horizon: float = math.inf,
) -> tuple[SurvfuncRight, Estimate]:
    """The Kaplan–Meier fit of one group's strides to convergence and its median as an
    estimate (:func:`km_median`: NaN when not reached before ``horizon``).

    Args:
        group: one row per subject.
        strides: its column of strides to convergence or censoring.
        converged: its column of whether each subject converged.
        name, protocol, estimand, contrast: the estimate's labels.
        horizon: the budget (strides).
    """
    fit, median, low, high = km_median(group[strides], group[converged], horizon=horizon)
    estimate = Estimate(
        name=name,
        protocol=protocol,
        estimand=estimand,
        contrast=contrast,
        estimate=median,
        ci_low=low,
        ci_high=high,
        method=KM_MEDIAN_METHOD,
        n=len(group),
    )
    return fit, estimate
