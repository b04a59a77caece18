"""The time-domain cost weights ``R_s``: their calibration, and how each stage cost tracks eq. (2).

``learning.representation.extrema_cost_matrix`` weights each term of the extrema state (eq. 6) by
the inverse of its naive stride-to-stride variance, ``R_s = c · diag(1 / σ_k²)``, with ``c``
making the mean naive cost equal the mean eq. (2) cost; ``σ_k²`` and ``c`` are shipped as numbers
(``EXTREMA_NAIVE_VARIANCE``, ``EXTREMA_COST_SCALE_DEG2``). This script

1. ``calibrate``: walks the calibration bodies (``EXTREMA_CALIBRATION_BODIES``, seed
   ``EXTREMA_CALIBRATION_SEED``, ``EXTREMA_CALIBRATION_STRIDES`` naive strides each), prints
   ``σ_k²`` and ``c`` as Python to paste into ``learning/representation.py``, and says whether
   the shipped numbers match;
2. ``correlate``: walks naive strides of one subject (default: the default subject, 1.75 m,
   75 kg, male) on the given seeds and prints, per seed and representation, the Pearson
   correlation across strides of the stage cost ``g(s, 0)`` with the squared knee RMSE
   (``gait.metrics.knee_rmse_deg(curve, target)**2``, Winter's target) -- for the time
   representation under the shipped rule and under the rule it replaced (``¼`` on each ``ΔP``,
   ``¼ (θ̄'_rms / 10°)²`` on each ``ΔD``) -- and each term's share of the variance of the time
   cost (``cov(term_k, g) / var(g)``, summing to 1) with its correlation with the squared RMSE.

    python benchmarks/extrema_weights.py calibrate [--strides 200]
    python benchmarks/extrema_weights.py correlate [--seeds 1 2 3] [--strides 150]
"""

from __future__ import annotations

import argparse

import numpy as np

from kneestudy.cohort import Subject
from kneestudy.gait import Walker
from kneestudy.gait.cycle import CYCLE_POINTS
from kneestudy.gait.metrics import knee_rmse_deg
from kneestudy.gait.targets import normative_knee_deg
from kneestudy.learning.features import EXTREMA_NAMES, fourier_coefficients
from kneestudy.learning.representation import (
    ANGLE_UNIT_DEG,
    EXTREMA_CALIBRATION_BODIES,
    EXTREMA_CALIBRATION_SEED,
    EXTREMA_CALIBRATION_STRIDES,
    EXTREMA_COST_SCALE_DEG2,
    EXTREMA_NAIVE_VARIANCE,
    StrideRepresentation,
    calibrate_extrema_weights,
    extrema_cost_matrix,
)

TERM_NAMES = [f"{kind}:{name}" for name in EXTREMA_NAMES for kind in ("dP", "dD")]


def naive_curves(height_m: float, mass_kg: float, sex: str, seed: int, n_strides: int):
    """The prosthetic knee curves of ``n_strides`` naive strides (falls left out), and the falls."""
    walker = Walker(Subject.from_anthropometry(height_m, mass_kg, sex), seed=seed)
    records = [walker.step_stride() for _ in range(n_strides)]
    curves = np.array([r.prosthetic_knee_deg for r in records if not r.fell])
    return curves, sum(r.fell for r in records)


def phase_slope_weights(target_deg: np.ndarray) -> np.ndarray:
    """The replaced ``R_s``: ``¼`` on each ``ΔP``, ``¼ mean(θ̄'²) / (10°)²`` on each ``ΔD``."""
    n_harmonics = (CYCLE_POINTS - 2) // 2
    c = fourier_coefficients(target_deg, n_harmonics, endpoint=True)
    omega = 2.0 * np.pi * np.arange(1, n_harmonics + 1)
    mean_square_slope = 0.5 * np.sum(omega**2 * (c[1::2] ** 2 + c[2::2] ** 2))
    return np.diag(np.tile([0.25, 0.25 * mean_square_slope / ANGLE_UNIT_DEG**2], 4))


def calibrate(args: argparse.Namespace) -> None:
    bodies = []
    for height_m, mass_kg, sex in EXTREMA_CALIBRATION_BODIES:
        curves, falls = naive_curves(height_m, mass_kg, sex, EXTREMA_CALIBRATION_SEED, args.strides)
        print(f"# {height_m:.2f} m {mass_kg:.0f} kg {sex}: {len(curves)} strides, {falls} falls")
        bodies.append(curves)
    variance, scale = calibrate_extrema_weights(bodies)
    print("EXTREMA_NAIVE_VARIANCE: tuple[float, ...] = (")
    for name, value in zip(TERM_NAMES, variance, strict=True):
        print(f"    {value:.8e},  # {name}")
    print(")")
    print(f"EXTREMA_COST_SCALE_DEG2 = {scale:.8e}")
    same = np.allclose(variance, EXTREMA_NAIVE_VARIANCE, rtol=1e-6) and np.isclose(
        scale, EXTREMA_COST_SCALE_DEG2, rtol=1e-6
    )
    print(f"# shipped numbers {'match' if same else 'DIFFER'} (rtol 1e-6)")
    if args.strides != EXTREMA_CALIBRATION_STRIDES:
        print(f"# (shipped calibration uses {EXTREMA_CALIBRATION_STRIDES} strides per body)")


