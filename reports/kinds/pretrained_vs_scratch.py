"""Analyses of pretrained versus from-scratch learning: time to convergence and final RMSE.

Strides to convergence are right-censored at the budget (``converged`` false). Each init gets
a Kaplan–Meier curve (statsmodels ``SurvfuncRight``) with its median and CI; the inits are
compared by the log-rank test (``survdiff``, stratified by subject when every subject ran
both) and by the restricted mean strides to convergence up to the budget (RMST), which stays
defined when a median is not reached. Final tracking RMSE is compared as a paired outcome.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pandas as pd
import scipy.stats
from statsmodels.duration.survfunc import SurvfuncRight, survdiff

from kneestudy.reports import figures
from kneestudy.reports.kaplan_meier import km_median_estimate, km_table
from kneestudy.reports.populations import OUTCOME, complete_subjects, subject_means
from kneestudy.reports.render import Heading
from kneestudy.reports.results import AnalysisResult, Estimate
from kneestudy.reports.study import Study
from kneestudy.reports.writer import MISSING_OUTCOMES, ReportKind, ReportWriter

PROTOCOL = "pretrained_vs_scratch"
#: The compared inits: ``TREATMENT - REFERENCE``.
REFERENCE, TREATMENT = "scratch", "pretrained"
CONTRAST = f"{TREATMENT} - {REFERENCE}"
N_BOOTSTRAP = 1999
ALPHA = 0.05


def restricted_mean(survival: SurvfuncRight, horizon: float) -> float:
    """Return the area under a Kaplan–Meier curve from 0 to ``horizon`` (RMST).

    Args:
        survival: a fitted ``SurvfuncRight``.
        horizon: the restriction time (strides).

    Returns:
        The restricted mean time to the event, in the unit of the times (strides).
    """
    times = np.asarray(survival.surv_times, dtype=float)
    probabilities = np.asarray(survival.surv_prob, dtype=float)
    keep = times <= horizon
    steps = np.concatenate([[0.0], times[keep], [horizon]])
    levels = np.concatenate([[1.0], probabilities[keep]])
    return float(np.sum(np.diff(steps) * levels))


def convergence(sessions: pd.DataFrame, *, seed: int) -> AnalysisResult:
    """Kaplan–Meier medians, log-rank test and RMST of strides to convergence per init.

    Args:
        sessions: the test subjects' sessions with ``init, converged_stride, converged,
            budget_strides``.
        seed: seed of the RMST bootstrap.

    Returns:
        Estimates ``km_median_<init>``, ``logrank``, ``rmst_<init>`` and ``rmst_difference``;
        tables ``km_curves`` (step curves with pointwise SEs) and ``km_summary``.
    """
    rows = sessions[sessions["init"].isin([REFERENCE, TREATMENT])]
    horizon = float(rows["budget_strides"].min())
    paired = complete_subjects(rows, "init", (REFERENCE, TREATMENT))
    is_paired = len(paired) == rows["subject_id"].nunique()
    estimates, curves, summary, notes = [], [], [], []
    fits: dict[str, SurvfuncRight] = {}
    for init in (TREATMENT, REFERENCE):
        group = rows[rows["init"] == init]
        fit, estimate = km_median_estimate(
            group,
            strides="converged_stride",
            converged="converged",
            name=f"km_median_{init}",
            protocol=PROTOCOL,
            estimand="median strides to convergence (strides), censored at the budget",
            contrast=init,
            horizon=horizon,
        )
        fits[init] = fit
        median = estimate.estimate
        if math.isnan(median):
            notes.append(f"the {init} median is not reached within the budget; see RMST")
        estimates.append(estimate)
        curves.append(km_table(fit, len(group), init=init))
        summary.append(
            {
                "init": init,
                "n": len(group),
                "converged": int(group["converged"].sum()),
                "censored": int((~group["converged"]).sum()),
                "median_strides": median,
            }
        )
    times = rows["converged_stride"].to_numpy(float)
    status = rows["converged"].to_numpy(int)
    group_codes = (rows["init"] == TREATMENT).to_numpy(int)
    strata = rows["subject_id"].to_numpy() if is_paired else None
    chi2, p_value = survdiff(times, status, group_codes, strata=strata)
    estimates.append(
        Estimate(
            name="logrank",
            protocol=PROTOCOL,
            estimand="log-rank chi-squared statistic (1 df) for strides to convergence",
            contrast=CONTRAST,
            estimate=float(chi2),
            p_value=float(p_value),
            method="log-rank test (statsmodels survdiff)"
            + (", stratified by subject" if is_paired else ""),
            n=int(rows["subject_id"].nunique()),
        )
    )
    rmst = {init: restricted_mean(fits[init], horizon) for init in (TREATMENT, REFERENCE)}
    intervals = _rmst_intervals(rows, horizon, paired=is_paired, seed=seed)
    for init in (TREATMENT, REFERENCE):
        low, high = intervals[init]
        estimates.append(
            Estimate(
                name=f"rmst_{init}",
                protocol=PROTOCOL,
                estimand=f"restricted mean strides to convergence up to {horizon:g} strides",
                contrast=init,
                estimate=rmst[init],
                ci_low=low,
                ci_high=high,
                method=_RMST_METHOD,
                n=int((rows["init"] == init).sum()),
            )
        )
    low, high = intervals["difference"]
    estimates.append(
        Estimate(
            name="rmst_difference",
            protocol=PROTOCOL,
            estimand=f"difference in restricted mean strides to convergence up to {horizon:g}",
            contrast=CONTRAST,
            estimate=rmst[TREATMENT] - rmst[REFERENCE],
            ci_low=low,
            ci_high=high,
            method=_RMST_METHOD + (", subjects resampled in pairs" if is_paired else ""),
            n=int(rows["subject_id"].nunique()),
        )
    )
    table = pd.DataFrame(summary)
    table["rmst_strides"] = table["init"].map(rmst)
    return AnalysisResult(
        "Strides to convergence",
        tuple(estimates),
        tables={"km_curves": pd.concat(curves, ignore_index=True), "km_summary": table},
        notes=tuple(notes),
    )


_RMST_METHOD = (
    "area under the Kaplan–Meier curve (statsmodels SurvfuncRight) to the budget; "
    f"percentile bootstrap 95% CI (scipy bootstrap, {N_BOOTSTRAP} resamples)"
)


def _rmst_intervals(
    rows: pd.DataFrame, horizon: float, *, paired: bool, seed: int
) -> dict[str, tuple[float, float]]:
    """Bootstrap CIs of each init's RMST and of their difference (subjects kept paired)."""
    # Sorted by subject, row k of each init is the same subject when the design is paired.
    tables = {
        init: rows[rows["init"] == init].sort_values("subject_id")
        for init in (TREATMENT, REFERENCE)
    }

    def rmst(init: str, index: np.ndarray) -> float:
        table = tables[init]
        fit = SurvfuncRight(
            table["converged_stride"].to_numpy(float)[index],
            table["converged"].to_numpy(int)[index],
        )
        return restricted_mean(fit, horizon)

    def interval(statistic: Callable[..., float], *samples: np.ndarray, pair: bool) -> tuple:
        ci = scipy.stats.bootstrap(
            samples,
            statistic,
            n_resamples=N_BOOTSTRAP,
            method="percentile",
            vectorized=False,
            paired=pair,
            rng=np.random.default_rng(seed),
        ).confidence_interval
        return float(ci.low), float(ci.high)

    treated, control = (np.arange(len(tables[init])) for init in (TREATMENT, REFERENCE))
    return {
        TREATMENT: interval(lambda i: rmst(TREATMENT, i), treated, pair=False),
        REFERENCE: interval(lambda i: rmst(REFERENCE, i), control, pair=False),
        "difference": interval(
            lambda i, j: rmst(TREATMENT, i) - rmst(REFERENCE, j), treated, control, pair=paired
        ),
    }


