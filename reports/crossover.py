"""Analyses of a blinded crossover: mixed model (primary), paired t, Wilcoxon, d_z, power.

Every function takes the sessions that contribute an outcome (see
:func:`reports.populations.outcome_sessions`) with an ``arm`` column naming each session's arm
(``A``/``B`` while blinded, ``naive``/``rl`` once unblinded), and the two arms as
``reference`` and ``treatment``: every estimate is ``treatment - reference`` in degrees of
knee RMSE.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pandas as pd
import scipy.stats
from statsmodels.stats.power import TTestPower
from statsmodels.tools.sm_exceptions import ConvergenceWarning

from reports import figures
from reports.blinding import ARMS, CODES, interpretations
from reports.mixed import fit_subject_mixedlm
from reports.populations import OUTCOME, subject_means
from reports.render import Bullets, Heading, Paragraph
from reports.results import (
    AnalysisResult,
    Estimate,
    not_estimable,
    p_text,
)
from reports.study import Study
from reports.writer import MISSING_OUTCOMES, ReportKind, ReportWriter, with_arm

PROTOCOL = "blinded_crossover"
#: Bootstrap resamples for the CI of d_z.
N_BOOTSTRAP = 9999
#: The power a follow-up study is sized for, and its two-sided alpha.
TARGET_POWER = 0.8
ALPHA = 0.05
#: Fewest subjects observed under both arms that the paired analyses need.
MIN_PAIRED = 2
#: Below this many subjects the report flags the bootstrap CI of d_z as unreliable.
SMALL_N = 10
#: The MCID of a study folder whose manifest names none (``outcome.mcid_deg``'s default), deg.
DEFAULT_MCID_DEG = 2.0


def arm_effect_mixedlm(
    rows: pd.DataFrame, *, reference: str, treatment: str, outcome: str = OUTCOME
) -> AnalysisResult:
    """Primary analysis: ``outcome ~ C(arm) + C(period) + C(sequence)``, subject random effects.

    The random effects are an intercept and an arm slope per subject where some subject has
    two or more sessions of an arm (the effect of a tuner differs between people, and a model
    without the slope reads that spread as residual noise: its Wald test then rejects a true
    null far more often than 5%: 13% of 300 simulated studies of 12 subjects, against 7% with
    the slope, in ``tests/reports/test_crossover.py``); with one session per arm the slope
    cannot be told from the residual and the model has a random intercept only. Where the
    model with the slope does not converge, the random-intercept model is used instead and a
    note says so (pre-specified fallback).

    Args:
        rows: outcome sessions with ``subject_id, arm, period, sequence`` and ``outcome``.
        reference: the arm the effect is measured from.
        treatment: the other arm.
        outcome: the outcome column (degrees).

    Returns:
        ``arm_effect_mixedlm``: the arm effect with its Wald 95% CI and p-value (REML fit of
        statsmodels ``MixedLM``), and the fitted fixed effects as table ``mixedlm_params``.
    """
    arm = f"C(arm, Treatment(reference={reference!r}))"
    terms = [arm]
    terms += [f"C({name})" for name in ("period", "sequence") if rows[name].nunique() > 1]
    formula = f"{outcome} ~ " + " + ".join(terms)
    data = rows[["subject_id", "arm", "period", "sequence", outcome]].reset_index(drop=True)
    data = data.assign(treated=(data["arm"] == treatment).astype(float))
    replicated = bool(len(data)) and int(data.groupby(["subject_id", "arm"]).size().max()) >= 2
    template = Estimate(
        name="arm_effect_mixedlm",
        protocol=PROTOCOL,
        estimand=(
            "difference in mean knee RMSE between arms (deg), adjusted for period and sequence"
        ),
        contrast=f"{treatment} - {reference}",
        estimate=float("nan"),
        method="",
        n=int(data["subject_id"].nunique()),
    )
    result = fit_subject_mixedlm(
        formula, data, slope="treated" if replicated else None, label="arm"
    )
    method = (
        f"linear mixed model {formula}, {result.effects}, REML (statsmodels MixedLM); Wald 95% CI"
    )
    template = dataclasses.replace(template, method=method)
    if result.fit is None:
        reason = f"the model cannot be fitted on {template.n} subjects: {result.error}"
        return AnalysisResult(
            "Primary analysis: linear mixed model", (not_estimable(template, reason),)
        )
    fit, notes = result.fit, list(result.notes)
    term = f"{arm}[T.{treatment}]"
    low, high = fit.conf_int(alpha=ALPHA).loc[term]
    params = pd.DataFrame(
        {
            "estimate": fit.fe_params,
            "std_error": fit.bse_fe,
            "p_value": fit.pvalues[fit.fe_params.index],
        }
    )
    params.index.name = "term"
    estimate = dataclasses.replace(
        template,
        estimate=float(fit.fe_params[term]),
        ci_low=float(low),
        ci_high=float(high),
        p_value=float(fit.pvalues[term]),
    )
    return AnalysisResult(
        "Primary analysis: linear mixed model",
        (estimate,),
        tables={"mixedlm_params": params.reset_index()},
        notes=tuple(dict.fromkeys(notes)),
    )


def paired_differences(
    rows: pd.DataFrame, *, reference: str, treatment: str, outcome: str = OUTCOME
) -> pd.DataFrame:
    """Return each complete subject's mean outcome per arm and their difference.

    Returns:
        One row per subject with both arms: ``subject_id, sequence, <reference>,
        <treatment>, difference`` (``treatment - reference``, degrees).
    """
    means = subject_means(rows, "arm", (reference, treatment), outcome=outcome)
    sequence = rows.groupby("subject_id")["sequence"].first()
    table = means.assign(difference=means[treatment] - means[reference])
    table.insert(0, "sequence", sequence.reindex(table.index).to_numpy())
    table.columns.name = None
    return table.reset_index()


def paired_t(differences: pd.DataFrame, *, contrast: str) -> AnalysisResult:
    """Sensitivity: one-sample t-test of per-subject mean differences against 0.

    Args:
        differences: :func:`paired_differences` output.
        contrast: ``"treatment - reference"`` as printed.
    """
    d = differences["difference"].to_numpy(dtype=float)
    template = Estimate(
        name="paired_t",
        protocol=PROTOCOL,
        estimand="mean of per-subject differences in mean knee RMSE between arms (deg)",
        contrast=contrast,
        estimate=math.nan,
        method="one-sample t-test of per-subject mean differences against 0 (scipy ttest_1samp)",
        n=len(d),
    )
    if len(d) < MIN_PAIRED:
        return AnalysisResult(
            "Sensitivity: paired t-test", (not_estimable(template, _too_few(len(d))),)
        )
    test = scipy.stats.ttest_1samp(d, 0.0)
    ci = test.confidence_interval(confidence_level=1 - ALPHA)
    estimate = dataclasses.replace(
        template,
        estimate=float(np.mean(d)),
        ci_low=float(ci.low),
        ci_high=float(ci.high),
        p_value=float(test.pvalue),
    )
    return AnalysisResult("Sensitivity: paired t-test", (estimate,))


def wilcoxon(differences: pd.DataFrame, *, contrast: str) -> AnalysisResult:
    """Sensitivity: Wilcoxon signed-rank test; Hodges–Lehmann shift with its exact-test CI.

    The CI is the set of shifts the two-sided signed-rank test does not reject at
    :data:`ALPHA` (test inversion, Bauer 1972): its ends are Walsh averages, found by bisection
    over the intervals between them with ``scipy.stats.wilcoxon`` evaluated inside each. With
    too few subjects for any shift to be rejected (n <= 5), the CI is unbounded.

    Args:
        differences: :func:`paired_differences` output.
        contrast: ``"treatment - reference"`` as printed.
    """
    d = differences["difference"].to_numpy(dtype=float)
    template = Estimate(
        name="wilcoxon",
        protocol=PROTOCOL,
        estimand="Hodges–Lehmann shift of per-subject differences in knee RMSE (deg)",
        contrast=contrast,
        estimate=math.nan,
        method=(
            "Wilcoxon signed-rank test (scipy wilcoxon); Hodges–Lehmann estimate with the 95% "
            "CI that inverts the same test"
        ),
        n=len(d),
    )
    title = "Sensitivity: Wilcoxon signed-rank test"
    if len(d) < MIN_PAIRED:
        return AnalysisResult(title, (not_estimable(template, _too_few(len(d))),))
    low, high = hodges_lehmann_interval(d)
    estimate = dataclasses.replace(
        template,
        estimate=float(hodges_lehmann(d)),
        ci_low=low,
        ci_high=high,
        p_value=float(scipy.stats.wilcoxon(d).pvalue),
    )
    return AnalysisResult(title, (estimate,))


def hodges_lehmann_interval(differences: np.ndarray) -> tuple[float, float]:
    """Return the shifts not rejected by the two-sided signed-rank test at :data:`ALPHA`.

    Between consecutive Walsh averages the signed-rank statistic of ``d - shift`` is constant
    and has neither zeros nor ties, and its p-value rises towards the Hodges–Lehmann estimate
    and falls beyond it, so each end of the interval is found by bisection.

    Args:
        differences: paired differences, ``(n,)``.

    Returns:
        ``(low, high)``; ``-inf``/``inf`` where no shift on that side is rejected.
    """
    d = np.asarray(differences, dtype=float)
    i, j = np.triu_indices(len(d))
    walsh = np.unique((d[i] + d[j]) / 2.0)
    # Test points: one inside each open interval between Walsh averages and one beyond each end.
    spread = max(float(np.ptp(walsh)), 1.0)
    points = np.concatenate(
        [[walsh[0] - spread], (walsh[:-1] + walsh[1:]) / 2.0, [walsh[-1] + spread]]
    )

    def accepted(k: int) -> bool:
        return bool(scipy.stats.wilcoxon(d - points[k]).pvalue >= ALPHA)

    centre = int(np.searchsorted(points, float(hodges_lehmann(d))))
    centre = min(max(centre, 0), len(points) - 1)
    if not accepted(centre):
        centre = next((k for k in range(len(points)) if accepted(k)), centre)
    # Lowest accepted point at or below the centre; interval k spans walsh[k-1]..walsh[k].
    lo, hi = 0, centre
    while lo < hi:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if accepted(mid) else (mid + 1, hi)
    low = -math.inf if lo == 0 else float(walsh[lo - 1])
    lo, hi = centre, len(points) - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        lo, hi = (mid, hi) if accepted(mid) else (lo, mid - 1)
    high = math.inf if lo == len(points) - 1 else float(walsh[lo])
    return low, high


def hodges_lehmann(differences: np.ndarray, axis: int = -1) -> np.ndarray:
    """Return the median of the Walsh averages ``(d_i + d_j) / 2``, ``i <= j``, along ``axis``.

    Args:
        differences: paired differences, ``(..., n)`` along ``axis``.
        axis: the axis holding the differences (for vectorised bootstrap resamples).
    """
    d = np.moveaxis(np.asarray(differences, dtype=float), axis, -1)
    i, j = np.triu_indices(d.shape[-1])
    return np.median((d[..., i] + d[..., j]) / 2.0, axis=-1)


def effect_size_dz(
    differences: pd.DataFrame,
    *,
    contrast: str,
    seed: int,
    mcid_deg: float = DEFAULT_MCID_DEG,
) -> AnalysisResult:
    """Effect size d_z (mean / SD of per-subject differences) with a BCa bootstrap CI, and power.

    Power (statsmodels ``TTestPower``, paired t-test, two-sided alpha :data:`ALPHA`):

    * pre-specified: the power at the protocol's MCID (``mcid_deg / SD`` of the per-subject
      differences) for the study's subjects, and the subjects needed for
      :data:`TARGET_POWER` at the MCID;
    * post hoc: the subjects a follow-up study needs for :data:`TARGET_POWER` at the
      observed |d_z| (labelled post hoc: it restates the observed effect).

    Args:
        differences: :func:`paired_differences` output.
        contrast: ``"treatment - reference"`` as printed.
        seed: seed of the bootstrap.
        mcid_deg: the minimal clinically important difference, deg.
    """
    d = differences["difference"].to_numpy(dtype=float)
    few = len(d) < MIN_PAIRED
    dz = ci_low = ci_high = math.nan
    if not few:
        dz = float(_dz(d))
        with np.errstate(divide="ignore", invalid="ignore"):  # resamples with SD 0
            ci = scipy.stats.bootstrap(
                (d,), _dz, n_resamples=N_BOOTSTRAP, method="BCa", rng=np.random.default_rng(seed)
            ).confidence_interval
        ci_low, ci_high = float(ci.low), float(ci.high)
    effect = Estimate(
        name="effect_size_dz",
        protocol=PROTOCOL,
        estimand="standardised mean of per-subject differences, d_z = mean / SD (unitless)",
        contrast=contrast,
        estimate=dz,
        ci_low=ci_low,
        ci_high=ci_high,
        method=f"d_z with BCa bootstrap 95% CI (scipy bootstrap, {N_BOOTSTRAP} resamples)",
        n=len(d),
    )
    notes = []
    if 0 < len(d) < SMALL_N and not few:
        notes.append(
            f"with {len(d)} subjects the bootstrap CI of d_z is unreliable (resamples repeat "
            "few values); read it as descriptive"
        )
    needed = subjects_for_power(dz)
    if not math.isfinite(needed) and not few:
        notes.append("d_z is too close to 0 for a finite sample size")
    power = Estimate(
        name="power_n_subjects",
        protocol=PROTOCOL,
        estimand=(
            f"post hoc: subjects needed for {TARGET_POWER:.0%} power at the observed |d_z| "
            f"(two-sided alpha {ALPHA})"
        ),
        contrast=contrast,
        estimate=needed,
        method=(
            "paired t-test power (statsmodels TTestPower.solve_power), rounded up; at least 2 "
            "(a paired t-test needs two subjects)"
        ),
        n=len(d),
    )
    if few:
        effect = not_estimable(effect, _too_few(len(d)))
        power = not_estimable(power, _too_few(len(d)))
    return AnalysisResult(
        "Effect size and power",
        (effect, *mcid_power(d, contrast=contrast, mcid_deg=mcid_deg), power),
        notes=tuple(notes),
    )


def mcid_power(d: np.ndarray, *, contrast: str, mcid_deg: float) -> tuple[Estimate, Estimate]:
    """The pre-specified power at the MCID, and the subjects needed for 80% power there.

    The standardised MCID is ``mcid_deg / SD(d)`` with ``d`` the per-subject differences
    (their observed SD, not their mean): the design's sensitivity, whatever the effect was.

    Returns:
        Estimates ``power_at_mcid`` (power with the study's ``len(d)`` subjects) and
        ``n_for_mcid`` (subjects for :data:`TARGET_POWER`, rounded up); NaN with a reason when
        fewer than 2 subjects or no spread leave the SD undefined.
    """
    sd = float(np.std(d, ddof=1)) if len(d) > 1 else math.nan
    method = (
        f"paired t-test power at MCID {mcid_deg:g} deg / SD of the per-subject differences, "
        "two-sided (noncentral t, scipy; subjects from statsmodels TTestPower.solve_power)"
    )
    at_mcid = Estimate(
        name="power_at_mcid",
        protocol=PROTOCOL,
        estimand=(
            f"power to detect the pre-specified MCID of {mcid_deg:g} deg with these "
            f"{len(d)} subjects (two-sided alpha {ALPHA})"
        ),
        contrast=contrast,
        estimate=math.nan,
        method=method,
        n=len(d),
    )
    needed = Estimate(
        name="n_for_mcid",
        protocol=PROTOCOL,
        estimand=(
            f"subjects needed for {TARGET_POWER:.0%} power at the pre-specified MCID of "
            f"{mcid_deg:g} deg (two-sided alpha {ALPHA})"
        ),
        contrast=contrast,
        estimate=math.nan,
        method=method + ", rounded up, at least 2",
        n=len(d),
    )
    if not (math.isfinite(sd) and sd > 0):
        reason = "the SD of the per-subject differences is undefined or 0"
        return not_estimable(at_mcid, reason), not_estimable(needed, reason)
    effect = mcid_deg / sd
    power = paired_t_power(effect, len(d))
    return (
        dataclasses.replace(at_mcid, estimate=power),
        dataclasses.replace(needed, estimate=subjects_for_power(effect)),
    )


#: Designs up to this many subjects are sized by counting (see :func:`subjects_for_power`).
SMALL_DESIGN_MAX = 50


def subjects_for_power(effect_size: float, *, power: float = TARGET_POWER) -> int | float:
    """Subjects a two-sided paired t-test needs for ``power`` at ``effect_size``, rounded up.

    At least 2, the smallest paired design. Up to :data:`SMALL_DESIGN_MAX` subjects the answer is
    counted with the noncentral-t power; beyond, statsmodels' ``TTestPower.solve_power`` (whose
    root finder returned NaN for large standardised effects, whose answer is 2-4 subjects).

    Returns:
        The whole number of subjects (an ``int``); NaN for an effect of 0 or not finite.
    """
    effect = abs(float(effect_size))
    if not (math.isfinite(effect) and effect > 0):
        return math.nan
    # Small designs by counting (power grows with n): statsmodels' root finder fails to
    # bracket the answer when it lies between 2 and a few subjects.
    for n_subjects in range(2, SMALL_DESIGN_MAX + 1):
        if paired_t_power(effect, n_subjects) >= power:
            return n_subjects
    try:
        with warnings.catch_warnings():
            # A root finder that fails warns and returns NaN; the NaN is reported with a note.
            warnings.simplefilter("ignore", ConvergenceWarning)
            n = float(
                TTestPower().solve_power(
                    effect_size=effect, alpha=ALPHA, power=power, alternative="two-sided"
                )
            )
    except (ValueError, RuntimeError, ZeroDivisionError):
        return math.nan
    return math.ceil(n) if math.isfinite(n) else math.nan


def paired_t_power(effect_size: float, n_subjects: int, *, alpha: float = ALPHA) -> float:
    """Power of a two-sided one-sample (paired) t-test, from the noncentral t.

    Args:
        effect_size: standardised mean difference ``mean(d) / SD(d)``.
        n_subjects: number of pairs (>= 2).
        alpha: two-sided significance level.

    Returns:
        The probability of rejecting ``mean(d) = 0``; the same as statsmodels'
        ``TTestPower().power`` where that is defined (it returns NaN within about 1e-13 of 1).
    """
    if n_subjects < 2 or not math.isfinite(effect_size):
        return math.nan
    df = n_subjects - 1
    critical = scipy.stats.t.ppf(1 - alpha / 2, df)
    shifted = scipy.stats.nct(df, effect_size * math.sqrt(n_subjects))
    # The far tail is below 1e-30 whenever its cdf underflows to NaN.
    far_tail = float(shifted.cdf(-critical))
    return float(shifted.sf(critical)) + (far_tail if math.isfinite(far_tail) else 0.0)


def _too_few(n_subjects: int) -> str:
    return (
        f"{n_subjects} subject(s) observed under both arms; the paired analyses need at least "
        f"{MIN_PAIRED}"
    )


def _dz(d: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean(d, axis=axis) / np.std(d, axis=axis, ddof=1)


def analyse(
    rows: pd.DataFrame,
    *,
    reference: str,
    treatment: str,
    seed: int,
    mcid_deg: float = DEFAULT_MCID_DEG,
) -> tuple[list[AnalysisResult], pd.DataFrame]:
    """Run every crossover analysis.

    Args:
        rows: outcome sessions with an ``arm`` column.
        reference: the arm effects are measured from (``A`` blinded, ``naive`` unblinded).
        treatment: the other arm.
        seed: seed of the bootstraps.
        mcid_deg: the protocol's minimal clinically important difference, deg.

    Returns:
        ``(results, differences)``: the results in report order and the per-subject table.
    """
    contrast = f"{treatment} - {reference}"
    differences = paired_differences(rows, reference=reference, treatment=treatment)
    results = [
        arm_effect_mixedlm(rows, reference=reference, treatment=treatment),
        paired_t(differences, contrast=contrast),
        wilcoxon(differences, contrast=contrast),
        effect_size_dz(differences, contrast=contrast, seed=seed, mcid_deg=mcid_deg),
    ]
    return results, differences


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
    """Add the crossover's results: by arm code while blinded, by arm once unblinded (``key``)."""
    reference, treatment = CODES if key is None else ARMS
    suffix = "" if key is None else "_unblinded"
    mcid = float((study.manifest.get("outcome") or {}).get("mcid_deg") or DEFAULT_MCID_DEG)
    results, differences = analyse(
        with_arm(rows, study, key=key),
        reference=reference,
        treatment=treatment,
        seed=seed,
        mcid_deg=mcid,
    )
    writer.add(Heading("Results", 2) if key is None else Heading("Unblinded results", 3))
    writer.results(results, f"Arm effect on knee RMSE ({treatment} - {reference})", suffix=suffix)
    writer.table(differences, f"per_subject_differences{suffix}", show=False)
    compared = [r.estimates[0] for r in results[:3]]
    writer.figure(
        figures.plot_estimates(compared),
        f"arm_effect{suffix}",
        f"Arm effect {treatment} - {reference} on knee RMSE (deg) by analysis, with 95% CIs.",
    )
    primary = results[0]["arm_effect_mixedlm"]
    if key is None and primary.reason:
        writer.add(
            Heading("Interpretation under each possible key", 3),
            Paragraph(f"The primary analysis is not estimable: {primary.reason}."),
        )
    elif key is None:
        writer.add(
            Heading("Interpretation under each possible key", 3),
            Paragraph(
                f"The primary estimate B - A = {primary.estimate:+.2f} deg "
                f"({p_text(primary.p_value)}) reads, depending on the sealed key:"
            ),
            Bullets(interpretations(primary)),
        )
    return results


REPORT = ReportKind(
    name=PROTOCOL,
    title="blinded crossover: RL versus naive knee control",
    plan=(
        "Primary: linear mixed model knee_rmse_deg ~ C(arm) + C(period) + C(sequence) with a "
        "random intercept and a random arm slope per subject where subjects have two or more "
        "sessions of an arm (a random intercept only with one session per arm, or where the "
        "model with the slope does not converge), REML; the arm effect B - A in degrees with "
        "its Wald 95% CI. Sensitivity: paired t-test and Wilcoxon signed-rank test "
        "(Hodges–Lehmann shift with the CI that inverts the test) on each subject's mean under "
        "B minus under A; effect size d_z with a BCa bootstrap 95% CI. Power, pre-specified: at"
        " the protocol's minimal clinically important difference (outcome.mcid_deg) over the "
        "observed SD of the per-subject differences, the power with the study's subjects and "
        "the subjects needed for 80%; post hoc (labelled so): the subjects for 80% power at the"
        " observed d_z. The result is stated under both possible keys before the key is opened."
        + MISSING_OUTCOMES
    ),
    section=section,
)
