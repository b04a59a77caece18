"""State representations of one stride's knee curve, and the stage costs built on them.

A *curve* is one gait cycle (heel strike to heel strike) of the knee flexion angle in degrees,
sampled uniformly in phase with the **endpoint excluded**: sample ``j`` of ``T`` lies at phase
``j / T`` (fraction of the cycle), so the array holds exactly one period. Every function here
accepts one curve, shape ``(n_samples,)``, or many strides at once, shape
``(n_strides, n_samples)``; outputs lose the last axis accordingly. A heel-strike-to-heel-strike
curve that *includes* its endpoint (for example 101 points at 0, 1, ..., 100 % of the cycle, where
the last point is the next stride's first) is accepted with ``endpoint=True``: the last sample is
dropped, leaving 100 samples at 0, 1, ..., 99 %. Dropping (rather than averaging the two ends)
keeps every remaining sample a measurement at its own phase.

Two representations of the paper (Sections II-A and II-B), both differences *measured - target*:

* :func:`fourier_state` -- ``s = [Δa0, Δa1, Δb1, ..., ΔaN, ΔbN]``, length ``2N + 1``, with the
  paper's convention ``θ_N(ζ) = a0/2 + Σ_{n=1..N} a_n cos(2πnζ) + b_n sin(2πnζ)`` (eq. 8). The
  paper's listing of ``s`` stops at ``Δa_{N-1}, Δb_{N-1}``; we read that as a typo, because its own
  Parseval argument sums ``n = 1..N`` and ``N = 6`` harmonics are said to suffice, so the state
  holds all ``N`` harmonics.
* :func:`extrema_state` -- ``s = [ΔP1, ΔD1, ..., ΔP4, ΔD4]`` (eq. 6) for the stance flexion peak,
  the stance extension minimum, the swing flexion peak and the swing extension minimum.

Stage costs: :func:`trajectory_cost` (eq. 2), :func:`extrema_cost` (eq. 7), :func:`fourier_cost`
(eq. 9, with the ``a0`` term of Parseval's relation corrected, see there).

Units: angles enter in degrees. Callers that want O(1) states and costs pass ``angle_unit_deg``
(e.g. ``10.0``: angles in units of 10°) to the *state* functions and to :func:`trajectory_cost`; the
cost functions of a state (:func:`fourier_cost`, :func:`extrema_cost`) take the state as it is, so
the unit is chosen once, where the state is made. Timings are fractions of the cycle (0.01 = 1 %).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kneestudy.infra.errors import InputError

__all__ = [
    "EXTREMA_NAMES",
    "KneeExtrema",
    "extrema_cost",
    "extrema_state",
    "fourier_coefficients",
    "fourier_cost",
    "fourier_cost_matrix",
    "fourier_reconstruct",
    "fourier_state",
    "knee_extrema",
    "periodic_samples",
    "trajectory_cost",
]

#: The four knee extrema of :func:`extrema_state`, in state order (and in cycle order).
EXTREMA_NAMES: tuple[str, ...] = (
    "stance_flexion_peak",
    "stance_extension_min",
    "swing_flexion_peak",
    "swing_extension_min",
)
_IS_MAXIMUM = np.array([True, False, True, False])

#: Fewest samples per cycle the extrema search accepts (four extrema need room to be told apart).
MIN_EXTREMA_SAMPLES = 12

#: Gauss-Newton iterations of the registration refinement (it starts within a sample of optimum).
_REGISTRATION_ITERATIONS = 6

FloatArray = NDArray[np.float64]


# --------------------------------------------------------------------------------------------------
# Curves
# --------------------------------------------------------------------------------------------------


def periodic_samples(
    curve: ArrayLike, *, endpoint: bool = False, name: str = "curve"
) -> FloatArray:
    """Return ``curve`` as a float array holding exactly one period.

    Args:
        curve: knee angle (deg), shape ``(n_samples,)`` or ``(n_strides, n_samples)``, uniformly
            sampled over one cycle.
        endpoint: ``True`` if the last sample repeats the cycle's start (heel strike to heel strike
            inclusive, e.g. 101 points at 0..100 %); it is dropped.
        name: the argument's name, for error messages.

    Returns:
        Float array of shape ``(n_samples,)`` or ``(n_strides, n_samples)`` (one fewer sample with
        ``endpoint=True``).

    Raises:
        InputError: if the array is not 1-D or 2-D, has fewer than 3 samples per period, or holds a
            non-finite value.
    """
    x = np.asarray(curve, dtype=np.float64)
    if x.ndim not in (1, 2):
        raise InputError(
            f"must have shape (n_samples,) or (n_strides, n_samples), got {x.shape}", field=name
        )
    if endpoint:
        x = x[..., :-1]
    if x.shape[-1] < 3:
        raise InputError(f"needs at least 3 samples per period, got {x.shape[-1]}", field=name)
    if not np.all(np.isfinite(x)):
        bad = np.argwhere(~np.isfinite(x))[0]
        raise InputError(
            f"holds a non-finite value at index {tuple(int(i) for i in bad)}", field=name
        )
    return x


def _check_harmonics(n_harmonics: int, n_samples: int) -> None:
    if isinstance(n_harmonics, bool) or not isinstance(n_harmonics, int | np.integer):
        raise InputError(f"must be an integer, got {n_harmonics!r}", field="n_harmonics")
    if n_harmonics < 0 or 2 * n_harmonics >= n_samples:
        raise InputError(
            f"must satisfy 0 <= n_harmonics < n_samples / 2 = {n_samples / 2} (the Nyquist limit), "
            f"got {n_harmonics}",
            field="n_harmonics",
        )


# --------------------------------------------------------------------------------------------------
# Fourier representation
# --------------------------------------------------------------------------------------------------


def fourier_coefficients(
    curve: ArrayLike, n_harmonics: int, *, endpoint: bool = False
) -> FloatArray:
    """Fourier series coefficients of a periodic curve with the paper's ``a0/2`` convention (eq. 8).

    ``θ_N(ζ) = a0/2 + Σ_{n=1..N} a_n cos(2πnζ) + b_n sin(2πnζ)`` with ``ζ`` the phase in cycles. The
    coefficients are the discrete ones, computed by ``numpy.fft.rfft``: ``a_n = (2/T) Re X_n``,
    ``b_n = -(2/T) Im X_n``. They are exact for a curve band-limited to fewer than ``T/2`` harmonics
    and independent of ``T`` for a well-resolved curve, so curves of different resolutions compare.

    Args:
        curve: angle (any unit; the coefficients carry it), shape ``(n_samples,)`` or
            ``(n_strides, n_samples)``, one period, endpoint excluded (see ``endpoint``).
        n_harmonics: ``N``; must be below ``n_samples / 2``.
        endpoint: drop a last sample that repeats the first (see :func:`periodic_samples`).

    Returns:
        ``[a0, a1, b1, ..., aN, bN]``, shape ``(2N + 1,)`` or ``(n_strides, 2N + 1)``.

    Raises:
        InputError: for a bad curve or ``n_harmonics``.
    """
    x = periodic_samples(curve, endpoint=endpoint)
    n_samples = x.shape[-1]
    _check_harmonics(n_harmonics, n_samples)
    spectrum = np.fft.rfft(x, axis=-1)[..., : n_harmonics + 1] * (2.0 / n_samples)
    coefficients = np.empty((*x.shape[:-1], 2 * n_harmonics + 1))
    coefficients[..., 0] = spectrum[..., 0].real
    coefficients[..., 1::2] = spectrum[..., 1:].real
    coefficients[..., 2::2] = -spectrum[..., 1:].imag
    return coefficients


def fourier_reconstruct(coefficients: ArrayLike, n_samples: int) -> FloatArray:
    """Evaluate the truncated series ``θ_N`` (eq. 8) at the phases ``j / n_samples``.

    The inverse of :func:`fourier_coefficients` for band-limited curves.

    Args:
        coefficients: ``[a0, a1, b1, ..., aN, bN]``, shape ``(2N + 1,)`` or ``(n_strides, 2N + 1)``.
        n_samples: samples per period of the result; must exceed ``2N``.

    Returns:
        The curve, shape ``(n_samples,)`` or ``(n_strides, n_samples)``, endpoint excluded.

    Raises:
        InputError: if the coefficient vector has even length or ``n_samples <= 2N``.
    """
    c = np.asarray(coefficients, dtype=np.float64)
    if c.ndim not in (1, 2) or c.shape[-1] % 2 != 1:
        raise InputError(
            f"must have shape (2N+1,) or (n_strides, 2N+1), got {c.shape}", field="coefficients"
        )
    n_harmonics = (c.shape[-1] - 1) // 2
    _check_harmonics(n_harmonics, n_samples)
    spectrum = np.zeros((*c.shape[:-1], n_samples // 2 + 1), dtype=np.complex128)
    spectrum[..., 0] = c[..., 0]
    spectrum[..., 1 : n_harmonics + 1] = c[..., 1::2] - 1j * c[..., 2::2]
    return np.fft.irfft(spectrum * (n_samples / 2.0), n=n_samples, axis=-1)


def fourier_state(
    measured: ArrayLike,
    target: ArrayLike,
    n_harmonics: int = 6,
    *,
    endpoint: bool = False,
    angle_unit_deg: float = 1.0,
) -> FloatArray:
    """The frequency-domain state ``s = [Δa0, Δa1, Δb1, ..., ΔaN, ΔbN]`` (Section II-B).

    ``Δ`` is measured minus target. The state has ``2N + 1`` entries: the paper's listing stops at
    ``N - 1``, which we treat as a typo (see the module docstring). ``b0`` does not exist in eq. (8)
    and is not part of the state.

    Args:
        measured: knee angle (deg), shape ``(n_samples,)`` or ``(n_strides, n_samples)``.
        target: target knee angle (deg), shape ``(n_target_samples,)`` (broadcast over strides) or
            the shape of ``measured``; its resolution may differ from ``measured``'s.
        n_harmonics: ``N``, below half of either resolution.
        endpoint: both curves include a duplicated endpoint, which is dropped.
        angle_unit_deg: the angle unit of the state, in degrees (``10.0``: units of 10°).

    Returns:
        ``s``, shape ``(2N + 1,)`` or ``(n_strides, 2N + 1)``, in units of ``angle_unit_deg``.

    Raises:
        InputError: for bad curves, ``n_harmonics`` or ``angle_unit_deg``.
    """
    unit = _check_unit(angle_unit_deg)
    delta = fourier_coefficients(measured, n_harmonics, endpoint=endpoint) - fourier_coefficients(
        target, n_harmonics, endpoint=endpoint
    )
    return delta / unit


def fourier_cost_matrix(n_harmonics: int) -> FloatArray:
    """The diagonal matrix ``S`` with ``fourier_cost(s, 0, ·) = sᵀ S s`` (eq. 9, corrected).

    ``S = ½ diag(½, 1, 1, ..., 1)``, shape ``(2N + 1, 2N + 1)``. Useful to build initial Q weights
    (:func:`learning.qfunction.naive_q_matrix`).

    Args:
        n_harmonics: ``N``.

    Returns:
        ``S``, shape ``(2N + 1, 2N + 1)``.
    """
    if n_harmonics < 0:
        raise InputError(f"must be >= 0, got {n_harmonics}", field="n_harmonics")
    weights = np.full(2 * n_harmonics + 1, 0.5)
    weights[0] = 0.25
    return np.diag(weights)


# --------------------------------------------------------------------------------------------------
# Stage costs
# --------------------------------------------------------------------------------------------------


def _check_unit(angle_unit_deg: float) -> float:
    unit = float(angle_unit_deg)
    if not (np.isfinite(unit) and unit > 0):
        raise InputError(
            f"must be a positive number of degrees, got {angle_unit_deg!r}", field="angle_unit_deg"
        )
    return unit


def _quadratic_form(x: FloatArray, matrix: ArrayLike, name: str) -> FloatArray:
    """``xᵀ M x`` over the last axis of ``x`` (shape ``(..., k)``) for a ``(k, k)`` matrix."""
    m = np.asarray(matrix, dtype=np.float64)
    k = x.shape[-1]
    if m.shape != (k, k):
        raise InputError(
            f"must have shape ({k}, {k}) to match a vector of length {k}, got {m.shape}", field=name
        )
    return np.einsum("...i,ij,...j->...", x, m, x)


def _action_cost(u: ArrayLike, r_u: ArrayLike) -> FloatArray:
    action = np.asarray(u, dtype=np.float64)
    if action.ndim not in (1, 2):
        raise InputError(
            f"must have shape (n_actions,) or (n_strides, n_actions), got {action.shape}", field="u"
        )
    return _quadratic_form(action, r_u, "r_u")


def _as_state(s: ArrayLike) -> FloatArray:
    state = np.asarray(s, dtype=np.float64)
    if state.ndim not in (1, 2):
        raise InputError(
            f"must have shape (state_dim,) or (n_strides, state_dim), got {state.shape}", field="s"
        )
    return state


def trajectory_cost(
    measured: ArrayLike,
    target: ArrayLike,
    u: ArrayLike,
    r_u: ArrayLike,
    *,
    endpoint: bool = False,
    angle_unit_deg: float = 1.0,
) -> FloatArray | float:
    """The original stage cost ``g_x = (1/T) ‖x - x̄‖² + uᵀ R_u u`` (eq. 2).

    Args:
        measured: knee angle (deg), shape ``(T,)`` or ``(n_strides, T)``.
        target: target knee angle (deg), shape ``(T,)`` or that of ``measured``.
        u: action, shape ``(m,)`` or ``(n_strides, m)``.
        r_u: ``R_u``, shape ``(m, m)``.
        endpoint: both curves include a duplicated endpoint, which is dropped (``T`` counts the
            rest).
        angle_unit_deg: the angle unit of the tracking term, in degrees; with ``10.0`` the first
            term is the mean squared error in units of (10°)².

    Returns:
        The cost, a float or shape ``(n_strides,)``.

    Raises:
        InputError: if the curves' resolutions differ or shapes do not match.
    """
    unit = _check_unit(angle_unit_deg)
    x = periodic_samples(measured, endpoint=endpoint, name="measured")
    x_bar = periodic_samples(target, endpoint=endpoint, name="target")
    if x.shape[-1] != x_bar.shape[-1]:
        raise InputError(
            f"has {x_bar.shape[-1]} samples per period but measured has {x.shape[-1]}",
            field="target",
        )
    tracking = np.mean(((x - x_bar) / unit) ** 2, axis=-1)
    return _maybe_scalar(tracking + _action_cost(u, r_u))


def fourier_cost(s: ArrayLike, u: ArrayLike, r_u: ArrayLike) -> FloatArray | float:
    """The frequency-domain stage cost (eq. 9, with the ``a0`` term corrected).

    ``g(s, u) = ½ (½ Δa0² + Σ_{n=1..N} Δa_n² + Δb_n²) + uᵀ R_u u``. With the ``a0/2`` convention,
    Parseval's relation is ``∫_0^1 (θ_N - θ̄_N)² dζ = Δa0²/4 + ½ Σ (Δa_n² + Δb_n²)``; the paper
    prints ``½ (a_n - ā_n)²`` for the constant term (and then ``½ ‖s‖²``), which double-counts
    ``Δa0``. Here the ``a0`` component is weighted by ½ inside the ``½ ‖·‖²`` so that for a curve
    band-limited to ``N`` harmonics the first term equals ``(1/T) ‖x - x̄‖²`` of
    :func:`trajectory_cost` exactly (in the same angle unit as ``s``).

    Args:
        s: Fourier state, shape ``(2N + 1,)`` or ``(n_strides, 2N + 1)``.
        u: action, shape ``(m,)`` or ``(n_strides, m)``.
        r_u: ``R_u``, shape ``(m, m)``.

    Returns:
        The cost, a float or shape ``(n_strides,)``.
    """
    state = _as_state(s)
    if state.shape[-1] % 2 != 1:
        raise InputError(f"a Fourier state has odd length 2N+1, got {state.shape[-1]}", field="s")
    tracking = 0.5 * (0.5 * state[..., 0] ** 2 + np.sum(state[..., 1:] ** 2, axis=-1))
    return _maybe_scalar(tracking + _action_cost(u, r_u))


def extrema_cost(s: ArrayLike, u: ArrayLike, r_s: ArrayLike, r_u: ArrayLike) -> FloatArray | float:
    """The time-domain stage cost ``g(s, u) = sᵀ R_s s + uᵀ R_u u`` (eq. 7).

    Args:
        s: extrema state, shape ``(8,)`` or ``(n_strides, 8)`` (any length works).
        u: action, shape ``(m,)`` or ``(n_strides, m)``.
        r_s: ``R_s``, shape ``(len(s), len(s))``; the state mixes angles and timings, so its
            diagonal sets their exchange rate (e.g. 1 per (10°)² against 1 per (10 % of cycle)²).
        r_u: ``R_u``, shape ``(m, m)``.

    Returns:
        The cost, a float or shape ``(n_strides,)``.
    """
    state = _as_state(s)
    return _maybe_scalar(_quadratic_form(state, r_s, "r_s") + _action_cost(u, r_u))


def _maybe_scalar(values: FloatArray) -> FloatArray | float:
    return float(values) if np.ndim(values) == 0 else values


# --------------------------------------------------------------------------------------------------
# Extrema representation
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class KneeExtrema:
    """The four knee extrema of one curve, in :data:`EXTREMA_NAMES` order.

    Attributes:
        timing_frac: phase of each extremum, fraction of the cycle in ``[0, 1)``, shape ``(4,)``.
        value_deg: knee angle at each extremum (deg), shape ``(4,)``.
    """

    timing_frac: FloatArray
    value_deg: FloatArray


def _smooth(x: FloatArray, smooth_frac: float) -> FloatArray:
    """Circular Savitzky-Golay smoothing (cubic) over about ``smooth_frac`` of the cycle.

    A cubic local fit leaves peaks nearly untouched (it is exact for polynomials up to degree 3),
    unlike a moving average, and ``mode='wrap'`` treats the curve as periodic.
    """
    n_samples = x.shape[-1]
    window = round(smooth_frac * n_samples)
    window += 1 - window % 2  # odd
    if window < 5:
        return x
    import scipy.signal  # lazy: scipy.signal pulls in scipy.stats (~0.4 s per process)

    return scipy.signal.savgol_filter(
        x, min(window, n_samples - 1 + n_samples % 2), 3, mode="wrap", axis=-1
    )


def _interpolant(x: FloatArray, phase: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Band-limited (trigonometric) interpolant of sampled curves, and its derivatives, at phases.

    Args:
        x: curves, shape ``(n, T)``.
        phase: one phase per curve (cycles), shape ``(n,)``.

    Returns:
        Value, first and second derivative with respect to phase (per cycle), each shape ``(n,)``.
    """
    n_samples = x.shape[-1]
    weights = np.full(n_samples // 2 + 1, 2.0 / n_samples)
    weights[0] = 1.0 / n_samples
    if n_samples % 2 == 0:
        weights[-1] = 1.0 / n_samples  # Nyquist bin is counted once
    spectrum = np.fft.rfft(x, axis=-1) * weights
    omega = 2j * np.pi * np.arange(spectrum.shape[-1])
    terms = spectrum * np.exp(np.outer(phase, omega))
    return (
        terms.real.sum(axis=-1),
        (terms * omega).real.sum(axis=-1),
        (terms * omega**2).real.sum(axis=-1),
    )


def _refine_extremum(
    x: FloatArray, index: FloatArray, is_max: bool, movable: NDArray[np.bool_]
) -> tuple[FloatArray, FloatArray]:
    """Newton steps on the interpolant's derivative from sample ``index``, kept within one sample.

    Rows where ``movable`` is false, or where the interpolant's curvature has the wrong sign (a flat
    or odd neighbourhood), keep the sample's phase.
    """
    n_samples = x.shape[-1]
    start = index / n_samples
    phase = start.copy()
    for _ in range(4):
        _, slope, curvature = _interpolant(x, phase)
        good = (curvature < 0) if is_max else (curvature > 0)
        step = np.where(good & movable, -slope / np.where(good, curvature, 1.0), 0.0)
        phase = np.clip(phase + step, start - 1.0 / n_samples, start + 1.0 / n_samples)
    value, _, _ = _interpolant(x, phase)
    return phase % 1.0, value


def _arc_argmin(y: FloatArray, start: int, stop: int) -> int:
    """Index of the minimum of periodic ``y`` strictly between ``start`` and ``stop`` (forward)."""
    n_samples = y.shape[-1]
    length = (stop - start) % n_samples
    if length < 2:
        raise InputError(
            "has its two flexion peaks on neighbouring samples; expected a knee-like curve",
            field="target",
        )
    arc = (start + np.arange(1, length)) % n_samples
    return int(arc[np.argmin(y[arc])])


def _extrema_indices(y: FloatArray) -> NDArray[np.intp]:
    """Sample indices of the four knee extrema of one periodic (smoothed) curve, in cycle order."""
    import scipy.signal  # lazy, see _smooth

    n_samples = y.shape[-1]
    tiled = np.concatenate([y, y, y])
    peaks, properties = scipy.signal.find_peaks(tiled, prominence=0.0)
    middle = (peaks >= n_samples) & (peaks < 2 * n_samples)
    peaks, prominences = peaks[middle] - n_samples, properties["prominences"][middle]
    swing = int(np.argmax(y))
    others = peaks != swing
    if not np.any(others) or np.ptp(y) == 0:
        raise InputError(
            "has a single flexion peak; expected a knee-like curve with a stance and a swing "
            "flexion peak (two local maxima)",
            field="target",
        )
    stance = int(peaks[others][np.argmax(prominences[others])])
    stance_min = _arc_argmin(y, stance, swing)
    swing_min = _arc_argmin(y, swing, stance)
    return np.array([stance, stance_min, swing, swing_min])


def knee_extrema(
    curve: ArrayLike, *, smooth_frac: float = 0.1, endpoint: bool = False
) -> KneeExtrema:
    """Find the four knee extrema of a clean, knee-like curve (the target).

    The swing flexion peak is the curve's maximum; the stance flexion peak is the most prominent
    other local maximum; the stance extension minimum and the swing extension minimum are the minima
    of the arcs between them. Each is refined off the sample grid by Newton steps on the curve's
    band-limited interpolant. The curve is first smoothed as in :func:`extrema_state` (same
    ``smooth_frac``), so that target and measured extrema come from the same operator.

    On Winter's normative curve (every 2 %): 15.6° at 14 %, 7.2° at 40 %, 59.8° at 70-71 %, -0.7°
    near 96-97 %.

    Args:
        curve: knee angle (deg), shape ``(n_samples,)``, ``n_samples >= 12``.
        smooth_frac: width of the circular cubic Savitzky-Golay smoother, fraction of the cycle
            (0 or anything under 5 samples: none).
        endpoint: drop a last sample that repeats the first.

    Returns:
        The extrema (timing in fraction of cycle, value in deg).

    Raises:
        InputError: if the curve is not 1-D, too short, or not knee-like (no second local maximum).
    """
    y = periodic_samples(curve, endpoint=endpoint, name="target")
    if y.ndim != 1:
        raise InputError(f"must be one curve of shape (n_samples,), got {y.shape}", field="target")
    _check_extrema_samples(y.shape[-1], "target")
    smoothed = _smooth(y, smooth_frac)
    indices = _extrema_indices(smoothed)
    timing = np.empty(4)
    value = np.empty(4)
    everywhere = np.ones(1, dtype=bool)
    for k, index in enumerate(indices):
        phase, val = _refine_extremum(
            smoothed[None, :], np.array([float(index)]), bool(_IS_MAXIMUM[k]), everywhere
        )
        timing[k], value[k] = phase[0], val[0]
    return KneeExtrema(timing_frac=timing, value_deg=value)


def _check_extrema_samples(n_samples: int, name: str) -> None:
    if n_samples < MIN_EXTREMA_SAMPLES:
        raise InputError(
            f"needs at least {MIN_EXTREMA_SAMPLES} samples per period for the extrema state, "
            f"got {n_samples}",
            field=name,
        )


def _window(centre_frac: float, half_width_frac: float, n_samples: int) -> NDArray[np.intp]:
    """Sample indices within ``half_width_frac`` (circularly) of ``centre_frac``, in phase order."""
    offsets = np.arange(n_samples) / n_samples - centre_frac
    distance = (offsets + 0.5) % 1.0 - 0.5
    inside = np.abs(distance) <= half_width_frac + 1e-12
    order = np.argsort(distance[inside])
    return np.flatnonzero(inside)[order]


def _peak_timing(
    x: FloatArray,
    centre_frac: float,
    window: NDArray[np.intp],
    is_max: bool,
    flat: NDArray[np.bool_],
) -> FloatArray:
    """Phase of the extremum of each row of ``x`` inside ``window`` (method ``"peak"``).

    Ties (within 1e-12 deg) go to the sample nearest the window's centre, so a flat window reports
    the centre; an extremum on the window's edge is not refined (it is a bound, not a peak).
    """
    n_samples = x.shape[-1]
    sign = 1.0 if is_max else -1.0
    values = sign * x[:, window]
    distance = np.abs((window / n_samples - centre_frac + 0.5) % 1.0 - 0.5)
    candidate = values >= values.max(axis=1, keepdims=True) - 1e-12
    best = np.argmin(np.where(candidate, distance, np.inf), axis=1)
    interior = (best > 0) & (best < window.size - 1) & ~flat
    phase, _ = _refine_extremum(x, window[best].astype(np.float64), is_max, interior)
    return np.where(flat, centre_frac, phase)


def _registration_shift(
    x: FloatArray,
    template: FloatArray,
    window: NDArray[np.intp],
    max_shift_frac: float,
    flat: NDArray[np.bool_],
) -> FloatArray:
    """Time shift (fraction of cycle) of each row's window against the template ("registration").

    Least squares ``x_j ≈ c + b · template(t_j - δ)`` over the window samples ``j``, for an offset
    ``c``, a gain ``b`` and a shift ``|δ| <= max_shift_frac``: a grid search over whole-sample
    shifts by normalised cross-correlation, then Gauss-Newton steps on ``(c, b, δ)`` with the
    template shifted off-grid through its band-limited interpolant. For ``x = template`` the result
    is exactly 0.
    """
    n_samples = x.shape[-1]
    max_shift = int(np.floor(max_shift_frac * n_samples + 1e-9))
    shifts = np.arange(-max_shift, max_shift + 1)
    observed = x[:, window]
    observed_c = observed - observed.mean(axis=1, keepdims=True)
    shifted = template[(window[None, :] - shifts[:, None]) % n_samples]  # (n_shifts, n_window)
    shifted_c = shifted - shifted.mean(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        correlation = (observed_c @ shifted_c.T) / np.sqrt(
            np.sum(observed_c**2, axis=1)[:, None] * np.sum(shifted_c**2, axis=1)[None, :]
        )
    correlation = np.where(np.isfinite(correlation), correlation, -np.inf)
    coarse = shifts[np.argmax(correlation, axis=1)] / n_samples

    spectrum = np.fft.rfft(template)
    omega = 2j * np.pi * np.arange(spectrum.size)
    delta = coarse.copy()
    # Initial offset and gain: linear least squares at the coarse shift.
    template_w = template[
        (window[None, :] - np.rint(coarse * n_samples).astype(int)[:, None]) % n_samples
    ]
    template_c = template_w - template_w.mean(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        gain = np.sum(observed_c * template_c, axis=1) / np.sum(template_c**2, axis=1)
    gain = np.where(np.isfinite(gain), gain, 0.0)
    offset = observed.mean(axis=1) - gain * template_w.mean(axis=1)
    for _ in range(_REGISTRATION_ITERATIONS):
        phase = np.exp(-np.outer(delta, omega))  # shifting by δ multiplies harmonic n by e^{-2πinδ}
        value = np.fft.irfft(spectrum * phase, n=n_samples, axis=-1)[:, window]
        slope = np.fft.irfft(spectrum * omega * phase, n=n_samples, axis=-1)[:, window]
        residual = observed - offset[:, None] - gain[:, None] * value
        jacobian = np.stack([np.ones_like(value), value, -gain[:, None] * slope], axis=-1)
        normal = np.einsum("rwi,rwj->rij", jacobian, jacobian)
        normal += 1e-9 * np.einsum("rii->ri", normal)[:, :, None] * np.eye(3) + 1e-12 * np.eye(3)
        step = np.linalg.solve(normal, np.einsum("rwi,rw->ri", jacobian, residual)[..., None])[
            ..., 0
        ]
        offset = offset + step[:, 0]
        gain = gain + step[:, 1]
        delta = np.clip(
            delta + np.clip(step[:, 2], -1.0 / n_samples, 1.0 / n_samples),
            -max_shift_frac,
            max_shift_frac,
        )
    delta = np.where(np.isfinite(delta), delta, coarse)
    delta[flat] = 0.0
    return delta


def extrema_state(
    measured: ArrayLike,
    target: ArrayLike,
    *,
    window_frac: float = 0.15,
    method: Literal["registration", "peak"] = "registration",
    smooth_frac: float = 0.1,
    endpoint: bool = False,
    angle_unit_deg: float = 1.0,
    flat_tol_deg: float = 1e-9,
) -> FloatArray:
    """The time-domain state ``s = [ΔP1, ΔD1, ΔP2, ΔD2, ΔP3, ΔD3, ΔP4, ΔD4]`` (eq. 6).

    ``ΔP_k`` is the measured minus the target angle at extremum ``k`` (units of ``angle_unit_deg``)
    and ``ΔD_k`` the measured minus the target timing (fraction of the cycle, positive = late), for
    the extrema of :data:`EXTREMA_NAMES`. The target's extrema come from :func:`knee_extrema`. Each
    measured extremum is looked for in a circular window of ``±window_frac`` around the target's, on
    the measured curve smoothed by the same operator as the target, so that the target's own state
    is exactly 0.

    Timing methods:

    * ``"registration"`` (default): the time shift that best aligns the measured window with the
      target's (least squares with a free offset and gain, i.e. the maximum of the normalised
      cross-correlation, refined off-grid). For a measured neighbourhood that is a shifted and
      scaled copy of the target's, this is exactly the extremum's shift; unlike an argmax it uses
      the flanks as well as the tip, which is what makes it robust to noise: the stance extrema are
      shallow (Winter's extension minimum curves by about 0.6° per (2 % of cycle)²), so 1° noise
      moves an argmax by several % of the cycle, while the shift estimate stays within 2 % at 100
      samples per cycle (largest errors over 2000 noisy Winter strides: 1.0, 1.6, 0.3, 0.4 % for
      the four extrema; the ``"peak"`` method: 3.8, 6.7, 1.8, 2.0 %). The price is locality: the
      shift is that of the whole ``±window_frac`` neighbourhood, so a delay confined to the tip is
      under-reported (a 3 % delay tapering off with an SD of 4 % of the cycle reads as 0.4-1.3 %,
      with an SD of 8 % as 1.5-2.4 %; the peak method reads 2.1-2.8 %). A smaller ``window_frac``
      makes it more local and noisier.
    * ``"peak"``: the literal extremum of the smoothed measured curve within the window, refined by
      Newton steps on its band-limited interpolant (what the time-domain literature does).

    ``ΔP_k`` is read off the smoothed measured curve (band-limited interpolant) at the measured
    timing. A window whose peak-to-peak range is at most ``flat_tol_deg`` (a flat stride) has no
    extremum; it reports the target's timing (``ΔD_k = 0``) and its own level. The output is finite
    for any finite input; ``|ΔD_k| <= window_frac``.

    Args:
        measured: knee angle (deg), shape ``(n_samples,)`` or ``(n_strides, n_samples)``,
            ``n_samples >= 12``.
        target: target knee angle (deg), shape ``(n_target_samples,)``, knee-like (two flexion
            peaks); resampled (FFT) to ``n_samples`` if its resolution differs.
        window_frac: half-width of the search window, fraction of the cycle, in ``(0, 0.5)``.
        method: ``"registration"`` or ``"peak"``, see above.
        smooth_frac: width of the circular cubic Savitzky-Golay smoother applied to both curves,
            fraction of the cycle (0: none).
        endpoint: both curves include a duplicated endpoint, which is dropped.
        angle_unit_deg: the angle unit of ``ΔP``, in degrees.
        flat_tol_deg: peak-to-peak range (deg) below which a window counts as flat.

    Returns:
        ``s``, shape ``(8,)`` or ``(n_strides, 8)``.

    Raises:
        InputError: for bad curves or arguments, or a target that is not knee-like.
    """
    unit = _check_unit(angle_unit_deg)
    if not 0.0 < window_frac < 0.5:
        raise InputError(f"must lie in (0, 0.5), got {window_frac!r}", field="window_frac")
    if method not in ("registration", "peak"):
        raise InputError(f"must be 'registration' or 'peak', got {method!r}", field="method")
    if not 0.0 <= smooth_frac < 1.0:
        raise InputError(f"must lie in [0, 1), got {smooth_frac!r}", field="smooth_frac")
    x = periodic_samples(measured, endpoint=endpoint, name="measured")
    single = x.ndim == 1
    x = np.atleast_2d(x)
    n_samples = x.shape[-1]
    _check_extrema_samples(n_samples, "measured")
    y = periodic_samples(target, endpoint=endpoint, name="target")
    if y.ndim != 1:
        raise InputError(f"must be one curve of shape (n_samples,), got {y.shape}", field="target")
    if y.shape[-1] != n_samples:
        import scipy.signal  # lazy, see _smooth

        y = scipy.signal.resample(y, n_samples)
    target_extrema = knee_extrema(y, smooth_frac=smooth_frac)
    smoothed_target = _smooth(y, smooth_frac)
    smoothed = _smooth(x, smooth_frac)

    state = np.empty((x.shape[0], 8))
    for k in range(4):
        centre = float(target_extrema.timing_frac[k])
        window = _window(centre, window_frac, n_samples)
        flat = np.ptp(smoothed[:, window], axis=1) <= flat_tol_deg
        if method == "peak":
            timing = _peak_timing(smoothed, centre, window, bool(_IS_MAXIMUM[k]), flat)
            shift = np.clip((timing - centre + 0.5) % 1.0 - 0.5, -window_frac, window_frac)
        else:
            shift = _registration_shift(smoothed, smoothed_target, window, window_frac, flat)
        value, _, _ = _interpolant(smoothed, (centre + shift) % 1.0)
        state[:, 2 * k] = (value - target_extrema.value_deg[k]) / unit
        state[:, 2 * k + 1] = shift
    return state[0] if single else state
