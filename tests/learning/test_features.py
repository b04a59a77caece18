"""Tests of learning/features.py: Fourier and extrema states, stage costs."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from kneestudy.infra.errors import InputError
from kneestudy.learning.features import (
    EXTREMA_NAMES,
    extrema_cost,
    extrema_state,
    fourier_coefficients,
    fourier_cost,
    fourier_cost_matrix,
    fourier_reconstruct,
    fourier_state,
    knee_extrema,
    trajectory_cost,
)

#: Winter (2009) normative knee flexion (deg) every 2 % of the cycle, 0..100 % (endpoint included);
#: the knee column of the shipped ``gait/data/winter_knee.csv`` (provenance in
#: ``gait/data/README.md``), embedded so the tests read as numbers
#: (``test_embedded_curve_matches_the_shipped_csv`` checks the copy).
WINTER_KNEE_DEG = np.array([
    1.2, 3.3, 5.7, 8.4, 11.1, 13.5, 15.1, 15.6, 15.3, 14.4, 13.3, 12.3, 11.5, 10.8, 10.2, 9.7, 9.1,
    8.5, 7.9, 7.4, 7.2, 7.6, 8.6, 10.3, 12.6, 15.7, 19.5, 24.2, 29.5, 35.3, 41.1, 46.8, 51.8,
    55.8, 58.7, 59.8, 59.4, 57.6, 54.2, 50.0, 45.0, 39.2, 32.9, 26.0, 18.7, 11.6, 5.5, 1.2, -0.7,
    -0.6, 1.0,
])  # fmt: skip


@pytest.fixture(scope="module")
def winter_100() -> np.ndarray:
    """Winter's curve as 100 samples per cycle (0..99 %), band-limited (FFT) interpolation."""
    return scipy.signal.resample(WINTER_KNEE_DEG[:-1], 100)


def band_limited(rng: np.random.Generator, n_curves: int, n_samples: int, n_harmonics: int):
    """Random curves with at most ``n_harmonics`` harmonics, and their coefficients."""
    coefficients = rng.normal(0.0, 10.0, (n_curves, 2 * n_harmonics + 1))
    return fourier_reconstruct(coefficients, n_samples), coefficients


