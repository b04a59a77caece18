"""Analyses of a tuner comparison: which tuner tracks the target best, how fast, how safely.

Every subject walked every tuner for the same budget on the same gait noise, so the analyses are
paired by subject:

* **Ranking** of the tuners by mean final knee RMSE (their evaluation strides), each with a t 95%
  CI, and each tuner's mean paired difference from the reference tuner (t 95% CI).
* **Primary: paired contrasts**: each tuner against the reference by the t-test of the
  per-subject differences (t with ``n - 1`` df, unadjusted t 95% CI), p-values Holm-adjusted
  over the contrasts (statsmodels ``multipletests``). One difference per subject: the test
  keeps its size at any number of subjects whatever a tuner's effect's spread between subjects.
* **Sensitivity: mixed model** ``knee_rmse_deg ~ C(tuner)`` (reference level the protocol's
  ``reference``) with a random intercept per subject (REML, statsmodels MixedLM): every tuner's
  fixed effect against the reference with its Wald z 95% CI, p-values Holm-adjusted over the
  contrasts. Its z ignores the uncertainty of the variance estimates (a 2-subject study gave a
  CI 0.04° wide), so it carries no result, and a boundary fit is flagged.
* **Learning curves**: per tuner and learning batch, the median and the IQR across subjects of
  the batch's mean knee RMSE.
* **Convergence**: strides until a tuner first reaches 90% of its own final gain, the gain of a
  batch being the subject's reference-tuner final RMSE minus the batch's mean RMSE and the final
  gain the reference's final RMSE minus the tuner's. A tuner with no final gain (or one that
  never reaches 90% of it) is censored at its budget. Kaplan–Meier curves per tuner
  (statsmodels ``SurvfuncRight``) and their medians.
* **Fraction of the ceiling**: with a ``naive`` and a ``best_fixed`` tuner in the comparison,
  each tuner's gain over naive as a fraction of the best fixed setting's gain (per subject whose
  best-fixed gain is positive), median and IQR.
* **Safety**: falls per 1000 strides per tuner (the report's adverse-events section, exact
  Poisson CIs) and each tuner's fall-rate ratio against the reference (Poisson GEE clustered by
  subject, :func:`reports.adverse_events.fall_rate_ratio`).
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pandas as pd
import scipy.stats
import statsmodels.formula.api as smf
from statsmodels.stats.multitest import multipletests

from kneestudy.reports import figures
from kneestudy.reports.adverse_events import fall_rate_ratio
from kneestudy.reports.kaplan_meier import km_median_estimate, km_table
from kneestudy.reports.kinds.tuner_comparison_figures import (
    plot_tuner_learning_curves,
    plot_tuner_ranking,
)
from kneestudy.reports.mixed import fit_problems, problem_note
from kneestudy.reports.populations import OUTCOME, mean_t_interval
from kneestudy.reports.render import Heading, Paragraph
from kneestudy.reports.results import (
    NOT_ESTIMABLE_ERRORS,
    AnalysisResult,
    Estimate,
    fit_warnings,
    not_estimable,
)
from kneestudy.reports.study import Study
from kneestudy.reports.writer import MISSING_OUTCOMES, ReportKind, ReportWriter

PROTOCOL = "tuner_comparison"
ALPHA = 0.05
#: The fraction of its own final gain at which a tuner counts as converged.
GAIN_FRACTION = 0.9
#: The family-wise rejection rate of the mixed model's Holm-adjusted Wald tests under a true
#: null in simulated 4-subject, 3-tuner studies at nominal 5%
#: (``tests/reports/size_simulation.py``).
MIXEDLM_FWER_AT_4 = "11%"
#: Why the primary is the primary: the report's one sentence.
PRIMARY_REASON = (
    "The primary results are the paired t-tests of the per-subject differences from the "
    "reference (tuner_<tuner>_vs_<reference>, Holm-adjusted), pre-specified because one "
    "difference per subject keeps each test's nominal size at any number of subjects; the mixed"
    " model is a sensitivity analysis, because its Wald z-tests ignore the uncertainty of its "
    f"variance estimates and rejected some true null in {MIXEDLM_FWER_AT_4} of simulated "
    "4-subject studies."
)


def reference_of(study: Study) -> str:
    """The protocol's reference tuner label (``naive`` if the manifest does not say)."""
    settings = study.manifest.get("protocol", {}).get("settings", {})
    return str(settings.get("protocol", {}).get("reference") or "naive")


