"""Subject mixed models: what decides that one cannot be estimated."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from kneestudy.reports.mixed import fit_subject_mixedlm

FORMULA = "y ~ C(arm) + C(period) + C(sequence)"


def _crossover(n_subjects: int, *, seed: int = 0) -> pd.DataFrame:
    """One session per period, subjects alternating between sequences AB and BA."""
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n_subjects):
        sequence = "AB" if i % 2 == 0 else "BA"
        for period, arm in enumerate(sequence, start=1):
            rows.append(
                {
                    "subject_id": f"S{i:03d}",
                    "arm": arm,
                    "period": period,
                    "sequence": sequence,
                    "y": 10.0 + (arm == "B") * 0.5 + rng.normal(0.0, 0.3),
                }
            )
    return pd.DataFrame(rows)


@pytest.mark.parametrize("seed", range(5))
def test_two_subjects_in_two_sequences_leave_no_residual_and_are_not_estimable(seed):
    """4 sessions, fixed effects and subjects of rank 4: decided from the design, whatever the
    numbers (statsmodels alone raises or returns a non-converged fit depending on rounding)."""
    result = fit_subject_mixedlm(FORMULA, _crossover(2, seed=seed), slope=None)
    assert result.fit is None
    assert "no residual degree of freedom (4 sessions" in str(result.error)


def test_four_subjects_in_two_sequences_are_fitted():
    result = fit_subject_mixedlm(FORMULA, _crossover(4), slope=None)
    assert result.fit is not None and result.error is None
