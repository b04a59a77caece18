"""Session outcomes and convergence on sequences with known answers."""

from __future__ import annotations

import numpy as np

from kneestudy.protocols.outcomes import convergence, outcome_strides, window_mean


def test_window_mean_skips_fallen_strides():
    values = [10.0, 1.0, 2.0, 99.0, 3.0]
    fell = [False, False, False, True, False]
    assert list(outcome_strides(fell, 3)) == [1, 2, 4]
    assert window_mean(values, fell, 3) == 2.0
    assert np.isnan(window_mean([1.0], [True], 5))


def test_an_exponential_decay_converges_where_it_enters_the_band():
    n, window, tolerance = 400, 20, 0.05
    t = np.arange(n)
    values = 10.0 + 20.0 * np.exp(-t / 30.0)
    result = convergence(values, [False] * n, window=window, tolerance=tolerance)
    assert result.converged
    plateau = values[-window:].mean()
    rolling = np.convolve(values, np.ones(window) / window, mode="valid")
    inside = np.abs(rolling - plateau) <= tolerance * plateau
    first_end = int(np.argmax(inside)) + window  # 1-based stride ending the first good window
    assert inside[first_end - window :].all()
    assert result.converged_stride == first_end
    assert np.isclose(result.plateau, plateau)


def test_a_run_still_drifting_at_the_end_is_censored():
    n = 200
    values = np.linspace(30.0, 10.0, n)
    result = convergence(values, [False] * n, window=20, tolerance=0.01)
    assert not result.converged
    assert result.converged_stride == n


def test_a_flat_run_converges_at_its_first_window():
    result = convergence(np.full(100, 5.0), [False] * 100, window=10, tolerance=0.05)
    assert (result.converged, result.converged_stride) == (True, 10)


def test_too_short_runs_are_censored():
    result = convergence(np.full(15, 5.0), [False] * 15, window=10, tolerance=0.05)
    assert (result.converged, result.converged_stride) == (False, 15)
