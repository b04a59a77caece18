"""Tests of learning/representation.py: the states and stage costs agent and env share."""

from __future__ import annotations

import numpy as np
import pytest

from kneestudy.gait.metrics import knee_rmse_deg
from kneestudy.gait.targets import normative_knee_deg
from kneestudy.infra.errors import InputError
from kneestudy.learning.features import extrema_state, fourier_reconstruct, trajectory_cost
from kneestudy.learning.representation import (
    EXTREMA_CALIBRATION_BODIES,
    EXTREMA_CALIBRATION_SEED,
    EXTREMA_CALIBRATION_STRIDES,
    EXTREMA_COST_SCALE_DEG2,
    EXTREMA_NAIVE_VARIANCE,
    StrideRepresentation,
    calibrate_extrema_weights,
    extrema_cost_matrix,
)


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


def test_extrema_cost_matrix_is_the_scaled_inverse_naive_variance():
    """R_s = c diag(1 / sigma_k^2), in state units: dP in 10 deg, dD in fractions of the cycle."""
    r_s = extrema_cost_matrix()
    sigma2 = np.array(EXTREMA_NAIVE_VARIANCE)
    c = EXTREMA_COST_SCALE_DEG2
    np.testing.assert_allclose(np.diag(r_s)[0::2], c / sigma2[0::2])
    np.testing.assert_allclose(np.diag(r_s)[1::2], c / (100.0 * sigma2[1::2]))
    np.testing.assert_array_equal(r_s, np.diag(np.diag(r_s)))
    assert np.all(np.diag(r_s) > 0)  # R_s > 0, as eq. (7) requires
    np.testing.assert_array_equal(StrideRepresentation("time", 3).state_cost_matrix, r_s)
    # One state SD of any term costs c / (10 deg)^2 in every angle unit: the noise of every term
    # is priced alike.
    for k in range(8):
        sd = np.zeros(8)
        sd[k] = np.sqrt(sigma2[k]) / (10.0 if k % 2 == 0 else 1.0)
        assert sd @ r_s @ sd == pytest.approx(c / 100.0)
    in_degrees = extrema_cost_matrix(angle_unit_deg=1.0)
    np.testing.assert_allclose(np.diag(in_degrees), c / sigma2)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"variance": [1.0] * 7}, "variance must be 8 finite positive variances"),
        ({"variance": [1.0] * 7 + [0.0]}, "variance must be 8 finite positive variances"),
        ({"scale_deg2": -1.0}, "scale_deg2 must be finite and positive"),
        ({"scale_deg2": float("nan")}, "scale_deg2 must be finite and positive"),
    ],
)
def test_extrema_cost_matrix_refuses_bad_calibrations(kwargs, message):
    with pytest.raises(InputError, match=message):
        extrema_cost_matrix(**kwargs)


def noisy_strides(rng, n_strides, sd_deg):
    """Winter's curve plus band-limited noise (4 harmonics, SD about sd_deg), endpoint included."""
    target = normative_knee_deg()
    coefficients = rng.normal(0.0, sd_deg / np.sqrt(4.5), (n_strides, 9))
    noise = fourier_reconstruct(coefficients, 100)
    return target + np.concatenate([noise, noise[:, :1]], axis=1)


def test_calibration_is_the_pooled_within_body_variance_and_matches_eq2_on_average():
    rng = np.random.default_rng(4)
    bodies = [noisy_strides(rng, 40, 1.0), noisy_strides(rng, 40, 2.5)]
    bodies[1][3, 50] = np.nan  # a fallen stride is left out
    target = normative_knee_deg()
    variance, scale = calibrate_extrema_weights(bodies)
    finite = [b[np.all(np.isfinite(b), axis=1)] for b in bodies]
    states = [extrema_state(b, target, endpoint=True) for b in finite]
    expected = np.mean([s.var(axis=0, ddof=1) for s in states], axis=0)
    np.testing.assert_allclose(variance, expected, rtol=1e-12)
    # With the calibrated R_s the mean naive cost of each body's strides, averaged over bodies,
    # is the mean eq. (2) cost: the scale c's definition.
    r_s = extrema_cost_matrix(variance=variance, scale_deg2=scale)
    rep = StrideRepresentation("time", 3)
    g = [np.mean(np.einsum("ij,jk,ik->i", rep.state(b), r_s, rep.state(b))) for b in finite]
    eq2 = [
        np.mean(
            trajectory_cost(
                b, target, np.zeros(3), np.zeros((3, 3)), endpoint=True, angle_unit_deg=10
            )
        )
        for b in finite
    ]
    assert np.mean(g) == pytest.approx(np.mean(eq2), rel=1e-9)