def test_embedded_curve_matches_the_shipped_csv():
    shipped = resources.files("kneestudy.gait").joinpath("data/winter_knee.csv")
    with resources.as_file(shipped) as path:
        table = np.loadtxt(path, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(table[:, 0], np.arange(0, 101, 2))
    np.testing.assert_array_equal(table[:, 1], WINTER_KNEE_DEG)


# ------------------------------------------------------------------------------------------------
# Fourier
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("n_samples", [50, 51, 100])
def test_fourier_coefficients_of_a_sum_of_sines_and_cosines(n_samples):
    zeta = np.arange(n_samples) / n_samples
    curve = (
        3.0
        + 2.0 * np.cos(2 * np.pi * zeta)
        - 1.5 * np.sin(2 * np.pi * 3 * zeta)
        + 0.7 * np.cos(2 * np.pi * 6 * zeta)
        + 0.2 * np.sin(2 * np.pi * 6 * zeta)
    )
    expected = np.zeros(13)
    expected[0] = 6.0  # θ = a0/2 + ..., so a constant 3 has a0 = 6
    expected[1] = 2.0  # a1
    expected[6] = -1.5  # b3
    expected[11], expected[12] = 0.7, 0.2  # a6, b6
    np.testing.assert_allclose(fourier_coefficients(curve, 6), expected, atol=1e-12)


def test_fourier_reconstruct_inverts_coefficients_and_endpoint_is_dropped():
    rng = np.random.default_rng(1)
    curves, coefficients = band_limited(rng, 5, 100, 6)
    np.testing.assert_allclose(fourier_coefficients(curves, 6), coefficients, atol=1e-10)
    with_endpoint = np.concatenate([curves, curves[:, :1]], axis=1)  # 101 points, 0..100 %
    np.testing.assert_allclose(
        fourier_coefficients(with_endpoint, 6, endpoint=True), coefficients, atol=1e-10
    )


def test_fourier_state_is_vectorised_and_zero_on_the_target(winter_100):
    rng = np.random.default_rng(2)
    measured = winter_100 + rng.normal(0.0, 2.0, (7, 100))
    states = fourier_state(measured, winter_100, 6, angle_unit_deg=10.0)
    assert states.shape == (7, 13)
    for row, state in zip(measured, states, strict=True):
        np.testing.assert_allclose(fourier_state(row, winter_100, 6, angle_unit_deg=10.0), state)
    np.testing.assert_allclose(fourier_state(winter_100, winter_100), np.zeros(13), atol=1e-12)
    # Resolution-independent: the 51-point CSV (endpoint included) against its 100-point
    # band-limited interpolation.
    np.testing.assert_allclose(
        fourier_coefficients(WINTER_KNEE_DEG, 6, endpoint=True),
        fourier_coefficients(winter_100, 6),
        atol=1e-9,
    )


@pytest.mark.parametrize("angle_unit_deg", [1.0, 10.0])
def test_parseval_trajectory_cost_equals_fourier_cost_for_band_limited_curves(angle_unit_deg):
    rng = np.random.default_rng(3)
    measured, _ = band_limited(rng, 50, 100, 6)
    target, _ = band_limited(rng, 1, 100, 6)
    u = rng.normal(size=(50, 3))
    r_u = 0.01 * np.eye(3)
    g_x = trajectory_cost(measured, target[0], u, r_u, angle_unit_deg=angle_unit_deg)
    s = fourier_state(measured, target[0], 6, angle_unit_deg=angle_unit_deg)
    g_s = fourier_cost(s, u, r_u)
    np.testing.assert_allclose(g_s, g_x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(
        np.einsum("ni,ij,nj->n", s, fourier_cost_matrix(6), s), g_x - np.sum(u * (u @ r_u), 1)
    )


def test_fourier_cost_weights_the_mean_term_correctly():
    # A pure offset c: (1/T)‖x - x̄‖² = c². Its state is Δa0 = 2c, so the paper's printed ½‖s‖² would
    # give 2c²; the corrected cost gives c².
    target = np.sin(2 * np.pi * np.arange(60) / 60)
    state = fourier_state(target + 3.0, target, 4)
    np.testing.assert_allclose(state, np.r_[6.0, np.zeros(8)], atol=1e-12)
    assert trajectory_cost(target + 3.0, target, [0.0], [[1.0]]) == pytest.approx(9.0)
    assert fourier_cost(state, [0.0], [[1.0]]) == pytest.approx(9.0)


def test_fourier_bad_input_raises_input_error():
    with pytest.raises(InputError, match="n_harmonics"):
        fourier_coefficients(np.zeros(12), 6)
    with pytest.raises(InputError, match="non-finite"):
        fourier_coefficients(np.r_[np.zeros(20), np.nan], 3)
    with pytest.raises(InputError, match="odd length"):
        fourier_cost(np.zeros(4), [0.0], [[1.0]])
    with pytest.raises(InputError, match="r_u"):
        fourier_cost(np.zeros(5), [0.0, 0.0], [[1.0]])


def test_costs_are_vectorised_over_rows():
    rng = np.random.default_rng(4)
    s = rng.normal(size=(6, 8))
    u = rng.normal(size=(6, 2))
    r_s = np.diag(rng.uniform(0.5, 2.0, 8))
    r_u = np.array([[0.2, 0.05], [0.05, 0.1]])
    costs = extrema_cost(s, u, r_s, r_u)
    assert costs.shape == (6,)
    for k in range(6):
        assert costs[k] == pytest.approx(s[k] @ r_s @ s[k] + u[k] @ r_u @ u[k])
        assert isinstance(extrema_cost(s[k], u[k], r_s, r_u), float)
    np.testing.assert_allclose(
        fourier_cost(rng.normal(size=(6, 13)) * 0, u, r_u), np.sum(u * (u @ r_u), 1)
    )


# ------------------------------------------------------------------------------------------------
# Extrema
# ------------------------------------------------------------------------------------------------


def test_knee_extrema_of_winter_curve():
    extrema = knee_extrema(WINTER_KNEE_DEG, endpoint=True)
    timing_pct = 100 * extrema.timing_frac
    assert len(EXTREMA_NAMES) == 4
    np.testing.assert_allclose(extrema.value_deg[:3], [15.6, 7.2, 59.8], atol=0.15)
    np.testing.assert_allclose(timing_pct[:3], [14.0, 40.0, 70.5], atol=0.6)
    assert -1.5 < extrema.value_deg[3] < 1.0
    assert 95.0 < timing_pct[3] < 100.0


@pytest.mark.parametrize("method", ["registration", "peak"])
def test_target_state_is_zero(winter_100, method):
    np.testing.assert_allclose(extrema_state(winter_100, winter_100, method=method), 0, atol=1e-9)
    np.testing.assert_allclose(
        extrema_state(WINTER_KNEE_DEG, WINTER_KNEE_DEG, method=method, endpoint=True), 0, atol=1e-9
    )


@pytest.mark.parametrize("method", ["registration", "peak"])
def test_shifted_and_scaled_targets(winter_100, method):
    shifted = extrema_state(np.roll(winter_100, 3), winter_100, method=method)
    np.testing.assert_allclose(shifted[1::2], 0.03, atol=1e-3)  # 3 samples late = 3 % of cycle
    np.testing.assert_allclose(shifted[0::2], 0.0, atol=0.05)
    scaled = extrema_state(1.2 * winter_100 + 2.0, winter_100, method=method, angle_unit_deg=10.0)
    expected_dp = (0.2 * knee_extrema(winter_100).value_deg + 2.0) / 10.0
    np.testing.assert_allclose(scaled[1::2], 0.0, atol=2e-3)
    np.testing.assert_allclose(scaled[0::2], expected_dp, atol=5e-3)


def test_timing_errors_under_one_degree_noise_stay_within_two_percent(winter_100):
    clean = extrema_state(winter_100, winter_100)
    for seed in range(5):
        rng = np.random.default_rng(seed)
        noisy = winter_100 + rng.normal(0.0, 1.0, (400, 100))
        states = extrema_state(noisy, winter_100)
        timing_error = np.abs(states[:, 1::2] - clean[1::2])
        assert timing_error.max() < 0.02, (seed, timing_error.max(axis=0))
        # Angles are read off the smoothed curve at the found time: unbiased to a fraction of 1°.
        assert np.all(np.abs(states[:, 0::2].mean(axis=0)) < 0.15)


def test_extrema_state_is_vectorised(winter_100):
    rng = np.random.default_rng(5)
    measured = winter_100 * rng.uniform(0.8, 1.2, (5, 1)) + rng.normal(0.0, 2.0, (5, 100))
    for method in ("registration", "peak"):
        states = extrema_state(measured, winter_100, method=method)
        for row, state in zip(measured, states, strict=True):
            np.testing.assert_allclose(extrema_state(row, winter_100, method=method), state)


@pytest.mark.parametrize("method", ["registration", "peak"])
def test_flat_stride_has_a_defined_state(winter_100, method):
    state = extrema_state(np.full(100, 20.0), winter_100, method=method)
    np.testing.assert_allclose(state[1::2], 0.0)
    np.testing.assert_allclose(state[0::2], 20.0 - knee_extrema(winter_100).value_deg, atol=1e-9)


def test_odd_strides_give_finite_states(winter_100):
    phase = np.arange(100) / 100
    odd = np.stack(
        [
            np.where(phase < 0.5, 0.0, 60.0),  # step
            60.0 * phase,  # sawtooth
            np.sin(2 * np.pi * phase),  # one peak only
            -winter_100,  # upside down
            np.r_[np.zeros(99), 1e4],  # spike
            20.0 + 1e-6 * np.random.default_rng(0).normal(size=100),  # almost flat
        ]
    )
    for method in ("registration", "peak"):
        states = extrema_state(odd, winter_100, method=method, window_frac=0.15)
        assert np.all(np.isfinite(states))
        assert np.all(np.abs(states[:, 1::2]) <= 0.15 + 1e-12)


@settings(max_examples=40, deadline=None)
@given(
    curve=hnp.arrays(
        np.float64,
        st.integers(12, 120),
        elements=st.floats(-90.0, 150.0, allow_nan=False, allow_infinity=False),
    ),
    method=st.sampled_from(["registration", "peak"]),
    window_frac=st.floats(0.05, 0.3),
)
def test_any_finite_stride_gives_a_finite_state(curve, method, window_frac):
    target = scipy.signal.resample(WINTER_KNEE_DEG[:-1], 50)
    state = extrema_state(curve, target, method=method, window_frac=window_frac)
    assert state.shape == (8,)
    assert np.all(np.isfinite(state))
    assert np.all(np.abs(state[1::2]) <= window_frac + 1e-12)


def test_extrema_bad_input_raises_input_error(winter_100):
    phase = np.arange(100) / 100
    with pytest.raises(InputError, match="single flexion peak"):
        extrema_state(winter_100, np.sin(2 * np.pi * phase))
    with pytest.raises(InputError, match="at least 12 samples"):
        extrema_state(np.zeros(8), winter_100)
    with pytest.raises(InputError, match="window_frac"):
        extrema_state(winter_100, winter_100, window_frac=0.6)
    with pytest.raises(InputError, match="non-finite"):
        extrema_state(np.r_[winter_100[:-1], np.inf], winter_100)


def test_target_of_another_resolution_is_resampled(winter_100):
    state = extrema_state(winter_100, winter_100[::2])  # 50 samples, same curve
    np.testing.assert_allclose(state[1::2], 0.0, atol=2e-3)
    np.testing.assert_allclose(state[0::2], 0.0, atol=0.2)


def test_a_local_delay_is_read_fully_by_peak_and_partly_by_registration(winter_100):
    # Delay the curve by up to 3 % of the cycle around each extremum, tapering off with an SD of
    # 8 % of the cycle: the documented locality price of the registration method.
    phase = np.arange(100) / 100
    coefficients = fourier_coefficients(winter_100, 49)
    harmonics = np.arange(1, 50)
    for k, centre in enumerate(knee_extrema(winter_100).timing_frac):
        taper = np.exp(-0.5 * (((phase - centre + 0.5) % 1.0 - 0.5) / 0.08) ** 2)
        source = (phase - 0.03 * taper)[:, None] * 2 * np.pi * harmonics
        delayed = (
            coefficients[0] / 2
            + np.cos(source) @ coefficients[1::2]
            + np.sin(source) @ coefficients[2::2]
        )
        peak = extrema_state(delayed, winter_100, method="peak")[2 * k + 1]
        registration = extrema_state(delayed, winter_100)[2 * k + 1]
        assert 0.02 < peak < 0.035
        assert 0.005 < registration < peak
