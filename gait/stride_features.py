"""Per-stride gait features: what a gait lab would measure on each stride of a walk.

The features and their units are the columns of the study folder's ``gait_features.csv``
(``infra.study_folder.GAIT_FEATURE_COLUMNS``, the one list of them).

:func:`stride_features` reads one ``gait.StrideRecord`` with the definitions of
:mod:`gait.metrics` (which summarises mean curves): knee features by
:func:`gait.metrics.knee_summary`, GRF features by :func:`gait.metrics.foot_summary`, contact by
:func:`gait.metrics.contact_end_pct`. The prosthetic side is read on the stride's own cycle
(prosthetic heel strike at 0%); the healthy side on its own, the curves rolled to the healthy
heel strike. A stride that fell has every feature NaN.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from kneestudy.gait.metrics import (
    SCUFF_THRESHOLD_BW,
    contact_end_pct,
    double_support_pct,
    foot_summary,
    knee_summary,
)
from kneestudy.gait.targets import rolled_to_heel_strike
from kneestudy.infra.study_folder import GAIT_FEATURE_COLUMNS, names

#: The feature names, in column order: the columns of ``gait_features.csv`` after its keys.
FEATURE_NAMES: tuple[str, ...] = names(GAIT_FEATURE_COLUMNS)


def stride_features(record: Any) -> dict[str, float]:
    """The features of one stride, :data:`FEATURE_NAMES` (every value NaN if it fell).

    Args:
        record: a ``gait.StrideRecord``.

    Returns:
        ``{name: value}`` in :data:`FEATURE_NAMES` order; floats, NaN where undefined (a
        missing GRF peak, a toe-off not detected).
    """
    if record.fell:
        return dict.fromkeys(FEATURE_NAMES, math.nan)
    out: dict[str, float] = {
        "stride_time_s": float(record.duration_s),
        "speed_m_s": float(record.speed_m_s),
        "cadence_steps_min": 120.0 / float(record.duration_s),
        "double_support_pct": double_support_pct(record.grf_prosthetic_bw, record.grf_healthy_bw),
        "prosthetic_toe_off_pct": float(record.toe_off_pct),
    }
    prosthetic_stance = contact_end_pct(record.grf_prosthetic_bw)
    out |= _side(
        "prosthetic",
        knee=np.asarray(record.prosthetic_knee_deg, dtype=float),
        heel_strike_deg=float(record.prosthetic_knee_deg[0]),
        hip=np.asarray(record.prosthetic_hip_deg, dtype=float),
        grf=np.asarray(record.grf_prosthetic_smooth_bw, dtype=float),
        stance_pct=prosthetic_stance,
    )
    hs_pct = float(record.healthy_heel_strike_pct)
    if math.isfinite(hs_pct):
        # The intact foot lands part-way through the prosthetic cycle and leaves in the next.
        healthy_stance = 100.0 - hs_pct + contact_end_pct(record.grf_healthy_bw)
        out |= _side(
            "healthy",
            knee=rolled_to_heel_strike(record.healthy_knee_deg, hs_pct),
            heel_strike_deg=float(record.heel_strike_healthy_knee_deg),
            hip=rolled_to_heel_strike(record.healthy_hip_deg, hs_pct),
            grf=rolled_to_heel_strike(record.grf_healthy_smooth_bw, hs_pct),
            stance_pct=healthy_stance,
        )
    else:
        out |= {name: math.nan for name in FEATURE_NAMES if name.startswith("healthy_")}
    out["stance_asymmetry_pct"] = out["healthy_stance_pct"] - out["prosthetic_stance_pct"]
    out["grf_peak_asymmetry_bw"] = _larger_peak(out, "healthy") - _larger_peak(out, "prosthetic")
    swing_grf = float(record.swing_grf_max_bw)
    out["min_toe_clearance_mm"] = float(record.min_toe_clearance_mm)
    out["swing_grf_max_bw"] = swing_grf
    # As ``gait.metrics.summarise`` counts it: no mid-swing window (no toe-off) is a scuff.
    out["scuff"] = 0.0 if swing_grf <= SCUFF_THRESHOLD_BW else 1.0
    return {name: float(out[name]) for name in FEATURE_NAMES}


def _side(
    side: str,
    *,
    knee: np.ndarray,
    heel_strike_deg: float,
    hip: np.ndarray,
    grf: np.ndarray,
    stance_pct: float,
) -> dict[str, float]:
    knees = knee_summary(knee, heel_strike_deg)
    foot = foot_summary(grf, stance_pct)
    return {
        f"{side}_stance_pct": stance_pct,
        f"{side}_knee_stance_flexion_deg": knees.stance_flexion_deg,
        f"{side}_knee_stance_peak_deg": knees.stance_peak_deg,
        f"{side}_knee_stance_peak_pct": knees.stance_peak_pct,
        f"{side}_knee_swing_peak_deg": knees.swing_peak_deg,
        f"{side}_knee_swing_peak_pct": knees.swing_peak_pct,
        f"{side}_knee_heel_strike_deg": knees.heel_strike_deg,
        f"{side}_hip_flexion_peak_deg": float(np.max(hip)),
        f"{side}_hip_extension_peak_deg": float(np.min(hip)),
        f"{side}_grf_heel_transient_bw": foot.grf_heel_transient_bw,
        f"{side}_grf_loading_peak_bw": foot.grf_loading_peak_bw,
        f"{side}_grf_valley_bw": foot.grf_valley_bw,
        f"{side}_grf_pushoff_peak_bw": foot.grf_pushoff_peak_bw,
    }


def _larger_peak(features: dict[str, float], side: str) -> float:
    peaks = [features[f"{side}_grf_loading_peak_bw"], features[f"{side}_grf_pushoff_peak_bw"]]
    finite = [p for p in peaks if math.isfinite(p)]
    return max(finite) if finite else math.nan
