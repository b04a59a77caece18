"""Analyses of a representation comparison: the paper's Table II across the cohort.

Per representation (``fourier``, ``time``): the headline ΔBE% (the learned Q against the fitted
no-control baseline on held-out transitions, :mod:`learning.bellman`), then the paper's eq. (18)
as printed (initial weights on the first batch against final weights on the final data, which
mostly measures how wrong the initial weights are), the iterations to convergence and the knee
RMSE beside both, each as a cohort mean with a t 95% CI; then the paired differences
(``fourier - time``) in the headline ΔBE% and in tracking RMSE; and the normalised Bellman-error
curves (mean ± 95% band across subjects per iteration).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import scipy.stats
from matplotlib.axes import Axes
from matplotlib.ticker import MaxNLocator

from kneestudy.reports.figures import arm_colour, arm_name, new_axes
from kneestudy.reports.populations import OUTCOME, mean_t_interval, subject_means
from kneestudy.reports.render import Heading
from kneestudy.reports.results import AnalysisResult, Estimate
from kneestudy.reports.study import Study
from kneestudy.reports.writer import MISSING_OUTCOMES, ReportKind, ReportWriter

PROTOCOL = "representation_comparison"
REFERENCE, TREATMENT = "time", "fourier"
REPRESENTATIONS = (TREATMENT, REFERENCE)
CONTRAST = f"{TREATMENT} - {REFERENCE}"
ALPHA = 0.05

# Table II rows: column of sessions.csv → (label, unit).
_MEASURES = {
    "delta_be_pct": ("ΔBE vs no control, held out", "%"),
    "delta_be_paper_pct": ("ΔBE (eq. 18 as printed)", "%"),
    "iterations_to_convergence": ("iterations to convergence", "iterations"),
    OUTCOME: ("knee RMSE", "deg"),
}


def table_two(rows: pd.DataFrame) -> AnalysisResult:
    """Table II: per representation, ΔBE% (held out), ΔBE% (eq. 18), iterations, RMSE.

    Args:
        rows: outcome sessions with ``representation`` and the Table II columns.

    Returns:
        Estimates ``delta_be_pct_<rep>``, ``delta_be_paper_pct_<rep>`` and
        ``iterations_to_convergence_<rep>``; table
        ``table_ii`` with every measure's mean and 95% CI per representation.
    """
    records, estimates = [], []
    for representation in REPRESENTATIONS:
        group = rows[rows["representation"] == representation]
        for column, (label, unit) in _MEASURES.items():
            mean, low, high, n = mean_t_interval(group[column].to_numpy(float))
            records.append(
                {
                    "representation": representation,
                    "measure": label,
                    "unit": unit,
                    "n": n,
                    "mean": mean,
                    "ci_low": low,
                    "ci_high": high,
                    "sd": float(np.nanstd(group[column].to_numpy(float), ddof=1)),
                }
            )
            if column in ("delta_be_pct", "delta_be_paper_pct", "iterations_to_convergence"):
                estimates.append(
                    Estimate(
                        name=f"{column}_{representation}",
                        protocol=PROTOCOL,
                        estimand=f"mean {label} ({unit})",
                        contrast=representation,
                        estimate=mean,
                        ci_low=low,
                        ci_high=high,
                        method="cohort mean with t 95% CI (scipy ttest_1samp)",
                        n=n,
                    )
                )
    return AnalysisResult(
        "Table II across the cohort", tuple(estimates), tables={"table_ii": pd.DataFrame(records)}
    )


def paired_differences(rows: pd.DataFrame) -> AnalysisResult:
    """Paired ``fourier - time`` differences in ΔBE% and in knee RMSE (paired t-tests).

    Args:
        rows: outcome sessions with ``representation``, ``delta_be_pct`` and the outcome.

    Returns:
        Estimates ``delta_be_pct_difference`` (percentage points) and ``rmse_difference``
        (deg); table ``representation_by_subject``.
    """
    estimates, tables = [], []
    for column, name, unit in (
        ("delta_be_pct", "delta_be_pct_difference", "percentage points"),
        (OUTCOME, "rmse_difference", "deg"),
    ):
        means = subject_means(rows, "representation", (REFERENCE, TREATMENT), outcome=column)
        d = (means[TREATMENT] - means[REFERENCE]).to_numpy(float)
        test = scipy.stats.ttest_1samp(d, 0.0)
        ci = test.confidence_interval(confidence_level=1 - ALPHA)
        label = _MEASURES[column][0]
        estimates.append(
            Estimate(
                name=name,
                protocol=PROTOCOL,
                estimand=f"paired difference in {label} ({unit})",
                contrast=CONTRAST,
                estimate=float(np.mean(d)),
                ci_low=float(ci.low),
                ci_high=float(ci.high),
                p_value=float(test.pvalue),
                method="paired t-test of per-subject differences (scipy ttest_1samp)",
                n=len(d),
            )
        )
        means.columns = [f"{column}_{c}" for c in means.columns]
        tables.append(means)
    by_subject = pd.concat(tables, axis=1).reset_index()
    return AnalysisResult(
        "Paired differences between representations",
        tuple(estimates),
        tables={"representation_by_subject": by_subject},
    )


def be_curves(learning_curves: pd.DataFrame, sessions: pd.DataFrame) -> pd.DataFrame:
    """Normalised Bellman error per iteration: mean and 95% band across subjects.

    Args:
        learning_curves: ``learning_curves.csv`` rows (with ``representation``, or the
            session's representation is looked up in ``sessions``).
        sessions: the sessions analysed (restricts the subjects).

    Returns:
        One row per representation × iteration: ``n, mean, ci_low, ci_high`` of
        ``bellman_error_normalised`` (t 95% CI of the mean across subjects).
    """
    keys = ["subject_id", "session"]
    curves = learning_curves.merge(
        sessions[[*keys, "representation"]], on=keys, how="inner", suffixes=("_lc", "")
    )
    per_subject = curves.groupby(["representation", "iteration", "subject_id"], as_index=False)[
        "bellman_error_normalised"
    ].mean()
    records = []
    for (representation, iteration), group in per_subject.groupby(["representation", "iteration"]):
        mean, low, high, n = mean_t_interval(group["bellman_error_normalised"].to_numpy(float))
        records.append(
            {
                "representation": representation,
                "iteration": int(iteration),
                "n": n,
                "mean": mean,
                "ci_low": low,
                "ci_high": high,
            }
        )
    return pd.DataFrame(records)


def analyse(rows: pd.DataFrame, learning_curves: pd.DataFrame) -> list[AnalysisResult]:
    """Run every representation analysis; the BE curves ride on Table II's result."""
    table = table_two(rows)
    curves = be_curves(learning_curves, rows)
    table = AnalysisResult(table.title, table.estimates, {**table.tables, "be_curves": curves})
    return [table, paired_differences(rows)]


# ---------------------------------------------------------------------------------------------
# The report's section


def plot_be_curves(be_curves: pd.DataFrame, *, ax: Axes | None = None) -> Axes:
    """Normalised Bellman error per iteration and representation: mean ± 95% band.

    Args:
        be_curves: :func:`reports.kinds.representation_comparison.be_curves` output.
        ax: where to draw (a new figure if ``None``).
    """
    ax = ax or new_axes()
    for representation, curve in be_curves.groupby("representation", sort=True):
        colour = arm_colour(representation)
        x = curve["iteration"].to_numpy(float)
        ax.fill_between(x, curve["ci_low"], curve["ci_high"], color=colour, alpha=0.2, linewidth=0)
        ax.plot(x, curve["mean"], color=colour, linewidth=2, label=arm_name(representation))
    ax.set_xlabel("learning iteration")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("Bellman error / first-iteration BE (unitless)")
    ax.set_title("Normalised Bellman error (mean ± 95% band across subjects)")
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
    """Add Table II, the paired differences and the Bellman-error curves."""
    results = analyse(rows, study.learning_curves)
    writer.add(Heading("Results", 2))
    writer.table(results[0].tables["table_ii"], "table_ii", "Table II across the cohort")
    writer.results(results, "Representation comparison")
    writer.figure(
        plot_be_curves(results[0].tables["be_curves"]),
        "be_curves",
        "Normalised Bellman error per iteration (mean ± 95% band across subjects).",
    )
    return results


REPORT = ReportKind(
    name=PROTOCOL,
    title="Fourier versus time-domain state representation",
    plan=(
        "Table II across the cohort: per representation, ΔBE% (the learned Q against the fitted "
        "no-control baseline on held-out transitions; about 0 = no control knowledge), ΔBE% "
        "by eq. (18) as the paper prints it (dominated by the initial weights' error), "
        "iterations to convergence and knee RMSE as means with t 95% CIs; paired differences "
        "(Fourier - time) in the held-out ΔBE% and in knee RMSE by paired t-tests; normalised "
        "Bellman-error curves as mean ± 95% band across subjects." + MISSING_OUTCOMES
    ),
    section=section,
)
