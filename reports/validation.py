"""The report of a ``walker_validation`` study: the credibility evidence of the virtual cohort.

In the words of ASME V&V 40 (2018) and the FDA's 2023 guidance on the credibility of
computational models: **verification** (is the model solved right: the features' change with
the physics timestep and their observed order of convergence), **validation** (does the
cohort's nominal walk match people: each feature's cohort median and P5-P95 against the
reference ranges the study folder carries, ``reference_ranges.csv``) and **sensitivity** (how
far the naive knee RMSE, the fall rate and every validated feature move when one walker
assumption moves, one at a time on common random numbers). A credibility summary opens the
section; whether the evidence suffices for a given use is the user's call (model risk), not
the report's.

Every per-subject value is the subject's median (or, for the scuff flag, mean) over the strides
of a session that neither fell nor stalled; cohort values are over subjects.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from infra import study_folder as contract
from reports import validation_figures
from reports.populations import mean_t_interval
from reports.render import Bullets, Heading, Paragraph
from reports.results import AnalysisResult, Estimate
from reports.study import Study, read_table
from reports.writer import ReportKind, ReportWriter

PROTOCOL = "walker_validation"
NOMINAL = "nominal"
#: The session measures the verification and sensitivity tables add to the features.
KNEE_RMSE = "knee_rmse_deg"
FALL_RATE = "falls_per_stride"
#: A measure whose value at the model's timestep differs from the finest timestep's by more
#: than this many between-subject SDs is named in the credibility summary: its numerical error
#: is not small against the differences between the people the cohort stands for.
VERIFICATION_SD = 0.5
#: Percentiles of the cohort's spread in the validation table.
SPREAD_PCT = (5.0, 95.0)


# ------------------------------------------------------------------------------- the tables
def load_tables(study: Study) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """``gait_features.csv``, ``gait_curves.csv`` and ``reference_ranges.csv``, typed."""
    tables = []
    for table in (contract.GAIT_FEATURES, contract.GAIT_CURVES, contract.REFERENCE_RANGES):
        tables.append(read_table(study.path / table.file, contract.dtypes(table.columns)))
    features, curves, references = tables
    return features, curves, references


def valid_strides(features: pd.DataFrame) -> pd.DataFrame:
    """The strides that neither fell nor stalled."""
    return features[~features["fell"] & ~features["stalled"]]


def subject_values(
    features: pd.DataFrame, columns: Sequence[str], *, statistic: str = "median"
) -> pd.DataFrame:
    """Per subject and condition, the ``statistic`` of each column over the valid strides.

    Returns:
        One row per (``subject_id``, ``condition``) that has strides, the columns in order
        (NaN where a subject has no valid stride with that feature).
    """
    strides = valid_strides(features)
    grouped = strides.groupby(["subject_id", "condition"], sort=False)[list(columns)]
    values = grouped.median() if statistic == "median" else grouped.mean()
    return values.reset_index()


def reference_kind(basis: str) -> str:
    """``project criterion`` where the range is the project's (its ``basis`` says so), else
    ``published``."""
    return "project criterion" if "criterion" in basis else "published"


def validation_table(features: pd.DataFrame, references: pd.DataFrame) -> pd.DataFrame:
    """Each reference row against the cohort's nominal walk.

    Args:
        features: ``gait_features.csv``.
        references: ``reference_ranges.csv``.

    Returns:
        One row per reference: ``feature, population, reference, kind, cohort_median, p5, p95,
        inside_fraction, n_subjects, result, source``; ``result`` is ``pass`` when the cohort
        median lies in ``[low, high]``, ``fail`` when it does not, ``no data`` without a
        subject value.
    """
    nominal = features[features["condition"] == NOMINAL]
    records = []
    for ref in references.itertuples(index=False):
        values = subject_values(nominal, [ref.feature], statistic=ref.per_subject)[ref.feature]
        x = values.to_numpy(float)
        x = x[np.isfinite(x)]
        low, high = float(ref.low), float(ref.high)
        if len(x):
            median = float(np.median(x))
            p_low, p_high = (float(v) for v in np.percentile(x, SPREAD_PCT))
            inside = float(np.mean((x >= low) & (x <= high)))
            result = "pass" if low <= median <= high else "fail"
        else:
            median = p_low = p_high = inside = math.nan
            result = "no data"
        records.append(
            {
                "feature": ref.feature,
                "population": ref.population,
                "reference": _range_text(low, high),
                "kind": reference_kind(ref.basis),
                "cohort_median": median,
                "p5": p_low,
                "p95": p_high,
                "inside_fraction": inside,
                "n_subjects": len(x),
                "result": result,
                "source": ref.source,
            }
        )
    return pd.DataFrame(records)


def _range_text(low: float, high: float) -> str:
    if math.isinf(high):
        return f">= {low:g}"
    if math.isinf(low):
        return f"<= {high:g}"
    return f"{low:g} to {high:g}"


def observed_order(values: Sequence[float], ratio: float) -> float:
    """Observed order of convergence of three solutions on timesteps refined by ``ratio``.

    ``p = ln(|f1 - f2| / |f2 - f3|) / ln(ratio)`` for the coarsest ``f1``, then ``f2``, then the
    finest ``f3`` (Roache 1998, Verification and Validation in Computational Science and
    Engineering): a first-order method gives 1.

    Returns:
        The order, NaN where the differences are zero, not finite or do not shrink.
    """
    f1, f2, f3 = (float(v) for v in values)
    coarse, fine = abs(f1 - f2), abs(f2 - f3)
    if not (math.isfinite(coarse) and math.isfinite(fine)) or coarse == 0.0 or fine == 0.0:
        return math.nan
    return math.log(coarse / fine) / math.log(ratio)


def session_measures(sessions: pd.DataFrame) -> pd.DataFrame:
    """Per subject and condition: the session's knee RMSE and falls per stride walked."""
    rows = sessions.assign(
        **{FALL_RATE: sessions["falls"] / sessions["strides"].where(sessions["strides"] > 0)}
    )
    return rows[["subject_id", "condition", KNEE_RMSE, FALL_RATE]]


