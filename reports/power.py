"""Simulation-based sample size: power per number of subjects, resampled from a pilot study.

A finished blinded crossover is the pilot. For each planned number of subjects ``n`` and each of
``reps`` replicates, ``n`` subjects are drawn with replacement from the pilot's complete
subjects (every session of a drawn subject comes along; a subject drawn twice counts as two
subjects), the kind's analysis is re-run on the resample, and a replicate rejects when its
two-sided p-value is below ``alpha``. Power is the fraction of replicates that reject, with an
exact (Clopper-Pearson) Monte-Carlo CI; a replicate the analysis cannot estimate counts as not
rejecting, and is counted.

With ``effect_deg`` the effect is injected: each subject's treatment-arm outcomes are shifted by
``effect_deg - mean(d)`` (``d`` the pilot's per-subject differences treatment - reference), so
that the pilot population's mean difference is exactly ``effect_deg`` and its spread, periods
and sequences are the pilot's own; ``effect_deg = 0`` gives the test's size (its type I error
at each ``n``). Without it the pilot is resampled as observed (power at the observed effect:
post hoc). Beside each simulated power stands the analytic power of a paired t-test at the
same standardised effect (``effect / SD(d)``): where the two differ, the analysis is not the
paired t-test the analytic formula assumes (the mixed model's Wald test uses the normal
distribution, which rejects more often than the t distribution at small ``n``).

Every draw flows from one seed: the replicates of ``n`` use ``SeedSequence([seed, n])``, so a
curve's points do not depend on which other ``n`` were asked for.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from statsmodels.stats.proportion import proportion_confint

from reports import crossover
from reports.crossover import paired_t_power
from reports.populations import OUTCOME, complete_subjects
from reports.results import AnalysisResult

__all__ = [
    "ANALYSES",
    "PowerCurve",
    "PowerPoint",
    "simulate_power",
]

#: Two-sided significance level of every replicate's test.
ALPHA = crossover.ALPHA
#: The analyses a replicate may run: name -> (what it is, the estimate it reads).
ANALYSES: dict[str, str] = {
    "primary": "the kind's primary analysis (blinded crossover: linear mixed model, Wald test)",
    "paired_t": "paired t-test of per-subject mean differences (the sensitivity analysis)",
}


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
        analytic_power: paired t-test power at the standardised effect (NaN where undefined).
    """

    n_subjects: int
    reps: int
    rejections: int
    not_estimable: int
    power: float
    ci_low: float
    ci_high: float
    analytic_power: float


