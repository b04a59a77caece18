"""The report of a ``walker_validation`` study: the credibility evidence of the virtual cohort.

In the words of ASME V&V 40 (2018) and the FDA's 2023 guidance on the credibility of
computational models: **verification** (is the model solved right: the features' change with
the physics timestep and their observed order of convergence), **validation** (does the
cohort's nominal walk match people: each feature's cohort median and P5-P95 against the
reference ranges the study folder carries, ``reference_ranges.csv``) and **sensitivity** (how
far the naive knee RMSE, the fall rate and every validated feature move when one walker
assumption moves, one at a time on common random numbers). The section opens with the
study's credibility plan as its protocol stated it before the run (the manifest keeps the
protocol: context of use, question of interest, model influence, decision consequence, model
risk, and each reference row's acceptance rule), then each row's verdict under its pre-set rule,
then the credibility summary and the rest. Verification gives, for three timesteps refined by
one ratio, each measure's observed order where its change is monotone and Roache's grid
convergence index (GCI, safety factor 1.25) as an error band on the finest timestep; a measure
that does not change monotonically is flagged, with neither. Each phase walked at a soft and a
stiff fixed knee setting is set against the expected directions of
``gait/data/knee_response_directions.csv`` (published, or physical reasoning labelled
``mechanics``): the stiff-minus-soft change of each feature, whether its sign agrees, and whether
it is attributable at all, the corners moving stiffness, damping and equilibrium together.

Every per-subject value is the subject's median (or, for the scuff flag, mean) over the strides
of a session that neither fell nor stalled; cohort values are over subjects.
"""

from __future__ import annotations

import importlib.util
import itertools
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from kneestudy.infra import study_folder as contract
from kneestudy.infra.knee_responses import RESPONSE_COLUMNS, RESPONSE_DIRECTIONS_FILE
from kneestudy.reports.kinds import walker_validation_figures as validation_figures
from kneestudy.reports.populations import mean_t_interval
from kneestudy.reports.render import Bullets, Heading, Paragraph
from kneestudy.reports.results import AnalysisResult, Estimate, estimates_frame
from kneestudy.reports.study import Study, read_table
from kneestudy.reports.writer import ReportKind, ReportWriter

PROTOCOL = "walker_validation"
NOMINAL = "nominal"
#: The session measures the verification and sensitivity tables add to the features.
KNEE_RMSE = "knee_rmse_deg"
FALL_RATE = "falls_per_stride"
#: A measure whose value at the model's timestep differs from the finest timestep's by more
#: than this many between-subject SDs is named in the credibility summary: its numerical error
#: is not small against the differences between the people the cohort stands for.
VERIFICATION_SD = 0.5
#: Percentiles of the cohort's spread in the validation table (and of ``p5_p95_inside``).
SPREAD_PCT = (5.0, 95.0)
#: The acceptance rules a credibility plan may set (``gait.references.ACCEPTANCE_RULES``).
MEDIAN_INSIDE, FRACTION_INSIDE, P5_P95_INSIDE = "median_inside", "fraction_inside", "p5_p95_inside"
ACCEPTANCE_RULES = (MEDIAN_INSIDE, FRACTION_INSIDE, P5_P95_INSIDE)
#: The kinds of reference row (``gait.references.REFERENCE_KINDS``).
PUBLISHED, ASSUMPTION = "published", "assumption"
#: Roache's safety factor of the grid convergence index with three grids.
GCI_SAFETY_FACTOR = 1.25
#: The verification table's word for a measure whose change over the three finest timesteps
#: is not monotone, and the flag the report adds below the table.
NOT_MONOTONE = "not monotone: no order or error band"
NOT_MONOTONE_FLAG = (
    f"{NOT_MONOTONE}; event-driven quantities such as stance-peak timing need not converge smoothly"
)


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
    """``assumption`` where the range is the project's (its ``basis`` starts with
    ``assumption:``; folders from before that label say ``project criterion``), else
    ``published``."""
    text = basis.strip().lower()
    return ASSUMPTION if text.startswith("assumption") or "criterion" in text else PUBLISHED


# ------------------------------------------------------------------ the credibility plan
def credibility_plan(manifest: Mapping[str, object]) -> tuple[dict, list[dict]]:
    """The credibility plan and acceptance entries the protocol stated (from the manifest).

    Returns:
        ``(plan, acceptance)``: the protocol's ``credibility`` mapping (empty where it has none:
        a folder from before plans were required) and its ``acceptance`` entries.
    """
    protocol = manifest.get("protocol", {})
    settings = protocol.get("settings", {}) if isinstance(protocol, Mapping) else {}
    block = settings.get("protocol", {}) if isinstance(settings, Mapping) else {}
    if not isinstance(block, Mapping):
        return {}, []
    plan = block.get("credibility") or {}
    acceptance = block.get("acceptance") or []
    return dict(plan), [dict(entry) for entry in acceptance]


def _specificity(rows: str) -> int:
    if rows == "all":
        return 0
    if rows in (PUBLISHED, ASSUMPTION):
        return 1
    return 3 if "/" in rows else 2


def _names(rows: str, feature: str, population: str, kind: str) -> bool:
    if rows in ("all", kind):
        return True
    name, _, group = rows.partition("/")
    return name == feature and group in ("", population)


