"""Target knee curves: the shipped normative curve and the contralateral target."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

from kneestudy.gait import Walker
from kneestudy.gait.targets import (
    contralateral_knee_deg,
    normative_knee_deg,
    resample_normative_knee_deg,
    rolled_to_heel_strike,
    write_resampled_table,
)


def test_normative_curve_has_winters_features():
    knee = normative_knee_deg()
    assert knee.shape == (101,)
    assert knee[0] == pytest.approx(knee[100])
    assert np.argmax(knee[:35]) == 14
    assert knee[14] == pytest.approx(15.6, abs=0.05)
    assert 70 <= np.argmax(knee) <= 71
    assert knee.max() == pytest.approx(59.8, abs=0.3)
    # The spline reproduces the shipped 2% samples exactly.
    table = np.loadtxt(
        resources.files("kneestudy.gait").joinpath("data/winter_knee.csv"),
        delimiter=",",
        skiprows=1,
    )
    np.testing.assert_allclose(knee[2:100:2], table[1:-1, 1], atol=1e-9)


def test_the_shipped_resampling_is_the_spline_of_winters_samples(tmp_path):
    """The shipped 1 % curve is the periodic spline of the 2 % source (to rounding: another
    SciPy may differ in the last bits; the shipped curve does not), and remaking it reads back
    to the same floats."""
    shipped = normative_knee_deg()
    np.testing.assert_allclose(shipped, resample_normative_knee_deg(), rtol=0, atol=1e-12)
    remade = np.loadtxt(write_resampled_table(tmp_path / "k.csv"), delimiter=",", skiprows=1)
    np.testing.assert_array_equal(remade[:, 1], resample_normative_knee_deg())
    np.testing.assert_array_equal(remade[:, 0], np.arange(101.0))
    shipped[0] = 99.0  # a caller's copy: the next call is untouched
    assert normative_knee_deg()[0] != 99.0


def test_rolling_moves_the_heel_strike_to_zero():
    curve = np.append(np.arange(100.0), 0.0)
    rolled = rolled_to_heel_strike(curve, 40.0)
    assert rolled[0] == 40.0 and rolled[59] == 99.0 and rolled[60] == 0.0
    assert rolled[100] == rolled[0]


def test_contralateral_target_is_a_knee_cycle_from_healthy_heel_strike(default_subject):
    target = contralateral_knee_deg(Walker(default_subject, seed=3), n_strides=10)
    assert target.shape == (101,)
    assert abs(target[0]) < 10.0  # knee nearly extended at its own heel strike
    assert 55 <= np.argmax(target) <= 80  # swing flexion late in its own cycle
    assert np.corrcoef(target, normative_knee_deg())[0, 1] > 0.85