def tuner_order(rows: pd.DataFrame, reference: str) -> list[str]:
    """The tuners, the reference first, then in the order their sessions are numbered."""
    listed = rows.sort_values("session")["tuner"].drop_duplicates().tolist()
    return [reference, *[t for t in listed if t != reference]] if reference in listed else listed


def ranking(rows: pd.DataFrame, reference: str) -> AnalysisResult:
    """Tuners ranked by mean final knee RMSE, with t CIs and paired differences from ``reference``.

    Args:
        rows: outcome sessions with ``subject_id, tuner, knee_rmse_deg``.
        reference: the reference tuner's label.

    Returns:
        Estimates ``rmse_<tuner>`` and ``paired_<tuner>_vs_<reference>``; table
        ``tuner_ranking`` (rank, tuner, n, mean, SD, CI, paired difference and its CI).
    """
    wide = rows.pivot_table(index="subject_id", columns="tuner", values=OUTCOME, aggfunc="mean")
    records, estimates = [], []
    for tuner in tuner_order(rows, reference):
        values = wide[tuner].to_numpy(float) if tuner in wide else np.array([])
        mean, low, high, _ = mean_t_interval(values)
        record = {
            "tuner": tuner,
            "n": int(np.isfinite(values).sum()),
            "rmse_mean_deg": mean,
            "rmse_sd_deg": float(np.nanstd(values, ddof=1))
            if np.isfinite(values).sum() > 1
            else math.nan,
            "rmse_ci_low_deg": low,
            "rmse_ci_high_deg": high,
        }
        estimates.append(
            Estimate(
                name=f"rmse_{tuner}",
                protocol=PROTOCOL,
                estimand="mean final knee RMSE over the evaluation strides (deg)",
                contrast=tuner,
                estimate=mean,
                ci_low=low,
                ci_high=high,
                method="mean over subjects, one-sample t 95% CI (scipy ttest_1samp)",
                n=record["n"],
            )
        )
        if tuner != reference and reference in wide:
            d = (wide[tuner] - wide[reference]).to_numpy(float)
            d_mean, d_low, d_high, _ = mean_t_interval(d)
            p_value = (
                float(scipy.stats.ttest_1samp(d[np.isfinite(d)], 0.0).pvalue)
                if np.isfinite(d).sum() > 1 and np.ptp(d[np.isfinite(d)]) > 0
                else math.nan
            )
            record.update(
                paired_diff_deg=d_mean, paired_ci_low_deg=d_low, paired_ci_high_deg=d_high
            )
            estimates.append(
                Estimate(
                    name=f"paired_{tuner}_vs_{reference}",
                    protocol=PROTOCOL,
                    estimand=f"final knee RMSE under {tuner} minus under {reference} (deg)",
                    contrast=f"{tuner} - {reference}",
                    estimate=d_mean,
                    ci_low=d_low,
                    ci_high=d_high,
                    p_value=p_value,
                    method="paired t-test of per-subject differences (scipy ttest_1samp); "
                    "unadjusted",
                    n=int(np.isfinite(d).sum()),
                )
            )
        records.append(record)
    table = pd.DataFrame(records).sort_values("rmse_mean_deg", kind="stable")
    table.insert(0, "rank", np.arange(1, len(table) + 1))
    return AnalysisResult(
        "Ranking by final knee RMSE", tuple(estimates), tables={"tuner_ranking": table}
    )


