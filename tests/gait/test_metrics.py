"""Gait metrics on synthetic strides with known answers, and on one short real walk."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kneestudy.gait import StrideRecord, Walker
from kneestudy.gait.metrics import (
    SCUFF_THRESHOLD_BW,
    contact_end_pct,
    double_support_pct,
    stance_peak,
    summarise,
)
from kneestudy.gait.targets import normative_knee_deg

CYCLE = np.arange(101)
#: Knots (% of the cycle, body weights) of a synthetic double-hump GRF over a 60% stance:
#: heel strike at 0.3 BW, loading peak 1.15 BW at 15%, valley 0.75 BW at 30%, push-off peak
#: 1.25 BW at 48%, and the contact threshold (0.05 BW) reached at 60%, unloaded after.
DOUBLE_HUMP = ((0, 0.3), (15, 1.15), (30, 0.75), (48, 1.25), (60, 0.05), (61, 0.0), (100, 0.0))
#: One hump: the GRF rises steadily to a push-off peak; no weight-acceptance peak.
SINGLE_HUMP = ((0, 0.3), (48, 1.25), (60, 0.05), (61, 0.0), (100, 0.0))


def _grf(knots: tuple[tuple[float, float], ...], heel_strike_pct: int = 0) -> np.ndarray:
    """A foot's GRF over the prosthetic cycle, its own stance starting at ``heel_strike_pct``."""
    pct, bw = zip(*knots, strict=True)
    period = np.roll(np.interp(CYCLE[:-1], pct, bw), heel_strike_pct)
    return np.append(period, period[0])


def _record(**changes) -> StrideRecord:
    """A stride with a normative knee, double-hump GRF on both feet (healthy landing at 50%)."""
    prosthetic_grf, healthy_grf = _grf(DOUBLE_HUMP), _grf(DOUBLE_HUMP, 50)
    fields = {
        "duration_s": 1.0,
        "prosthetic_knee_deg": normative_knee_deg(),
        "healthy_knee_deg": np.roll(normative_knee_deg(), 50),
        "prosthetic_hip_deg": np.zeros(101),
        "healthy_hip_deg": np.zeros(101),
        "grf_prosthetic_bw": prosthetic_grf,
        "grf_healthy_bw": healthy_grf,
        "grf_peak_bw": 1.25,
        "prosthetic_knee_200hz_deg": normative_knee_deg(),
        "toe_off_pct": 60.0,
        "swe_onset_pct": 72.0,
        "speed_m_s": 1.2,
        "knee": {},
        "fell": False,
        "heel_strike_healthy_knee_deg": 0.0,
        "healthy_heel_strike_pct": 50.0,
        "grf_prosthetic_smooth_bw": prosthetic_grf,
        "grf_healthy_smooth_bw": healthy_grf,
        "min_toe_clearance_mm": 15.0,
        "swing_grf_max_bw": 0.0,
    }
    return StrideRecord(**(fields | changes))


# ------------------------------------------------------------------ knee: stance peak
def test_normative_stance_peak_is_winters():
    peak_deg, peak_pct, flexion_deg = stance_peak(normative_knee_deg())
    assert peak_deg == pytest.approx(15.6, abs=0.2)
    assert peak_pct == 14
    assert flexion_deg == pytest.approx(15.6 - normative_knee_deg()[0], abs=0.2)


def test_the_end_of_swing_at_heel_strike_is_not_the_stance_peak():
    # The prosthetic knee lands flexed from the previous swing (8 deg), extends to 0 by 5%,
    # then flexes 5 deg under load: the peak is the loading response, not the landing angle.
    curve = np.interp(CYCLE, [0, 5, 15, 30, 45, 70, 100], [8.0, 0.0, 5.0, 0.0, 0.0, 60.0, 8.0])
    assert stance_peak(curve) == pytest.approx((5.0, 15.0, 5.0))
    assert summarise([_record(prosthetic_knee_deg=curve)])["prosthetic_knee"][
        "stance_peak_deg"
    ] == pytest.approx(5.0)