def final_rmse(sessions: pd.DataFrame) -> AnalysisResult:
    """Final tracking RMSE, pretrained minus scratch: paired t-test (Welch if unpaired).

    Args:
        sessions: outcome sessions (see :func:`reports.populations.outcome_sessions`).

    Returns:
        Estimate ``final_rmse``; table ``final_rmse_by_subject`` when paired.
    """
    means = subject_means(sessions, "init", (REFERENCE, TREATMENT))
    tables = {}
    if len(means) >= 2:
        d = (means[TREATMENT] - means[REFERENCE]).to_numpy(float)
        test = scipy.stats.ttest_1samp(d, 0.0)
        estimate, n = float(np.mean(d)), len(d)
        method = "paired t-test of per-subject differences (scipy ttest_1samp)"
        table = means.assign(difference=d)
        table.columns.name = None
        tables["final_rmse_by_subject"] = table.reset_index()
    else:
        treated = sessions.loc[sessions["init"] == TREATMENT, OUTCOME].to_numpy(float)
        control = sessions.loc[sessions["init"] == REFERENCE, OUTCOME].to_numpy(float)
        test = scipy.stats.ttest_ind(treated, control, equal_var=False)
        estimate = float(np.mean(treated) - np.mean(control))
        n = int(sessions["subject_id"].nunique())
        method = "Welch two-sample t-test (scipy ttest_ind, equal_var=False)"
    ci = test.confidence_interval(confidence_level=1 - ALPHA)
    result = Estimate(
        name="final_rmse",
        protocol=PROTOCOL,
        estimand="difference in final knee RMSE (deg)",
        contrast=CONTRAST,
        estimate=estimate,
        ci_low=float(ci.low),
        ci_high=float(ci.high),
        p_value=float(test.pvalue),
        method=method,
        n=n,
    )
    return AnalysisResult("Final tracking RMSE", (result,), tables=tables)


# ---------------------------------------------------------------------------------------------
# The report's section


def section(
    study: Study,
    writer: ReportWriter,
    rows: pd.DataFrame,
    *,
    seed: int,
    key: dict[str, str] | None = None,
) -> list[AnalysisResult]:
    """Add the convergence survival analysis and the final RMSE of pretrained versus scratch."""
    sessions = study.test_sessions
    stopped = sessions["discontinued"] & ~sessions["converged"]
    # A run stopped early is censored where it stopped, not at the budget.
    timed = sessions.assign(
        converged_stride=sessions["converged_stride"].where(
            ~stopped, sessions[["converged_stride", "strides"]].min(axis=1)
        )
    )
    results = [convergence(timed, seed=seed), final_rmse(rows)]
    writer.add(Heading("Results", 2))
    writer.results(results, "Pretrained versus scratch")
    writer.table(results[0].tables["km_summary"], "km_summary", "Convergence by init")
    writer.figure(
        figures.plot_convergence(results[0].tables["km_curves"]),
        "convergence_km",
        "Kaplan–Meier curves of strides to convergence (censored at the budget).",
    )
    return results


REPORT = ReportKind(
    name=PROTOCOL,
    title="pretrained versus from-scratch learning",
    plan=(
        "Strides to convergence, censored at the budget: Kaplan–Meier curve per init with the "
        "median and its 95% CI; log-rank test (stratified by subject when every subject ran "
        "both inits); restricted mean strides to convergence up to the budget (RMST), which "
        "stays defined when a median is not reached, with bootstrap 95% CIs. Final tracking "
        "RMSE: paired t-test of pretrained minus scratch." + MISSING_OUTCOMES
    ),
    section=section,
)
