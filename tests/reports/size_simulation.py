"""Studies under a true null, for the size of each kind's tests (no walker).

Each generator writes ``reps`` independent studies of ``n`` subjects as one long session table
(``rep`` numbers the study; subject ids, ``rep · n + k``, are unique across studies), from a
model in which each subject's own effect is drawn around a zero mean (``effect_sd``), on top of
subject levels, period (or session-position) effects and within-subject noise. The primary
analyses are run on all studies at once (their per-subject summaries are one group-by away),
the mixed models one study at a time.

``python -m tests.reports.size_simulation [--reps N]`` prints each analysis's rejection rate at
nominal 5% per number of subjects with its exact 95% Monte-Carlo CI (the table the README and
the reports quote); ``tests/reports/test_size.py`` asserts the primaries' rows.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import pandas as pd
import scipy.stats
from statsmodels.stats.proportion import proportion_confint

from kneestudy.reports.kinds import blinded_crossover as crossover
from kneestudy.reports.kinds import step_budget as budget
from kneestudy.reports.kinds import tuner_comparison as tuners
from kneestudy.reports.populations import OUTCOME

ALPHA = 0.05
#: The quickstart's design: 4 days, two sequences.
SEQUENCES = ("ABBA", "BAAB")
#: Period effects of the crossover model (deg; not linear: a first day that differs).
PERIOD_EFFECTS_DEG = (0.0, 0.4, 0.6, 0.7)
#: The tuners of the tuner model, the reference first, and the position effects of sessions.
TUNERS = ("naive", "t1", "t2")
POSITION_EFFECTS_DEG = (0.0, 0.3, 0.5)
#: The budgets of the step-budget model.
BUDGETS = (25, 50, 100, 200, 400, 800)


def crossover_null(
    n_subjects: int,
    reps: int,
    rng: np.random.Generator,
    *,
    sequences: tuple[str, ...] = SEQUENCES,
    subject_sd: float = 2.0,
    effect_sd: float = 0.5,
    residual_sd: float = 0.5,
    period_effects: tuple[float, ...] = PERIOD_EFFECTS_DEG,
) -> pd.DataFrame:
    """``reps`` crossovers with no mean arm effect, each subject's effect ~ N(0, effect_sd²).

    Subjects are allocated to ``sequences`` in turn (balanced for a multiple of their count).
    """
    n_periods = len(sequences[0])
    allocation = np.array([sequences[k % len(sequences)] for k in range(n_subjects)])
    arms = np.array([list(s) for s in allocation])  # (n, periods)
    level = rng.normal(10.0, subject_sd, (reps, n_subjects, 1))
    effect = rng.normal(0.0, effect_sd, (reps, n_subjects, 1))
    noise = rng.normal(0.0, residual_sd, (reps, n_subjects, n_periods))
    y = level + effect * (arms == "B") + np.asarray(period_effects[:n_periods]) + noise
    rep, subject, period = np.meshgrid(
        np.arange(reps), np.arange(n_subjects), np.arange(n_periods), indexing="ij"
    )
    return pd.DataFrame(
        {
            "rep": rep.ravel(),
            "subject_id": rep.ravel() * n_subjects + subject.ravel(),
            "arm": np.broadcast_to(arms, y.shape).ravel(),
            "period": period.ravel() + 1,
            "sequence": np.broadcast_to(allocation[:, None], y.shape).ravel(),
            OUTCOME: y.ravel(),
        }
    )


def tuner_null(
    n_subjects: int,
    reps: int,
    rng: np.random.Generator,
    *,
    tuner_names: tuple[str, ...] = TUNERS,
    subject_sd: float = 2.0,
    effect_sd: float = 0.5,
    residual_sd: float = 0.5,
    position_effects: tuple[float, ...] = POSITION_EFFECTS_DEG,
) -> pd.DataFrame:
    """``reps`` tuner comparisons with no mean tuner effect.

    Each subject walks every tuner once in a random order; its own effect of each tuner other
    than the reference is ~ N(0, effect_sd²), and the session's position adds
    ``position_effects``.
    """
    k = len(tuner_names)
    level = rng.normal(12.0, subject_sd, (reps, n_subjects, 1))
    effect = rng.normal(0.0, effect_sd, (reps, n_subjects, k))
    effect[..., 0] = 0.0
    order = rng.permuted(np.broadcast_to(np.arange(k), (reps, n_subjects, k)), axis=-1)
    position = np.argsort(order, axis=-1)  # each tuner's session position
    y = (
        level
        + effect
        + np.asarray(position_effects)[position]
        + rng.normal(0, residual_sd, effect.shape)
    )
    rep, subject, tuner = np.meshgrid(
        np.arange(reps), np.arange(n_subjects), np.arange(k), indexing="ij"
    )
    return pd.DataFrame(
        {
            "rep": rep.ravel(),
            "subject_id": rep.ravel() * n_subjects + subject.ravel(),
            "tuner": np.asarray(tuner_names)[tuner.ravel()],
            "session": position.ravel() + 1,
            OUTCOME: y.ravel(),
        }
    )


def budget_null(
    n_subjects: int,
    reps: int,
    rng: np.random.Generator,
    *,
    budgets: tuple[int, ...] = BUDGETS,
    subject_sd: float = 1.0,
    slope_sd: float = 0.3,
    residual_sd: float = 0.3,
) -> pd.DataFrame:
    """``reps`` step-budget studies whose mean slope on log2(budget) is 0 (subject slopes vary)."""
    centred = np.log2(budgets) - np.log2(budgets).mean()
    level = rng.normal(7.0, subject_sd, (reps, n_subjects, 1))
    slope = rng.normal(0.0, slope_sd, (reps, n_subjects, 1))
    y = level + slope * centred + rng.normal(0.0, residual_sd, (reps, n_subjects, len(budgets)))
    rep, subject, b = np.meshgrid(
        np.arange(reps), np.arange(n_subjects), np.arange(len(budgets)), indexing="ij"
    )
    return pd.DataFrame(
        {
            "rep": rep.ravel(),
            "subject_id": rep.ravel() * n_subjects + subject.ravel(),
            "budget_strides": np.asarray(budgets)[b.ravel()],
            OUTCOME: y.ravel(),
        }
    )


# ---------------------------------------------------------------------------------------------
# The primaries on every study at once


def crossover_primary_p(frame: pd.DataFrame) -> np.ndarray:
    """The primary's p-value (:func:`reports.kinds.blinded_crossover.arm_effect`) of every study,
    ``(reps,)``."""
    reps = int(frame["rep"].max()) + 1
    table = crossover.paired_differences(frame, reference="A", treatment="B")
    table = table.sort_values("subject_id", kind="stable")
    n = len(table) // reps
    d = table["difference"].to_numpy(float).reshape(reps, n)
    groups = crossover.primary_groups(table["sequence"].to_numpy()[:n])
    return np.asarray(crossover.sequence_adjusted_t(d, groups).p_value)


def tuner_primary_p(frame: pd.DataFrame) -> np.ndarray:
    """Each study's unadjusted paired-t p-values against the reference, ``(reps, tuners - 1)``
    (columns in the order of :data:`TUNERS`).

    The primary rejects some contrast at Holm-adjusted level ``alpha`` exactly when the
    smallest of these is below ``alpha / (tuners - 1)`` (Holm's first step).
    """
    wide = frame.pivot_table(index=["rep", "subject_id"], columns="tuner", values=OUTCOME)
    reps = int(frame["rep"].max()) + 1
    reference, *others = TUNERS
    columns = []
    for tuner in others:
        d = (wide[tuner] - wide[reference]).to_numpy(float).reshape(reps, -1)
        columns.append(tuners.paired_t_p(d))
    return np.column_stack(columns)


def budget_primary_p(frame: pd.DataFrame) -> np.ndarray:
    """The two-stage primary's p (:func:`reports.kinds.step_budget.log2_budget_two_stage`),
    ``(reps,)``."""
    reps = int(frame["rep"].max()) + 1
    slopes = budget.subject_slopes(frame).sort_values("subject_id", kind="stable")
    values = slopes["slope_deg_per_doubling"].to_numpy(float).reshape(reps, -1)
    return np.asarray(scipy.stats.ttest_1samp(values, 0.0, axis=-1).pvalue)


# ---------------------------------------------------------------------------------------------
# The mixed models, one study at a time


def _each(frame: pd.DataFrame):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _, study in frame.groupby("rep", sort=True):
            yield study


def crossover_mixedlm_p(frame: pd.DataFrame) -> np.ndarray:
    """The mixed model's Wald p (:func:`reports.kinds.blinded_crossover.arm_effect_mixedlm`) per
    study."""
    return np.array(
        [
            crossover.arm_effect_mixedlm(study, reference="A", treatment="B").estimates[0].p_value
            for study in _each(frame)
        ]
    )


def tuner_mixedlm_min_holm_p(frame: pd.DataFrame) -> np.ndarray:
    """The smallest Holm-adjusted Wald p of :func:`reports.kinds.tuner_comparison.tuner_mixedlm`
    per study."""
    out = []
    for study in _each(frame):
        p = [e.p_value for e in tuners.tuner_mixedlm(study, TUNERS[0]).estimates]
        out.append(np.nanmin(p) if np.isfinite(p).any() else np.nan)
    return np.array(out)


def budget_mixedlm_p(frame: pd.DataFrame) -> np.ndarray:
    """The mixed model's Wald p (:func:`reports.kinds.step_budget.log2_budget_mixedlm`) per
    study."""
    return np.array(
        [budget.log2_budget_mixedlm(study).estimates[0].p_value for study in _each(frame)]
    )


def rate(p_values: np.ndarray, *, alpha: float = ALPHA) -> tuple[float, float, float, int]:
    """Rejection rate (a NaN p counts as not rejecting) with its exact 95% CI, and the reps."""
    p = np.asarray(p_values, dtype=float)
    rejections = int((p[np.isfinite(p)] < alpha).sum())
    low, high = proportion_confint(rejections, len(p), alpha=0.05, method="beta")
    return rejections / len(p), float(low), float(high), len(p)


def table(n_values=(4, 8, 12, 24), reps: int = 4000, mixed_reps: int = 400, seed: int = 1):
    """Rows ``(analysis, n, rate, ci_low, ci_high, reps)``: every primary and its mixed model."""
    rows = []
    for n in n_values:
        rng = np.random.default_rng([seed, n])
        frame = crossover_null(n, reps, rng)
        rows.append(
            ("crossover primary (sequence-adjusted t)", n, *rate(crossover_primary_p(frame)))
        )
        rows.append(("crossover paired t (n-1 df)", n, *rate(_paired_p(frame))))
        mixed = frame[frame["rep"] < mixed_reps]
        rows.append(("crossover MixedLM Wald (old primary)", n, *rate(crossover_mixedlm_p(mixed))))
        frame = tuner_null(n, reps, rng)
        m = len(TUNERS) - 1
        fwer = tuner_primary_p(frame).min(axis=1) * m
        rows.append(("tuner primary (paired t, Holm; FWER)", n, *rate(fwer)))
        mixed = frame[frame["rep"] < mixed_reps]
        rows.append(
            ("tuner MixedLM Wald, Holm (old; FWER)", n, *rate(tuner_mixedlm_min_holm_p(mixed)))
        )
        frame = budget_null(n, reps, rng)
        rows.append(("budget primary (two-stage slopes t)", n, *rate(budget_primary_p(frame))))
        mixed = frame[frame["rep"] < mixed_reps]
        rows.append(("budget MixedLM Wald (old primary)", n, *rate(budget_mixedlm_p(mixed))))
    return rows


def _paired_p(frame: pd.DataFrame) -> np.ndarray:
    reps = int(frame["rep"].max()) + 1
    table = crossover.paired_differences(frame, reference="A", treatment="B")
    table = table.sort_values("subject_id", kind="stable")
    d = table["difference"].to_numpy(float).reshape(reps, -1)
    return np.asarray(scipy.stats.ttest_1samp(d, 0.0, axis=-1).pvalue)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", default="4,8,12,24")
    parser.add_argument("--reps", type=int, default=4000)
    parser.add_argument("--mixed-reps", type=int, default=400)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    rows = table(tuple(int(n) for n in args.n.split(",")), args.reps, args.mixed_reps, args.seed)
    print("| analysis | n | rejection rate at nominal 0.05 (95% MC CI) | reps |")
    print("|---|---|---|---|")
    for name, n, value, low, high, reps in rows:
        print(f"| {name} | {n} | {value:.3f} ({low:.3f}-{high:.3f}) | {reps} |")
    print(f"({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