@dataclass(frozen=True)
class PowerCurve:
    """A simulated power curve and how it was made.

    Attributes:
        analysis: the key of :data:`ANALYSES` each replicate ran.
        contrast: ``"treatment - reference"`` (``"B - A"`` blinded).
        effect_deg: the effect the power is for (injected, or the pilot's observed mean
            difference), deg of knee RMSE.
        injected: whether ``effect_deg`` was injected (``False``: post hoc, as observed).
        pilot_subjects: complete subjects of the pilot the replicates are drawn from.
        sd_differences_deg: SD (ddof 1) of the pilot's per-subject differences, deg.
        alpha: two-sided significance level.
        seed: the seed every replicate flows from.
        points: one per number of subjects, in the order asked.
    """

    analysis: str
    contrast: str
    effect_deg: float
    injected: bool
    pilot_subjects: int
    sd_differences_deg: float
    alpha: float
    seed: int
    points: tuple[PowerPoint, ...]

    def to_dict(self) -> dict:
        """Plain data (JSON-ready but for NaN, which :func:`reports.results.json_safe` maps)."""
        return {**asdict(self), "points": [asdict(p) for p in self.points]}

    def table(self) -> pd.DataFrame:
        """One row per number of subjects."""
        return pd.DataFrame([asdict(p) for p in self.points])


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
        effect_deg: inject this mean difference (treatment - reference, deg); ``None``: the
            pilot as observed (post hoc).
        analysis: a key of :data:`ANALYSES`.
        workers: processes that run the replicates (1: this process); the results are the
            same for every value.
        progress: called with ``(replicates done, replicates in all)`` after each replicate.

    Returns:
        The curve, its points in the order of ``n_subjects``.

    Raises:
        ValueError: an unknown analysis, an ``n`` below 2, ``reps`` below 1, or a pilot with
            fewer than 2 subjects observed under both arms.
    """
    if analysis not in ANALYSES:
        raise ValueError(f"unknown analysis {analysis!r}; one of {', '.join(ANALYSES)}")
    if reps < 1 or any(n < 2 for n in n_subjects):
        raise ValueError("every n must be >= 2 and reps >= 1")
    pilot = rows[rows["arm"].isin([reference, treatment])]
    subjects = complete_subjects(pilot, "arm", (reference, treatment))
    if len(subjects) < 2:
        raise ValueError(
            f"the pilot has {len(subjects)} subject(s) observed under both arms; resampling "
            "needs at least 2"
        )
    pilot = pilot[pilot["subject_id"].isin(subjects)]
    differences = crossover.paired_differences(pilot, reference=reference, treatment=treatment)
    d = differences.set_index("subject_id").loc[list(subjects), "difference"].to_numpy(float)
    sd = float(np.std(d, ddof=1))
    observed = float(np.mean(d))
    effect = observed if effect_deg is None else float(effect_deg)
    shift_deg = effect - observed  # added to every treatment-arm outcome
    treated = pilot["arm"].to_numpy() == treatment
    pilot = pilot.assign(**{OUTCOME: pilot[OUTCOME].to_numpy(float) + shift_deg * treated})
    by_subject = [
        pilot.loc[pilot["subject_id"] == s, ["arm", "period", "sequence", OUTCOME]]
        for s in subjects
    ]
    # Every draw is made here, before any analysis runs: the results cannot depend on workers.
    draws = {
        int(n): np.random.default_rng(np.random.SeedSequence([seed, int(n)])).integers(
            0, len(subjects), size=(reps, int(n))
        )
        for n in n_subjects
    }
    p_values = _run(
        by_subject, d + shift_deg, draws, reference, treatment, analysis, workers, progress
    )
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
                analytic_power=paired_t_power(effect / sd, int(n)) if sd > 0 else math.nan,
            )
        )
    return PowerCurve(
        analysis=analysis,
        contrast=f"{treatment} - {reference}",
        effect_deg=effect,
        injected=effect_deg is not None,
        pilot_subjects=len(subjects),
        sd_differences_deg=sd,
        alpha=ALPHA,
        seed=seed,
        points=tuple(points),
    )


#: Replicates per task handed to a worker process.
CHUNK = 25


def _run(
    by_subject: list[pd.DataFrame],
    differences_deg: np.ndarray,
    draws: dict[int, np.ndarray],
    reference: str,
    treatment: str,
    analysis: str,
    workers: int,
    progress: Callable[[int, int], None] | None,
) -> dict[int, np.ndarray]:
    """Each replicate's p-value, per number of subjects, in draw order."""
    total = sum(len(d) for d in draws.values())
    tasks = [(n, start) for n, d in draws.items() for start in range(0, len(d), CHUNK)]
    out = {n: np.full(len(d), np.nan) for n, d in draws.items()}
    done = 0

    def store(n: int, start: int, values: list[float]) -> None:
        nonlocal done
        out[n][start : start + len(values)] = values
        done += len(values)
        if progress is not None:
            progress(done, total)

    if workers <= 1:
        for n, start in tasks:
            chunk = draws[n][start : start + CHUNK]
            store(
                n,
                start,
                _replicates(by_subject, differences_deg, chunk, reference, treatment, analysis),
            )
        return out
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {
            pool.submit(
                _replicates,
                by_subject,
                differences_deg,
                draws[n][start : start + CHUNK],
                reference,
                treatment,
                analysis,
            ): (n, start)
            for n, start in tasks
        }
        for future in as_completed(futures):
            store(*futures[future], future.result())
    return out


def _replicates(
    by_subject: list[pd.DataFrame],
    differences_deg: np.ndarray,
    chunk: np.ndarray,
    reference: str,
    treatment: str,
    analysis: str,
) -> list[float]:
    """The p-values of the resamples ``chunk`` (rows of subject indices)."""
    with warnings.catch_warnings():
        # A resample of one subject drawn n times has no spread: scipy warns, the test is NaN.
        warnings.simplefilter("ignore", RuntimeWarning)
        return [
            _replicate(by_subject, differences_deg, drawn, reference, treatment, analysis)
            for drawn in chunk
        ]


def _replicate(
    by_subject: list[pd.DataFrame],
    differences_deg: np.ndarray,
    drawn: np.ndarray,
    reference: str,
    treatment: str,
    analysis: str,
) -> float:
    """The two-sided p-value of one resample (NaN where not estimable)."""
    contrast = f"{treatment} - {reference}"
    if analysis == "paired_t":
        # The paired t-test reads each subject's difference of arm means only: a resample's
        # differences are the drawn subjects' own (the same as re-pivoting their sessions).
        differences = pd.DataFrame({"difference": [differences_deg[i] for i in drawn]})
        result: AnalysisResult = crossover.paired_t(differences, contrast=contrast)
    else:
        sample = pd.concat(
            [by_subject[i].assign(subject_id=f"r{j}") for j, i in enumerate(drawn)],
            ignore_index=True,
        )
        result = crossover.arm_effect_mixedlm(sample, reference=reference, treatment=treatment)
    p_value = result.estimates[0].p_value
    return math.nan if p_value is None or not math.isfinite(p_value) else float(p_value)