def acceptance_rule(
    acceptance: Sequence[Mapping[str, object]], feature: str, population: str, kind: str
) -> tuple[str, float | None, bool]:
    """The rule a row is judged by: the most specific acceptance entry naming it.

    Returns:
        ``(rule, threshold, preset)``: without an entry naming the row (a folder from before
        plans were required), ``median_inside`` and ``preset`` false.
    """
    named = [e for e in acceptance if _names(str(e["rows"]), feature, population, kind)]
    if not named:
        return MEDIAN_INSIDE, None, False
    entry = max(named, key=lambda e: _specificity(str(e["rows"])))
    threshold = entry.get("threshold")
    return str(entry["rule"]), None if threshold is None else float(threshold), True


def rule_text(rule: str, threshold: float | None) -> str:
    """``fraction_inside >= 0.8``, ``median_inside``."""
    return f"{rule} >= {threshold:g}" if rule == FRACTION_INSIDE else rule


def judge(
    values: np.ndarray, low: float, high: float, rule: str, threshold: float | None = None
) -> tuple[str, str]:
    """A row's verdict under its rule over the subjects' values.

    Args:
        values: the subjects' per-subject statistics (finite).
        low, high: the reference range.
        rule: ``median_inside``, ``fraction_inside`` or ``p5_p95_inside``.
        threshold: the fraction ``fraction_inside`` needs.

    Returns:
        ``(result, observed)``: ``pass``, ``fail`` or ``no data``, and the statistic the rule
        reads, in words.
    """
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if not len(x):
        return "no data", "no subject value"
    if rule == MEDIAN_INSIDE:
        median = float(np.median(x))
        return ("pass" if low <= median <= high else "fail"), f"median {median:.3g}"
    if rule == FRACTION_INSIDE:
        if threshold is None:
            raise ValueError("fraction_inside needs a threshold")
        inside = float(np.mean((x >= low) & (x <= high)))
        ok = inside >= threshold - 1e-12
        return ("pass" if ok else "fail"), (
            f"{inside:.2f} of {len(x)} subjects inside (needs >= {threshold:g})"
        )
    if rule == P5_P95_INSIDE:
        p_low, p_high = (float(v) for v in np.percentile(x, SPREAD_PCT))
        ok = low <= p_low and p_high <= high
        return ("pass" if ok else "fail"), f"P5-P95 {p_low:.3g} to {p_high:.3g}"
    raise ValueError(f"unknown acceptance rule {rule!r}; expected one of {ACCEPTANCE_RULES}")