def paired_t_p(differences: np.ndarray) -> np.ndarray:
    """Two-sided one-sample t p-values of per-subject differences along the last axis.

    ``(..., n)`` -> ``(...)``: scipy ``ttest_1samp`` against 0 with ``n - 1`` df; NaN where the
    differences have no spread.
    """
    d = np.asarray(differences, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # no spread: scipy warns, p is NaN
        p = scipy.stats.ttest_1samp(d, 0.0, axis=-1).pvalue
    spread = np.ptp(d, axis=-1) > 0
    return np.where(spread, p, np.nan)


def paired_contrasts(rows: pd.DataFrame, reference: str) -> AnalysisResult:
    """Primary: every tuner against ``reference`` by the paired t-test, Holm-adjusted.

    Per contrast, the subjects with an outcome under both tuners give ``d = tuner -
    reference`` (their mean final knee RMSE under each); ``mean(d)`` with its t 95% CI
    (unadjusted) and the t-test against 0 (``n - 1`` df), the p-values Holm-adjusted over the
    contrasts (statsmodels ``multipletests``; a contrast that cannot be tested is left out of
    the family and reported as not estimable).

    Returns:
        Estimates ``tuner_<tuner>_vs_<reference>``; table ``tuner_paired_contrasts`` (contrast,
        n, estimate and CI, unadjusted and Holm-adjusted p).
    """
    wide = rows.pivot_table(index="subject_id", columns="tuner", values=OUTCOME, aggfunc="mean")
    others = [t for t in tuner_order(rows, reference) if t != reference]
    method = (
        "paired t-test of per-subject differences (t with n - 1 df, scipy ttest_1samp); "
        "unadjusted t 95% CI; p Holm-adjusted over the contrasts (statsmodels multipletests)"
    )
    title = "Primary analysis: paired t-tests against the reference, Holm-adjusted"
    tested = []
    for tuner in others:
        if tuner in wide and reference in wide:
            d = (wide[tuner] - wide[reference]).to_numpy(float)
            d = d[np.isfinite(d)]
        else:
            d = np.array([])
        template = Estimate(
            name=f"tuner_{tuner}_vs_{reference}",
            protocol=PROTOCOL,
            estimand=(
                f"mean of per-subject differences in final knee RMSE, {tuner} minus {reference} "
                "(deg)"
            ),
            contrast=f"{tuner} - {reference}",
            estimate=math.nan,
            method=method,
            n=len(d),
        )
        if len(d) < 2:
            reason = f"{len(d)} subject(s) with both tuners; a paired t-test needs at least 2"
            tested.append((not_estimable(template, reason), math.nan))
        elif not np.ptp(d) > 0:
            reason = "the per-subject differences have no spread"
            tested.append((not_estimable(template, reason), math.nan))
        else:
            mean, low, high, _ = mean_t_interval(d, alpha=ALPHA)
            estimate = dataclasses.replace(template, estimate=mean, ci_low=low, ci_high=high)
            tested.append((estimate, float(paired_t_p(d))))
    raw = [p for _, p in tested]
    finite = [p for p in raw if math.isfinite(p)]
    holm = list(multipletests(finite, alpha=ALPHA, method="holm")[1]) if finite else []
    adjusted = [float(holm.pop(0)) if math.isfinite(p) else math.nan for p in raw]
    estimates = [
        dataclasses.replace(e, p_value=p) if not e.reason else e
        for (e, _), p in zip(tested, adjusted, strict=True)
    ]
    table = pd.DataFrame(
        {
            "contrast": [e.contrast for e in estimates],
            "n": [e.n for e in estimates],
            "estimate_deg": [e.estimate for e in estimates],
            "ci_low_deg": [e.ci_low for e in estimates],
            "ci_high_deg": [e.ci_high for e in estimates],
            "p_unadjusted": raw,
            "p_holm": adjusted,
        }
    )
    return AnalysisResult(title, tuple(estimates), tables={"tuner_paired_contrasts": table})


def tuner_mixedlm(rows: pd.DataFrame, reference: str) -> AnalysisResult:
    """Sensitivity: ``knee_rmse_deg ~ C(tuner, Treatment(reference))``, random intercept per
    subject (REML).

    Its Wald z-tests are anti-conservative with few subjects (:data:`MIXEDLM_FWER_AT_4`), so it
    carries no result; a fit on the boundary or with a Hessian that is not positive definite is
    flagged in a note.

    Returns:
        Estimates ``tuner_<tuner>_vs_<reference>_mixedlm`` with Wald 95% CIs and Holm-adjusted
        p-values over the contrasts (the unadjusted p in table ``tuner_contrasts``).
    """
    others = [t for t in tuner_order(rows, reference) if t != reference]
    data = rows[["subject_id", "tuner", OUTCOME]].reset_index(drop=True)
    formula = f"{OUTCOME} ~ C(tuner, Treatment({reference!r}))"
    n = int(data["subject_id"].nunique())
    method = (
        f"linear mixed model {formula}, random intercept per subject, REML (statsmodels "
        "MixedLM); Wald z 95% CI; p (normal reference) Holm-adjusted over the contrasts "
        "(statsmodels multipletests)"
    )
    templates = [
        Estimate(
            name=f"tuner_{tuner}_vs_{reference}_mixedlm",
            protocol=PROTOCOL,
            estimand=f"difference in final knee RMSE, {tuner} minus {reference} (deg)",
            contrast=f"{tuner} - {reference}",
            estimate=math.nan,
            method=method,
            n=n,
        )
        for tuner in others
    ]
    title = "Sensitivity: mixed model, tuner against the reference (Wald z)"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            fit = smf.mixedlm(formula, data, groups=data["subject_id"]).fit(reml=True)
        except NOT_ESTIMABLE_ERRORS as error:
            reason = f"the model cannot be fitted on {n} subjects: {error}"
            return AnalysisResult(title, tuple(not_estimable(t, reason) for t in templates))
    intervals = fit.conf_int(alpha=ALPHA)
    terms = [f"C(tuner, Treatment({reference!r}))[T.{tuner}]" for tuner in others]
    raw = [float(fit.pvalues[term]) for term in terms]
    finite = [p for p in raw if math.isfinite(p)]
    adjusted_finite = list(multipletests(finite, alpha=ALPHA, method="holm")[1]) if finite else []
    adjusted = [adjusted_finite.pop(0) if math.isfinite(p) else math.nan for p in raw]
    estimates, contrasts = [], []
    for template, term, p_raw, p_holm in zip(templates, terms, raw, adjusted, strict=True):
        low, high = intervals.loc[term]
        estimates.append(
            dataclasses.replace(
                template,
                estimate=float(fit.fe_params[term]),
                ci_low=float(low),
                ci_high=float(high),
                p_value=float(p_holm),
            )
        )
        contrasts.append(
            {
                "contrast": template.contrast,
                "estimate_deg": float(fit.fe_params[term]),
                "ci_low_deg": float(low),
                "ci_high_deg": float(high),
                "p_unadjusted": p_raw,
                "p_holm": float(p_holm),
            }
        )
    problems = fit_problems(fit, caught)
    notes = ((problem_note(problems),) if problems else ()) + tuple(fit_warnings(caught))
    return AnalysisResult(
        title,
        tuple(estimates),
        tables={"tuner_contrasts": pd.DataFrame(contrasts)},
        notes=notes,
    )


def learning_curves(curves: pd.DataFrame, tuners: list[str]) -> pd.DataFrame:
    """Per tuner and batch: median and IQR across subjects of the batch's mean knee RMSE.

    Args:
        curves: ``learning_curves.csv`` rows with ``tuner, subject_id, strides_seen,
            mean_rmse_deg``.
        tuners: the tuners, in report order.

    Returns:
        Columns ``tuner, strides_seen, n, rmse_median_deg, rmse_q25_deg, rmse_q75_deg``.
    """
    rows = []
    for tuner in tuners:
        group = curves[curves["tuner"] == tuner]
        for strides, batch in group.groupby("strides_seen", sort=True):
            values = batch["mean_rmse_deg"].to_numpy(float)
            values = values[np.isfinite(values)]
            q25, median, q75 = (
                np.percentile(values, [25, 50, 75]) if len(values) else (math.nan,) * 3
            )
            rows.append(
                {
                    "tuner": tuner,
                    "strides_seen": int(strides),
                    "n": len(values),
                    "rmse_median_deg": float(median),
                    "rmse_q25_deg": float(q25),
                    "rmse_q75_deg": float(q75),
                }
            )
    return pd.DataFrame(
        rows,
        columns=[
            "tuner",
            "strides_seen",
            "n",
            "rmse_median_deg",
            "rmse_q25_deg",
            "rmse_q75_deg",
        ],
    )


def convergence_times(rows: pd.DataFrame, curves: pd.DataFrame, reference: str) -> pd.DataFrame:
    """Strides until each subject × tuner first reaches 90% of its own final gain.

    Returns:
        One row per outcome session: ``subject_id, tuner, final_gain_deg, strides, converged``
        (``strides`` the budget when censored).
    """
    final = rows.set_index(["subject_id", "tuner"])[OUTCOME]
    records = []
    for (subject, tuner), outcome in final.items():
        budget_rows = rows[(rows["subject_id"] == subject) & (rows["tuner"] == tuner)]
        budget = float(budget_rows["train_strides"].iloc[0])
        base = final.get((subject, reference), math.nan)
        gain = float(base - outcome)
        batches = curves[(curves["subject_id"] == subject) & (curves["tuner"] == tuner)]
        batches = batches.sort_values("strides_seen")
        converged, strides = False, budget
        if math.isfinite(gain) and gain > 0:
            reached = batches[(base - batches["mean_rmse_deg"]) >= GAIN_FRACTION * gain]
            if len(reached):
                converged, strides = True, float(reached["strides_seen"].iloc[0])
        records.append(
            {
                "subject_id": subject,
                "tuner": tuner,
                "final_gain_deg": gain,
                "strides": strides,
                "converged": converged,
            }
        )
    return pd.DataFrame(
        records, columns=["subject_id", "tuner", "final_gain_deg", "strides", "converged"]
    )


def convergence(rows: pd.DataFrame, curves: pd.DataFrame, reference: str) -> AnalysisResult:
    """Kaplan–Meier curves and medians of strides to 90% of each tuner's own final gain.

    Returns:
        Estimates ``km_median_<tuner>`` (NaN with a note when not reached within the budget);
        tables ``convergence_times`` and ``km_curves`` (column ``tuner``).
    """
    times = convergence_times(rows, curves, reference)
    estimates, tables, notes = [], [], []
    for tuner in tuner_order(rows, reference):
        if tuner == reference:
            continue
        group = times[times["tuner"] == tuner]
        if group.empty:
            continue
        fit, estimate = km_median_estimate(
            group,
            strides="strides",
            converged="converged",
            name=f"km_median_{tuner}",
            protocol=PROTOCOL,
            estimand=f"median learning strides to {GAIN_FRACTION:.0%} of the tuner's own "
            f"final gain over {reference} (strides), censored at the budget",
            contrast=tuner,
        )
        if math.isnan(estimate.estimate):
            notes.append(f"{tuner}: the median is not reached within the budget")
        estimates.append(estimate)
        tables.append(km_table(fit, len(group), tuner=tuner))
    km = (
        pd.concat(tables, ignore_index=True)
        if tables
        else pd.DataFrame(columns=["tuner", "strides", "not_converged", "se", "n_at_risk"])
    )
    return AnalysisResult(
        "Strides to 90% of the final gain",
        tuple(estimates),
        tables={"convergence_times": times, "km_curves": km},
        notes=tuple(notes),
    )


def ceiling_fractions(rows: pd.DataFrame) -> pd.DataFrame | None:
    """Each tuner's gain over ``naive`` as a fraction of ``best_fixed``'s, per subject.

    Returns:
        Per tuner: ``n`` subjects with a positive best-fixed gain, the median and IQR of the
        fraction; ``None`` without both a ``naive`` and a ``best_fixed`` tuner (by registered
        name).
    """
    names = rows.drop_duplicates("tuner").set_index("tuner")["tuner_name"]
    naive = names.index[names == "naive"].tolist()
    ceiling = names.index[names == "best_fixed"].tolist()
    if not naive or not ceiling:
        return None
    wide = rows.pivot_table(index="subject_id", columns="tuner", values=OUTCOME, aggfunc="mean")
    best_gain = wide[naive[0]] - wide[ceiling[0]]
    usable = best_gain > 0
    records = []
    for tuner in wide.columns:
        if tuner in (naive[0], ceiling[0]):
            continue
        fraction = ((wide[naive[0]] - wide[tuner]) / best_gain)[usable].to_numpy(float)
        fraction = fraction[np.isfinite(fraction)]
        q25, median, q75 = (
            np.percentile(fraction, [25, 50, 75]) if len(fraction) else (math.nan,) * 3
        )
        records.append(
            {
                "tuner": tuner,
                "n": len(fraction),
                "fraction_median": float(median),
                "fraction_q25": float(q25),
                "fraction_q75": float(q75),
            }
        )
    return pd.DataFrame(
        records, columns=["tuner", "n", "fraction_median", "fraction_q25", "fraction_q75"]
    )


def fall_ratios(sessions: pd.DataFrame, reference: str) -> AnalysisResult:
    """Each tuner's fall-rate ratio against the reference (Poisson GEE clustered by subject)."""
    estimates, notes = [], []
    for tuner in tuner_order(sessions, reference):
        if tuner == reference:
            continue
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ratio = fall_rate_ratio(sessions, "tuner", treatment=tuner, reference=reference)
        notes += list(dict.fromkeys(f"{tuner}: {w.category.__name__}: {w.message}" for w in caught))
        estimates.append(
            Estimate(
                name=f"fall_rate_ratio_{tuner}",
                protocol=PROTOCOL,
                estimand="ratio of fall rates per stride (unitless)",
                contrast=f"{tuner} / {reference}",
                estimate=ratio.ratio,
                ci_low=ratio.ci_low,
                ci_high=ratio.ci_high,
                p_value=ratio.p_value,
                method=ratio.method + "; unadjusted",
                n=ratio.n_subjects,
                reason=ratio.reason,
            )
        )
    return AnalysisResult(
        "Safety: fall-rate ratio against the reference", tuple(estimates), notes=tuple(notes)
    )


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
    """Add the ranking, the mixed model, learning and convergence curves, ceiling and falls."""
    reference = reference_of(study)
    tuners = tuner_order(rows, reference)
    curves = study.learning_curves
    curves = curves[curves["subject_id"].isin(study.test_subject_ids)]
    results = [
        ranking(rows, reference),
        paired_contrasts(rows, reference),
        tuner_mixedlm(rows, reference),
        convergence(rows, curves, reference),
        fall_ratios(study.test_sessions, reference),
    ]
    writer.add(Heading("Results", 2))
    writer.results(results, f"Tuners against {reference}")
    writer.add(Paragraph(PRIMARY_REASON.replace("<reference>", reference)))
    ranked = results[0].tables["tuner_ranking"]
    writer.table(ranked, "tuner_ranking", "Tuners ranked by mean final knee RMSE (deg)")
    writer.table(
        results[1].tables["tuner_paired_contrasts"],
        "tuner_paired_contrasts",
        "Primary: paired contrasts against the reference, unadjusted and Holm-adjusted p",
    )
    writer.table(
        results[2].tables.get("tuner_contrasts", pd.DataFrame()),
        "tuner_contrasts",
        "Sensitivity: mixed-model contrasts against the reference, unadjusted and Holm-adjusted"
        " p (Wald z)",
    )
    fractions = ceiling_fractions(rows)
    if fractions is not None:
        writer.table(
            fractions,
            "ceiling_fractions",
            "Gain over naive as a fraction of the best fixed setting's gain (per subject)",
        )
    curve_table = learning_curves(curves, tuners)
    writer.table(curve_table, "tuner_learning_curves", show=False)
    writer.figure(
        plot_tuner_ranking(ranked),
        "tuner_ranking",
        "Mean final knee RMSE per tuner with its t 95% CI.",
    )
    writer.figure(
        plot_tuner_learning_curves(curve_table, tuners),
        "tuner_learning_curves",
        "Mean knee RMSE per learning batch: median (line) and IQR (band) across subjects.",
    )
    writer.figure(
        figures.plot_convergence(results[3].tables["km_curves"], group="tuner"),
        "tuner_convergence",
        f"Fraction of subjects not yet at {GAIN_FRACTION:.0%} of the tuner's final gain "
        "(Kaplan–Meier, pointwise 95% band).",
    )
    return results


REPORT = ReportKind(
    name=PROTOCOL,
    title="tuners compared on one cohort",
    plan=(
        "Tuners ranked by mean final knee RMSE (t 95% CIs) with paired differences from the "
        "reference tuner. Primary: each tuner against the reference by the paired t-test of the "
        "per-subject differences (t with n - 1 df, t 95% CI), p-values Holm-adjusted over the "
        "contrasts. Sensitivity: a linear mixed model of final RMSE with tuner as a fixed effect "
        "and a random intercept per subject, each tuner against the reference (Wald z) with "
        "Holm-adjusted p-values, flagged where its fit lies on the boundary or its Hessian is not"
        " positive definite; learning curves (median and IQR across subjects per batch); "
        "Kaplan–Meier curves of strides to 90% of each tuner's own final gain over the reference;"
        " the fraction of the best fixed setting's gain reached (with naive and best_fixed "
        "tuners); falls per 1000 strides per tuner and fall-rate ratios against the reference "
        "(Poisson GEE clustered by subject)." + MISSING_OUTCOMES
    ),
    section=section,
)