#: Feature columns, each with the statistic taken over a subject's strides (``median`` or
#: ``mean``, as ``reference_ranges.csv``'s ``per_subject`` says); a plain list means medians.
Columns = Mapping[str, str] | Sequence[str]


def _measures(features: pd.DataFrame, sessions: pd.DataFrame, columns: Columns) -> pd.DataFrame:
    """Per subject and condition: the session measures and the features' subject values."""
    statistics = dict(columns) if isinstance(columns, Mapping) else dict.fromkeys(columns, "median")
    out = session_measures(sessions)
    for statistic in ("median", "mean"):
        chosen = [name for name, s in statistics.items() if s == statistic]
        if chosen:
            values = subject_values(features, chosen, statistic=statistic)
            out = out.merge(values, on=["subject_id", "condition"], how="left")
    return out


def verification_table(
    features: pd.DataFrame, sessions: pd.DataFrame, columns: Columns
) -> pd.DataFrame:
    """Each measure at each physics timestep (cohort mean of the subjects' values).

    Only subjects with a value at every timestep count (paired). With three or more timesteps
    refined by one constant ratio, the finest three give the observed order.

    Returns:
        One row per measure: ``measure``, ``dt=<timestep>`` per timestep (coarsest first),
        ``nominal_minus_finest``, ``difference_sd`` (that difference over the subjects' SD at
        the finest timestep: how the numerical error compares with the cohort's spread),
        ``observed_order``, ``n_subjects``; empty without verification walks.
    """
    runs = sessions[sessions["group"].isin(["nominal", "verification"])]
    timesteps = sorted(set(runs["timestep_s"]), reverse=True)
    if len(timesteps) < 2:
        return pd.DataFrame()
    condition_of = dict(zip(runs["timestep_s"], runs["condition"], strict=False))
    measures = _measures(features, runs, columns)
    ratios = [a / b for a, b in itertools.pairwise(timesteps)]
    constant = len(timesteps) >= 3 and all(
        math.isclose(r, ratios[-1], rel_tol=1e-6) for r in ratios[-2:]
    )
    nominal_dt = float(runs.loc[runs["group"] == "nominal", "timestep_s"].iloc[0])
    records = []
    for measure in [KNEE_RMSE, FALL_RATE, *columns]:
        wide = measures.pivot_table(
            index="subject_id", columns="condition", values=measure, dropna=False
        )
        names = [condition_of[dt] for dt in timesteps]
        if not set(names) <= set(wide.columns):
            continue
        paired = wide[names].dropna()
        means = [float(paired[name].mean()) if len(paired) else math.nan for name in names]
        finest = means[-1]
        spread = float(paired[names[-1]].std(ddof=1)) if len(paired) > 1 else math.nan
        difference = means[timesteps.index(nominal_dt)] - finest
        record = {"measure": measure}
        record |= {f"dt={dt:g}": mean for dt, mean in zip(timesteps, means, strict=True)}
        record |= {
            "nominal_minus_finest": difference,
            "difference_sd": difference / spread if spread > 0 else math.nan,
            "observed_order": observed_order(means[-3:], ratios[-1]) if constant else math.nan,
            "n_subjects": len(paired),
        }
        records.append(record)
    return pd.DataFrame(records)


