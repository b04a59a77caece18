"""gait.stride_features: one stride's features, by the definitions of gait.metrics."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from kneestudy.gait import Walker
from kneestudy.gait.metrics import knee_summary
from kneestudy.gait.stride_features import FEATURE_NAMES, stride_features
from kneestudy.infra.study_folder import GAIT_FEATURE_COLUMNS, names


@pytest.fixture(scope="module")
def strides(default_subject):
    return Walker(default_subject, seed=0).walk(12)


def test_every_feature_of_the_contract_and_only_those(strides):
    features = stride_features(strides[0])
    assert tuple(features) == FEATURE_NAMES == names(GAIT_FEATURE_COLUMNS)
    assert all(isinstance(v, float) for v in features.values())


def test_features_follow_the_stride_and_the_metrics_definitions(strides):
    for record in strides:
        f = stride_features(record)
        assert f["stride_time_s"] == pytest.approx(record.duration_s)
        assert f["cadence_steps_min"] == pytest.approx(120.0 / record.duration_s)
        knee = knee_summary(record.prosthetic_knee_deg, float(record.prosthetic_knee_deg[0]))
        assert f["prosthetic_knee_swing_peak_deg"] == pytest.approx(knee.swing_peak_deg)
        assert f["prosthetic_knee_stance_flexion_deg"] == pytest.approx(knee.stance_flexion_deg)
        assert f["healthy_knee_heel_strike_deg"] == pytest.approx(
            record.heel_strike_healthy_knee_deg
        )
        assert f["scuff"] == (0.0 if record.swing_grf_max_bw <= 0.02 else 1.0)
        assert f["stance_asymmetry_pct"] == pytest.approx(
            f["healthy_stance_pct"] - f["prosthetic_stance_pct"]
        )
        # A walking stride: a stance between 40 and 80 % of each foot's cycle.
        assert 40.0 < f["prosthetic_stance_pct"] < 80.0
        assert 40.0 < f["healthy_stance_pct"] < 80.0


def test_a_fallen_stride_has_no_features(strides):
    fallen = dataclasses.replace(strides[0], fell=True)
    assert all(math.isnan(v) for v in stride_features(fallen).values())


def test_a_stride_without_an_intact_heel_strike_has_no_intact_features(strides):
    record = dataclasses.replace(strides[0], healthy_heel_strike_pct=float("nan"))
    f = stride_features(record)
    assert all(math.isnan(v) for k, v in f.items() if k.startswith("healthy_"))
    assert np.isfinite(f["prosthetic_knee_swing_peak_deg"])
