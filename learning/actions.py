"""Scaled actions: the agent's and the environment's view of the prosthetic knee's impedances.

An action ``u`` is the deviation of the tuned phases' impedance parameters from the subject's naive
(body-mass normalised) ones, three scaled numbers per phase, in the order of ``phases``:

    u = [log2(K / K0), (θs - θ0) / 10°, log2(C / C0)]   for each tuned phase,

with ``K`` the stiffness (N·m/rad), ``θs`` the set-point (equilibrium) angle (deg), ``C`` the
damping (N·m·s/rad) and ``K0, θ0, C0`` the naive values of that phase
(:func:`gait.prosthesis.naive_knee_for_mass`). ``u = 0`` is the naive controller. The logarithm
makes "twice as stiff" and "half as stiff" equally far from naive, and one unit of every component
is a comparable change (a doubling, or 10°), so one exploration SD and one ``R_u = r·I`` fit all
three. The action box is :func:`gait.scaled_bounds` in these units, the same for every body mass
(bounds and naive values both scale with mass): stiffness from half to twice naive (``[-1, 1]``),
damping from half naive to twice naive in stance and to 1.5 times naive in swing (``[-1, 1]`` and
``[-1, log2 1.5 ≈ 0.585]``), and the phase's set-point band (SWE: 0-20° around the naive 5°, i.e.
``[-0.5, 1.5]``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kneestudy.gait.prosthesis import (
    BOUNDS_REFERENCE_MASS_KG,
    PHASES,
    KneeImpedance,
    naive_knee_for_mass,
    scaled_bounds,
)
from kneestudy.infra.errors import InputError

__all__ = [
    "ACTION_COMPONENTS",
    "EQUILIBRIUM_STEP_DEG",
    "ActionScaling",
    "check_phases",
]

#: One scaled unit of the set-point angle, deg.
EQUILIBRIUM_STEP_DEG = 10.0
#: Names of the three scaled components of each phase, in action order.
ACTION_COMPONENTS: tuple[str, ...] = ("log2_stiffness", "equilibrium_10deg", "log2_damping")

#: Tolerance (scaled units) within which an action counts as inside its box.
_BOX_TOLERANCE = 1e-9

FloatArray = NDArray[np.float64]


def check_phases(phases: Sequence[str]) -> tuple[str, ...]:
    """Validate the tuned phases and return them as a tuple, in the order given.

    Args:
        phases: a non-empty subset of :data:`gait.PHASES` without repeats, e.g. ``("swe",)``.

    Returns:
        The phases as a tuple.

    Raises:
        InputError: for an empty, repeated or unknown phase.
    """
    if isinstance(phases, str):
        raise InputError(
            f"must be a sequence of phase names, not the string {phases!r}", field="phases"
        )
    chosen = tuple(phases)
    if not chosen:
        raise InputError(f"must name at least one of {list(PHASES)}", field="phases")
    unknown = [p for p in chosen if p not in PHASES]
    if unknown:
        raise InputError(f"has unknown phase(s) {unknown}; expected {list(PHASES)}", field="phases")
    if len(set(chosen)) != len(chosen):
        raise InputError(f"repeats a phase: {list(chosen)}", field="phases")
    return chosen


@dataclass(frozen=True, slots=True)
class ActionScaling:
    """The map between scaled actions and phase impedances for one body mass.

    Args:
        phases: the tuned phases (a subset of :data:`gait.PHASES`), in action order.
        mass_kg: the user's body mass, kg (sets the naive values and the bounds).

    Attributes:
        naive: the naive impedance of every phase (phase -> :class:`gait.KneeImpedance`).
        low: lower corner of the action box, shape ``(3 * len(phases),)``, scaled units.
        high: upper corner of the action box, same shape.
    """

    phases: tuple[str, ...]
    mass_kg: float
    naive: Mapping[str, KneeImpedance] = field(init=False, repr=False)
    low: FloatArray = field(init=False, repr=False)
    high: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        phases = check_phases(self.phases)
        mass = float(self.mass_kg)
        if not (np.isfinite(mass) and mass > 0):
            raise InputError(
                f"must be a positive mass in kg, got {self.mass_kg!r}", field="mass_kg"
            )
        naive = naive_knee_for_mass(mass)
        # Bounds and naive values both scale linearly with mass, so the box in scaled units is the
        # same for every body; computing it at the bounds' reference mass makes it bit-identical.
        ref_naive = naive_knee_for_mass(BOUNDS_REFERENCE_MASS_KG)
        bounds = scaled_bounds(BOUNDS_REFERENCE_MASS_KG)
        low = np.concatenate([self._scale(bounds[p][0], ref_naive[p]) for p in phases])
        high = np.concatenate([self._scale(bounds[p][1], ref_naive[p]) for p in phases])
        object.__setattr__(self, "phases", phases)
        object.__setattr__(self, "mass_kg", mass)
        object.__setattr__(self, "naive", naive)
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    @staticmethod
    def _scale(knee: KneeImpedance, naive: KneeImpedance) -> FloatArray:
        return np.array(
            [
                np.log2(knee.stiffness_nm_per_rad / naive.stiffness_nm_per_rad),
                (knee.equilibrium_deg - naive.equilibrium_deg) / EQUILIBRIUM_STEP_DEG,
                np.log2(knee.damping_nms_per_rad / naive.damping_nms_per_rad),
            ]
        )

    @property
    def dim(self) -> int:
        """``m = 3 * len(phases)``."""
        return 3 * len(self.phases)

    @property
    def names(self) -> tuple[str, ...]:
        """Component names, e.g. ``("swe.log2_stiffness", "swe.equilibrium_10deg", ...)``."""
        return tuple(f"{p}.{c}" for p in self.phases for c in ACTION_COMPONENTS)

    def sub_box(
        self, bounds: Any, *, field: str, holds_naive: bool = False
    ) -> tuple[FloatArray, FloatArray]:
        """``bounds = (low, high)`` checked as a box of scaled actions inside this one.

        Args:
            bounds: a pair of length-``dim`` sequences of numbers.
            field: the parameter's name, for the error.
            holds_naive: the box must also hold the naive setting 0.

        Returns:
            ``(low, high)`` as float arrays, shape ``(dim,)`` each.

        Raises:
            InputError: not such a pair, or not ``low < high`` inside this box (one line).
        """
        m = self.dim
        try:
            low, high = (np.asarray(side, dtype=np.float64) for side in bounds)
        except (TypeError, ValueError):
            raise InputError(
                f"must be a pair (low, high) of length-{m} sequences, got {bounds!r}", field=field
            ) from None
        if low.shape != (m,) or high.shape != (m,):
            raise InputError(
                f"must be a pair (low, high) of length-{m} sequences for phases "
                f"{list(self.phases)}, got shapes {low.shape} and {high.shape}",
                field=field,
            )
        naive = not holds_naive or (np.all(low <= 0.0) and np.all(high >= 0.0))
        if not (
            np.all(np.isfinite(low) & np.isfinite(high))
            and np.all(high > low)
            and np.all(low >= self.low - 1e-12)
            and np.all(high <= self.high + 1e-12)
            and naive
        ):
            middle = " <= low <= 0 <= high <= " if holds_naive else " <= low < high <= "
            raise InputError(
                f"must satisfy {self.low.tolist()}{middle}{self.high.tolist()} "
                f"(gait.scaled_bounds in scaled units), got low={low.tolist()}, "
                f"high={high.tolist()}",
                field=field,
            )
        return np.maximum(low, self.low), np.minimum(high, self.high)

    def clip(self, action: ArrayLike) -> FloatArray:
        """``action`` clipped to the box, shape ``(m,)`` or ``(K, m)``."""
        return np.clip(self._as_action(action), self.low, self.high)

    def _as_action(self, action: ArrayLike) -> FloatArray:
        u = np.asarray(action, dtype=np.float64)
        if u.shape[-1:] != (self.dim,) or u.ndim not in (1, 2):
            raise InputError(
                f"must have shape ({self.dim},) for phases {list(self.phases)}, got {u.shape}",
                field="action",
            )
        if not np.all(np.isfinite(u)):
            raise InputError(f"holds a non-finite value: {u.tolist()}", field="action")
        return u

    def to_knee(self, action: ArrayLike) -> dict[str, KneeImpedance]:
        """The impedance of each tuned phase for one scaled action.

        Args:
            action: ``u``, shape ``(m,)``, inside the box (to within 1e-9).

        Returns:
            Phase -> :class:`gait.KneeImpedance` for the tuned phases only (a walker runs the other
            phases naive).

        Raises:
            InputError: for a wrong shape, a non-finite value or an action outside the box.
        """
        u = self._as_action(action)
        if u.ndim != 1:
            raise InputError(f"must be one action of shape ({self.dim},), got {u.shape}")
        outside = (u < self.low - _BOX_TOLERANCE) | (u > self.high + _BOX_TOLERANCE)
        if np.any(outside):
            k = int(np.flatnonzero(outside)[0])
            raise InputError(
                f"component {self.names[k]} = {u[k]:.6g} lies outside "
                f"[{self.low[k]:.6g}, {self.high[k]:.6g}]",
                field="action",
            )
        u = np.clip(u, self.low, self.high)
        knee = {}
        for i, phase in enumerate(self.phases):
            naive = self.naive[phase]
            log_k, theta, log_c = u[3 * i : 3 * i + 3]
            knee[phase] = KneeImpedance(
                stiffness_nm_per_rad=float(naive.stiffness_nm_per_rad * 2.0**log_k),
                equilibrium_deg=float(naive.equilibrium_deg + EQUILIBRIUM_STEP_DEG * theta),
                damping_nms_per_rad=float(naive.damping_nms_per_rad * 2.0**log_c),
            )
        return knee

    def from_knee(self, knee: Mapping[str, KneeImpedance]) -> FloatArray:
        """The scaled action of phase impedances (the inverse of :meth:`to_knee`).

        Args:
            knee: phase -> impedance; must hold every tuned phase (others are ignored).

        Returns:
            ``u``, shape ``(m,)`` (not clipped: parameters outside the bounds give an action
            outside the box).

        Raises:
            InputError: if a tuned phase is missing or a stiffness or damping is not positive.
        """
        missing = [p for p in self.phases if p not in knee]
        if missing:
            raise InputError(f"misses tuned phase(s) {missing}", field="knee")
        for phase in self.phases:
            imp = knee[phase]
            if not (imp.stiffness_nm_per_rad > 0 and imp.damping_nms_per_rad > 0):
                raise InputError(
                    f"needs positive stiffness and damping, got {imp}", field=f"knee.{phase}"
                )
        return np.concatenate([self._scale(knee[p], self.naive[p]) for p in self.phases])
