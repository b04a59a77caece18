"""Gait metrics over a list of ``StrideRecord``s: the numbers ``kneestudy walk --json`` prints.

Curves are on the 101-point gait cycle (0, 1, ..., 100%). The prosthetic side's cycle starts
at prosthetic heel strike, as the records do; the healthy side's features are read on its own
cycle, the records' curves rolled so that the healthy heel strike is at 0%
(:func:`gait.targets.rolled_to_heel_strike`, periodic).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from kneestudy.gait.controller import CONTACT_THRESHOLD_BW
from kneestudy.gait.targets import normative_knee_deg, rolled_to_heel_strike

#: Windows of the gait cycle (percent) in which knee features are looked for. The stance
#: window starts at heel strike: its first samples still carry the end of the previous swing.
STANCE_WINDOW_PCT = (0, 40)
SWING_WINDOW_PCT = (50, 95)
#: Loading-response flexion (a stance peak above the lowest angle before it) below this, deg,
#: counts as none: the mean curve's noise is a few tenths of a degree, a human's loading
#: response 10-20 degrees.
LOADING_FLEXION_MIN_DEG = 1.0
#: A stride that does not fall but moves forward slower than this, m/s, is a stall: the walker
#: shuffles or stands in place, it does not walk. The slowest household ambulators walk about
#: 0.4 m/s (Perry et al. 1995, Stroke 26:982), transfemoral prosthesis users 0.6-1.1 m/s; a
#: tenth of a metre per second is well below any walking a gait lab would score.
STALL_SPEED_M_S = 0.1
#: A stride scuffs when the prosthetic foot's vertical GRF in swing exceeds this, body weights.
SCUFF_THRESHOLD_BW = 0.02
#: Parts of a foot's stance (fractions of its duration) in which the GRF features are looked
#: for: the heel-strike transient, the loading (weight acceptance) peak, the push-off peak.
HEEL_TRANSIENT_STANCE = (0.0, 0.05)
LOADING_PEAK_STANCE = (0.05, 0.5)
PUSHOFF_PEAK_STANCE = (0.5, 1.0)


@dataclass(frozen=True, slots=True)
class KneeSummary:
    """Features of a mean knee curve over its own gait cycle.

    Attributes:
        stance_peak_deg: loading-response flexion peak, deg (see :func:`stance_peak`): the
            largest rise above the lowest angle before it, within ``STANCE_WINDOW_PCT``. A
            knee with less than ``LOADING_FLEXION_MIN_DEG`` of such flexion has no peak; this
            is then the lowest angle it reached in the window (its stance extension).
        stance_peak_pct: where the stance peak is, % of the cycle (NaN: no loading flexion).
        stance_flexion_deg: the loading-response flexion, the stance peak minus the lowest
            angle before it, deg (0: none).
        swing_peak_deg: largest flexion within ``SWING_WINDOW_PCT``, deg.
        swing_peak_pct: where the swing peak is, % of the cycle.
        heel_strike_deg: knee angle at heel strike, deg.
        rmse_vs_normative_deg: RMSE against Winter's normative curve, deg.
    """

    stance_peak_deg: float
    stance_peak_pct: float
    stance_flexion_deg: float
    swing_peak_deg: float
    swing_peak_pct: float
    heel_strike_deg: float
    rmse_vs_normative_deg: float


@dataclass(frozen=True, slots=True)
class FootSummary:
    """Features of a foot's mean vertical GRF (20 ms moving average) over its own stance.

    Percentages of the foot's own gait cycle (0 at its heel strike); GRF in body weights.
    A peak is the largest local maximum of the curve inside its part of the stance (NaN when
    that part holds none, e.g. a GRF that rises monotonically into push-off has no loading
    peak).

    Attributes:
        stance_pct: heel strike to toe-off (the first time the raw GRF falls to the
            0.05 BW contact threshold, interpolated on the 1% grid), % of the cycle; the
            mean over strides.
        grf_heel_transient_bw: largest GRF within the first 5% of the stance (the rising
            edge's value there when there is no transient).
        grf_loading_peak_bw: loading (weight-acceptance) peak, within 5-50% of the stance.
        grf_loading_peak_pct: where the loading peak is, % of the cycle.
        grf_pushoff_peak_bw: push-off peak, within 50-100% of the stance.
        grf_pushoff_peak_pct: where the push-off peak is, % of the cycle.
        grf_valley_bw: mid-stance minimum between the two peaks (NaN if either is missing).
    """

    stance_pct: float
    grf_heel_transient_bw: float
    grf_loading_peak_bw: float
    grf_loading_peak_pct: float
    grf_pushoff_peak_bw: float
    grf_pushoff_peak_pct: float
    grf_valley_bw: float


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


def stride_stalled(speed_m_s: float, fell: bool) -> bool:
    """Whether a stride that did not fall stalled (moved slower than ``STALL_SPEED_M_S``)."""
    return not fell and not speed_m_s >= STALL_SPEED_M_S


def stance_peak(curve_deg: np.ndarray) -> tuple[float, float, float]:
    """Loading-response flexion peak of a knee curve over its own cycle.

    At heel strike the knee still carries the end of swing; it first extends, then (in a
    healthy knee) flexes under load. Within ``STANCE_WINDOW_PCT``, the flexion at each
    sample is its angle minus the lowest angle since heel strike; the peak is the sample
    with the largest flexion. Below ``LOADING_FLEXION_MIN_DEG`` there is no loading
    response (a knee locked straight in stance): the "peak" is then the lowest angle reached.
    Winter's normative curve gives 15.6 deg at 14%; a knee that extends to 0 deg and stays
    there gives 0 deg and no position.

    Args:
        curve_deg: knee flexion, shape ``(101,)``, deg at 0, 1, ..., 100% of the cycle.

    Returns:
        ``(peak_deg, peak_pct, flexion_deg)``: the peak (or lowest) angle, deg; its position,
        % of the cycle (NaN without loading flexion); the flexion above the lowest angle
        before it, deg (0.0 without loading flexion).
    """
    lo, hi = STANCE_WINDOW_PCT
    window = np.asarray(curve_deg, dtype=float)[lo : hi + 1]
    lowest_so_far = np.minimum.accumulate(window)
    flexion = window - lowest_so_far
    i = int(np.argmax(flexion))
    if not flexion[i] >= LOADING_FLEXION_MIN_DEG:
        return float(lowest_so_far[-1]), math.nan, 0.0
    return float(window[i]), float(lo + i), float(flexion[i])


def knee_summary(mean_curve_deg: np.ndarray, heel_strike_deg: float) -> KneeSummary:
    """Summarise a mean knee curve, shape ``(101,)``, against the normative curve."""
    slo, shi = SWING_WINDOW_PCT
    swing = mean_curve_deg[slo : shi + 1]
    rmse = float(knee_rmse_deg(mean_curve_deg, normative_knee_deg()))
    peak_deg, peak_pct, flexion_deg = stance_peak(mean_curve_deg)
    return KneeSummary(
        stance_peak_deg=peak_deg,
        stance_peak_pct=peak_pct,
        stance_flexion_deg=flexion_deg,
        swing_peak_deg=float(np.max(swing)),
        swing_peak_pct=float(slo + np.argmax(swing)),
        heel_strike_deg=float(heel_strike_deg),
        rmse_vs_normative_deg=rmse,
    )


def contact_end_pct(grf_bw: np.ndarray, start_pct: float = 0.0) -> float:
    """When a foot's raw GRF first falls to the contact threshold, % of the cycle.

    Args:
        grf_bw: vertical GRF over the cycle, shape ``(101,)``, body weights.
        start_pct: where to start looking, % of the cycle.

    Returns:
        The crossing, linearly interpolated between the 1% samples; ``start_pct`` if the
        foot is not loaded there; NaN if it stays loaded to the end of the cycle.
    """
    grf = np.asarray(grf_bw, dtype=float)
    first = math.ceil(start_pct)
    unloaded = np.flatnonzero(grf[first:] <= CONTACT_THRESHOLD_BW)
    if len(unloaded) == 0:
        return math.nan
    k = first + int(unloaded[0])
    if k == first:
        return float(start_pct)
    before, after = grf[k - 1], grf[k]
    return float(k - 1 + (before - CONTACT_THRESHOLD_BW) / (before - after))


def double_support_pct(grf_a_bw: np.ndarray, grf_b_bw: np.ndarray) -> float:
    """Share of the cycle with both feet above the contact threshold, %.

    Args:
        grf_a_bw, grf_b_bw: raw vertical GRF of each foot over the same cycle, shape
            ``(101,)``, body weights.

    Returns:
        Percentage of the samples 0, 1, ..., 99% (100% repeats 0%) with both feet loaded.
    """
    a = np.asarray(grf_a_bw, dtype=float)[:-1] > CONTACT_THRESHOLD_BW
    b = np.asarray(grf_b_bw, dtype=float)[:-1] > CONTACT_THRESHOLD_BW
    return 100.0 * float(np.mean(a & b))


def _largest_local_max(curve: np.ndarray, lo: int, hi: int) -> tuple[float, float]:
    """Largest local maximum of ``curve`` at indices ``lo..hi-1`` (value, index); NaN if none.

    A local maximum rises from its left neighbour and does not fall to its right one, so a
    plateau counts once; neighbours are read outside the range too.
    """
    best_value, best_index = -math.inf, math.nan
    for i in range(max(lo, 1), min(hi, len(curve) - 1)):
        if curve[i] > curve[i - 1] and curve[i] >= curve[i + 1] and curve[i] > best_value:
            best_value, best_index = float(curve[i]), float(i)
    if math.isnan(best_index):
        return math.nan, math.nan
    return best_value, best_index


def foot_summary(mean_curve_bw: np.ndarray, stance_pct: float) -> FootSummary:
    """GRF features of a foot's mean smoothed GRF over its own cycle.

    Args:
        mean_curve_bw: the foot's mean 20 ms moving-average vertical GRF, shape ``(101,)``,
            body weights, 0% at the foot's heel strike.
        stance_pct: the foot's stance duration, % of the cycle.

    Returns:
        The features; all NaN but ``stance_pct`` if the stance is unknown.
    """
    curve = np.asarray(mean_curve_bw, dtype=float)
    nan = math.nan
    if not (math.isfinite(stance_pct) and stance_pct > 0):
        return FootSummary(stance_pct, nan, nan, nan, nan, nan, nan)

    def part(bounds: tuple[float, float]) -> tuple[int, int]:
        # Indices i with lo <= i / stance < hi, as a range [first, stop); the last part
        # keeps its end (toe-off).
        lo, hi = bounds
        stop = math.floor(stance_pct) + 1 if hi >= 1.0 else math.ceil(hi * stance_pct)
        return math.ceil(lo * stance_pct), stop

    heel_lo, heel_hi = part(HEEL_TRANSIENT_STANCE)
    heel_transient = float(np.max(curve[heel_lo : max(heel_hi, heel_lo + 1)]))
    loading, loading_i = _largest_local_max(curve, *part(LOADING_PEAK_STANCE))
    pushoff, pushoff_i = _largest_local_max(curve, *part(PUSHOFF_PEAK_STANCE))
    valley = nan
    if math.isfinite(loading_i) and math.isfinite(pushoff_i):
        valley = float(np.min(curve[int(loading_i) : int(pushoff_i) + 1]))
    return FootSummary(
        stance_pct=float(stance_pct),
        grf_heel_transient_bw=heel_transient,
        grf_loading_peak_bw=loading,
        grf_loading_peak_pct=loading_i,
        grf_pushoff_peak_bw=pushoff,
        grf_pushoff_peak_pct=pushoff_i,
        grf_valley_bw=valley,
    )


def _mean_or_nan(values: Sequence[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if finite else math.nan


def _median_or_nan(values: Sequence[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.median(finite)) if finite else math.nan


def summarise(records: Sequence[Any], *, elapsed_s: float | None = None) -> dict[str, Any]:
    """Summary of a walk: stride time, speed, GRF, knee and foot features.

    Fallen strides count in ``falls`` and are left out of every other number. Keys:

    * ``strides``, ``falls``; ``stride_time_s`` (``mean``, ``cv``), ``speed_m_s``,
      ``cadence_steps_min``; ``strides_per_s`` (with ``elapsed_s``).
    * ``grf_peak_bw``: median over strides of the larger per-foot peak of the 20 ms
      moving-average vertical GRF, body weights.
    * ``healthy_knee``, ``prosthetic_knee``: :class:`KneeSummary` of the mean curve of each
      knee over its own cycle; ``healthy_knee_corr_normative``: correlation of the mean
      healthy knee with Winter's curve.
    * ``toe_off_pct``: mean prosthetic toe-off (the controller's), % of the cycle.
    * ``double_support_pct``: mean share of the prosthetic cycle with both feet above the
      0.05 BW contact threshold, % (:func:`double_support_pct` of the raw GRF curves).
    * ``swing_foot_scuff_fraction``: fraction of strides whose prosthetic foot carries more
      than ``SCUFF_THRESHOLD_BW`` in swing (``swing_grf_max_bw``); a stride with no toe-off
      (the foot never unloaded) counts as scuffing.
    * ``min_toe_clearance_mm``: median over strides of each stride's minimum prosthetic-foot
      clearance in swing, mm (strides without toe-off left out).
    * ``prosthetic_foot``, ``healthy_foot``: :class:`FootSummary` of each foot's mean 20 ms
      moving-average GRF over its own stance.

    Args:
        records: ``gait.StrideRecord``s of one walk.
        elapsed_s: wall time the walk took, s (adds ``strides_per_s``).

    Returns:
        The summary, JSON-ready (floats, NaN where undefined, e.g. a missing GRF peak).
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
    summary |= _foot_metrics(ok)
    if elapsed_s:
        summary["strides_per_s"] = len(records) / elapsed_s
    return summary


def _foot_metrics(ok: Sequence[Any]) -> dict[str, Any]:
    """The swing, contact and per-foot GRF keys of :func:`summarise` (non-fallen strides)."""
    scuffs = [not (r.swing_grf_max_bw <= SCUFF_THRESHOLD_BW) for r in ok]
    healthy_hs = np.array([r.healthy_heel_strike_pct for r in ok])
    hs_pct = _median_or_nan(healthy_hs)
    prosthetic_stance = [contact_end_pct(r.grf_prosthetic_bw) for r in ok]
    # The healthy foot lands part-way through the prosthetic cycle and leaves in the next
    # one: its stance runs to 100% and on to its toe-off in the (periodic) cycle's start.
    healthy_stance = [
        100.0 - hs + contact_end_pct(r.grf_healthy_bw) for r, hs in zip(ok, healthy_hs, strict=True)
    ]
    mean_prosthetic_bw = np.mean([r.grf_prosthetic_smooth_bw for r in ok], axis=0)
    mean_healthy_bw = np.mean([r.grf_healthy_smooth_bw for r in ok], axis=0)
    if math.isfinite(hs_pct):
        healthy_foot = asdict(
            foot_summary(
                rolled_to_heel_strike(mean_healthy_bw, hs_pct), _mean_or_nan(healthy_stance)
            )
        )
    else:
        healthy_foot = asdict(foot_summary(mean_healthy_bw, math.nan))
    return {
        "double_support_pct": float(
            np.mean([double_support_pct(r.grf_prosthetic_bw, r.grf_healthy_bw) for r in ok])
        ),
        "swing_foot_scuff_fraction": float(np.mean(scuffs)),
        "min_toe_clearance_mm": _median_or_nan([r.min_toe_clearance_mm for r in ok]),
        "prosthetic_foot": asdict(
            foot_summary(mean_prosthetic_bw, _mean_or_nan(prosthetic_stance))
        ),
        "healthy_foot": healthy_foot,
    }
