"""Simulation-based sample size: power per number of subjects, from a pilot study's estimates.

A finished blinded crossover is the pilot. Its complete subjects give one difference each,
``d = mean under treatment - mean under reference``, with their group of the primary
(:func:`reports.kinds.blinded_crossover.primary_groups`: one group where the pilot's sequences
balance every
period, else the sequences); from them the pilot estimates each group's mean difference ``m_s``,
the effect ``theta`` (the mean of the ``m_s``, the primary's estimate) and the pooled
within-group SD ``sigma`` of the differences (``n_pilot - S`` df;
:func:`reports.kinds.blinded_crossover.within_sequence_sd`).

Each replicate is a new study of ``n`` *new* subjects (a parametric bootstrap): they are
allocated to the pilot's sequences in turn, and subject ``j`` in sequence ``s`` has the
difference ``d_j = (m_s - theta) + effect + sigma · z_j`` with ``z_j`` standard normal. So the
simulated population has the pilot's sequence (period) offsets and spread, and mean effect
``effect``: ``effect_deg`` where given (``0`` gives the test's size, its type I error at each
``n``), else the pilot's ``theta`` (post hoc power at the observed effect). The replicate's
analysis is run on its differences and it rejects when its two-sided p-value is below
``alpha``; power is the fraction that reject, with an exact (Clopper-Pearson) Monte-Carlo CI.

Why not resample the pilot's subjects: drawing ``n`` subjects with replacement from 4 repeats
them, so the resamples vary less than a population would (with four near-identical subjects,
hardly at all) and a true null is rejected far too often (14-16% at nominal 5% on the
quickstart, whatever ``n``). New subjects drawn with the pilot's estimated spread do not
depend on how many distinct subjects the pilot had: for the primary (the sequence-adjusted
t-test, :func:`reports.kinds.blinded_crossover.sequence_adjusted_t`) the simulated size is
``alpha`` by
construction and the power is the noncentral t's, which ``analytic_power`` states beside each
point. What the simulation cannot remove is that ``sigma`` from a small pilot is itself
uncertain: each point also gives the analytic power with the SD at its one-sided 80% upper
confidence limit (``sigma · sqrt(df / chi2_0.2(df))``, Browne 1995), the conservative figure to
size a study on.

Every draw flows from one seed: the replicates of ``n`` use ``SeedSequence([seed, n])``, so a
curve's points do not depend on which other ``n`` were asked for, nor on ``workers``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
import scipy.stats
from statsmodels.stats.proportion import proportion_confint

from kneestudy.reports.kinds import blinded_crossover as crossover
from kneestudy.reports.kinds.blinded_crossover import (
    balanced_counts,
    paired_t_power,
    sequence_adjusted_t,
    sequence_t_power,
    within_sequence_sd,
)
from kneestudy.reports.populations import complete_subjects

__all__ = [
    "ANALYSES",
    "METHOD",
    "PowerCurve",
    "PowerPoint",
    "simulate_power",
]

#: Two-sided significance level of every replicate's test.
ALPHA = crossover.ALPHA
#: The analyses a replicate may run: name -> what it is.
ANALYSES: dict[str, str] = {
    "primary": (
        "the kind's primary analysis (blinded crossover: sequence-adjusted t-test of the "
        "per-subject differences, n - S df)"
    ),
    "paired_t": "paired t-test of the per-subject differences, n - 1 df (a sensitivity analysis)",
}
#: The one-sided confidence of the SD's upper limit used for conservative power.
SD_UPPER_CONFIDENCE = 0.8
#: How the replicates are made, in words (``power.json``'s ``method``).
METHOD = (
    "parametric bootstrap of new subjects: each replicate's per-subject differences drawn "
    "normal about the pilot's group means (one group where its sequences balance every period, "
    "else its sequences), recentred on the effect, with the pilot's pooled within-group SD"
)


@dataclass(frozen=True)
class PowerPoint:
    """Simulated and analytic power at one number of subjects.

    Attributes:
        n_subjects: subjects per replicate.
        reps: replicates run.
        rejections: replicates with p < alpha.
        not_estimable: replicates the analysis could not estimate (counted as not rejecting).
        power: ``rejections / reps``.
        ci_low, ci_high: exact (Clopper-Pearson) 95% Monte-Carlo CI of ``power``.
        analytic_power: the noncentral-t power of the replicates' analysis at the simulated
            effect and SD (for ``paired_t``, at the SD of the drawn differences, sequence
            offsets included: approximate where the sequences' means differ); NaN where
            undefined.
        analytic_power_sd_upper80: the same with the SD at its one-sided 80% upper
            confidence limit from the pilot (``PowerCurve.sd_upper80_deg``).
    """

    n_subjects: int
    reps: int
    rejections: int
    not_estimable: int
    power: float
    ci_low: float
    ci_high: float
    analytic_power: float
    analytic_power_sd_upper80: float


@dataclass(frozen=True)
class PowerCurve:
    """A simulated power curve and how it was made.

    Attributes:
        analysis: the key of :data:`ANALYSES` each replicate ran.
        contrast: ``"treatment - reference"`` (``"B - A"`` blinded).
        effect_deg: the effect the power is for (injected, or the pilot's observed effect),
            deg of knee RMSE.
        injected: whether ``effect_deg`` was injected (``False``: post hoc, as observed).
        pilot_subjects: complete subjects of the pilot the estimates come from.
        sd_differences_deg: SD (ddof 1) of the pilot's per-subject differences, deg.
        sd_within_sequence_deg: the pooled within-sequence SD of the pilot's per-subject
            differences, deg: the SD each replicate's new subjects are drawn with.
        sd_upper80_deg: its one-sided 80% upper confidence limit (chi-square, ``pilot_subjects
            - sequences`` df), deg.
        sequences: the pilot's sequences, in the order new subjects are allocated to them.
        sequence_offsets_deg: each sequence's mean difference minus the pilot's effect, deg
            (what a period effect leaves in a sequence's differences), kept in the draws.
        alpha: two-sided significance level.
        seed: the seed every replicate flows from.
        method: how the replicates were made (:data:`METHOD`).
        points: one per number of subjects, in the order asked.
    """

    analysis: str
    contrast: str
    effect_deg: float
    injected: bool
    pilot_subjects: int
    sd_differences_deg: float
    sd_within_sequence_deg: float
    sd_upper80_deg: float
    sequences: tuple[str, ...]
    sequence_offsets_deg: tuple[float, ...]
    alpha: float
    seed: int
    method: str
    points: tuple[PowerPoint, ...]

    def to_dict(self) -> dict:
        """Plain data (JSON-ready but for NaN, which :func:`reports.results.json_safe` maps)."""
        return {
            **asdict(self),
            "sequences": list(self.sequences),
            "sequence_offsets_deg": list(self.sequence_offsets_deg),
            "points": [asdict(p) for p in self.points],
        }

    def table(self) -> pd.DataFrame:
        """One row per number of subjects."""
        return pd.DataFrame([asdict(p) for p in self.points])

    def analytic(self, n_subjects: int, *, sd_deg: float | None = None) -> float:
        """The analytic power of :attr:`analysis` with ``n_subjects`` at :attr:`effect_deg`.

        Args:
            n_subjects: subjects, allocated to :attr:`sequences` in turn.
            sd_deg: the within-sequence SD (default :attr:`sd_within_sequence_deg`).
        """
        sd = self.sd_within_sequence_deg if sd_deg is None else float(sd_deg)
        offsets_sd = float(np.sqrt(np.mean(np.square(self.sequence_offsets_deg))))
        return _analytic(
            self.analysis, self.effect_deg, sd, offsets_sd, n_subjects, len(self.sequences)
        )


def _analytic(
    analysis: str, effect: float, sd: float, offsets_sd: float, n: int, n_sequences: int
) -> float:
    if not (math.isfinite(sd) and sd > 0):
        return math.nan
    if analysis == "paired_t":
        return paired_t_power(effect / math.sqrt(sd**2 + offsets_sd**2), int(n))
    return sequence_t_power(effect / sd, balanced_counts(int(n), n_sequences))


def simulate_power(
    rows: pd.DataFrame,
    *,
    reference: str,
    treatment: str,
    n_subjects: Sequence[int],
    reps: int,
    seed: int,
    effect_deg: float | None = None,
    analysis: str = "primary",
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> PowerCurve:
    """Simulate the power of a crossover's analysis at each number of subjects.

    Args:
        rows: the pilot's outcome sessions (:func:`reports.populations.outcome_sessions`) with
            ``subject_id, arm, period, sequence`` and the outcome column.
        reference, treatment: the two arms (``A``/``B`` blinded, ``naive``/``rl`` unblinded).
        n_subjects: the numbers of subjects to simulate, each >= 2.
        reps: replicates per number of subjects, >= 1.
        seed: the seed (``>= 0``) every replicate flows from.
        effect_deg: the population's mean difference (treatment - reference, deg); ``None``:
            the pilot's observed effect (post hoc).
        analysis: a key of :data:`ANALYSES`.
        workers: processes that run the replicates (1: this process); the results are the
            same for every value.
        progress: called with ``(replicates done, replicates in all)`` after each chunk.

    Returns:
        The curve, its points in the order of ``n_subjects``.

    Raises:
        ValueError: an unknown analysis, an ``n`` below 2, ``reps`` below 1, or a pilot whose
            complete subjects do not outnumber its sequences or whose differences have no
            spread within sequences (no SD to draw new subjects with).
    """
    if analysis not in ANALYSES:
        raise ValueError(f"unknown analysis {analysis!r}; one of {', '.join(ANALYSES)}")
    if reps < 1 or any(n < 2 for n in n_subjects):
        raise ValueError("every n must be >= 2 and reps >= 1")
    pilot = rows[rows["arm"].isin([reference, treatment])]
    subjects = complete_subjects(pilot, "arm", (reference, treatment))
    pilot = pilot[pilot["subject_id"].isin(subjects)]
    table = crossover.paired_differences(pilot, reference=reference, treatment=treatment)
    table = table.set_index("subject_id").loc[list(subjects)]
    d = table["difference"].to_numpy(float)
    labels = crossover.primary_groups(table["sequence"].astype(str).to_numpy())
    sequences = tuple(sorted(set(labels)))
    if len(subjects) < max(2, len(sequences) + 1):
        raise ValueError(
            f"the pilot has {len(subjects)} subject(s) observed under both arms in "
            f"{len(sequences)} sequence(s); estimating the spread of the per-subject "
            "differences needs at least 2 and more subjects than sequences"
        )
    sd_within = within_sequence_sd(d, labels)
    if not sd_within > 0:
        raise ValueError("the pilot's per-subject differences have no spread within sequences")
    df_pilot = len(d) - len(sequences)
    lower_quantile = scipy.stats.chi2.ppf(1 - SD_UPPER_CONFIDENCE, df_pilot)
    sd_upper = sd_within * math.sqrt(df_pilot / lower_quantile)
    means = np.array([d[labels == s].mean() for s in sequences])
    observed = float(means.mean())
    effect = observed if effect_deg is None else float(effect_deg)
    offsets = means - observed  # each sequence's offset from the effect
    # Every draw is made here, before any analysis runs: the results cannot depend on workers.
    draws = {
        int(n): np.random.default_rng(np.random.SeedSequence([seed, int(n)])).standard_normal(
            (reps, int(n))
        )
        for n in n_subjects
    }
    p_values = _run(draws, offsets, effect, sd_within, analysis, workers, progress)
    offsets_sd = float(np.sqrt(np.mean(offsets**2)))
    points = []
    for n in n_subjects:
        p = p_values[int(n)]
        not_estimable = int(np.isnan(p).sum())
        rejections = int((p[~np.isnan(p)] < ALPHA).sum())
        low, high = proportion_confint(rejections, reps, alpha=0.05, method="beta")
        points.append(
            PowerPoint(
                n_subjects=int(n),
                reps=reps,
                rejections=rejections,
                not_estimable=not_estimable,
                power=rejections / reps,
                ci_low=float(low),
                ci_high=float(high),
                analytic_power=_analytic(
                    analysis, effect, sd_within, offsets_sd, int(n), len(sequences)
                ),
                analytic_power_sd_upper80=_analytic(
                    analysis, effect, sd_upper, offsets_sd, int(n), len(sequences)
                ),
            )
        )
    return PowerCurve(
        analysis=analysis,
        contrast=f"{treatment} - {reference}",
        effect_deg=effect,
        injected=effect_deg is not None,
        pilot_subjects=len(subjects),
        sd_differences_deg=float(np.std(d, ddof=1)),
        sd_within_sequence_deg=sd_within,
        sd_upper80_deg=sd_upper,
        sequences=sequences,
        sequence_offsets_deg=tuple(float(v) for v in offsets),
        alpha=ALPHA,
        seed=seed,
        method=METHOD,
        points=tuple(points),
    )


#: Replicates per task handed to a worker process.
CHUNK = 500


def replicate_differences(
    z: np.ndarray, offsets: np.ndarray, effect_deg: float, sd_deg: float
) -> tuple[np.ndarray, np.ndarray]:
    """New subjects' differences from standard normal draws ``z`` (``(reps, n)``).

    Subject ``j`` is allocated to sequence ``j mod S`` (``S = len(offsets)``) and has the
    difference ``offsets[s] + effect_deg + sd_deg · z_j``.

    Returns:
        ``(differences, sequence_index)``: ``(reps, n)`` and ``(n,)``.
    """
    z = np.asarray(z, dtype=float)
    index = np.arange(z.shape[-1]) % len(offsets)
    return offsets[index] + effect_deg + sd_deg * z, index


def replicate_p_values(
    z: np.ndarray, offsets: np.ndarray, effect_deg: float, sd_deg: float, analysis: str
) -> np.ndarray:
    """The two-sided p-values of the replicates drawn from ``z`` (NaN where not estimable)."""
    d, index = replicate_differences(z, offsets, effect_deg, sd_deg)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if analysis == "paired_t":
            p = scipy.stats.ttest_1samp(d, 0.0, axis=-1).pvalue
        else:
            p = sequence_adjusted_t(d, index).p_value
    return np.asarray(p, dtype=float)


def _run(
    draws: dict[int, np.ndarray],
    offsets: np.ndarray,
    effect_deg: float,
    sd_deg: float,
    analysis: str,
    workers: int,
    progress: Callable[[int, int], None] | None,
) -> dict[int, np.ndarray]:
    """Each replicate's p-value, per number of subjects, in draw order."""
    total = sum(len(d) for d in draws.values())
    tasks = [(n, start) for n, d in draws.items() for start in range(0, len(d), CHUNK)]
    out = {n: np.full(len(d), np.nan) for n, d in draws.items()}
    done = 0

    def store(n: int, start: int, values: np.ndarray) -> None:
        nonlocal done
        out[n][start : start + len(values)] = values
        done += len(values)
        if progress is not None:
            progress(done, total)

    def arguments(n: int, start: int) -> tuple:
        return (draws[n][start : start + CHUNK], offsets, effect_deg, sd_deg, analysis)

    if workers <= 1:
        for n, start in tasks:
            store(n, start, replicate_p_values(*arguments(n, start)))
        return out
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {
            pool.submit(replicate_p_values, *arguments(n, start)): (n, start) for n, start in tasks
        }
        for future in as_completed(futures):
            store(*futures[future], future.result())
    return out