def sensitivity_table(
    features: pd.DataFrame,
    sessions: pd.DataFrame,
    columns: Columns,
    *,
    group: str = "sensitivity",
) -> pd.DataFrame:
    """Each perturbation's (or, ``group="knee_setting"``, each fixed knee setting's) paired
    change of every measure against the nominal walk.

    Returns:
        One row per perturbation and measure: ``parameter, factor, condition, measure,
        delta, ci_low, ci_high, n_subjects`` (the mean over subjects of condition minus
        nominal, with its t 95% CI); empty without sensitivity walks.
    """
    perturbed = sessions[sessions["group"] == group]
    if perturbed.empty:
        return pd.DataFrame()
    measures = _measures(features, sessions, columns)
    nominal = measures[measures["condition"] == NOMINAL].set_index("subject_id")
    records = []
    runs = perturbed.drop_duplicates("condition")[["condition", "parameter", "factor"]]
    for run in runs.itertuples(index=False):
        changed = measures[measures["condition"] == run.condition].set_index("subject_id")
        common = changed.index.intersection(nominal.index)
        for measure in [KNEE_RMSE, FALL_RATE, *columns]:
            delta = (changed.loc[common, measure] - nominal.loc[common, measure]).to_numpy(float)
            mean, low, high, n = mean_t_interval(delta)
            records.append(
                {
                    "parameter": run.parameter,
                    "factor": float(run.factor),
                    "condition": run.condition,
                    "measure": measure,
                    "delta": mean,
                    "ci_low": low,
                    "ci_high": high,
                    "n_subjects": n,
                }
            )
    return pd.DataFrame(records)


def credibility_summary(
    validation: pd.DataFrame,
    verification: pd.DataFrame,
    sensitivity: pd.DataFrame,
    knees: pd.DataFrame | None = None,
) -> list[str]:
    """The credibility summary's lines, in V&V 40's terms (the evidence, not a verdict);
    ``knees``: the fixed knee settings' changes (:func:`sensitivity_table` of that group)."""
    lines = []
    if len(validation):
        for kind in ("published", "project criterion"):
            rows = validation[validation["kind"] == kind]
            if rows.empty:
                continue
            passed = rows[rows["result"] == "pass"]
            failed = rows[rows["result"] != "pass"]
            line = (
                f"Validation against {kind} ranges: {len(passed)} of {len(rows)} comparisons "
                "within range (cohort median)"
            )
            if len(failed):
                line += "; outside: " + ", ".join(
                    f"{r.feature} ({r.population}) {r.cohort_median:.3g} vs {r.reference}"
                    for r in failed.itertuples(index=False)
                )
            lines.append(line)
    else:
        lines.append("Validation: no reference ranges")
    if len(verification):
        rmse = verification[verification["measure"] == KNEE_RMSE]
        if len(rmse):
            row = rmse.iloc[0]
            order = row["observed_order"]
            lines.append(
                "Verification (calculation): the naive knee RMSE at the model's timestep differs "
                f"from the finest by {row['nominal_minus_finest']:+.3g} deg "
                f"({row['difference_sd']:+.2g} between-subject SD)"
                + (f"; observed order {order:.2g}" if math.isfinite(order) else "")
                + f"; {int((verification['difference_sd'].abs() > VERIFICATION_SD).sum())} of "
                f"{len(verification)} measures differ by more than {VERIFICATION_SD:g} "
                "between-subject SD"
            )
    else:
        lines.append("Verification: no timestep study in this protocol")
    if len(sensitivity):
        rmse = sensitivity[sensitivity["measure"] == KNEE_RMSE].copy()
        rmse["size"] = rmse["delta"].abs()
        top = rmse.sort_values("size", ascending=False).head(3)
        lines.append(
            "Sensitivity: largest changes of the naive knee RMSE: "
            + ", ".join(f"{r.condition} {r.delta:+.2f} deg" for r in top.itertuples(index=False))
        )
        falls = sensitivity[(sensitivity["measure"] == FALL_RATE) & (sensitivity["delta"] > 0)]
        if len(falls):
            worst = falls.sort_values("delta", ascending=False).iloc[0]
            lines.append(
                f"Sensitivity: the fall rate rises most under {worst['condition']} "
                f"({worst['delta']:+.3f} falls per stride)"
            )
    else:
        lines.append("Sensitivity: no perturbations in this protocol")
    if knees is not None and len(knees):
        rmse = knees[knees["measure"] == KNEE_RMSE]
        parts = []
        for parameter, rows in rmse.groupby("parameter", sort=False):
            largest = rows.loc[rows["delta"].abs().idxmax()]
            parts.append(f"{parameter}: {largest['condition']} {largest['delta']:+.2f} deg")
        lines.append(
            "Fixed knee settings, largest change of the knee RMSE per phase: " + "; ".join(parts)
        )
    lines.append(
        "Whether this evidence is enough for a question is the user's call: V&V 40 weighs "
        "credibility against the model's influence on a decision and that decision's "
        "consequence (model risk)"
    )
    return lines