def test_a_knee_locked_straight_in_stance_has_no_stance_flexion():
    # Extends from 6.5 deg at heel strike to 0 by 5%, stays straight (with 0.1-deg noise),
    # flexes only for swing.
    noise = np.random.default_rng(0).normal(0.0, 0.1, 101)
    curve = np.interp(CYCLE, [0, 5, 45, 70, 100], [6.5, 0.0, 0.0, 60.0, 6.5]) + noise * (CYCLE > 5)
    peak_deg, peak_pct, flexion_deg = stance_peak(curve)
    assert abs(peak_deg) < 0.7
    assert math.isnan(peak_pct)
    assert flexion_deg == 0.0
    knee = summarise([_record(prosthetic_knee_deg=curve)])["prosthetic_knee"]
    assert abs(knee["stance_peak_deg"]) < 0.7 and math.isnan(knee["stance_peak_pct"])


def test_healthy_knee_is_read_on_its_own_cycle():
    knee = summarise([_record()])["healthy_knee"]
    assert knee["stance_peak_deg"] == pytest.approx(15.6, abs=0.2)
    assert knee["stance_peak_pct"] == 14


# ------------------------------------------------------------------ feet: GRF and contact
def test_double_hump_grf_features_of_both_feet():
    summary = summarise([_record(), _record()])
    heel_transient = 0.3 + (1.15 - 0.3) * 2 / 15  # the rising edge at 2% (5% of 60% = 3%)
    for foot in ("prosthetic_foot", "healthy_foot"):
        assert summary[foot] == pytest.approx(
            {
                "stance_pct": 60.0,
                "grf_heel_transient_bw": heel_transient,
                "grf_loading_peak_bw": 1.15,
                "grf_loading_peak_pct": 15.0,
                "grf_pushoff_peak_bw": 1.25,
                "grf_pushoff_peak_pct": 48.0,
                "grf_valley_bw": 0.75,
            }
        ), foot


def test_a_heel_strike_spike_shows_as_a_transient_above_the_loading_peak():
    grf = _grf(DOUBLE_HUMP)
    grf[1] = 1.6
    foot = summarise([_record(grf_prosthetic_smooth_bw=grf)])["prosthetic_foot"]
    assert foot["grf_heel_transient_bw"] == pytest.approx(1.6)
    assert foot["grf_loading_peak_bw"] == pytest.approx(1.15)


def test_a_single_hump_grf_has_no_loading_peak_and_no_valley():
    grf = _grf(SINGLE_HUMP)
    foot = summarise([_record(grf_prosthetic_bw=grf, grf_prosthetic_smooth_bw=grf)])[
        "prosthetic_foot"
    ]
    assert math.isnan(foot["grf_loading_peak_bw"]) and math.isnan(foot["grf_loading_peak_pct"])
    assert math.isnan(foot["grf_valley_bw"])
    assert foot["grf_pushoff_peak_bw"] == pytest.approx(1.25)
    assert foot["stance_pct"] == pytest.approx(60.0)


def test_double_support_from_known_contact_windows():
    # Prosthetic foot loaded 0-60%, healthy 50-110%: both at 0-10% and 50-60%.
    assert double_support_pct(_grf(DOUBLE_HUMP), _grf(DOUBLE_HUMP, 50)) == pytest.approx(20.0)
    # The healthy foot landing at 45% stays until 105%: 5% + 15%.
    assert double_support_pct(_grf(DOUBLE_HUMP), _grf(DOUBLE_HUMP, 45)) == pytest.approx(20.0)
    early = _record(grf_healthy_bw=_grf(DOUBLE_HUMP, 40), healthy_heel_strike_pct=40.0)
    summary = summarise([_record(), early])  # 20% and 20% (0-0, 40-60)
    assert summary["double_support_pct"] == pytest.approx(20.0)
    assert summary["healthy_foot"]["stance_pct"] == pytest.approx(60.0)
    # Feet that never share the ground: a walk with flight phases.
    flight = ((0, 0.3), (20, 1.2), (40, 0.05), (41, 0.0), (100, 0.0))
    assert double_support_pct(_grf(flight), _grf(flight, 50)) == 0.0


