"""Safe exploration: where a learning knee may go, and how fast it may get there.

In learning runs on the walker, falls came from the greedy policy's corners, not from the
exploration noise: 12 of 13, 11 of 15 and 27 of 35 falls happened with an action component at a
bound of the box (fall rate 2.4-4.2 % there, 0.1-0.3 % elsewhere), and smaller noise made falls
worse. A :class:`SafetyRule` therefore limits the actions themselves, greedy and exploring alike:

* **Trust box.** Every walked action lies in ``[-ρ, ρ]^m`` around the naive setting ``u = 0``
  (intersected with the physical box), scaled units (one unit: a doubling of K or C, or 10° of
  set-point). ``ρ`` starts at ``trust_radius`` and grows only with evidence:

      ρ = min(max_radius, trust_radius + growth_per_100_strides · E / 100),

  where ``E`` is the evidence, the fall-free strides walked so far, minus
  ``fall_setback_strides`` for every fall (never below 0). The box is fixed for a batch and
  updated after it.
* **Step limit.** The greedy action may move at most ``max_step`` per component and per batch:
  it is clipped to ``anchor ± max_step``, where the anchor is the mean greedy action of the
  previous batch (0, naive, before the first). Exploration noise is added after this clip and the
  sum is clipped to the trust box, so exploration still probes around the policy.
* **Corners.** The trust box keeps the greedy action off the physical box's corners until
  ``E`` has grown enough for ``ρ`` to reach them (with the defaults, ρ = 1, the K and C bounds,
  after 1500 fall-free strides), and the step limit keeps it from jumping there after one
  under-determined update. A fall stays a terminal cost in the Q-function.

The defaults come from the walker: a trust box of about ``K ≥ 0.7×``, ``C ≤ 1×`` naive and
``θs ≤ 10°`` had no fall in 54 fixed settings on the default subject, while the best fixed SWE
setting lies on a corner, so the box has to be able to grow there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kneestudy.infra.errors import InputError

__all__ = ["SafetyRule", "SafetyState"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class SafetyRule:
    """The trust box and step limit of safe exploration (see the module docstring).

    Attributes:
        trust_radius: ``ρ`` with no evidence, scaled units (> 0).
        growth_per_100_strides: growth of ``ρ`` per 100 fall-free strides of evidence, scaled
            units (>= 0).
        max_radius: the largest ``ρ`` (> 0; ``inf``: up to the physical box).
        fall_setback_strides: evidence, in strides, that one fall takes away (>= 0).
        max_step: largest move of the greedy action per batch and component, scaled units
            (> 0; ``inf``: no step limit).
    """

    trust_radius: float = 0.25
    growth_per_100_strides: float = 0.05
    max_radius: float = float("inf")
    fall_setback_strides: float = 500.0
    max_step: float = 0.1

    def __post_init__(self) -> None:
        for name in ("trust_radius", "max_radius", "max_step"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value > 0 and not np.isnan(value)):
                raise InputError(f"must be a number > 0, got {value!r}", field=f"safety.{name}")
        for name in ("growth_per_100_strides", "fall_setback_strides"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value >= 0):
                raise InputError(
                    f"must be a finite number >= 0, got {value!r}", field=f"safety.{name}"
                )
        if self.max_radius < self.trust_radius:
            raise InputError(
                f"must be >= trust_radius = {self.trust_radius}, got {self.max_radius}",
                field="safety.max_radius",
            )

    def radius(self, evidence_strides: float) -> float:
        """``ρ`` for ``evidence_strides`` of evidence, scaled units."""
        grown = self.trust_radius + self.growth_per_100_strides * max(0.0, evidence_strides) / 100
        return float(min(self.max_radius, grown))

    def evidence_after(self, evidence_strides: float, standing: int, falls: int) -> float:
        """The evidence after a batch with ``standing`` fall-free strides and ``falls`` falls."""
        return float(max(0.0, evidence_strides + standing - self.fall_setback_strides * falls))


@dataclass(frozen=True, slots=True)
class SafetyState:
    """Where the safety rule stands: the evidence and the greedy anchor.

    Attributes:
        evidence_strides: ``E`` of the module docstring.
        anchor: the previous batch's mean greedy action, shape ``(m,)``, scaled units.
    """

    evidence_strides: float
    anchor: FloatArray

    @classmethod
    def start(cls, action_dim: int) -> SafetyState:
        """No evidence, anchored at the naive setting."""
        return cls(0.0, np.zeros(action_dim))

    def box(
        self, rule: SafetyRule | None, low: ArrayLike, high: ArrayLike
    ) -> tuple[FloatArray, FloatArray]:
        """The trust box inside the physical box ``[low, high]`` (the box itself without a rule)."""
        lo, hi = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
        if rule is None:
            return lo, hi
        radius = rule.radius(self.evidence_strides)
        return np.maximum(lo, -radius), np.minimum(hi, radius)

    def greedy_window(
        self, rule: SafetyRule | None, low: ArrayLike, high: ArrayLike
    ) -> tuple[FloatArray, FloatArray]:
        """Where the greedy action may lie this batch: the trust box within ``anchor ± max_step``.

        The anchor is first brought into the trust box (it may lie outside after a fall shrank
        the box), so the window is never empty.
        """
        lo, hi = self.box(rule, low, high)
        if rule is None or not np.isfinite(rule.max_step):
            return lo, hi
        anchor = np.clip(self.anchor, lo, hi)
        return np.maximum(lo, anchor - rule.max_step), np.minimum(hi, anchor + rule.max_step)

    def after_batch(
        self, rule: SafetyRule | None, greedy_actions: ArrayLike, standing: int, falls: int
    ) -> SafetyState:
        """The state after a batch: new evidence, the batch's mean greedy action as anchor."""
        greedy = np.atleast_2d(np.asarray(greedy_actions, dtype=np.float64))
        anchor = greedy.mean(axis=0) if greedy.shape[0] else self.anchor
        evidence = (
            self.evidence_strides
            if rule is None
            else rule.evidence_after(self.evidence_strides, standing, falls)
        )
        return SafetyState(evidence, anchor)
