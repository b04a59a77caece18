"""Tests of learning/strides.py: the rule of a stride that ended the episode."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from kneestudy.gait.cycle import CYCLE_POINTS
from kneestudy.gait.targets import normative_knee_deg
from kneestudy.learning.strides import stride_fell


def record(curve, fell=False):
    return SimpleNamespace(prosthetic_knee_deg=curve, fell=fell)


def test_a_standing_stride_with_a_whole_finite_curve_did_not_fall():
    assert stride_fell(record(normative_knee_deg())) is False


@pytest.mark.parametrize(
    "bad",
    [
        np.full(CYCLE_POINTS, np.nan),  # a diverged or partial stride
        np.r_[normative_knee_deg()[:-1], np.inf],
        normative_knee_deg()[:50],  # a wrong shape
        np.zeros((2, CYCLE_POINTS)),
    ],
)
def test_a_curve_with_nothing_to_learn_from_counts_as_a_fall(bad):
    assert stride_fell(record(bad)) is True


def test_the_walkers_fall_is_a_fall_whatever_the_curve():
    assert stride_fell(record(normative_knee_deg(), fell=True)) is True