def validation_table(
    features: pd.DataFrame,
    references: pd.DataFrame,
    acceptance: Sequence[Mapping[str, object]] = (),
) -> pd.DataFrame:
    """Each reference row against the cohort's nominal walk, judged by its pre-set rule.

    Args:
        features: ``gait_features.csv``.
        references: ``reference_ranges.csv``.
        acceptance: the protocol's acceptance entries (:func:`credibility_plan`); a row no
            entry names is judged by ``median_inside`` (marked not pre-set).

    Returns:
        One row per reference: ``feature, population, reference, kind, rule, preset,
        observed, result, cohort_median, p5, p95, inside_fraction, n_subjects, n, source``;
        ``result`` is ``pass`` or ``fail`` under the row's rule (:func:`judge`), ``no data``
        without a subject value; ``observed`` is the statistic the rule reads.
    """
    nominal = features[features["condition"] == NOMINAL]
    records = []
    for ref in references.itertuples(index=False):
        values = subject_values(nominal, [ref.feature], statistic=ref.per_subject)[ref.feature]
        x = values.to_numpy(float)
        x = x[np.isfinite(x)]
        low, high = float(ref.low), float(ref.high)
        kind = reference_kind(ref.basis)
        rule, threshold, preset = acceptance_rule(acceptance, ref.feature, ref.population, kind)
        result, observed = judge(x, low, high, rule, threshold)
        if len(x):
            median = float(np.median(x))
            p_low, p_high = (float(v) for v in np.percentile(x, SPREAD_PCT))
            inside = float(np.mean((x >= low) & (x <= high)))
        else:
            median = p_low = p_high = inside = math.nan
        records.append(
            {
                "feature": ref.feature,
                "population": ref.population,
                "reference": _range_text(low, high),
                "kind": kind,
                "rule": rule_text(rule, threshold),
                "preset": preset,
                "observed": observed,
                "result": result,
                "cohort_median": median,
                "p5": p_low,
                "p95": p_high,
                "inside_fraction": inside,
                "n_subjects": len(x),
                "n": str(getattr(ref, "n", "")),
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
        The order, NaN where a difference is zero or not finite, or where the change is not
        monotone (the two differences of opposite sign).
    """
    return convergence(values, ratio)["observed_order"]


def convergence(values: Sequence[float], ratio: float) -> dict[str, float | str]:
    """Roache's three-grid analysis of solutions on timesteps refined by one ``ratio``.

    With ``f1`` the coarsest, ``f2``, and ``f3`` the finest: where the change is monotone
    (``f1 - f2`` and ``f2 - f3`` of one sign) and shrinks, the observed order
    ``p = ln(|f1 - f2| / |f2 - f3|) / ln(r)`` and the grid convergence index on the finest,
    ``GCI = Fs |f2 - f3| / (r^p - 1)`` with ``Fs = 1.25`` (Roache 1998), here in the measure's
    unit (``error_band``) and relative to ``|f3|`` (``error_band_pct``, %).

    Returns:
        ``convergence`` (``monotone``; ``unchanged`` where neither difference is above
        rounding, band 0; ``unchanged between two timesteps only`` where one is;
        ``monotone, not converging`` where the finer difference is not the smaller; or
        :data:`NOT_MONOTONE`, where the differences change sign), ``observed_order``,
        ``error_band`` and ``error_band_pct`` (NaN where there are none).
    """
    f1, f2, f3 = (float(v) for v in values)
    nan = math.nan
    out: dict[str, float | str] = {
        "convergence": NOT_MONOTONE,
        "observed_order": nan,
        "error_band": nan,
        "error_band_pct": nan,
    }
    if not all(math.isfinite(v) for v in (f1, f2, f3)) or ratio <= 1.0:
        out["convergence"] = "not finite at every timestep: no order or error band"
        return out
    coarse, fine = f1 - f2, f2 - f3
    tolerance = 1e-12 * max(abs(f1), abs(f2), abs(f3), 1.0)
    still = (abs(coarse) <= tolerance, abs(fine) <= tolerance)
    if all(still):
        out |= {"convergence": "unchanged", "error_band": 0.0, "error_band_pct": 0.0}
        return out
    if any(still):
        out["convergence"] = "unchanged between two timesteps only: no order or error band"
        return out
    if coarse * fine < 0.0:
        return out
    if abs(fine) >= abs(coarse):
        out["convergence"] = "monotone, not converging: no error band"
        out["observed_order"] = math.log(abs(coarse) / abs(fine)) / math.log(ratio)
        return out
    order = math.log(abs(coarse) / abs(fine)) / math.log(ratio)
    band = GCI_SAFETY_FACTOR * abs(fine) / (ratio**order - 1.0)
    out |= {
        "convergence": "monotone",
        "observed_order": order,
        "error_band": band,
        "error_band_pct": 100.0 * band / abs(f3) if f3 != 0.0 else nan,
    }
    return out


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
    refined by one constant ratio, the finest three give :func:`convergence`: the observed order
    where the change is monotone and the GCI error band on the finest timestep.

    Returns:
        One row per measure: ``measure``, ``dt=<timestep>`` per timestep (coarsest first),
        ``nominal_minus_finest``, ``difference_sd`` (that difference over the subjects' SD at
        the finest timestep: how the numerical error compares with the cohort's spread),
        ``convergence``, ``observed_order``, ``error_band`` (GCI on the finest timestep, the
        measure's unit), ``error_band_pct``, ``n_subjects``; empty without verification walks.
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
        if constant:
            grid = convergence(means[-3:], ratios[-1])
        else:
            why = "fewer than three timesteps" if len(timesteps) < 3 else "no constant ratio"
            grid = {
                "convergence": f"{why}: no order or error band",
                "observed_order": math.nan,
                "error_band": math.nan,
                "error_band_pct": math.nan,
            }
        record |= {
            "nominal_minus_finest": difference,
            "difference_sd": difference / spread if spread > 0 else math.nan,
            **grid,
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
        key = {"parameter": run.parameter, "factor": float(run.factor), "condition": run.condition}
        records += [{**key, **row} for row in paired_changes(nominal, changed, columns)]
    return pd.DataFrame(records)


def paired_changes(
    before: pd.DataFrame, after: pd.DataFrame, columns: Sequence[str]
) -> list[dict[str, object]]:
    """Per measure (the knee RMSE, the fall rate and ``columns``), the mean over the subjects in
    both of ``after - before`` with its t 95% CI: ``measure, delta, ci_low, ci_high,
    n_subjects``. Both frames are indexed by subject."""
    common = after.index.intersection(before.index)
    rows = []
    for measure in [KNEE_RMSE, FALL_RATE, *columns]:
        delta = (after.loc[common, measure] - before.loc[common, measure]).to_numpy(float)
        mean, low, high, n = mean_t_interval(delta)
        rows.append(
            {"measure": measure, "delta": mean, "ci_low": low, "ci_high": high, "n_subjects": n}
        )
    return rows


def credibility_summary(
    validation: pd.DataFrame,
    verification: pd.DataFrame,
    sensitivity: pd.DataFrame,
    knees: pd.DataFrame | None = None,
    responses: pd.DataFrame | None = None,
) -> list[str]:
    """The credibility summary's lines, in V&V 40's terms (the evidence, not a verdict);
    ``knees``: the fixed knee settings' changes (:func:`sensitivity_table` of that group);
    ``responses``: their corners against the expected directions (:func:`response_table`)."""
    lines = []
    if len(validation):
        nouns = ((PUBLISHED, "published ranges"), (ASSUMPTION, "the project's assumptions"))
        for kind, noun in nouns:
            rows = validation[validation["kind"] == kind]
            if rows.empty:
                continue
            passed = rows[rows["result"] == "pass"]
            failed = rows[rows["result"] != "pass"]
            line = (
                f"Validation against {noun}: {len(passed)} of {len(rows)} rows pass their "
                "pre-set rule"
            )
            if len(failed):
                line += "; fail: " + ", ".join(
                    f"{r.feature} ({r.population}) {r.observed} vs {r.reference}"
                    for r in failed.itertuples(index=False)
                )
            lines.append(line)
    else:
        lines.append("Validation: no reference ranges")
    if len(verification):
        rmse = verification[verification["measure"] == KNEE_RMSE]
        if len(rmse):
            row = rmse.iloc[0]
            order, band = row["observed_order"], row["error_band"]
            grid = (
                f"; observed order {order:.2g}, GCI error band on the finest +-{band:.2g} deg"
                if row["convergence"] == "monotone"
                else f"; {row['convergence'].split(':')[0]}"
            )
            lines.append(
                "Verification (calculation): the naive knee RMSE at the model's timestep differs "
                f"from the finest by {row['nominal_minus_finest']:+.3g} deg "
                f"({row['difference_sd']:+.2g} between-subject SD)"
                + grid
                + f"; {int((verification['difference_sd'].abs() > VERIFICATION_SD).sum())} of "
                f"{len(verification)} measures differ by more than {VERIFICATION_SD:g} "
                "between-subject SD"
            )
        wavering = verification[verification["convergence"] == NOT_MONOTONE]
        if len(wavering):
            lines.append(
                f"Verification: {len(wavering)} of {len(verification)} measures are not "
                "monotone over the three finest timesteps (no order or error band): "
                + ", ".join(wavering["measure"])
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
    if responses is not None and len(responses):
        lines.append(response_summary(responses))
    lines.append(
        "Whether this evidence is enough for the plan's question is weighed against its model "
        "risk (V&V 40: the model's influence on the decision and that decision's consequence); "
        "the verdicts above are under the rules the plan set before the run"
    )
    return lines


# ------------------------------------------------------------------ plan and verdicts
def plan_blocks(plan: Mapping[str, object], validation: pd.DataFrame) -> list[object]:
    """The credibility plan as the protocol stated it, and each row's acceptance rule."""
    blocks: list[object] = [Heading("Credibility plan")]
    if not plan:
        blocks.append(
            Paragraph(
                "This study's protocol states no credibility plan (a folder from before "
                "walker_validation protocols had to): no context of use, question or model "
                "risk was set in advance, and every reference row is judged by median_inside, "
                "a rule not set before the run."
            )
        )
        return blocks
    items = [
        f"Context of use: {plan.get('context_of_use', '')}",
        f"Question of interest: {plan.get('question_of_interest', '')}",
        f"Model influence: {plan.get('model_influence', '')}; decision consequence: "
        f"{plan.get('decision_consequence', '')}; model risk: {plan.get('model_risk', '')} "
        "(ASME V&V 40)",
    ]
    if plan.get("rationale"):
        items.append(f"Rationale: {plan['rationale']}")
    blocks += [
        Paragraph(
            "Stated in the protocol before the run (manifest.json keeps the protocol and its "
            "SHA-256):"
        ),
        Bullets(tuple(items)),
    ]
    if len(validation):
        rules = validation.groupby(["kind", "rule"]).size().reset_index(name="rows")
        blocks.append(
            Paragraph(
                "Acceptance rules set in advance: "
                + "; ".join(
                    f"{r.rule} for {r.rows} {r.kind} row(s)" for r in rules.itertuples(index=False)
                )
                + ". median_inside: the cohort median of the per-subject values lies in the "
                "range; fraction_inside >= t: at least that fraction of the subjects lie in it; "
                "p5_p95_inside: the cohort's P5 and P95 both lie in it."
            )
        )
    return blocks


def verdict_table(validation: pd.DataFrame) -> pd.DataFrame:
    """Each reference row's verdict under its pre-set rule and the statistic it read."""
    columns = ["feature", "population", "kind", "reference", "rule", "observed", "result"]
    return validation[columns].reset_index(drop=True) if len(validation) else pd.DataFrame()


# ------------------------------------- the response to knee settings against expected directions
#: The table of expected response directions: ``gait/data/knee_response_directions.csv`` (read by
#: The impedance components a knee corner sets, with the symbols the report writes.
CORNER_SYMBOLS = {"stiffness": "K", "damping": "B", "equilibrium": "θe"}
#: A row's verdict: the 95% CI of the soft-to-stiff change lies on the side the row expects
#: (``agrees``), on the other side (``disagrees``), includes zero (``inconclusive``); ``no data``
#: with fewer than two paired subjects; ``not moved`` where the corners leave the parameter as
#: is; ``not recorded`` where the folder does not say how the corners set it.
AGREES, DISAGREES, INCONCLUSIVE, NO_DATA, NOT_MOVED, NOT_RECORDED = (
    "agrees",
    "disagrees",
    "inconclusive",
    "no data",
    "not moved",
    "not recorded",
)
RESPONSES_HEADING = "Response to knee settings against published directions"
#: The columns of the response table the report shows (all of them: tables/knee_responses.csv).
RESPONSES_SHOWN = [
    "phase",
    "parameter",
    "feature",
    "expected_direction",
    "expected_change",
    "delta",
    "ci_low",
    "ci_high",
    "n_subjects",
    "sign_agrees",
    "verdict",
    "attribution",
    "basis",
]
RESPONSES_NOTE = (
    "Each row's expected_direction is the sign of the feature's change as that one parameter "
    "increases. A phase's soft and stiff corners move its stiffness K, damping B and equilibrium "
    "θe together, so the measured change (stiff minus soft, paired over subjects on one seed) is "
    "their sum: it tests a row's direction only where every parameter the corners move acts the "
    "same way on that feature in this table (attributable), and even then it does not separate "
    "them. Where they act against each other (or one has no stated direction) the sign comparison "
    "is shown but says nothing about that parameter alone: it tells only which side outweighs "
    "the other at these corners. basis 'published': the direction was read in the cited text; "
    "'mechanics': physical reasoning, not a published finding."
)


def shipped_response_directions_path() -> Path | None:
    """Where ``gait/data/knee_response_directions.csv`` lies, found without importing ``gait``
    (``importlib.util.find_spec`` of a top-level package does not run it); ``None`` if absent."""
    spec = importlib.util.find_spec("gait")
    if spec is None or not spec.submodule_search_locations:
        return None
    for folder in spec.submodule_search_locations:
        path = Path(folder) / "data" / RESPONSE_DIRECTIONS_FILE
        if path.is_file():
            return path
    return None


def read_response_directions(path: Path) -> pd.DataFrame:
    """A ``knee_response_directions.csv``, ``expected_direction`` as integers.

    Raises:
        ValueError: other columns, or a direction that is not +1 or -1.
    """
    table = pd.read_csv(path, dtype=str, keep_default_na=False)
    if tuple(table.columns) != RESPONSE_COLUMNS:
        raise ValueError(
            f"{path.name} has the columns {list(table.columns)}; expected {list(RESPONSE_COLUMNS)}"
        )
    table["expected_direction"] = table["expected_direction"].astype(int)
    if not table["expected_direction"].isin([-1, 1]).all():
        raise ValueError(f"{path.name}: every expected_direction must be +1 or -1")
    return table


def response_directions(study: Study) -> tuple[pd.DataFrame, str]:
    """The expected directions the report compares with, and which copy it read.

    Returns:
        ``(table, origin)``: the study folder's ``knee_response_directions.csv`` where it keeps
        one, else the shipped ``gait/data`` table; an empty table where neither is found.
    """
    kept = study.path / RESPONSE_DIRECTIONS_FILE
    if kept.is_file():
        return read_response_directions(kept), f"the study folder's {RESPONSE_DIRECTIONS_FILE}"
    shipped = shipped_response_directions_path()
    if shipped is not None:
        return read_response_directions(shipped), (
            f"gait/data/{RESPONSE_DIRECTIONS_FILE} as shipped with this code (the study folder "
            "keeps no copy)"
        )
    return pd.DataFrame(columns=list(RESPONSE_COLUMNS)), "no table found"


def _sign(value: float) -> int:
    return 0 if value == 0 else (1 if value > 0 else -1)


def _corner_key(run: Mapping[str, object]) -> tuple[float, float]:
    """Softer first: by stiffness factor, then damping factor."""
    return float(run["stiffness_factor"]), float(run.get("damping_factor") or 1.0)


def knee_corners(manifest: Mapping[str, object], sessions: pd.DataFrame) -> dict[str, dict]:
    """Per phase walked, its soft and stiff corner and how each impedance component moves.

    The corners are the phase's fixed knee settings of the lowest and the highest stiffness
    factor (then damping factor) among those the study walked. The protocol's ``knee_settings``
    (kept in the manifest) say what each sets; a folder without them gives the stiffness factor
    alone (``sessions.csv``'s ``factor``), the other components unknown.

    Returns:
        ``{phase: {"soft": condition, "stiff": condition, "moves": {component: +1, -1, 0 or
        None (unknown)}, "text": "K x0.5 -> x2.306, ..."}}``, phases in the order walked.
    """
    walked = sessions[sessions["group"] == "knee_setting"]
    conditions = list(dict.fromkeys(walked["condition"]))
    protocol = manifest.get("protocol", {})
    settings = protocol.get("settings", {}) if isinstance(protocol, Mapping) else {}
    block = settings.get("protocol", {}) if isinstance(settings, Mapping) else {}
    entries = (block.get("knee_settings") or []) if isinstance(block, Mapping) else []
    by_phase: dict[str, list[dict]] = {}
    for entry in entries:
        condition = f"knee {entry['label']}"
        if condition in conditions:
            by_phase.setdefault(str(entry["phase"]), []).append({**entry, "condition": condition})
    if not by_phase:  # no knee_settings in the manifest: the sessions' stiffness factors only
        for run in walked.drop_duplicates("condition").itertuples(index=False):
            phase = str(run.parameter).removeprefix("knee_")
            by_phase.setdefault(phase, []).append(
                {"condition": run.condition, "stiffness_factor": float(run.factor)}
            )
    corners: dict[str, dict] = {}
    for phase, runs in by_phase.items():
        if len(runs) < 2:
            continue
        soft, stiff = min(runs, key=_corner_key), max(runs, key=_corner_key)
        moves: dict[str, int | None] = {}
        parts = []
        factors = (("stiffness", "stiffness_factor"), ("damping", "damping_factor"))
        for component, field_name in factors:
            if field_name not in soft or field_name not in stiff:
                moves[component] = None
                parts.append(f"{CORNER_SYMBOLS[component]} not recorded")
                continue
            low, high = float(soft[field_name]), float(stiff[field_name])
            moves[component] = _sign(high - low)
            parts.append(f"{CORNER_SYMBOLS[component]} x{low:g} -> x{high:g}")
        if "equilibrium_deg" not in soft or "equilibrium_deg" not in stiff:
            moves["equilibrium"] = None
            parts.append("θe not recorded")
        else:
            low_eq, high_eq = soft["equilibrium_deg"], stiff["equilibrium_deg"]
            if low_eq is None and high_eq is None:
                moves["equilibrium"] = 0
                parts.append("θe naive")
            elif low_eq is None or high_eq is None:
                moves["equilibrium"] = None  # one corner keeps the naive θe, not in the folder
                parts.append(
                    f"θe {low_eq if low_eq is not None else 'naive'} -> "
                    f"{high_eq if high_eq is not None else 'naive'} deg"
                )
            else:
                moves["equilibrium"] = _sign(float(high_eq) - float(low_eq))
                parts.append(f"θe {float(low_eq):g} -> {float(high_eq):g} deg")
        corners[phase] = {
            "soft": soft["condition"],
            "stiff": stiff["condition"],
            "moves": moves,
            "text": ", ".join(parts),
        }
    return corners


def corner_changes(
    features: pd.DataFrame,
    sessions: pd.DataFrame,
    corners: Mapping[str, Mapping[str, object]],
    columns: Columns,
) -> pd.DataFrame:
    """Each phase's change of every measure from its soft to its stiff corner, paired.

    Each subject's stiff-corner value minus its soft-corner value (the same seed, so the same as
    the difference of the two paired changes against the nominal walk the knee-settings table
    gives); the mean over subjects with its t 95% CI.

    Returns:
        One row per phase and measure: ``phase, soft, stiff, measure, delta, ci_low, ci_high,
        n_subjects``; empty without corners.
    """
    if not corners:
        return pd.DataFrame()
    measures = _measures(features, sessions, columns)
    names = list(columns)
    records = []
    for phase, corner in corners.items():
        soft = measures[measures["condition"] == corner["soft"]].set_index("subject_id")
        stiff = measures[measures["condition"] == corner["stiff"]].set_index("subject_id")
        key = {"phase": phase, "soft": corner["soft"], "stiff": corner["stiff"]}
        records += [{**key, **row} for row in paired_changes(soft, stiff, names)]
    return pd.DataFrame(records)


def response_verdict(delta: float, ci_low: float, ci_high: float, n: int, expected: int) -> str:
    """``agrees``, ``disagrees`` or ``inconclusive`` (the CI includes 0), ``no data`` (n < 2)."""
    if n < 2 or not all(math.isfinite(v) for v in (delta, ci_low, ci_high)):
        return NO_DATA
    if ci_low > 0.0 or ci_high < 0.0:
        return AGREES if _sign(delta) == expected else DISAGREES
    return INCONCLUSIVE


def _attribution(
    directions: pd.DataFrame, phase: str, feature: str, moves: Mapping[str, int | None]
) -> tuple[bool, str]:
    """Whether a phase's corner change on ``feature`` can be read against its rows, and why."""
    rows = directions[(directions["phase"] == phase) & (directions["feature"] == feature)]
    stated = dict(zip(rows["parameter"], rows["expected_direction"], strict=True))
    unknown = [c for c, move in moves.items() if move is None]
    if unknown:
        names = ", ".join(CORNER_SYMBOLS[c] for c in unknown)
        return False, f"no: how the corners move {names} is not recorded"
    moved = {c: move for c, move in moves.items() if move}
    missing = [c for c in moved if c not in stated]
    if missing:
        return False, (
            "no: the corners also move "
            + ", ".join(CORNER_SYMBOLS[c] for c in missing)
            + ", with no stated direction on this feature"
        )
    signs = {c: move * int(stated[c]) for c, move in moved.items()}
    text = ", ".join(f"{CORNER_SYMBOLS[c]} {s:+d}" for c, s in signs.items())
    if len(set(signs.values())) == 1:
        return True, f"yes: {text} (all one way; the change is their sum, not separated)"
    return False, f"no: {text} act against each other"


def response_table(
    directions: pd.DataFrame,
    changes: pd.DataFrame,
    corners: Mapping[str, Mapping[str, object]],
) -> pd.DataFrame:
    """Each expected direction against the walker's soft-to-stiff change of its phase.

    Args:
        directions: ``knee_response_directions.csv`` (:func:`read_response_directions`).
        changes: :func:`corner_changes`.
        corners: :func:`knee_corners`.

    Returns:
        One row per direction whose phase the study walked at two corners: ``phase,
        parameter, feature, expected_direction`` (of an increase), ``corners`` (what the
        corners move), ``expected_change`` (the sign the row predicts for stiff minus soft:
        its direction times the way the corners move the parameter; 0 where they do not),
        ``delta, ci_low, ci_high, n_subjects`` (the measured stiff-minus-soft change),
        ``sign_agrees`` (``yes``/``no``; empty without a change to compare), ``verdict``
        (:func:`response_verdict`, ``not moved`` or ``not recorded``), ``attributable`` and
        ``attribution`` (whether every parameter the corners move acts the same way on the
        feature), ``size_note, basis, source``.
    """
    records = []
    for row in directions.itertuples(index=False):
        corner = corners.get(row.phase)
        if corner is None:
            continue
        moves = corner["moves"]
        move = moves.get(row.parameter)
        found = (
            changes[(changes["phase"] == row.phase) & (changes["measure"] == row.feature)]
            if len(changes)
            else changes
        )
        if len(found):
            change = found.iloc[0]
            delta, low, high, n = (
                float(change["delta"]),
                float(change["ci_low"]),
                float(change["ci_high"]),
                int(change["n_subjects"]),
            )
        else:
            delta = low = high = math.nan
            n = 0
        attributable, attribution = _attribution(directions, row.phase, row.feature, moves)
        if move is None:
            expected, verdict, agrees = 0, NOT_RECORDED, ""
        elif move == 0:
            expected, verdict, agrees = 0, NOT_MOVED, ""
        else:
            expected = int(move) * int(row.expected_direction)
            verdict = response_verdict(delta, low, high, n, expected)
            agrees = "" if verdict == NO_DATA else ("yes" if _sign(delta) == expected else "no")
        records.append(
            {
                "phase": row.phase,
                "parameter": row.parameter,
                "feature": row.feature,
                "expected_direction": int(row.expected_direction),
                "corners": corner["text"],
                "expected_change": expected,
                "delta": delta,
                "ci_low": low,
                "ci_high": high,
                "n_subjects": n,
                "sign_agrees": agrees,
                "verdict": verdict,
                "attributable": attributable and move not in (None, 0),
                "attribution": attribution,
                "size_note": row.size_note,
                "basis": row.basis,
                "source": row.source,
            }
        )
    return pd.DataFrame(records)


def response_summary(responses: pd.DataFrame) -> str:
    """The credibility summary's line on the responses (the evidence, not a verdict)."""
    bases = responses["basis"].value_counts()
    attributable = responses[responses["attributable"]]
    pairs = attributable.drop_duplicates(["phase", "feature"])
    line = (
        f"Response to knee settings: {len(responses)} expected directions "
        f"({int(bases.get(PUBLISHED, 0))} published, {int(bases.get('mechanics', 0))} from "
        f"mechanics), {len(attributable)} of them attributable (every parameter the corners move "
        "acts the same way on the feature)"
    )
    if len(pairs):
        line += ": " + "; ".join(
            f"{r.phase} soft -> stiff {r.feature} {r.delta:+.3g} (95% CI {r.ci_low:.3g} to "
            f"{r.ci_high:.3g}), {r.verdict} with the expected {r.expected_change:+d}"
            for r in pairs.itertuples(index=False)
        )
    return line + "; the rest are confounded by the corners moving K, B and θe together"


def response_blocks(responses: pd.DataFrame, origin: str) -> list[object]:
    """The note and sources under the response table."""
    published = responses[responses["basis"] == PUBLISHED]
    lines = [
        RESPONSES_NOTE,
        f"Directions read from {origin}; "
        + (
            f"{len(published)} of {len(responses)} rows rest on a published text, "
            if len(published)
            else f"none of the {len(responses)} rows rests on a published text (every one is "
            "mechanics), "
        )
        + "so agreement here shows the walker responds as its mechanics says, not as people "
        "have been measured to.",
    ]
    if len(published):
        lines.append(
            "Published sources: "
            + "; ".join(
                f"{r.phase} {r.parameter} -> {r.feature}: {r.source}"
                for r in published.itertuples(index=False)
            )
        )
    return [Paragraph(text) for text in lines]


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
                method=f"median over subjects; {row.result} under {row.rule} ({row.kind})",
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
    plan, acceptance = credibility_plan(study.manifest)
    # Each feature with the statistic its reference rows take (the scuff flag: a mean).
    columns = dict(zip(references["feature"], references["per_subject"], strict=True))
    validation = validation_table(features, references, acceptance)
    verification = verification_table(features, study.test_sessions, columns)
    sensitivity = sensitivity_table(features, study.test_sessions, columns)
    knees = sensitivity_table(features, study.test_sessions, columns, group="knee_setting")
    corners, changes, responses, origin = _responses(study, features, columns)
    writer.add(*plan_blocks(plan, validation))
    writer.add(Heading("Verdict per reference row"))
    verdicts = verdict_table(validation)
    if len(verdicts):
        passed = int((verdicts["result"] == "pass").sum())
        writer.table(
            verdicts,
            "verdicts",
            f"Each reference row under the acceptance rule set before the run: {passed} of "
            f"{len(verdicts)} pass; kind 'assumption' marks the project's bands and targets, "
            "not published ranges",
        )
    else:
        writer.add(Paragraph("No reference ranges in this study folder."))
    writer.add(
        Heading("Credibility summary"),
        Bullets(
            tuple(credibility_summary(validation, verification, sensitivity, knees, responses))
        ),
    )
    writer.add(Heading("Validation"))
    writer.table(
        validation,
        "validation",
        "Validation: the cohort's nominal walk (per-subject medians; the scuff flag: means) "
        "against each reference range: the verdict under the row's pre-set rule, the cohort "
        "median, P5-P95 and the fraction of subjects inside",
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
            validation_figures.plot_grf_curves(nominal_curves, references),
            "validation_grf",
            "Mean vertical GRF of each foot (20 ms moving average; mean ± SD across subjects), "
            "each on its own cycle; grey: the reference range of its loading and push-off peaks "
            "(reference_ranges.csv), drawn over stance (0-60 % of the cycle).",
        )
    writer.add(Heading("Verification"))
    if len(verification):
        writer.table(
            verification,
            "verification",
            "Verification: each measure at each physics timestep (cohort mean over the "
            "subjects walked at all of them); where the three finest timesteps are refined by "
            "one ratio and the change is monotone, the observed order and the GCI error band "
            f"on the finest timestep (Roache, safety factor {GCI_SAFETY_FACTOR:g})",
        )
        wavering = verification[verification["convergence"] == NOT_MONOTONE]
        if len(wavering):
            writer.add(
                Paragraph(
                    f"{', '.join(wavering['measure'])}: {NOT_MONOTONE_FLAG}. Their change with "
                    "the timestep is stated by nominal_minus_finest and difference_sd alone."
                )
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
        if len(responses):
            writer.add(Heading(RESPONSES_HEADING))
            writer.table(changes, "knee_corner_changes", show=False)
            writer.table(responses, "knee_responses", show=False)
            writer.add(
                Paragraph(
                    "The corners, soft -> stiff: "
                    + "; ".join(f"{phase} {c['text']}" for phase, c in corners.items())
                    + "."
                )
            )
            shown = responses[RESPONSES_SHOWN].reset_index(drop=True)
            for name in ("expected_direction", "expected_change"):
                shown[name] = [f"{int(v):+d}" if v else "0" for v in shown[name]]
            writer.table(
                shown,
                "knee_responses_headline",
                "Each expected direction (of an increase of one parameter) against the change "
                "of its feature from the phase's soft to its stiff corner (stiff minus soft, "
                "paired over subjects, mean and t 95% CI); expected_change: the sign the row "
                "predicts for that change; every row with its source: tables/knee_responses.csv",
            )
            writer.add(*response_blocks(responses, origin))
    results = [
        AnalysisResult(
            "Walker validation",
            _estimates(validation, sensitivity, knees),
            tables={"validation": validation},
        )
    ]
    # The estimates as every kind's report tabulates them (the section shows its own tables).
    writer.table(estimates_frame(results), "analyses", show=False)
    return results


def _responses(
    study: Study, features: pd.DataFrame, columns: Mapping[str, str]
) -> tuple[dict[str, dict], pd.DataFrame, pd.DataFrame, str]:
    """The knee corners, their soft-to-stiff changes and the expected directions against them.

    Returns:
        ``(corners, changes, responses, origin)`` (:func:`knee_corners`, :func:`corner_changes`,
        :func:`response_table`, and which directions table was read); empty tables without
        fixed knee settings or without a directions table.
    """
    sessions = study.test_sessions
    corners = knee_corners(study.manifest, sessions)
    directions, origin = response_directions(study)
    if not corners or directions.empty:
        return corners, pd.DataFrame(), pd.DataFrame(), origin
    # Each feature with the statistic its reference rows take (the scuff flag: a mean).
    wanted = dict(columns)
    for feature in directions["feature"]:
        wanted.setdefault(feature, "mean" if feature == "scuff" else "median")
    wanted = {name: statistic for name, statistic in wanted.items() if name in features.columns}
    changes = corner_changes(features, sessions, corners, wanted)
    return corners, changes, response_table(directions, changes, corners), origin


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
        "The protocol's credibility plan (context of use, question of interest, model "
        "influence, decision consequence, model risk; ASME V&V 40) and each reference row's "
        "acceptance rule were set before the run and are read from the manifest. Validation: "
        "for every row of the study's reference_ranges.csv, each subject's median (the scuff "
        "flag: mean) of the feature over the nominal walk's strides that neither fell nor "
        "stalled; the row passes or fails under its pre-set rule (median_inside: the cohort "
        "median lies in the range; fraction_inside >= t: at least that fraction of subjects "
        "lie in it; p5_p95_inside: the cohort's P5 and P95 both do); the cohort's median, "
        "P5-P95 and the fraction of subjects inside are shown. Rows of kind 'assumption' are "
        "the project's bands and targets, not published ranges. Verification: each measure's "
        "cohort mean at each physics timestep, over the subjects walked at all of them; with "
        "three timesteps refined by one ratio r and a monotone change, the observed order p = "
        "ln(|f1 - f2| / |f2 - f3|) / ln(r) and the grid convergence index on the finest, GCI = "
        "1.25 |f2 - f3| / (r^p - 1) (Roache 1998); a measure that does not change monotonically "
        "gets neither and is flagged. Sensitivity: for each perturbed condition, the mean over "
        "subjects of its difference from the same subject's nominal walk (same seed) in the "
        "naive knee RMSE, the falls per stride and every feature, with a t 95% CI. Response "
        "to knee settings: for each phase walked at two fixed knee settings, each subject's "
        "stiff-corner value minus its soft-corner value of every feature, mean and t 95% CI, "
        "set against each row of knee_response_directions.csv for that phase (the sign an "
        "increase of one parameter should give, published or from mechanics): agrees or "
        "disagrees where the CI excludes 0, else inconclusive; attributable only where every "
        "parameter the corners move has a row of the same sign on the feature."
    ),
    section=section,
    uses_tuner=False,
    # Its 20-odd conditions would crowd one trajectory figure; it draws the cohort's curves.
    condition_figures=False,
)
