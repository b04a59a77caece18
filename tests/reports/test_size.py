"""The primaries keep their size: synthetic studies under a true null, no walker.

Every subject has its own effect (~ N(0, tau²), tau equal to the residual SD), on top of subject
levels, period effects that are not linear and within-subject noise
(``tests/reports/size_simulation.py``). At 4, 8 and 16 subjects each primary rejects at most
5% + 2 Monte-Carlo SEs of the studies; the family of a tuner comparison's Holm-adjusted
contrasts rejects some true null at most that often. (The mixed models' rates, which these
primaries replaced, are in the README's table; they are not asserted here.)
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from statsmodels.stats.multitest import multipletests

from kneestudy.reports.kinds import blinded_crossover as crossover
from kneestudy.reports.kinds import step_budget as budget
from kneestudy.reports.kinds import tuner_comparison as tuners
from tests.reports import size_simulation as sim

#: Studies per number of subjects: Monte-Carlo SE 0.004 at a rate of 0.05.
REPS = 3000
N_SUBJECTS = (4, 8, 16)


def _at_most_nominal(rejected: np.ndarray) -> None:
    rate = float(np.mean(rejected))
    se = math.sqrt(0.05 * 0.95 / len(rejected))
    assert rate <= 0.05 + 2 * se, f"rejection rate {rate:.4f} over {len(rejected)} studies"


@pytest.mark.parametrize("n", N_SUBJECTS)
def test_the_crossover_primary_keeps_its_size(n):
    frame = sim.crossover_null(n, REPS, np.random.default_rng([11, n]))
    p = sim.crossover_primary_p(frame)
    assert np.isfinite(p).all()
    _at_most_nominal(p < 0.05)


@pytest.mark.parametrize("n", N_SUBJECTS)
def test_the_tuner_primary_keeps_its_family_wise_size(n):
    frame = sim.tuner_null(n, REPS, np.random.default_rng([12, n]))
    p = sim.tuner_primary_p(frame)  # (reps, contrasts), unadjusted
    # Holm rejects some contrast exactly when its first step does: min p < alpha / m.
    _at_most_nominal(p.min(axis=1) * p.shape[1] < 0.05)
    for column in p.T:  # and each contrast on its own
        _at_most_nominal(column < 0.05)


@pytest.mark.parametrize("n", N_SUBJECTS)
def test_the_step_budget_primary_keeps_its_size(n):
    frame = sim.budget_null(n, REPS, np.random.default_rng([13, n]))
    _at_most_nominal(sim.budget_primary_p(frame) < 0.05)


def test_the_vectorised_primaries_are_the_reports_analyses():
    """The simulation's fast path gives each study the p-value its report would print."""
    rng = np.random.default_rng(3)
    frame = sim.crossover_null(6, 5, rng)
    fast = sim.crossover_primary_p(frame)
    for rep, study in frame.groupby("rep"):
        table = crossover.paired_differences(study, reference="A", treatment="B")
        (estimate,) = crossover.arm_effect(table, contrast="B - A").estimates
        assert estimate.p_value == pytest.approx(fast[rep], rel=1e-10)
    frame = sim.tuner_null(5, 5, rng)
    fast = sim.tuner_primary_p(frame)
    for rep, study in frame.groupby("rep"):
        result = tuners.paired_contrasts(study, "naive")
        holm = multipletests(fast[rep], method="holm")[1]
        for tuner, p_value in zip(sim.TUNERS[1:], holm, strict=True):
            assert result[f"tuner_{tuner}_vs_naive"].p_value == pytest.approx(p_value, rel=1e-10)
    frame = sim.budget_null(5, 5, rng)
    fast = sim.budget_primary_p(frame)
    for rep, study in frame.groupby("rep"):
        (estimate,) = budget.log2_budget_two_stage(study).estimates
        assert estimate.p_value == pytest.approx(fast[rep], rel=1e-10)


def test_the_null_studies_have_the_structure_they_claim():
    frame = sim.crossover_null(4, 2, np.random.default_rng(0))
    assert len(frame) == 2 * 4 * 4 and frame["subject_id"].nunique() == 8
    first = frame[frame["subject_id"] == 0].sort_values("period")
    assert "".join(first["arm"]) == first["sequence"].iloc[0] == "ABBA"
    tuner = sim.tuner_null(3, 2, np.random.default_rng(0))
    per_subject = tuner.groupby("subject_id")
    assert (per_subject["tuner"].nunique() == 3).all()
    assert (per_subject["session"].apply(lambda s: sorted(s) == [1, 2, 3])).all()
    steps = sim.budget_null(3, 2, np.random.default_rng(0))
    assert isinstance(steps, pd.DataFrame)
    assert set(steps["budget_strides"]) == set(sim.BUDGETS)
