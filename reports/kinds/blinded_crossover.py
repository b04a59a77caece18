"""Analyses of a blinded crossover: the per-subject t-test (primary), mixed model, paired t,
Wilcoxon, d_z, power.

Every function takes the sessions that contribute an outcome (see
:func:`reports.populations.outcome_sessions`) with an ``arm`` column naming each session's arm
(``A``/``B`` while blinded, ``naive``/``rl`` once unblinded), and the two arms as
``reference`` and ``treatment``: every estimate is ``treatment - reference`` in degrees of
knee RMSE.

The primary analysis (:func:`arm_effect`) works on one number per subject, the difference of
its mean outcome under the two arms. Those differences are independent across subjects
whatever the effect's spread between subjects, the subjects' levels and the within-subject
correlation, so a t-test on them has its nominal size at every number of subjects (exactly,
for normal differences). Where every period holds as many sessions of each arm (the shipped
designs without dropout) a period effect cancels in the plain mean of the differences, and the t
has ``n - 1`` degrees of freedom; otherwise the mean difference is taken within each sequence and
the sequences' means are averaged, so a period effect cancels even where dropout leaves the
sequences unequal (the classical analysis of a crossover: Jones & Kenward, *Design and Analysis
of Cross-Over Trials*, ch. 2), with ``n - S`` degrees of freedom (``n`` subjects, ``S``
sequences; :func:`primary_groups`). The mixed model, whose Wald z-test rejected a true null in
:data:`MIXEDLM_SIZE_AT_4` of simulated 4-subject studies at nominal 5%
(``tests/reports/size_simulation.py``), is a sensitivity analysis.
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

from kneestudy.infra.crossover import BALANCED_GROUP
from kneestudy.infra.crossover import primary_groups as crossover_groups
from kneestudy.reports.blinding import ARMS, CODES, interpretations
from kneestudy.reports.kinds.blinded_crossover_figures import plot_estimates
from kneestudy.reports.mixed import fit_subject_mixedlm, problem_note
from kneestudy.reports.populations import OUTCOME, subject_means
from kneestudy.reports.render import Bullets, Heading, Paragraph
from kneestudy.reports.results import (
    AnalysisResult,
    Estimate,
    not_estimable,
    one_sample_t,
    p_text,
)
from kneestudy.reports.study import Study
from kneestudy.reports.writer import MISSING_OUTCOMES, ReportKind, ReportWriter, with_arm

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
#: The rejection rate of the mixed model's Wald test under a true null in simulated 4-subject
#: ABBA/BAAB studies at nominal 5% (``tests/reports/size_simulation.py``), as the report says it.
MIXEDLM_SIZE_AT_4 = "14%"
#: Why the primary is the primary: the report's one sentence.
PRIMARY_REASON = (
    "The primary result is the t-test of the per-subject differences (arm_effect: paired where "
    "every period is balanced between the arms, sequence-adjusted otherwise), pre-specified "
    "because it keeps its nominal 5% size at any number of subjects "
    "whatever the effect's spread between subjects and the period effects; the mixed model is a"
    " sensitivity analysis, because its Wald z-test ignores the uncertainty of its variance "
    f"estimates and rejected a true null in {MIXEDLM_SIZE_AT_4} of simulated 4-subject studies."
)


@dataclasses.dataclass(frozen=True)
class SummaryT:
    """A t-test of per-subject summaries (arrays broadcast over leading replicate axes).

    Attributes:
        estimate: the estimate (deg).
        se: its standard error.
        df: the t's degrees of freedom (0: not estimable).
        p_value: two-sided p-value.
        ci_low, ci_high: the ``1 - alpha`` CI.
    """

    estimate: np.ndarray
    se: np.ndarray
    df: int
    p_value: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray


def sequence_adjusted_t(
    differences: np.ndarray, sequences: np.ndarray, *, alpha: float = ALPHA
) -> SummaryT:
    """The t-test of per-subject differences with each sequence weighted equally.

    The estimate is the mean over sequences of each sequence's mean difference; its variance
    is ``s^2 · sum(1 / n_s) / S^2`` with ``s^2`` the pooled within-sequence variance on
    ``n - S`` degrees of freedom. This is the ordinary least squares fit of
    ``difference ~ C(sequence, Sum)`` (the intercept), i.e. the classical two-stage analysis of
    a crossover; with one sequence it is the one-sample (paired) t-test.

    Args:
        differences: per-subject differences, ``(..., n)`` (leading axes: replicates).
        sequences: each subject's sequence, ``(n,)``.
        alpha: two-sided level of the CI.

    Returns:
        The test; NaN (and ``df`` 0) where there are no more subjects than sequences; where
        the differences have no spread within sequences, ``se`` is 0 and the p-value NaN.
    """
    d = np.asarray(differences, dtype=float)
    _, index = np.unique(np.asarray(sequences).astype(str), return_inverse=True)
    index = index.ravel()
    n_groups = int(index.max()) + 1 if len(index) else 0
    counts = np.bincount(index, minlength=n_groups).astype(float)
    df = d.shape[-1] - n_groups
    nan = np.full(d.shape[:-1], np.nan)
    if df < 1:
        return SummaryT(nan, nan, 0, nan, nan, nan)
    onehot = np.eye(n_groups)[index]  # (n, S)
    means = (d @ onehot) / counts  # (..., S)
    residual = d - means[..., index]
    variance = (residual**2).sum(axis=-1) / df
    se = np.sqrt(variance * (1.0 / counts).sum()) / n_groups
    estimate = means.mean(axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        statistic = np.where(se > 0, estimate / se, np.nan)
    p_value = 2.0 * scipy.stats.t.sf(np.abs(statistic), df)
    half = scipy.stats.t.ppf(1 - alpha / 2, df) * se
    return SummaryT(estimate, se, df, p_value, estimate - half, estimate + half)


def primary_groups(sequences: np.ndarray) -> np.ndarray:
    """The groups the primary's mean and SD are taken within, one label per subject
    (:func:`infra.crossover.primary_groups`: one group where the sequences balance every
    period, else the sequences)."""
    return np.asarray(crossover_groups(np.asarray(sequences).astype(str).tolist()), dtype=str)


def arm_effect(differences: pd.DataFrame, *, contrast: str) -> AnalysisResult:
    """Primary analysis: the sequence-adjusted t-test of per-subject differences.

    Each complete subject contributes ``d = mean under treatment - mean under reference``;
    :func:`sequence_adjusted_t` tests the mean of the sequences' mean ``d`` against 0 with a t
    on ``n - S`` degrees of freedom. Valid at any number of subjects: the ``d`` are independent
    between subjects, and a between-subject spread of the effect is part of their spread.

    Args:
        differences: :func:`paired_differences` output (with ``sequence``).
        contrast: ``"treatment - reference"`` as printed.

    Returns:
        ``arm_effect`` with its t 95% CI and p-value; not estimable with no more complete
        subjects than sequences, or no spread of the differences within sequences.
    """
    d = differences["difference"].to_numpy(dtype=float)
    sequences = primary_groups(differences["sequence"].astype(str).to_numpy())
    balanced = bool(len(sequences)) and sequences[0] == BALANCED_GROUP
    n_sequences = len(set(sequences))
    title = "Primary analysis: t-test of per-subject differences" + (
        " (period-balanced design)" if balanced else ", sequence-adjusted"
    )
    template = Estimate(
        name="arm_effect",
        protocol=PROTOCOL,
        estimand=(
            "difference in mean knee RMSE between arms (deg): the mean over sequences of the "
            "per-subject differences, so that a period effect cancels"
        ),
        contrast=contrast,
        estimate=math.nan,
        method=(
            (
                "t-test of per-subject mean differences (every period holds as many sessions "
                f"of each arm, so a period effect cancels in their mean; t with n - 1 = "
                f"{len(d) - 1} df); t 95% CI"
            )
            if balanced
            else (
                "t-test of per-subject mean differences with each sequence weighted equally "
                f"(OLS difference ~ C(sequence, Sum); t with n - {n_sequences} = "
                f"{len(d) - n_sequences} df from the pooled within-sequence SD); t 95% CI"
            )
        ),
        n=len(d),
    )
    test = sequence_adjusted_t(d, sequences)
    if test.df < 1:
        reason = (
            f"{len(d)} complete subject(s) in {n_sequences} sequence(s) leave no degree of "
            "freedom for the t-test (it needs more subjects than sequences)"
        )
        return AnalysisResult(title, (not_estimable(template, reason),))
    if not float(test.se) > 0:
        reason = "the per-subject differences have no spread within sequences"
        return AnalysisResult(title, (not_estimable(template, reason),))
    notes = []
    if n_sequences == 1 and not balanced:
        notes.append(
            "every complete subject followed one sequence: a period effect is not separated "
            "from the arm effect"
        )
    estimate = dataclasses.replace(
        template,
        estimate=float(test.estimate),
        ci_low=float(test.ci_low),
        ci_high=float(test.ci_high),
        p_value=float(test.p_value),
    )
    return AnalysisResult(title, (estimate,), notes=tuple(notes))


MIXEDLM_TITLE = "Sensitivity: linear mixed model (Wald z)"


def arm_effect_mixedlm(
    rows: pd.DataFrame, *, reference: str, treatment: str, outcome: str = OUTCOME
) -> AnalysisResult:
    """Sensitivity: ``outcome ~ C(arm) + C(period) + C(sequence)``, subject random effects.

    The random effects are an intercept and an arm slope per subject where some subject has
    two or more sessions of an arm (the effect of a tuner differs between people, and a model
    without the slope reads that spread as residual noise: its Wald test then rejects a true
    null far more often than 5%: 13% of 300 simulated studies of 12 subjects, against 7% with
    the slope, in ``tests/reports/test_crossover.py``); with one session per arm the slope
    cannot be told from the residual and the model has a random intercept only. Where the
    model with the slope does not converge, the random-intercept model is used instead and a
    note says so (pre-specified fallback). Its Wald z-test is anti-conservative with few
    subjects (:data:`MIXEDLM_SIZE_AT_4` at 4 subjects), so it never carries the primary result,
    and a fit on the boundary or with a Hessian that is not positive definite is flagged.

    Args:
        rows: outcome sessions with ``subject_id, arm, period, sequence`` and ``outcome``.
        reference: the arm the effect is measured from.
        treatment: the other arm.
        outcome: the outcome column (degrees).

    Returns:
        ``arm_effect_mixedlm``: the arm effect with its Wald z 95% CI and p-value (REML fit of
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
        f"linear mixed model {formula}, {result.effects}, REML (statsmodels MixedLM); Wald z "
        "95% CI and p (normal reference distribution)"
    )
    template = dataclasses.replace(template, method=method)
    if result.fit is None:
        reason = f"the model cannot be fitted on {template.n} subjects: {result.error}"
        return AnalysisResult(MIXEDLM_TITLE, (not_estimable(template, reason),))
    fit, notes = result.fit, list(result.notes)
    if result.problems:
        notes.insert(0, problem_note(result.problems))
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
        MIXEDLM_TITLE,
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
    estimate = one_sample_t(template, d, alpha=ALPHA)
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

    Power (two-sided alpha :data:`ALPHA`):

    * pre-specified: the primary's power at the protocol's MCID (``mcid_deg`` over the
      within-sequence SD of the per-subject differences) for the study's subjects, and the
      subjects needed for :data:`TARGET_POWER` at the MCID (:func:`mcid_power`);
    * post hoc: the subjects a follow-up study needs for :data:`TARGET_POWER` of a paired
      t-test at the observed |d_z| (statsmodels ``TTestPower``; labelled post hoc: it
      restates the observed effect).

    Args:
        differences: :func:`paired_differences` output.
        contrast: ``"treatment - reference"`` as printed.
        seed: seed of the bootstrap.
        mcid_deg: the minimal clinically important difference, deg.
    """
    d = differences["difference"].to_numpy(dtype=float)
    sequences = (
        primary_groups(differences["sequence"].astype(str).to_numpy())
        if "sequence" in differences
        else None
    )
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
        (effect, *mcid_power(d, contrast=contrast, mcid_deg=mcid_deg, sequences=sequences), power),
        notes=tuple(notes),
    )


def within_sequence_sd(d: np.ndarray, sequences: np.ndarray | None = None) -> float:
    """The pooled within-sequence SD of the per-subject differences (``n - S`` df).

    With ``sequences`` ``None`` (or one sequence), the plain SD (ddof 1). NaN without a degree
    of freedom.
    """
    d = np.asarray(d, dtype=float)
    labels = np.zeros(len(d), dtype=int) if sequences is None else np.asarray(sequences)
    _, index = np.unique(labels.astype(str), return_inverse=True)
    df = len(d) - (int(index.max()) + 1 if len(d) else 0)
    if df < 1:
        return math.nan
    means = np.bincount(index, weights=d) / np.bincount(index)
    return float(np.sqrt(((d - means[index]) ** 2).sum() / df))


def mcid_power(
    d: np.ndarray,
    *,
    contrast: str,
    mcid_deg: float,
    sequences: np.ndarray | None = None,
) -> tuple[Estimate, Estimate]:
    """The primary's pre-specified power at the MCID, and the subjects needed for 80% there.

    The standardised MCID is ``mcid_deg / SD`` with SD the pooled within-sequence SD of the
    per-subject differences ``d`` (:func:`within_sequence_sd`; their observed spread, not their
    mean): the design's sensitivity, whatever the effect was. The power is the noncentral-t
    power of the primary (:func:`sequence_t_power`) with the study's subjects per sequence; the
    subjects needed are allocated to the sequences in equal numbers (as near as may be).

    Args:
        d: the per-subject differences.
        contrast: ``"treatment - reference"`` as printed.
        mcid_deg: the minimal clinically important difference, deg.
        sequences: each subject's sequence (``None``: one sequence, the paired t-test).

    Returns:
        Estimates ``power_at_mcid`` (power with the study's ``len(d)`` subjects) and
        ``n_for_mcid`` (subjects for :data:`TARGET_POWER`, rounded up); NaN with a reason when
        too few subjects or no spread leave the SD undefined.
    """
    labels = np.zeros(len(d), dtype=int) if sequences is None else np.asarray(sequences)
    _, counts = np.unique(labels.astype(str), return_counts=True)
    n_sequences = max(len(counts), 1)
    sd = within_sequence_sd(d, labels)
    method = (
        f"power of the primary t-test (noncentral t, n - {n_sequences} df, scipy) at MCID "
        f"{mcid_deg:g} deg / the within-sequence SD of the per-subject differences, two-sided"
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
        method=method + f", in {n_sequences} equal sequence group(s); rounded up",
        n=len(d),
    )
    if not (math.isfinite(sd) and sd > 0):
        reason = "the within-sequence SD of the per-subject differences is undefined or 0"
        return not_estimable(at_mcid, reason), not_estimable(needed, reason)
    effect = mcid_deg / sd
    power = sequence_t_power(effect, counts.tolist())
    return (
        dataclasses.replace(at_mcid, estimate=power),
        dataclasses.replace(needed, estimate=subjects_for_power(effect, n_sequences=n_sequences)),
    )


def balanced_counts(n_subjects: int, n_sequences: int) -> list[int]:
    """``n_subjects`` allocated to ``n_sequences`` sequences in equal numbers, as near as may be."""
    base, extra = divmod(int(n_subjects), int(n_sequences))
    return [base + (k < extra) for k in range(int(n_sequences))]


def sequence_t_power(
    effect_size: float, counts: list[int] | tuple[int, ...], *, alpha: float = ALPHA
) -> float:
    """Power of the primary (:func:`sequence_adjusted_t`), two-sided, from the noncentral t.

    Args:
        effect_size: the mean difference over the within-sequence SD of the differences.
        counts: subjects per sequence (every one >= 1).
        alpha: two-sided significance level.

    Returns:
        The probability of rejecting a zero effect, with ``sum(counts) - len(counts)`` df and
        noncentrality ``effect_size · S / sqrt(sum(1 / n_s))``; with one sequence the paired
        t-test's power (:func:`paired_t_power`). NaN without a degree of freedom.
    """
    counts = [int(c) for c in counts]
    df = sum(counts) - len(counts)
    if df < 1 or min(counts, default=0) < 1 or not math.isfinite(effect_size):
        return math.nan
    noncentrality = effect_size * len(counts) / math.sqrt(sum(1.0 / c for c in counts))
    critical = scipy.stats.t.ppf(1 - alpha / 2, df)
    shifted = scipy.stats.nct(df, noncentrality)
    # The far tail is below 1e-30 whenever its cdf underflows to NaN.
    far_tail = float(shifted.cdf(-critical))
    return float(shifted.sf(critical)) + (far_tail if math.isfinite(far_tail) else 0.0)


#: Designs up to this many subjects are sized by counting (see :func:`subjects_for_power`).
SMALL_DESIGN_MAX = 50


def subjects_for_power(
    effect_size: float, *, power: float = TARGET_POWER, n_sequences: int = 1
) -> int | float:
    """Subjects a two-sided paired t-test needs for ``power`` at ``effect_size``, rounded up.

    At least 2, the smallest paired design. Up to :data:`SMALL_DESIGN_MAX` subjects the answer is
    counted with the noncentral-t power; beyond, statsmodels' ``TTestPower.solve_power`` (whose
    root finder returned NaN for large standardised effects, whose answer is 2-4 subjects).
    With ``n_sequences`` above 1, the subjects the primary :func:`sequence_adjusted_t` needs
    with the subjects allocated to the sequences in equal numbers (:func:`balanced_counts`),
    at least ``n_sequences + 1``, by counting and then bisection (its power grows with n).

    Returns:
        The whole number of subjects (an ``int``); NaN for an effect of 0 or not finite.
    """
    effect = abs(float(effect_size))
    if not (math.isfinite(effect) and effect > 0):
        return math.nan
    if n_sequences > 1:
        return _subjects_by_bisection(effect, power, int(n_sequences))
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


#: The largest design :func:`subjects_for_power` searches.
LARGEST_DESIGN = 10_000_000


def _subjects_by_bisection(effect: float, power: float, n_sequences: int) -> int | float:
    def enough(n: int) -> bool:
        return sequence_t_power(effect, balanced_counts(n, n_sequences)) >= power

    low = n_sequences  # no degree of freedom: never enough
    high = n_sequences + 1
    while not enough(high):
        low, high = high, 2 * high
        if high > LARGEST_DESIGN:
            return math.nan
    while high - low > 1:
        middle = (low + high) // 2
        low, high = (low, middle) if enough(middle) else (middle, high)
    return high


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
        arm_effect(differences, contrast=contrast),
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
    writer.add(Paragraph(PRIMARY_REASON))
    compared = [r.estimates[0] for r in results[:4]]
    writer.figure(
        plot_estimates(compared),
        f"arm_effect{suffix}",
        f"Arm effect {treatment} - {reference} on knee RMSE (deg) by analysis, with 95% CIs.",
    )
    primary = results[0]["arm_effect"]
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
        "Primary: each complete subject's mean knee RMSE under B minus under A; the arm effect "
        "B - A is the mean over sequences of the sequences' mean differences (a period effect "
        "cancels), tested against 0 with a t on n - S degrees of freedom (n subjects, S "
        "sequences) from the pooled within-sequence SD, with its t 95% CI (valid at any number "
        "of subjects). Sensitivity: linear mixed model knee_rmse_deg ~ C(arm) + C(period) + "
        "C(sequence) with a random intercept and a random arm slope per subject where subjects "
        "have two or more sessions of an arm (a random intercept only with one session per arm,"
        " or where the model with the slope does not converge), REML, Wald z 95% CI, flagged "
        "where its fit lies on the boundary or its Hessian is not positive definite; paired "
        "t-test (n - 1 df) and Wilcoxon signed-rank test (Hodges–Lehmann shift with the CI that "
        "inverts the test) on the per-subject differences; effect size d_z with a BCa bootstrap "
        "95% CI. Power, pre-specified: the primary's power at the protocol's minimal clinically "
        "important difference (outcome.mcid_deg) over the observed within-sequence SD of the "
        "per-subject differences with the study's subjects, and the subjects needed for 80%; "
        "post hoc (labelled so): the subjects for 80% power of a paired t-test at the observed "
        "d_z. The result is stated under both possible keys before the key is opened."
        + MISSING_OUTCOMES
    ),
    section=section,
)
