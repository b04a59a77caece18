"""Target knee trajectories over the gait cycle (101 points, 0-100%, degrees).

* ``normative_knee_deg()``: the healthy knee flexion curve of Winter (2009),
  Appendix A.1 (see ``gait/data/README.md`` for its provenance), resampled from
  every 2% to every 1% with a periodic cubic spline.
* ``contralateral_knee_deg(walker)``: the subject's own healthy-knee curve under the
  naive prosthetic controller (mean over strides).
"""

from __future__ import annotations

from functools import cache
from importlib import resources
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from kneestudy.gait.cycle import CYCLE_PCT


@cache
def _normative_table() -> np.ndarray:
    with resources.files("kneestudy.gait").joinpath("data/winter_knee.csv").open("r") as handle:
        return np.loadtxt(handle, delimiter=",", skiprows=1)


def normative_knee_deg() -> np.ndarray:
    """Winter's healthy knee flexion, shape ``(101,)``, degrees at 0, 1, ..., 100% of the cycle."""
    table = _normative_table()
    pct, knee = table[:, 0], table[:, 1].copy()
    # Heel strike to heel strike: close the cycle exactly for a periodic spline.
    knee[-1] = knee[0] = 0.5 * (knee[0] + knee[-1])
    return CubicSpline(pct, knee, bc_type="periodic")(CYCLE_PCT)


def rolled_to_heel_strike(curve_deg: np.ndarray, heel_strike_pct: float) -> np.ndarray:
    """Shift a ``(101,)`` cycle curve so that ``heel_strike_pct`` becomes 0% (periodic).

    Strides are recorded from prosthetic heel strike; the healthy knee's own cycle
    starts at the healthy heel strike, part-way through.
    """
    period = np.asarray(curve_deg)[:-1]
    rolled = np.roll(period, -(round(heel_strike_pct) % 100))
    return np.append(rolled, rolled[0])


def contralateral_knee_deg(walker: Any, n_strides: int = 20) -> np.ndarray:
    """The subject's own healthy-knee curve under the naive controller, shape ``(101,)``.

    Walks ``walker`` (a ``gait.Walker``) ``n_strides`` strides with the naive
    prosthetic controller and averages the healthy knee over its own gait cycle
    (from healthy heel strike); fallen strides are left out.

    Raises:
        RuntimeError: every stride fell.
    """
    records = [r for r in walker.walk(n_strides) if not r.fell]
    if not records:
        raise RuntimeError("the walker fell on every stride; no contralateral target")
    heel_strike_pct = float(np.nanmedian([r.healthy_heel_strike_pct for r in records]))
    return np.mean(
        [rolled_to_heel_strike(r.healthy_knee_deg, heel_strike_pct) for r in records], axis=0
    )