def shares(state: np.ndarray, r_s: np.ndarray, squared_rmse: np.ndarray):
    """Per term: its share of var(g) (cov(term, g) / var(g)) and its correlation with RMSE²."""
    terms = state**2 * np.diag(r_s)
    g = terms.sum(axis=1)
    share = np.array([np.cov(t, g)[0, 1] for t in terms.T]) / np.var(g, ddof=1)
    corr = np.array([np.corrcoef(t, squared_rmse)[0, 1] for t in terms.T])
    return share, corr


def correlate(args: argparse.Namespace) -> None:
    target = normative_knee_deg()
    fourier = StrideRepresentation("fourier", action_dim=1)
    time = StrideRepresentation("time", action_dim=1)
    rules = {"shipped": extrema_cost_matrix(), "replaced": phase_slope_weights(target)}
    print(
        f"subject {args.height:.2f} m {args.mass:.0f} kg {args.sex}, {args.strides} naive strides"
    )
    print("seed strides  r_fourier  r_time(shipped)  r_time(replaced)")
    pooled: dict[str, list] = {"state": [], "squared": []}
    for seed in args.seeds:
        curves, falls = naive_curves(args.height, args.mass, args.sex, seed, args.strides)
        squared = knee_rmse_deg(curves, target) ** 2
        s_f, s_t = fourier.state(curves), time.state(curves)
        g_f = fourier.cost(s_f, np.zeros((len(curves), 1)))
        r = {
            name: np.corrcoef(np.sum(s_t**2 * np.diag(m), 1), squared)[0, 1]
            for name, m in rules.items()
        }
        r_f = np.corrcoef(g_f, squared)[0, 1]
        print(
            f"{seed:4d} {len(curves):7d}  {r_f:9.4f}  {r['shipped']:15.3f}  {r['replaced']:16.3f}"
            + (f"  ({falls} falls left out)" if falls else "")
        )
        pooled["state"].append(s_t)
        pooled["squared"].append(squared)
    state, squared = np.vstack(pooled["state"]), np.concatenate(pooled["squared"])
    print(
        f"\nper term, all seeds pooled ({len(squared)} strides): share of var(g),"
        " corr(term, RMSE²),"
    )
    print("state mean and SD (dP in 10 deg, dD in fraction of cycle)")
    table = {name: shares(state, m, squared) for name, m in rules.items()}
    print(
        f"{'term':28s} {'share shipped':>13s} {'corr':>6s} {'share replaced':>14s} {'corr':>6s}"
        f" {'mean':>8s} {'SD':>7s}"
    )
    for k, name in enumerate(TERM_NAMES):
        print(
            f"{name:28s} {table['shipped'][0][k]:13.3f} {table['shipped'][1][k]:6.2f}"
            f" {table['replaced'][0][k]:14.3f} {table['replaced'][1][k]:6.2f}"
            f" {state[:, k].mean():8.3f} {state[:, k].std(ddof=1):7.4f}"
        )
    for name, m in rules.items():
        g = np.sum(state**2 * np.diag(m), 1)
        print(
            f"time ({name}): mean naive tracking cost {g.mean():.3f}, r pooled "
            f"{np.corrcoef(g, squared)[0, 1]:.3f}"
        )
    print(f"eq. (2) mean naive cost {np.mean(squared) / ANGLE_UNIT_DEG**2:.3f} (10 deg)^2")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    cal = sub.add_parser("calibrate", help="walk the calibration bodies, print sigma^2 and c")
    cal.add_argument("--strides", type=int, default=EXTREMA_CALIBRATION_STRIDES)
    cor = sub.add_parser("correlate", help="stage cost vs squared knee RMSE over naive strides")
    cor.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    cor.add_argument("--strides", type=int, default=150)
    cor.add_argument("--height", type=float, default=1.75)
    cor.add_argument("--mass", type=float, default=75.0)
    cor.add_argument("--sex", default="male")
    args = parser.parse_args()
    calibrate(args) if args.command == "calibrate" else correlate(args)


if __name__ == "__main__":
    main()
