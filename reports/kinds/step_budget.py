"""Analyses of a step-budget study: final RMSE against the number of learning strides.

Views of one dose–response: the primary, a two-stage summary-statistics analysis of the slope
of final RMSE on log2(budget) (each subject's least-squares slope, then a one-sample t-test of
the slopes, ``n - 1`` df: valid at any number of subjects however learning differs between
them); the same slope from a linear mixed model with a random intercept and a log2-budget slope
per subject (sensitivity: its Wald z-test ignores the uncertainty of the variance estimates and
statsmodels gives no Satterthwaite or Kenward–Roger degrees of freedom); each budget against
the largest (paired t-tests, Holm-adjusted); and a plateau fit of the improvement over the
naive controller,
``improvement(b) = delta_max · (1 - exp(-b / tau))`` (scipy ``curve_fit``), from which the
budget reaching 90% of the plateau improvement is ``tau · ln 10``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import scipy.optimize
import scipy.stats
from matplotlib.axes import Axes
from statsmodels.stats.multitest import multipletests

from kneestudy.reports.figures import ARM_COLOURS, new_axes
from kneestudy.reports.mixed import fit_subject_mixedlm, problem_note
from kneestudy.reports.populations import OUTCOME, subject_means
from kneestudy.reports.render import Heading, Paragraph
from kneestudy.reports.results import (
    AnalysisResult,
    Estimate,
    not_estimable,
    one_sample_t,
)
from kneestudy.reports.study import Study
from kneestudy.reports.writer import MISSING_OUTCOMES, ReportKind, ReportWriter

PROTOCOL = "step_budget"
ALPHA = 0.05
#: Budgets per subject from which the budget model carries a random slope (with two, a
#: per-subject slope cannot be told from the residual).
MIN_SLOPE_BUDGETS = 3
#: The fraction of the plateau improvement whose budget is reported.
PLATEAU_FRACTION = 0.9
#: The rejection rate of the mixed model's Wald test of the slope under a true null in
#: simulated 4-subject studies at nominal 5% (``tests/reports/size_simulation.py``; 24-31% at
#: 8-24 subjects: there the slope model mostly does not converge and the random-intercept
#: fallback reads the spread of the slopes as residual noise).
MIXEDLM_SIZE_AT_4 = "34%"
#: Why the primary is the primary: the report's one sentence.
PRIMARY_REASON = (
    "The primary result is the two-stage slope (rmse_log2_budget: each subject's least-squares"
    " slope on log2(budget), then a one-sample t-test of the slopes), pre-specified because one"
    " slope per subject keeps its nominal 5% size at any number of subjects however learning "
    "differs between them; the mixed model is a sensitivity analysis, because its Wald z-test "
    "ignores the uncertainty of its variance estimates and, with its fallback to a random "
    "intercept where the slope model does not converge, rejected a true null in "
    f"{MIXEDLM_SIZE_AT_4} of simulated 4-subject studies."
)


def subject_slopes(rows: pd.DataFrame) -> pd.DataFrame:
    """Each subject's least-squares slope of final knee RMSE on log2(budget_strides).

    Args:
        rows: outcome sessions with ``subject_id, budget_strides, knee_rmse_deg``.

    Returns:
        One row per subject with two or more distinct budgets, in first-appearance order:
        ``subject_id, n_budgets, slope_deg_per_doubling``.
    """
    data = rows[["subject_id", "budget_strides", OUTCOME]]
    x = np.log2(data["budget_strides"].to_numpy(float))
    y = data[OUTCOME].to_numpy(float)
    frame = pd.DataFrame({"subject_id": data["subject_id"].to_numpy(), "x": x, "y": y})
    grouped = frame.groupby("subject_id", sort=False)
    centred = frame.assign(
        x=frame["x"] - grouped["x"].transform("mean"), y=frame["y"] - grouped["y"].transform("mean")
    )
    sums = centred.assign(xy=centred["x"] * centred["y"], xx=centred["x"] ** 2)
    sums = sums.groupby("subject_id", sort=False)[["xy", "xx"]].sum()
    budgets = data.groupby("subject_id", sort=False)["budget_strides"].nunique()
    table = pd.DataFrame(
        {
            "subject_id": sums.index,
            "n_budgets": budgets.reindex(sums.index).to_numpy(),
            "slope_deg_per_doubling": (sums["xy"] / sums["xx"]).to_numpy(),
        }
    )
    return table[table["n_budgets"] >= 2].reset_index(drop=True)


def log2_budget_two_stage(rows: pd.DataFrame) -> AnalysisResult:
    """Primary: the mean per-subject slope of final RMSE on log2(budget), one-sample t-test.

    Stage one fits each subject's least-squares slope (:func:`subject_slopes`); stage two tests
    their mean against 0 with a t on ``n - 1`` df (scipy ``ttest_1samp``). The slopes are
    independent between subjects, so a spread of learning between subjects is part of their
    spread and the test keeps its size at any number of subjects. Each subject counts once
    (equally weighted, also where a subject lacks some budgets).

    Args:
        rows: outcome sessions with ``subject_id, budget_strides, knee_rmse_deg``.

    Returns:
        Estimate ``rmse_log2_budget``: the change in RMSE per doubling of the budget; table
        ``budget_subject_slopes``.
    """
    slopes = subject_slopes(rows)
    values = slopes["slope_deg_per_doubling"].to_numpy(float)
    template = Estimate(
        name="rmse_log2_budget",
        protocol=PROTOCOL,
        estimand=(
            "mean over subjects of the change in final knee RMSE per doubling of the learning "
            "budget (deg)"
        ),
        contrast="per doubling of budget_strides",
        estimate=float("nan"),
        method=(
            "two-stage summary statistics: each subject's least-squares slope of knee_rmse_deg "
            "on log2(budget_strides), then a one-sample t-test of the slopes against 0 (t with "
            "n - 1 df, scipy ttest_1samp); t 95% CI"
        ),
        n=len(values),
    )
    title = "Primary analysis: two-stage slope on log2(budget)"
    notes = []
    dropped = int(rows["subject_id"].nunique()) - len(values)
    if dropped:
        notes.append(f"{dropped} subject(s) with fewer than 2 budgets have no slope")
    if len(values) < 2 or not np.ptp(values) > 0:
        reason = (
            f"{len(values)} subject(s) with a slope; the t-test needs at least 2"
            if len(values) < 2
            else "the per-subject slopes have no spread"
        )
        return AnalysisResult(title, (not_estimable(template, reason),), notes=tuple(notes))
    estimate = one_sample_t(template, values, alpha=ALPHA)
    return AnalysisResult(
        title, (estimate,), tables={"budget_subject_slopes": slopes}, notes=tuple(notes)
    )


def log2_budget_mixedlm(rows: pd.DataFrame) -> AnalysisResult:
    """Sensitivity: mixed model ``knee_rmse_deg ~ log2_budget`` with subject random effects.

    The random effects are an intercept and a log2-budget slope per subject where subjects
    have three or more budgets (how fast learning pays off differs between people; without the
    slope the test of the budget effect rejects a true null in 24% of simulated studies at
    nominal 5%, 6% with it, ``tests/reports/test_budget.py``), with the pre-specified fallback
    to the random intercept where that model does not converge (:mod:`reports.mixed`). REML;
    its Wald z-test is anti-conservative with few subjects (:data:`MIXEDLM_SIZE_AT_4` at 4
    subjects), so it carries no result, and a boundary fit is flagged in a note.

    Args:
        rows: outcome sessions with ``subject_id, budget_strides, knee_rmse_deg``.

    Returns:
        Estimate ``rmse_log2_budget_mixedlm``: the change in RMSE per doubling of the budget.
    """
    data = rows[["subject_id", "budget_strides", OUTCOME]].reset_index(drop=True)
    data = data.assign(log2_budget=np.log2(data["budget_strides"].astype(float)))
    formula = f"{OUTCOME} ~ log2_budget"
    budgets = data.groupby("subject_id")["budget_strides"].nunique()
    slope = "log2_budget" if len(budgets) and int(budgets.max()) >= MIN_SLOPE_BUDGETS else None
    result = fit_subject_mixedlm(formula, data, slope=slope, label="log2-budget")
    template = Estimate(
        name="rmse_log2_budget_mixedlm",
        protocol=PROTOCOL,
        estimand="change in final knee RMSE per doubling of the learning budget (deg)",
        contrast="per doubling of budget_strides",
        estimate=float("nan"),
        method=(
            f"linear mixed model {formula} (log2_budget = log2(budget_strides)), "
            f"{result.effects}, REML (statsmodels MixedLM); Wald z 95% CI and p (normal "
            "reference distribution)"
        ),
        n=int(data["subject_id"].nunique()),
    )
    title = "Sensitivity: mixed model of final RMSE on log2(budget) (Wald z)"
    if result.fit is None:
        reason = f"the model cannot be fitted on {template.n} subjects: {result.error}"
        return AnalysisResult(title, (not_estimable(template, reason),))
    fit = result.fit
    low, high = fit.conf_int(alpha=ALPHA).loc["log2_budget"]
    estimate = dataclasses.replace(
        template,
        estimate=float(fit.fe_params["log2_budget"]),
        ci_low=float(low),
        ci_high=float(high),
        p_value=float(fit.pvalues["log2_budget"]),
    )
    notes = ((problem_note(result.problems),) if result.problems else ()) + result.notes
    return AnalysisResult(title, (estimate,), notes=notes)


def budgets_vs_largest(rows: pd.DataFrame) -> AnalysisResult:
    """Each budget against the largest: paired t-tests, p-values Holm-adjusted.

    Args:
        rows: outcome sessions with ``subject_id, budget_strides, knee_rmse_deg``.

    Returns:
        Estimates ``budget_<b>_vs_<largest>`` (RMSE at ``b`` minus RMSE at the largest, deg)
        with unadjusted 95% CIs and Holm-adjusted p-values.
    """
    budgets = sorted(int(b) for b in rows["budget_strides"].unique())
    largest = budgets[-1]
    tests = []
    for budget in budgets[:-1]:
        means = subject_means(rows, "budget_strides", (budget, largest))
        d = (means[budget] - means[largest]).to_numpy(float)
        tests.append((budget, d, scipy.stats.ttest_1samp(d, 0.0)))
    adjusted = multipletests([t.pvalue for _, _, t in tests], alpha=ALPHA, method="holm")[1]
    estimates = []
    for (budget, d, test), p_value in zip(tests, adjusted, strict=True):
        ci = test.confidence_interval(confidence_level=1 - ALPHA)
        estimates.append(
            Estimate(
                name=f"budget_{budget}_vs_{largest}",
                protocol=PROTOCOL,
                estimand=f"final knee RMSE at {budget} minus at {largest} strides (deg)",
                contrast=f"{budget} - {largest} strides",
                estimate=float(np.mean(d)),
                ci_low=float(ci.low),
                ci_high=float(ci.high),
                p_value=float(p_value),
                method=(
                    "paired t-test (scipy ttest_1samp of per-subject differences); Holm-adjusted "
                    "p over all budgets (statsmodels multipletests); unadjusted 95% CI"
                ),
                n=len(d),
            )
        )
    return AnalysisResult(f"Each budget against {largest} strides", tuple(estimates))


def improvement_model(budget: np.ndarray, delta_max: float, tau: float) -> np.ndarray:
    """``delta_max · (1 - exp(-budget / tau))``: improvement over naive (deg) at a budget."""
    return delta_max * (1.0 - np.exp(-np.asarray(budget, dtype=float) / tau))


def plateau_fit(rows: pd.DataFrame) -> AnalysisResult:
    """Fit the plateau of improvement over naive and find the budget reaching 90% of it.

    The improvement of a session is ``rmse_naive_deg - knee_rmse_deg`` (the same subject and
    noise under the naive controller). :func:`improvement_model` is fitted to every session by
    least squares (scipy ``curve_fit``); CIs are Wald intervals from its covariance with
    ``n_sessions - 2`` degrees of freedom (sessions treated as independent).

    Args:
        rows: outcome sessions with ``budget_strides, rmse_naive_deg, knee_rmse_deg``.

    Returns:
        Estimates ``plateau_improvement`` (deg), ``budget_90pct`` (strides, ``tau · ln 10``)
        and ``smallest_budget_90pct`` (the smallest tested budget at or beyond it, CI mapped
        from ``budget_90pct``'s); table ``budget_means`` (per budget: n, mean RMSE, mean
        improvement with 95% CI, fitted improvement).
    """
    budgets = rows["budget_strides"].to_numpy(float)
    improvement = (rows["rmse_naive_deg"] - rows[OUTCOME]).to_numpy(float)
    start = (max(float(np.max(improvement)), 1e-6), float(np.median(budgets)))
    params, covariance = scipy.optimize.curve_fit(
        improvement_model, budgets, improvement, p0=start, bounds=([-np.inf, 1e-9], np.inf)
    )
    delta_max, tau = (float(v) for v in params)
    se_delta, se_tau = (float(v) for v in np.sqrt(np.diag(covariance)))
    dof = len(budgets) - 2
    t_crit = float(scipy.stats.t.ppf(1 - ALPHA / 2, dof))
    b90 = tau * math.log(1.0 / (1.0 - PLATEAU_FRACTION))
    b90_se = se_tau * math.log(1.0 / (1.0 - PLATEAU_FRACTION))
    tested = sorted(set(budgets))
    n = int(rows["subject_id"].nunique())
    fit_method = (
        "least squares fit of improvement = delta_max·(1 - exp(-budget/tau)) over naive "
        f"(scipy curve_fit); Wald 95% CI, t with {dof} df"
    )
    plateau = Estimate(
        name="plateau_improvement",
        protocol=PROTOCOL,
        estimand="plateau improvement in final knee RMSE over the naive controller (deg)",
        contrast="naive - learned, at the plateau",
        estimate=delta_max,
        ci_low=delta_max - t_crit * se_delta,
        ci_high=delta_max + t_crit * se_delta,
        p_value=float(2 * scipy.stats.t.sf(abs(delta_max / se_delta), dof)),
        method=fit_method,
        n=n,
    )
    budget_90 = Estimate(
        name="budget_90pct",
        protocol=PROTOCOL,
        estimand=f"budget reaching {PLATEAU_FRACTION:.0%} of the plateau improvement (strides)",
        contrast="tau·ln 10",
        estimate=b90,
        ci_low=b90 - t_crit * b90_se,
        ci_high=b90 + t_crit * b90_se,
        method=fit_method,
        n=n,
    )
    smallest = Estimate(
        name="smallest_budget_90pct",
        protocol=PROTOCOL,
        estimand=(
            f"smallest tested budget reaching {PLATEAU_FRACTION:.0%} of the plateau improvement "
            "(strides)"
        ),
        contrast="tested budgets",
        estimate=_first_at_least(tested, b90),
        ci_low=_first_at_least(tested, budget_90.ci_low),
        ci_high=_first_at_least(tested, budget_90.ci_high),
        method="smallest tested budget >= budget_90pct; CI: the same for its CI ends",
        n=n,
    )
    table = (
        rows.assign(improvement_deg=improvement)
        .groupby("budget_strides")
        .agg(
            n=(OUTCOME, "size"),
            mean_rmse_deg=(OUTCOME, "mean"),
            mean_rmse_naive_deg=("rmse_naive_deg", "mean"),
            mean_improvement_deg=("improvement_deg", "mean"),
            sd_improvement_deg=("improvement_deg", "std"),
        )
        .reset_index()
    )
    half = scipy.stats.t.ppf(1 - ALPHA / 2, table["n"] - 1) * table["sd_improvement_deg"]
    half = half / np.sqrt(table["n"])
    table["improvement_ci_low"] = table["mean_improvement_deg"] - half
    table["improvement_ci_high"] = table["mean_improvement_deg"] + half
    table["fitted_improvement_deg"] = improvement_model(table["budget_strides"], delta_max, tau)
    notes = []
    if b90 > tested[-1]:
        notes.append("the 90% budget lies beyond the largest tested budget")
    return AnalysisResult(
        "Plateau of improvement over the naive controller",
        (plateau, budget_90, smallest),
        tables={"budget_means": table, "plateau_fit": _fit_table(delta_max, tau, se_delta, se_tau)},
        notes=tuple(notes),
    )


def _first_at_least(tested: list[float], value: float) -> float:
    """The smallest of ``tested`` that is >= ``value`` (NaN if none is)."""
    if not math.isfinite(value):
        return math.nan
    return next((float(b) for b in tested if b >= value), math.nan)


def _fit_table(delta_max: float, tau: float, se_delta: float, se_tau: float) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "parameter": ["delta_max_deg", "tau_strides"],
            "estimate": [delta_max, tau],
            "std_error": [se_delta, se_tau],
        }
    )


def analyse(rows: pd.DataFrame) -> list[AnalysisResult]:
    """Run every step-budget analysis on the outcome sessions, in report order."""
    return [
        log2_budget_two_stage(rows),
        log2_budget_mixedlm(rows),
        budgets_vs_largest(rows),
        plateau_fit(rows),
    ]


# ---------------------------------------------------------------------------------------------
# The report's section


def plot_budget_response(
    budget_means: pd.DataFrame, fitted: pd.DataFrame, *, ax: Axes | None = None
) -> Axes:
    """Improvement over the naive controller against budget: means, CIs and plateau fit.

    Args:
        budget_means: table ``budget_means`` of :func:`reports.kinds.step_budget.plateau_fit`.
        fitted: table ``plateau_fit`` (``delta_max_deg``, ``tau_strides``).
        ax: where to draw (a new figure if ``None``).
    """
    ax = ax or new_axes()
    budgets = budget_means["budget_strides"].to_numpy(float)
    mean = budget_means["mean_improvement_deg"].to_numpy(float)
    ax.errorbar(
        budgets,
        mean,
        yerr=[
            mean - budget_means["improvement_ci_low"],
            budget_means["improvement_ci_high"] - mean,
        ],
        fmt="o",
        color="#333333",
        capsize=3,
        label="cohort mean ± 95% CI",
    )
    params = dict(zip(fitted["parameter"], fitted["estimate"], strict=True))
    grid = np.geomspace(budgets.min() / 1.5, budgets.max() * 1.5, 200)
    curve = params["delta_max_deg"] * (1 - np.exp(-grid / params["tau_strides"]))
    ax.plot(grid, curve, color=ARM_COLOURS["rl"], linewidth=2, label="plateau fit")
    ax.axhline(0.9 * params["delta_max_deg"], color="0.5", linestyle=":", label="90% of plateau")
    ax.set_xscale("log", base=2)
    ax.set_xticks(budgets, [str(int(b)) for b in budgets])
    ax.set_xlabel("learning budget (strides)")
    ax.set_ylabel("improvement over naive (deg of knee RMSE)")
    ax.set_title("Final RMSE improvement against learning budget")
    ax.legend(frameon=False, fontsize=8)
    return ax


def section(
    study: Study,
    writer: ReportWriter,
    rows: pd.DataFrame,
    *,
    seed: int,
    key: dict[str, str] | None = None,
) -> list[AnalysisResult]:
    """Add the dose–response analyses and the plateau figure."""
    results = analyse(rows)
    writer.add(Heading("Results", 2))
    writer.results(results, "Final RMSE against learning budget")
    writer.add(Paragraph(PRIMARY_REASON))
    plateau = results[3]
    writer.table(plateau.tables["budget_means"], "budget_means", "Means per budget")
    writer.figure(
        plot_budget_response(plateau.tables["budget_means"], plateau.tables["plateau_fit"]),
        "budget_response",
        "Improvement in final knee RMSE over the naive controller against budget, with the "
        "plateau fit.",
    )
    return results


REPORT = ReportKind(
    name=PROTOCOL,
    title="learning-budget dose–response",
    plan=(
        "Primary: the two-stage slope of final knee RMSE on log2(budget): each subject's "
        "least-squares slope, then a one-sample t-test of the slopes (n - 1 df, t 95% CI). "
        "Sensitivity: a linear mixed model of final knee RMSE on log2(budget) with a random "
        "intercept and a random log2-budget slope per subject (the intercept only with fewer than"
        " 3 budgets, or where the model with the slope does not converge), Wald z, flagged where "
        "its fit lies on the boundary or its Hessian is not positive definite; each budget "
        "against the largest by paired t-tests with Holm-adjusted p-values; a plateau fit "
        "improvement = delta_max·(1 - exp(-budget/tau)) of the improvement over the naive "
        "controller, and the budget reaching 90% of the plateau improvement (tau·ln 10), with the"
        " smallest tested budget at or beyond it." + MISSING_OUTCOMES
    ),
    section=section,
)
