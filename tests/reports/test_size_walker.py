"""The primaries keep their size on null studies walked by the walker itself.

A pool of :data:`POOL_SUBJECTS` subjects of the default cohort each walks :data:`DAYS` sessions
(days 0, 1, 2, 3) of :data:`STRIDES` strides with the naive knee; a session's outcome is its mean
knee RMSE against Winter's curve over the strides that did not fall
(:func:`protocols.outcomes.window_mean`). Every simulated study then draws its subjects without
replacement from the pool and only relabels their sessions, so the truth is exactly 0 while the
outcomes carry the walker's own subject levels, day-to-day speed offsets, stride noise and
measurement noise (not the normal model of ``tests/reports/test_size.py``):

* crossover (``A``/``B`` both the naive knee): each study's subjects get the shipped
  ``random_balanced`` sequences (:func:`protocols.kinds.blinded_crossover.crossover_sequences`),
  their four sessions are labelled by them, and the primary is the report's
  (:func:`reports.kinds.blinded_crossover.paired_differences`,
  :func:`~reports.kinds.blinded_crossover.primary_groups`,
  :func:`~reports.kinds.blinded_crossover.sequence_adjusted_t`, as in
  :func:`~reports.kinds.blinded_crossover.arm_effect`);
* tuner comparison (A/A/A): three of each subject's four sessions, chosen and ordered at random
  per subject, are the reference ``naive`` and two "tuners" ``t1``, ``t2``; the primary is the
  report's paired t-tests against the reference, Holm-adjusted
  (:func:`reports.kinds.tuner_comparison.paired_contrasts`), and the family rejects when some
  adjusted p < 0.05.

At 4, 8 and 16 subjects each rejects at most 5% + 2 Monte-Carlo SEs of :data:`REPS` studies.
The studies reuse the same 32 subjects, so they are not independent: their rejection rate is a
rate conditional on this one pool, its spread between pools is larger than the binomial SE used
as the bound, and a conservative reading would need more subjects (a fresh pool per study).
The bound is the binomial one anyway; the rates are printed (``pytest -s``).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pandas as pd
import pytest
from statsmodels.stats.multitest import multipletests

from kneestudy import cohort, gait
from kneestudy.gait import metrics, targets
from kneestudy.protocols.kinds.blinded_crossover import crossover_sequences
from kneestudy.protocols.outcomes import window_mean
from kneestudy.reports.kinds import blinded_crossover as crossover
from kneestudy.reports.kinds import tuner_comparison as tuners
from kneestudy.reports.populations import OUTCOME

pytestmark = pytest.mark.slow

POOL_SUBJECTS = 32
COHORT_SEED = 2026
#: Subject ``k`` of the pool walks with ``WALKER_SEED + k`` (every day: the walker's own stream
#: differs per day, :class:`gait.Walker`).
WALKER_SEED = 26_000
DAYS = 4
STRIDES = 25
#: Studies per number of subjects: binomial Monte-Carlo SE 0.0049 at a rate of 0.05.
REPS = 2000
N_SUBJECTS = (4, 8, 16)
ALPHA = 0.05
TUNERS = ("naive", "t1", "t2")


@dataclasses.dataclass(frozen=True)
class Pool:
    """The walked pool: ``outcomes[k, d]`` is subject ``k``'s session outcome on day ``d``."""

    outcomes: np.ndarray
    strides: int
    falls: int
    dropped: int
    seconds: float


