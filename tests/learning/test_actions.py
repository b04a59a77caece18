"""Tests of learning/actions.py: the scaled action <-> impedance map and its box."""

from __future__ import annotations

import numpy as np
import pytest

from kneestudy.gait import PHASES, KneeImpedance, scaled_bounds
from kneestudy.gait.prosthesis import naive_knee_for_mass
from kneestudy.infra.errors import InputError
from kneestudy.learning.actions import ActionScaling, check_phases


@pytest.mark.parametrize("mass_kg", [48.0, 75.0, 112.5])
def test_box_is_scaled_bounds_in_scaled_units(mass_kg):
    scaling = ActionScaling(PHASES, mass_kg)
    bounds = scaled_bounds(mass_kg)
    low, high = scaling.to_knee(scaling.low), scaling.to_knee(scaling.high)
    for phase in PHASES:
        for corner, expected in ((low, bounds[phase][0]), (high, bounds[phase][1])):
            assert corner[phase].stiffness_nm_per_rad == pytest.approx(
                expected.stiffness_nm_per_rad, rel=1e-12
            )
            assert corner[phase].equilibrium_deg == pytest.approx(expected.equilibrium_deg)
            assert corner[phase].damping_nms_per_rad == pytest.approx(
                expected.damping_nms_per_rad, rel=1e-12
            )
    # K from half to twice naive, C from half to 1.5x naive (the swing damping cap); the SWE
    # set-point band 0-20 deg around the naive 5 deg.
    swe = slice(9, 12)
    np.testing.assert_array_equal(scaling.low[swe], [-1.0, -0.5, -1.0])
    np.testing.assert_allclose(scaling.high[swe], [1.0, 1.5, np.log2(1.5)], rtol=1e-12)


def test_zero_is_the_naive_controller_and_round_trip_is_exact():
    scaling = ActionScaling(("swe", "stf"), 81.0)
    naive = naive_knee_for_mass(81.0)
    assert scaling.to_knee(np.zeros(6)) == {"swe": naive["swe"], "stf": naive["stf"]}
    rng = np.random.default_rng(3)
    for _ in range(20):
        u = rng.uniform(scaling.low, scaling.high)
        np.testing.assert_allclose(scaling.from_knee(scaling.to_knee(u)), u, atol=1e-12)


def test_components_mean_octaves_and_ten_degrees():
    scaling = ActionScaling(("swe",), 75.0)
    naive = scaling.naive["swe"]
    knee = scaling.to_knee(np.array([1.0, 0.5, -1.0]))["swe"]
    assert knee.stiffness_nm_per_rad == pytest.approx(2.0 * naive.stiffness_nm_per_rad)
    assert knee.equilibrium_deg == pytest.approx(naive.equilibrium_deg + 5.0)
    assert knee.damping_nms_per_rad == pytest.approx(0.5 * naive.damping_nms_per_rad)
    assert scaling.names == ("swe.log2_stiffness", "swe.equilibrium_10deg", "swe.log2_damping")


def test_actions_outside_the_box_or_malformed_are_refused():
    scaling = ActionScaling(("swe",), 75.0)
    with pytest.raises(InputError, match=r"swe.log2_stiffness = 1.1 lies outside \[-1, 1\]"):
        scaling.to_knee(np.array([1.1, 0.0, 0.0]))
    with pytest.raises(InputError, match=r"must have shape \(3,\)"):
        scaling.to_knee(np.zeros(4))
    with pytest.raises(InputError, match="non-finite"):
        scaling.to_knee(np.array([np.nan, 0.0, 0.0]))
    np.testing.assert_array_equal(scaling.clip([5.0, -5.0, 0.2]), [1.0, -0.5, 0.2])
    with pytest.raises(InputError, match="positive stiffness"):
        scaling.from_knee({"swe": KneeImpedance(0.0, 5.0, 1.0)})


@pytest.mark.parametrize(
    ("phases", "message"),
    [
        ((), "must name at least one"),
        (("swe", "swe"), "repeats a phase"),
        (("swx",), r"unknown phase\(s\) \['swx'\]"),
        ("swe", "not the string"),
    ],
)
def test_bad_phases(phases, message):
    with pytest.raises(InputError, match=message):
        check_phases(phases)
