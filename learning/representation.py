"""The chosen state representation of a stride and its stage cost, shared by agent and env.

A :class:`StrideRepresentation` turns a stride's prosthetic knee curve (101 points, heel strike to
heel strike, deg, as :class:`gait.StrideRecord` holds it) into the learner's state and prices a
state-action pair. It is a thin, validated configuration over :mod:`learning.features`, so that
:class:`learning.agent.HarmonicQAgent` and :class:`learning.env.KneeStrideEnv` compute exactly the
same numbers.

Units: angles in units of :data:`ANGLE_UNIT_DEG` = 10°, so that a 10° tracking error costs about 1
and both representations' costs are O(1); timings in fractions of the cycle.

* ``"fourier"`` (Section II-B): ``s = [Δa0, Δa1, Δb1, ..., ΔaN, ΔbN]`` (length ``2N + 1``) from
  :func:`learning.features.fourier_state`; stage cost eq. (9),
  ``g = ½ (½ Δa0² + Σ Δa_n² + Δb_n²) + uᵀ R_u u`` (:func:`learning.features.fourier_cost`, with
  the ``a0`` term corrected), which for a curve band-limited to ``N`` harmonics is exactly eq. (2)'s
  mean squared tracking error in (10°)².
* ``"time"`` (Section II-A): ``s = [ΔP1, ΔD1, ..., ΔP4, ΔD4]`` (length 8) from
  :func:`learning.features.extrema_state` (registration timing, ±15 %-of-cycle windows); stage
  cost eq. (7), ``g = sᵀ R_s s + uᵀ R_u u``, with the diagonal ``R_s`` of
  :func:`extrema_cost_matrix`: ``¼`` on each ``ΔP_k`` and ``¼ (θ̄'_rms / 10°)²`` on each
  ``ΔD_k``, where ``θ̄'_rms`` is the RMS phase-slope of the target (deg per cycle; 176 for
  Winter's curve, so the timing weight is 77.7). With these weights a uniform offset ``c`` of the
  whole curve (``ΔP_k = c``) and a uniform time shift ``δ`` (``ΔD_k = δ``) cost what eq. (2)
  charges for them, ``c²`` and ``δ² · mean(θ̄'²)``, so the two representations price the same
  curve on the same scale. The paper leaves ``R_s`` as a tuning matrix; this is our choice.

A fall has no meaningful curve: its transition is priced by a fixed cost-to-go instead (see
:class:`learning.agent.HarmonicQAgent`), never by :meth:`StrideRepresentation.cost`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gait.cycle import CYCLE_POINTS
from gait.targets import normative_knee_deg
from infra.errors import InputError
from learning.features import (
    extrema_cost,
    extrema_state,
    fourier_coefficients,
    fourier_cost,
    fourier_cost_matrix,
    fourier_state,
)

__all__ = [
    "ANGLE_UNIT_DEG",
    "EXTREMA_STATE_DIM",
    "REPRESENTATIONS",
    "StrideRepresentation",
    "check_target",
    "extrema_cost_matrix",
    "state_size",
    "state_width",
]

#: Angle unit of states and costs, deg.
ANGLE_UNIT_DEG = 10.0
#: Length of the extrema state (four extrema, value and timing).
EXTREMA_STATE_DIM = 8
#: The representations, by name.
REPRESENTATIONS: tuple[str, ...] = ("fourier", "time")

FloatArray = NDArray[np.float64]
Representation = Literal["fourier", "time"]


def check_target(target_deg: ArrayLike) -> FloatArray:
    """``target_deg`` as a float array, checked: 101 finite knee angles, deg (0-100 % of the cycle).

    Raises:
        InputError: for another shape or a non-finite angle (field ``target_deg``).
    """
    target = np.asarray(target_deg, dtype=np.float64)
    if target.shape != (CYCLE_POINTS,) or not np.all(np.isfinite(target)):
        raise InputError(
            f"must be {CYCLE_POINTS} finite knee angles (deg, 0-100 % of the cycle), "
            f"got shape {target.shape}",
            field="target_deg",
        )
    return target


def state_size(kind: str, n_harmonics: int) -> int:
    """``n``, the length of a state: ``2N + 1`` for ``"fourier"``, :data:`EXTREMA_STATE_DIM`
    (8) for ``"time"``.

    Args:
        kind: ``"fourier"`` or ``"time"``.
        n_harmonics: ``N`` of the Fourier state (ignored for ``"time"``).
    """
    return 2 * int(n_harmonics) + 1 if kind == "fourier" else EXTREMA_STATE_DIM


def state_width(kinds: Sequence[str], n_harmonics: int) -> int:
    """The longest state of ``kinds``: how many state columns hold any of them (the shorter
    ones padded), e.g. a study's ``state_0 .. state_{w-1}``.

    Args:
        kinds: representation names (``"fourier"``, ``"time"``), at least one.
        n_harmonics: ``N`` of the Fourier state.
    """
    return max(state_size(kind, n_harmonics) for kind in kinds)


def extrema_cost_matrix(target_deg: ArrayLike, *, angle_unit_deg: float = ANGLE_UNIT_DEG):
    """The time-domain ``R_s`` (eq. 7) calibrated on the target curve, shape ``(8, 8)``.

    ``R_s = diag(¼, ¼ w, ¼, ¼ w, ¼, ¼ w, ¼, ¼ w)`` with ``w = mean(θ̄'²) / angle_unit_deg²``, the
    mean squared phase-slope of the target (``θ̄' = dθ̄/dζ``, deg per cycle, from its Fourier
    series up to the Nyquist limit). A uniform offset ``c`` at the four extrema then costs ``c²``
    and a uniform shift ``δ`` costs ``δ² mean(θ̄'²)``, as eq. (2) charges for them (see the module
    docstring).

    Args:
        target_deg: target knee angle, shape ``(101,)``, deg, endpoint included.
        angle_unit_deg: the angle unit of the state's ``ΔP`` (deg).

    Returns:
        ``R_s``, shape ``(8, 8)``.
    """
    target = check_target(target_deg)
    n_samples = CYCLE_POINTS - 1
    n_harmonics = (n_samples - 1) // 2
    c = fourier_coefficients(target, n_harmonics, endpoint=True)
    omega = 2.0 * np.pi * np.arange(1, n_harmonics + 1)
    mean_square_slope = 0.5 * np.sum(omega**2 * (c[1::2] ** 2 + c[2::2] ** 2))
    weights = np.tile([0.25, 0.25 * mean_square_slope / angle_unit_deg**2], 4)
    return np.diag(weights)


@dataclass(frozen=True, eq=False)
class StrideRepresentation:
    """A stride's state and stage cost under one representation.

    Args:
        kind: ``"fourier"`` or ``"time"`` (extrema).
        action_dim: ``m``, the length of the scaled action.
        n_harmonics: ``N`` of the Fourier state (ignored for ``"time"``).
        r_u: ``R_u``: a non-negative scalar (``r_u · I``) or an ``(m, m)`` symmetric positive
            semi-definite matrix, per scaled action unit squared.
        target_deg: target knee curve, shape ``(101,)``, deg; default Winter's normative curve.

    Attributes:
        state_dim: ``n`` (``2N + 1`` or 8).
        r_u_matrix: ``R_u``, shape ``(m, m)``.
        state_cost_matrix: ``S`` with tracking cost ``sᵀ S s``, shape ``(n, n)``
            (:func:`learning.features.fourier_cost_matrix` or :func:`extrema_cost_matrix`).
    """

    kind: Representation
    action_dim: int
    n_harmonics: int = 6
    r_u: float | ArrayLike = 0.01
    target_deg: ArrayLike | None = None
    state_dim: int = field(init=False)
    r_u_matrix: FloatArray = field(init=False, repr=False)
    state_cost_matrix: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.kind not in REPRESENTATIONS:
            raise InputError(
                f"must be one of {list(REPRESENTATIONS)}, got {self.kind!r}", field="representation"
            )
        m = self.action_dim
        if isinstance(m, bool) or not isinstance(m, int | np.integer) or m < 1:
            raise InputError(f"must be a positive integer, got {m!r}", field="action_dim")
        target = check_target(normative_knee_deg() if self.target_deg is None else self.target_deg)
        object.__setattr__(self, "target_deg", target)
        r_u = np.asarray(self.r_u, dtype=np.float64)
        r_u = float(r_u) * np.eye(m) if r_u.ndim == 0 else r_u
        if (
            r_u.shape != (m, m)
            or not np.all(np.isfinite(r_u))
            or not np.allclose(r_u, r_u.T)
            or np.linalg.eigvalsh(0.5 * (r_u + r_u.T)).min() < 0.0
        ):
            raise InputError(
                f"must be a scalar >= 0 or a symmetric positive semi-definite ({m}, {m}) matrix, "
                f"got {np.asarray(self.r_u).tolist()!r}",
                field="r_u",
            )
        object.__setattr__(self, "r_u_matrix", r_u)
        if self.kind == "fourier":
            n_harmonics = self.n_harmonics
            if (
                isinstance(n_harmonics, bool)
                or not isinstance(n_harmonics, int | np.integer)
                or not 1 <= n_harmonics < (CYCLE_POINTS - 1) // 2
            ):
                largest = (CYCLE_POINTS - 1) // 2 - 1
                raise InputError(
                    f"must be an integer in [1, {largest}], got {n_harmonics!r}",
                    field="n_harmonics",
                )
            object.__setattr__(self, "state_dim", state_size(self.kind, n_harmonics))
            object.__setattr__(self, "state_cost_matrix", fourier_cost_matrix(int(n_harmonics)))
        else:
            object.__setattr__(self, "state_dim", state_size(self.kind, self.n_harmonics))
            object.__setattr__(self, "state_cost_matrix", extrema_cost_matrix(target))

    def state(self, curve_deg: ArrayLike) -> FloatArray:
        """The state of one or many strides.

        Args:
            curve_deg: prosthetic knee angle, shape ``(101,)`` or ``(n_strides, 101)``, deg,
                heel strike to heel strike (endpoint included), finite.

        Returns:
            ``s``, shape ``(n,)`` or ``(n_strides, n)``, angles in units of 10°.

        Raises:
            InputError: for a wrong shape or a non-finite sample.
        """
        curve = np.asarray(curve_deg, dtype=np.float64)
        if curve.shape[-1:] != (CYCLE_POINTS,):
            raise InputError(
                f"must have {CYCLE_POINTS} samples per stride, got shape {curve.shape}",
                field="curve_deg",
            )
        if self.kind == "fourier":
            return fourier_state(
                curve,
                self.target_deg,
                self.n_harmonics,
                endpoint=True,
                angle_unit_deg=ANGLE_UNIT_DEG,
            )
        return extrema_state(curve, self.target_deg, endpoint=True, angle_unit_deg=ANGLE_UNIT_DEG)

    def cost(self, state: ArrayLike, action: ArrayLike) -> FloatArray | float:
        """The stage cost ``g(s, u)``: eq. (9) for ``"fourier"``, eq. (7) for ``"time"``.

        Args:
            state: ``s``, shape ``(n,)`` or ``(K, n)``.
            action: ``u``, shape ``(m,)`` or ``(K, m)``, scaled units.

        Returns:
            The cost, a float or shape ``(K,)``.
        """
        if self.kind == "fourier":
            return fourier_cost(state, action, self.r_u_matrix)
        return extrema_cost(state, action, self.state_cost_matrix, self.r_u_matrix)

    def cost_parts(self, state: ArrayLike, action: ArrayLike) -> tuple[float, float]:
        """``(tracking, effort)``: the ``s`` and ``u`` terms of :meth:`cost` for one pair."""
        u = np.asarray(action, dtype=np.float64)
        tracking = float(self.cost(state, np.zeros(self.action_dim)))
        return tracking, float(u @ self.r_u_matrix @ u)