@pytest.fixture(scope="module")
def pool() -> Pool:
    start = time.perf_counter()
    subjects = cohort.generate(cohort.CohortSpec(), POOL_SUBJECTS, seed=COHORT_SEED).subjects
    target = targets.normative_knee_deg()
    rows, strides, falls = [], 0, 0
    for k, subject in enumerate(subjects):
        row = []
        for day in range(DAYS):
            records = gait.Walker(subject, seed=WALKER_SEED + k, day=day).walk(STRIDES)
            fell = np.array([r.fell for r in records])
            rmse = [metrics.knee_rmse_deg(r.prosthetic_knee_deg, target) for r in records]
            row.append(window_mean(rmse, fell, STRIDES))
            strides += len(records)
            falls += int(fell.sum())
        rows.append(row)
    outcomes = np.array(rows)
    # A subject with a session without one standing stride has no outcome that day: left out
    # of the pool (so every study has complete subjects, as the analyses' fast path assumes).
    complete = np.isfinite(outcomes).all(axis=1)
    walked = Pool(
        outcomes[complete], strides, falls, int((~complete).sum()), time.perf_counter() - start
    )
    print(
        f"\nwalker pool: {len(walked.outcomes)} subjects ({walked.dropped} dropped), "
        f"{DAYS} sessions x {STRIDES} strides = {strides} strides, {falls} falls, "
        f"{walked.seconds:.0f} s; session outcome mean {np.mean(walked.outcomes):.2f} deg, "
        f"between-subject SD {np.std(walked.outcomes.mean(axis=1), ddof=1):.2f}, "
        f"within-subject SD {np.sqrt(np.mean(np.var(walked.outcomes, axis=1, ddof=1))):.2f}"
    )
    assert len(walked.outcomes) >= 2 * max(N_SUBJECTS)
    return walked


# ---------------------------------------------------------------------------------------------
# Null studies drawn from the pool


def crossover_null(pool: Pool, n: int, reps: int, rng: np.random.Generator) -> pd.DataFrame:
    """``reps`` crossovers of ``n`` pool subjects each, one long table of sessions."""
    frames = []
    for rep in range(reps):
        chosen = rng.choice(len(pool.outcomes), size=n, replace=False)
        sequences = crossover_sequences(n, DAYS, "random_balanced", rng)
        frames.append(
            pd.DataFrame(
                {
                    "rep": rep,
                    "subject_id": np.repeat(rep * n + np.arange(n), DAYS),
                    "arm": [code for s in sequences for code in s],
                    "period": np.tile(np.arange(1, DAYS + 1), n),
                    "sequence": np.repeat(sequences, DAYS),
                    OUTCOME: pool.outcomes[chosen].ravel(),
                }
            )
        )
    return pd.concat(frames, ignore_index=True)


def crossover_primary_p(frame: pd.DataFrame) -> np.ndarray:
    """Each study's primary p (:func:`reports.kinds.blinded_crossover.arm_effect`'s computation),
    ``(reps,)``."""
    table = crossover.paired_differences(frame, reference="A", treatment="B")
    table = table.sort_values("subject_id", kind="stable")
    reps = int(frame["rep"].max()) + 1
    d = table["difference"].to_numpy(float).reshape(reps, -1)
    sequences = table["sequence"].astype(str).to_numpy().reshape(reps, -1)
    return np.array(
        [
            float(crossover.sequence_adjusted_t(row, crossover.primary_groups(s)).p_value)
            for row, s in zip(d, sequences, strict=True)
        ]
    )


def tuner_null(pool: Pool, n: int, reps: int, rng: np.random.Generator) -> pd.DataFrame:
    """``reps`` A/A/A tuner comparisons: three of each subject's days, in a random order."""
    k = len(TUNERS)
    chosen = np.array([rng.choice(len(pool.outcomes), size=n, replace=False) for _ in range(reps)])
    days = rng.permuted(np.broadcast_to(np.arange(DAYS), (reps, n, DAYS)), axis=-1)[..., :k]
    session = np.argsort(np.argsort(days, axis=-1), axis=-1) + 1  # position among the three
    y = pool.outcomes[chosen[..., None], days]
    rep, subject, tuner = np.meshgrid(np.arange(reps), np.arange(n), np.arange(k), indexing="ij")
    return pd.DataFrame(
        {
            "rep": rep.ravel(),
            "subject_id": rep.ravel() * n + subject.ravel(),
            "tuner": np.asarray(TUNERS)[tuner.ravel()],
            "session": session.ravel(),
            OUTCOME: y.ravel(),
        }
    )