def test_contact_end_is_interpolated_between_samples():
    grf = np.interp(CYCLE, [0, 50, 60, 100], [1.0, 1.0, 0.0, 0.0])  # 0.05 BW at 59.5%
    assert contact_end_pct(grf) == pytest.approx(59.5)
    assert contact_end_pct(np.ones(101)) != contact_end_pct(np.ones(101))  # NaN: never left
    assert contact_end_pct(np.zeros(101), 3.0) == 3.0


# ------------------------------------------------------------------ swing: scuffs, clearance
def test_scuff_fraction_counts_strides_loading_the_swing_foot():
    swing_bw = [0.0, 0.01, SCUFF_THRESHOLD_BW, 0.021, 0.3, 0.0, 0.0, 0.0, 0.0, math.nan]
    records = [_record(swing_grf_max_bw=bw) for bw in swing_bw]
    records.append(_record(swing_grf_max_bw=0.5, fell=True))  # a fall is not counted
    summary = summarise(records)
    # 0.021 and 0.3 scuff, 0.02 does not; no toe-off (NaN: the foot never left) does.
    assert summary["swing_foot_scuff_fraction"] == pytest.approx(3 / 10)
    assert summary["falls"] == 1


def test_toe_clearance_is_the_median_of_the_stride_minima():
    clearances = [5.0, 40.0, -2.0, 12.0, math.nan]
    summary = summarise([_record(min_toe_clearance_mm=c) for c in clearances])
    assert summary["min_toe_clearance_mm"] == pytest.approx(8.5)
    nothing = summarise([_record(min_toe_clearance_mm=math.nan)])
    assert math.isnan(nothing["min_toe_clearance_mm"])


# ------------------------------------------------------------------ the whole summary
def test_summary_keeps_its_keys_and_a_fallen_walk_has_none():
    summary = summarise([_record()], elapsed_s=2.0)
    assert set(summary) == {
        "strides", "falls", "stride_time_s", "speed_m_s", "cadence_steps_min", "grf_peak_bw",
        "healthy_knee", "prosthetic_knee", "healthy_knee_corr_normative", "toe_off_pct",
        "double_support_pct", "swing_foot_scuff_fraction", "min_toe_clearance_mm",
        "prosthetic_foot", "healthy_foot", "strides_per_s",
    }  # fmt: skip
    assert summary["grf_peak_bw"] == 1.25 and summary["toe_off_pct"] == 60.0
    assert summarise([_record(fell=True)]) == {"strides": 1, "falls": 1}


def test_a_real_walk_has_every_new_feature(default_subject):
    records = Walker(default_subject, seed=0).walk(6)
    for r in records:
        smooth_peak = max(np.max(r.grf_prosthetic_smooth_bw), np.max(r.grf_healthy_smooth_bw))
        # The curve is resampled from the moving average the peak is read from.
        assert smooth_peak <= r.grf_peak_bw + 1e-9
        assert smooth_peak == pytest.approx(r.grf_peak_bw, abs=0.1)
        assert -50.0 < r.min_toe_clearance_mm < 300.0
        assert 0.0 <= r.swing_grf_max_bw < 2.0
    summary = summarise(records)
    for foot in ("prosthetic_foot", "healthy_foot"):
        assert 40.0 < summary[foot]["stance_pct"] < 80.0
        assert 0.5 < summary[foot]["grf_pushoff_peak_bw"] < 2.0
    assert 0.0 < summary["double_support_pct"] < 40.0
