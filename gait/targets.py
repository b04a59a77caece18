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

CYCLE_PCT = np.linspace(0.0, 100.0, 101)


@cache
def _normative_table() -> np.ndarray:
    with resources.files("gait").joinpath("data/winter_knee.csv").open("r") as handle:
        return np.loadtxt(handle, delimiter=",", skiprows=1)


def normative_knee_deg() -> np.ndarray:
    """Winter's healthy knee flexion, shape ``(101,)``, degrees at 0, 1, ..., 100% of the cycle."""
    table = _normative_table()
    pct, knee = table[:, 0], table[:, 1].copy()
    # Heel strike to heel strike: close the cycle exactly for a periodic spline.
    knee[-1] = knee[0] = 0.5 * (knee[0] + knee[-1])
    return CubicSpline(pct, knee, bc_type="periodic")(CYCLE_PCT)


def contralateral_knee_deg(walker: Any, n_strides: int = 20) -> np.ndarray:
    """The subject's healthy-knee mean curve over ``n_strides`` naive strides, shape ``(101,)``.

    Walks ``walker`` (a ``gait.Walker``) with the naive prosthetic controller;
    fallen strides are left out.
    """
    records = [r for r in walker.walk(n_strides) if not r.fell]
    if not records:
        raise RuntimeError("the walker fell on every stride; no contralateral target")
    return np.mean([r.healthy_knee_deg for r in records], axis=0)
