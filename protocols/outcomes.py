"""Session-level outcomes computed from per-stride values: the window mean and convergence.

Per-stride tracking RMSE itself is :func:`gait.metrics.knee_rmse_deg`; these functions only
aggregate a session's strides. Strides that fell or stalled never count toward an outcome: their
curves are those of a fall or of standing, not of walking (the callers pass which strides are
excluded).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


def outcome_strides(excluded: Sequence[bool], window: int) -> np.ndarray:
    """Indices of the last ``window`` strides of a session that are not excluded, in order.

    Args:
        excluded: per stride, whether it is kept out of outcomes (it fell or stalled), shape
            ``(n_strides,)``.
        window: how many strides the outcome averages.

    Returns:
        Integer indices, shape ``(min(window, n_ok),)``.
    """
    ok = np.flatnonzero(~np.asarray(excluded, dtype=bool))
    return ok[-window:] if window > 0 else ok[:0]


def window_mean(values: Sequence[float], excluded: Sequence[bool], window: int) -> float:
    """Mean of ``values`` over the last ``window`` strides not excluded (NaN if there are none)."""
    chosen = outcome_strides(excluded, window)
    if chosen.size == 0:
        return float("nan")
    selected = np.asarray(values, dtype=float)[chosen]
    finite = selected[np.isfinite(selected)]
    return float(np.mean(finite)) if finite.size else float("nan")


@dataclass(frozen=True, slots=True)
class Convergence:
    """When a learning run converged.

    Attributes:
        converged_stride: the first stride (1-based count of strides walked) from which the
            rolling mean stays within the band around the plateau; the strides walked if
            censored.
        converged: ``False`` when censored (never settled before the final window).
        plateau: the run's final plateau, the mean over its last ``window`` strides not excluded
            (that neither fell nor stalled).
    """

    converged_stride: int
    converged: bool
    plateau: float


def convergence(
    values: Sequence[float], excluded: Sequence[bool], *, window: int, tolerance: float
) -> Convergence:
    """The stride at which a run's rolling metric settles within ``tolerance`` of its plateau.

    The rolling metric at stride ``t`` (1-based, ``t >= window``) is the mean over strides
    ``t - window + 1 .. t`` of ``values``, excluded strides left out. The plateau is the mean over
    the last ``window`` strides not excluded. The run has converged at the first ``s`` from which
    ``|rolling(t) - plateau| <= tolerance × |plateau|`` for every ``t >= s``. The rolling mean
    always reaches the plateau at the last stride, so convergence must be shown before the final
    window: if ``s > n - window``, the run is censored at ``n``.

    Args:
        values: per-stride metric, shape ``(n,)``.
        excluded: per stride, whether it is kept out (it fell or stalled), shape ``(n,)``.
        window: rolling window, strides.
        tolerance: relative band around the plateau.

    Returns:
        The convergence stride, whether it converged, and the plateau.
    """
    x = np.asarray(values, dtype=float).copy()
    x[np.asarray(excluded, dtype=bool) | ~np.isfinite(x)] = np.nan
    n = x.size
    plateau = window_mean(values, excluded, window)
    if n < 2 * window or not np.isfinite(plateau):
        return Convergence(n, False, plateau)
    ok = np.isfinite(x)
    sums = np.concatenate([[0.0], np.cumsum(np.where(ok, x, 0.0))])
    counts = np.concatenate([[0], np.cumsum(ok)])
    ends = np.arange(window, n + 1)
    count = counts[ends] - counts[ends - window]
    with np.errstate(invalid="ignore", divide="ignore"):
        rolling = (sums[ends] - sums[ends - window]) / count
    inside = np.abs(rolling - plateau) <= tolerance * abs(plateau)
    inside &= count > 0
    outside = np.flatnonzero(~inside)
    first = window if outside.size == 0 else int(ends[outside[-1]]) + 1
    if first > n - window:
        return Convergence(n, False, plateau)
    return Convergence(first, True, plateau)
