"""Tests of learning/representation.py: the states and stage costs agent and env share."""

from __future__ import annotations

import numpy as np
import pytest

from gait.targets import normative_knee_deg
from infra.errors import InputError
from learning.features import fourier_reconstruct, trajectory_cost
from learning.representation import StrideRepresentation, extrema_cost_matrix


def test_target_has_zero_state_and_cost():
    target = normative_knee_deg()
    for kind in ("fourier", "time"):
        rep = StrideRepresentation(kind, action_dim=3)
        np.testing.assert_allclose(rep.state(target), 0.0, atol=1e-9)
        assert rep.cost(rep.state(target), np.zeros(3)) == pytest.approx(0.0, abs=1e-12)


def test_fourier_cost_is_eq2_mean_squared_error_in_tens_of_degrees():
    """Band-limited deviation: eq. (9) on the 10-degree state equals eq. (2) / 100."""
    rep = StrideRepresentation("fourier", action_dim=3, n_harmonics=6)
    rng = np.random.default_rng(0)
    deviation = fourier_reconstruct(rng.normal(0.0, 5.0, 13), 100)
    target = normative_knee_deg()
    curve = target + np.append(deviation, deviation[0])
    u = np.array([0.3, -0.2, 0.1])
    expected = trajectory_cost(curve, target, u, 0.01 * np.eye(3), endpoint=True, angle_unit_deg=10)
    assert rep.cost(rep.state(curve), u) == pytest.approx(expected, rel=1e-9)
    tracking, effort = rep.cost_parts(rep.state(curve), u)
    assert effort == pytest.approx(0.01 * u @ u)
    assert tracking + effort == pytest.approx(expected, rel=1e-9)


def test_extrema_cost_matrix_prices_offsets_and_shifts_like_eq2():
    target = normative_knee_deg()
    r_s = extrema_cost_matrix(target)
    # A uniform 10 deg offset is one unit at every extremum: eq. (2) charges 1.
    offset = np.tile([1.0, 0.0], 4)
    assert offset @ r_s @ offset == pytest.approx(1.0)
    # A small uniform time shift delta: eq. (2) charges about delta^2 mean(slope^2) / 100.
    delta = 0.004
    x = np.linspace(0.0, 1.0, 1001)[:-1]
    shifted = np.interp((x - delta) % 1.0, np.linspace(0.0, 1.0, 101), target)
    reference = np.interp(x, np.linspace(0.0, 1.0, 101), target)
    eq2 = np.mean(((shifted - reference) / 10.0) ** 2)
    shift = np.tile([0.0, delta], 4)
    assert shift @ r_s @ shift == pytest.approx(eq2, rel=0.05)


def test_time_state_sees_a_delayed_swing_peak():
    target = normative_knee_deg()
    rep = StrideRepresentation("time", action_dim=3)
    delayed = np.interp((np.linspace(0, 1, 101) - 0.03) % 1.0, np.linspace(0, 1, 101), target)
    state = rep.state(delayed)
    assert state[5] == pytest.approx(0.03, abs=0.005)  # swing flexion peak timing (fraction)
    assert abs(state[4]) < 0.05  # its value (10 deg units) barely changes


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"kind": "wavelet"}, "representation must be one of"),
        ({"n_harmonics": 0}, r"n_harmonics must be an integer in \[1, 49\]"),
        ({"r_u": -1.0}, "r_u must be a scalar >= 0"),
        ({"target_deg": np.zeros(50)}, r"target_deg must be 101 finite knee angles"),
    ],
)
def test_bad_arguments(kwargs, message):
    arguments = {"kind": "fourier", "action_dim": 3, **kwargs}
    with pytest.raises(InputError, match=message):
        StrideRepresentation(**arguments)


def test_curve_of_wrong_length_is_refused():
    rep = StrideRepresentation("fourier", action_dim=3)
    with pytest.raises(InputError, match="must have 101 samples per stride"):
        rep.state(np.zeros(100))


def test_state_sizes_are_the_representations_and_the_width_the_longest():
    from learning.representation import state_size, state_width

    for kind, n_harmonics in (("fourier", 6), ("fourier", 2), ("time", 6)):
        rep = StrideRepresentation(kind, action_dim=3, n_harmonics=n_harmonics)
        assert state_size(kind, n_harmonics) == rep.state_dim
    assert state_width(["fourier"], 6) == 13 and state_width(["time"], 6) == 8
    assert state_width(("fourier", "time"), 2) == 8 and state_width(("time", "fourier"), 6) == 13