# ---------------------------------------------------------------------------- the section
def _estimates(
    validation: pd.DataFrame, sensitivity: pd.DataFrame, knees: pd.DataFrame
) -> tuple[Estimate, ...]:
    estimates = []
    for row in validation.itertuples(index=False):
        estimates.append(
            Estimate(
                name=f"validation_{row.feature}_{row.population}",
                protocol=PROTOCOL,
                estimand=f"cohort median of {row.feature} (reference {row.reference})",
                contrast="nominal",
                estimate=row.cohort_median,
                method=f"median over subjects; {row.result} ({row.kind})",
                n=int(row.n_subjects),
                reason="" if row.n_subjects else "no subject has a valid stride",
            )
        )
    for table, prefix in ((sensitivity, "sensitivity"), (knees, "knee_setting")):
        if table.empty:
            continue
        for row in table[table["measure"] == KNEE_RMSE].itertuples(index=False):
            name = (
                f"{prefix}_{row.parameter}_x{row.factor:g}"
                if prefix == "sensitivity"
                else f"{prefix}_{row.condition.removeprefix('knee ')}"
            )
            estimates.append(
                Estimate(
                    name=name,
                    protocol=PROTOCOL,
                    estimand="change of the naive knee RMSE, deg",
                    contrast=f"{row.condition} - nominal",
                    estimate=row.delta,
                    ci_low=row.ci_low,
                    ci_high=row.ci_high,
                    method="paired mean difference, t 95% CI (scipy.stats.ttest_1samp)",
                    n=int(row.n_subjects),
                    reason="" if row.n_subjects >= 2 else "fewer than 2 paired subjects",
                )
            )
    return tuple(estimates)


