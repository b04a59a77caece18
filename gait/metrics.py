"""Gait metrics over a list of ``StrideRecord``s: the numbers ``kneestudy walk --json`` prints."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from gait.targets import normative_knee_deg, rolled_to_heel_strike

#: Windows of the gait cycle (percent) in which knee features are looked for.
STANCE_WINDOW_PCT = (0, 35)
SWING_WINDOW_PCT = (50, 95)


@dataclass(frozen=True, slots=True)
class KneeSummary:
    """Features of a mean knee curve (degrees, % of cycle)."""

    stance_peak_deg: float
    swing_peak_deg: float
    swing_peak_pct: float
    heel_strike_deg: float
    rmse_vs_normative_deg: float


def knee_rmse_deg(curve_deg: np.ndarray, target_deg: np.ndarray) -> float | np.ndarray:
    """Tracking RMSE of time-normalised knee curves against a target, degrees.

    The one definition of the study's primary outcome (per-stride tracking error).
    The closing 100% sample repeats heel strike, so it is left out: the RMS runs
    over one period of 100 uniform samples (0, 1, ..., 99 %), which makes this the
    square root of eq. (2)'s ``(1/T) ||x - x_bar||^2``.

    Args:
        curve_deg: knee flexion, shape ``(101,)`` or ``(n_strides, 101)``, degrees.
        target_deg: target knee flexion, shape ``(101,)`` (broadcast over strides), degrees.

    Returns:
        A float for one curve, shape ``(n_strides,)`` for several. A curve holding
        NaN (a stride too short to resample) gives NaN.
    """
    error = np.asarray(curve_deg, dtype=float)[..., :-1] - np.asarray(target_deg, dtype=float)[:-1]
    rmse = np.sqrt(np.mean(error**2, axis=-1))
    return float(rmse) if np.ndim(rmse) == 0 else rmse


def knee_summary(mean_curve_deg: np.ndarray, heel_strike_deg: float) -> KneeSummary:
    """Summarise a mean knee curve, shape ``(101,)``, against the normative curve."""
    lo, hi = STANCE_WINDOW_PCT
    slo, shi = SWING_WINDOW_PCT
    swing = mean_curve_deg[slo : shi + 1]
    rmse = float(knee_rmse_deg(mean_curve_deg, normative_knee_deg()))
    return KneeSummary(
        stance_peak_deg=float(np.max(mean_curve_deg[lo : hi + 1])),
        swing_peak_deg=float(np.max(swing)),
        swing_peak_pct=float(slo + np.argmax(swing)),
        heel_strike_deg=float(heel_strike_deg),
        rmse_vs_normative_deg=rmse,
    )


def summarise(records: Sequence[Any], *, elapsed_s: float | None = None) -> dict[str, Any]:
    """Summary of a walk: stride time, speed, GRF and knee features.

    Fallen strides count in ``falls`` and are left out of every other number.
    """
    ok = [r for r in records if not r.fell]
    summary: dict[str, Any] = {"strides": len(records), "falls": len(records) - len(ok)}
    if not ok:
        return summary
    durations = np.array([r.duration_s for r in ok])
    prosthetic = np.array([r.prosthetic_knee_deg for r in ok])
    healthy_hs_pct = np.nanmedian([r.healthy_heel_strike_pct for r in ok])
    healthy = np.array([rolled_to_heel_strike(r.healthy_knee_deg, healthy_hs_pct) for r in ok])
    mean_healthy = healthy.mean(axis=0)
    mean_prosthetic = prosthetic.mean(axis=0)
    summary |= {
        "stride_time_s": {
            "mean": float(durations.mean()),
            "cv": float(durations.std(ddof=1) / durations.mean()) if len(ok) > 1 else 0.0,
        },
        "speed_m_s": float(np.mean([r.speed_m_s for r in ok])),
        "cadence_steps_min": float(120.0 / durations.mean()),
        "grf_peak_bw": float(np.median([r.grf_peak_bw for r in ok])),
        "healthy_knee": asdict(
            knee_summary(
                mean_healthy, float(np.nanmean([r.heel_strike_healthy_knee_deg for r in ok]))
            )
        ),
        "prosthetic_knee": asdict(knee_summary(mean_prosthetic, float(np.mean(prosthetic[:, 0])))),
        "healthy_knee_corr_normative": float(np.corrcoef(mean_healthy, normative_knee_deg())[0, 1]),
        "toe_off_pct": float(np.nanmean([r.toe_off_pct for r in ok])),
    }
    if elapsed_s:
        summary["strides_per_s"] = len(records) / elapsed_s
    return summary