def test_calibration_refuses_too_few_strides():
    with pytest.raises(InputError, match="needs at least one body"):
        calibrate_extrema_weights([])
    with pytest.raises(InputError, match="at least two finite strides per body"):
        calibrate_extrema_weights([noisy_strides(np.random.default_rng(0), 1, 1.0)])
    with pytest.raises(InputError, match=r"must be \(n_strides, 101\) per body"):
        calibrate_extrema_weights([np.zeros((3, 100))])


def walk_naive(height_m, mass_kg, sex, seed, n_strides):
    from kneestudy.cohort import Subject
    from kneestudy.gait import Walker

    walker = Walker(Subject.from_anthropometry(height_m, mass_kg, sex), seed=seed)
    records = [walker.step_stride() for _ in range(n_strides)]
    return np.array([r.prosthetic_knee_deg for r in records if not r.fell])


@pytest.mark.slow
def test_shipped_calibration_is_what_the_calibration_walk_gives():
    """The shipped sigma_k^2 and c are a re-run of benchmarks/extrema_weights.py calibrate."""
    bodies = [
        walk_naive(*body, EXTREMA_CALIBRATION_SEED, EXTREMA_CALIBRATION_STRIDES)
        for body in EXTREMA_CALIBRATION_BODIES
    ]
    assert all(len(b) == EXTREMA_CALIBRATION_STRIDES for b in bodies)
    variance, scale = calibrate_extrema_weights(bodies)
    np.testing.assert_allclose(variance, EXTREMA_NAIVE_VARIANCE, rtol=1e-6)
    assert scale == pytest.approx(EXTREMA_COST_SCALE_DEG2, rel=1e-6)


def _naive_cost_correlation(kind: str) -> float:
    """Pearson r of g(s, 0) with knee_rmse_deg**2 over 450 naive strides of the default subject
    (seeds 1-3, 150 strides each, pooled; the calibration walked seed 0)."""
    target = normative_knee_deg()
    curves = np.vstack([walk_naive(1.75, 75.0, "male", seed, 150) for seed in (1, 2, 3)])
    squared = knee_rmse_deg(curves, target) ** 2
    rep = StrideRepresentation(kind, action_dim=1)
    g = rep.cost(rep.state(curves), np.zeros((len(curves), 1)))
    return float(np.corrcoef(g, squared)[0, 1])


@pytest.mark.slow
def test_the_fourier_stage_cost_tracks_the_squared_knee_rmse_over_naive_strides():
    """Measured 0.9996 (eq. 9 is eq. 2 for a band-limited curve)."""
    assert _naive_cost_correlation("fourier") >= 0.99


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="measured 0.400 pooled (0.35-0.46 per seed; 0.12-0.50 on seeds 1-9): the stance "
    "extension minimum's value, read where the registration jumps between the two minima that "
    "flank this walker's mid-stance bump, carries 29 % of the cost's variance with r -0.35 "
    "(learning/representation.py, benchmarks/extrema_weights.py correlate)",
)
def test_the_time_stage_cost_tracks_the_squared_knee_rmse_over_naive_strides():
    assert _naive_cost_correlation("time") >= 0.5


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
    from kneestudy.learning.representation import state_size, state_width

    for kind, n_harmonics in (("fourier", 6), ("fourier", 2), ("time", 6)):
        rep = StrideRepresentation(kind, action_dim=3, n_harmonics=n_harmonics)
        assert state_size(kind, n_harmonics) == rep.state_dim
    assert state_width(["fourier"], 6) == 13 and state_width(["time"], 6) == 8
    assert state_width(("fourier", "time"), 2) == 8 and state_width(("time", "fourier"), 6) == 13