def section(
    study: Study,
    writer: ReportWriter,
    rows: pd.DataFrame,
    *,
    seed: int,
    key: Mapping[str, str] | None = None,
) -> list[AnalysisResult]:
    """The credibility summary, validation, verification and sensitivity sections."""
    features, curves, references = load_tables(study)
    # Each feature with the statistic its reference rows take (the scuff flag: a mean).
    columns = dict(zip(references["feature"], references["per_subject"], strict=True))
    validation = validation_table(features, references)
    verification = verification_table(features, study.test_sessions, columns)
    sensitivity = sensitivity_table(features, study.test_sessions, columns)
    knees = sensitivity_table(features, study.test_sessions, columns, group="knee_setting")
    writer.add(
        Heading("Credibility summary"),
        Bullets(tuple(credibility_summary(validation, verification, sensitivity, knees))),
    )
    writer.add(Heading("Validation"))
    writer.table(
        validation,
        "validation",
        "Validation: the cohort's nominal walk (per-subject medians) against each reference "
        "range; pass = the cohort median lies in the range",
    )
    writer.table(references, "reference_ranges", show=False)
    writer.add(
        Paragraph(
            "Sources: "
            + "; ".join(
                f"{r.feature} ({r.population}): {r.source}" for r in references.itertuples()
            )
        )
    )
    nominal_curves = curves[curves["condition"] == NOMINAL]
    target = study.target
    if len(nominal_curves):
        writer.figure(
            validation_figures.plot_knee_curves(nominal_curves, target),
            "validation_knee",
            "Mean knee curves of the cohort's nominal walk (mean ± SD across subjects), each "
            "side on its own cycle, against the target curve.",
        )
        writer.figure(
            validation_figures.plot_grf_curves(nominal_curves),
            "validation_grf",
            "Mean vertical GRF of each foot (20 ms moving average; mean ± SD across subjects), "
            "each on its own cycle.",
        )
    writer.add(Heading("Verification"))
    if len(verification):
        writer.table(
            verification,
            "verification",
            "Verification: each measure at each physics timestep (cohort mean over the "
            "subjects walked at all of them); observed order of convergence where three "
            "timesteps are refined by one ratio",
        )
    else:
        writer.add(Paragraph("No timestep study: the protocol lists no `timesteps_s`."))
    writer.add(Heading("Sensitivity"))
    if len(sensitivity):
        _changes(
            writer,
            sensitivity,
            "sensitivity",
            "Sensitivity of the naive knee RMSE (deg) and the fall rate (falls per stride), "
            "paired over subjects on common random numbers (mean, t 95% CI)",
        )
        writer.figure(
            validation_figures.plot_tornado(sensitivity, [KNEE_RMSE, FALL_RATE]),
            "sensitivity_tornado",
            "Tornado chart: change of the naive knee RMSE and of the fall rate per perturbation "
            "(mean over subjects, 95% CI).",
        )
    else:
        writer.add(Paragraph("No sensitivity study: the protocol lists no `sensitivity`."))
    if len(knees):
        writer.add(Heading("Fixed knee settings"))
        _changes(
            writer,
            knees,
            "knee_settings",
            "Fixed knee settings: change of the knee RMSE (deg) and the fall rate against the "
            "naive knee, paired over subjects on the same seed (mean, t 95% CI)",
        )
    return [
        AnalysisResult(
            "Walker validation",
            _estimates(validation, sensitivity, knees),
            tables={"validation": validation},
        )
    ]


def _changes(writer: ReportWriter, changes: pd.DataFrame, name: str, caption: str) -> None:
    """Write every measure's change to ``tables/<name>.csv``; show the knee RMSE and falls."""
    writer.table(changes, name, show=False)
    headline = changes[changes["measure"].isin([KNEE_RMSE, FALL_RATE])].reset_index(drop=True)
    writer.table(
        headline, f"{name}_headline", f"{caption}; every feature's change: tables/{name}.csv"
    )


REPORT = ReportKind(
    name=PROTOCOL,
    title="the virtual cohort's verification, validation and sensitivity (credibility)",
    plan=(
        "Validation: for every row of the study's reference_ranges.csv, each subject's median "
        "(the scuff flag: mean) of the feature over the nominal walk's strides that neither "
        "fell nor stalled; the row passes when the cohort median of those values lies in the "
        "reference range; the cohort's P5-P95 and the fraction of subjects inside are shown. "
        "Ranges marked 'project criterion' are the project's targets, not published ranges. "
        "Verification: each measure's cohort mean at each physics timestep, over the subjects "
        "walked at all of them; with three timesteps refined by one ratio, the observed order "
        "ln(|f1 - f2| / |f2 - f3|) / ln(ratio). Sensitivity: for each perturbed condition, the "
        "mean over subjects of its difference from the same subject's nominal walk (same "
        "seed) in the naive knee RMSE, the falls per stride and every feature, with a t 95% "
        "CI. No test decides credibility: the summary states what passed and what did not."
    ),
    section=section,
    uses_tuner=False,
    # Its 20-odd conditions would crowd one trajectory figure; it draws the cohort's curves.
    condition_figures=False,
)
