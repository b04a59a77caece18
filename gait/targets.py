"""Target knee trajectories over the gait cycle (101 points, 0-100%, degrees).

* ``normative_knee_deg()``: the healthy knee flexion curve of Winter (2009),
  Appendix A.1 (see ``gait/data/README.md`` for its provenance), resampled from
  every 2% to every 1% with a periodic cubic spline. The resampled curve is shipped
  (``gait/data/winter_knee_1pct.csv``, written by ``python -m kneestudy.gait.targets``),
  so that walking imports no ``scipy.interpolate`` (which imports ``scipy.optimize``,
  about 0.8 s of CPU in every worker process) and the target does not move with the
  installed SciPy; a test checks it against the spline.
* ``contralateral_knee_deg(walker)``: the subject's own healthy-knee curve under the
  naive prosthetic controller (mean over strides).
"""

from __future__ import annotations

import sys
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from kneestudy.gait.cycle import CYCLE_PCT

#: Winter's samples every 2 % (the source) and the curve resampled to every 1 % (shipped).
SOURCE_FILE, RESAMPLED_FILE = "winter_knee.csv", "winter_knee_1pct.csv"


def _table(name: str) -> np.ndarray:
    with resources.files("kneestudy.gait").joinpath(f"data/{name}").open("r") as handle:
        return np.loadtxt(handle, delimiter=",", skiprows=1)


@cache
def _resampled_knee_deg() -> np.ndarray:
    knee = _table(RESAMPLED_FILE)[:, 1]
    knee.setflags(write=False)
    return knee


def normative_knee_deg() -> np.ndarray:
    """Winter's healthy knee flexion, shape ``(101,)``, degrees at 0, 1, ..., 100% of the cycle
    (a new array each call; the shipped resampling of :func:`resample_normative_knee_deg`)."""
    return _resampled_knee_deg().copy()


def resample_normative_knee_deg() -> np.ndarray:
    """Winter's 2 % samples resampled to every 1 % with a periodic cubic spline (SciPy),
    shape ``(101,)``, degrees: how the shipped ``winter_knee_1pct.csv`` is made."""
    from scipy.interpolate import CubicSpline  # only to remake the shipped table

    table = _table(SOURCE_FILE)
    pct, knee = table[:, 0], table[:, 1].copy()
    # Heel strike to heel strike: close the cycle exactly for a periodic spline.
    knee[-1] = knee[0] = 0.5 * (knee[0] + knee[-1])
    return CubicSpline(pct, knee, bc_type="periodic")(CYCLE_PCT)


def write_resampled_table(path: Path) -> Path:
    """Write :func:`resample_normative_knee_deg` to ``path`` as CSV, each value in full
    (``repr``, so that it reads back to the same float); returns ``path``."""
    knee = resample_normative_knee_deg().tolist()
    rows = [f"{pct:g},{value!r}" for pct, value in zip(CYCLE_PCT, knee, strict=True)]
    path.write_text("gait_cycle_pct,knee_flexion_deg\n" + "\n".join(rows) + "\n", encoding="utf-8")
    return path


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


if __name__ == "__main__":
    written = write_resampled_table(Path(__file__).with_name("data") / RESAMPLED_FILE)
    print(f"wrote {written}", file=sys.stderr)