def tuner_primary_p(frame: pd.DataFrame) -> np.ndarray:
    """Each study's unadjusted paired-t p of ``t1``, ``t2`` against ``naive``, ``(reps, 2)``
    (:func:`reports.kinds.tuner_comparison.paired_contrasts` before its Holm step)."""
    wide = frame.pivot_table(index=["rep", "subject_id"], columns="tuner", values=OUTCOME)
    reps = int(frame["rep"].max()) + 1
    reference, *others = TUNERS
    return np.column_stack(
        [
            tuners.paired_t_p((wide[t] - wide[reference]).to_numpy(float).reshape(reps, -1))
            for t in others
        ]
    )


def holm_rejects_some(p: np.ndarray) -> np.ndarray:
    """Whether Holm at :data:`ALPHA` rejects some contrast: exactly when its first step does."""
    return p.min(axis=1) * p.shape[1] < ALPHA


# ---------------------------------------------------------------------------------------------
# The tests


def _at_most_nominal(rejected: np.ndarray, label: str) -> None:
    rate = float(np.mean(rejected))
    bound = ALPHA + 2 * math.sqrt(ALPHA * (1 - ALPHA) / len(rejected))
    print(f"\n{label}: rejection rate {rate:.4f} of {len(rejected)} studies (bound {bound:.4f})")
    assert rate <= bound, f"{label}: rejection rate {rate:.4f} over {len(rejected)} studies"


@pytest.mark.parametrize("n", N_SUBJECTS)
def test_the_crossover_primary_keeps_its_size_on_the_walker(pool, n):
    frame = crossover_null(pool, n, REPS, np.random.default_rng([21, n]))
    p = crossover_primary_p(frame)
    assert np.isfinite(p).all()
    _at_most_nominal(p < ALPHA, f"walker crossover primary, n = {n}")


@pytest.mark.parametrize("n", N_SUBJECTS)
def test_the_tuner_primary_keeps_its_family_wise_size_on_the_walker(pool, n):
    frame = tuner_null(pool, n, REPS, np.random.default_rng([22, n]))
    p = tuner_primary_p(frame)
    assert np.isfinite(p).all()
    _at_most_nominal(holm_rejects_some(p), f"walker tuner primary (Holm, FWER), n = {n}")
    for tuner, column in zip(TUNERS[1:], p.T, strict=True):
        _at_most_nominal(column < ALPHA, f"walker tuner {tuner} vs naive (unadjusted), n = {n}")


def test_the_fast_path_is_the_reports_analysis(pool):
    """On a few walker studies the p-values above are those the reports print."""
    rng = np.random.default_rng(23)
    frame = crossover_null(pool, 6, 5, rng)
    fast = crossover_primary_p(frame)
    for rep, study in frame.groupby("rep"):
        table = crossover.paired_differences(study, reference="A", treatment="B")
        (estimate,) = crossover.arm_effect(table, contrast="B - A").estimates
        assert estimate.p_value == pytest.approx(fast[rep], rel=1e-10)
    frame = tuner_null(pool, 5, 5, rng)
    fast = tuner_primary_p(frame)
    for rep, study in frame.groupby("rep"):
        result = tuners.paired_contrasts(study, "naive")
        holm = multipletests(fast[rep], method="holm")[1]
        for tuner, p_value in zip(TUNERS[1:], holm, strict=True):
            assert result[f"tuner_{tuner}_vs_naive"].p_value == pytest.approx(p_value, rel=1e-10)
    per_subject = frame.groupby("subject_id")
    assert (per_subject["tuner"].nunique() == 3).all()
    assert (per_subject["session"].apply(lambda s: sorted(s) == [1, 2, 3])).all()
