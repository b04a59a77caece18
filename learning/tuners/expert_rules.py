"""``expert_rules``: rule-based expert tuning on the knee curve's peak errors, phase by phase.

Clinicians tune a powered knee by watching a few strides and nudging each phase's impedance
against what they see: too much flexion in a phase → stiffer, a lower set-point or more damping.
Wang et al. 2013 ("Design of an expert system to automatically calibrate impedance control for
powered knee prostheses", IEEE ICORR, doi:10.1109/ICORR.2013.6650402) and Huang et al. 2016
("A cyber expert system for auto-tuning powered prosthesis impedance control parameters", Ann
Biomed Eng 44:1613–1624) encode this as fuzzy-logic rules on each phase's peak-angle (and
duration) error, converging within a few minutes of walking. This tuner is a crisp,
proportional version of those rules, on the peak-angle error of each tuned phase:

=====  ===============================================  ===========================================
phase  error ``e``, deg (measured − target, mean curve)  rule (scaled units per degree of ``e``)
=====  ===============================================  ===========================================
stf    stance-flexion peak (max over 0–35 % of cycle)   log2 K +0.04 e, θe −0.05 e (10° units)
ste    late-stance extension (min over 30–60 %)         log2 K +0.04 e, θe −0.05 e
swf    swing-flexion peak (max over 55–85 %)            log2 K +0.04 e, log2 C +0.04 e
swe    terminal-swing extension (mean over 85–100 %)    log2 K +0.04 e, θe −0.05 e, log2 C −0.04 e
=====  ===============================================  ===========================================

i.e. a knee that flexes too much in a phase gets a stiffer spring and a lower set-point there
(swing flexion: more damping, which brakes the swing), and a swing that does not extend gets less
damping. Each told setting (``strides_per_setting`` strides, their mean curve) moves every
component by ``gain`` × its rule, at most ``max_step`` per component, inside the action box; the
rules act on the phases tuned and leave the rest naive. It draws no random numbers. Converged:
three settings in a row moved no component by more than 0.01.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from kneestudy.infra.errors import InputError
from kneestudy.learning.tuners.base import AskTellTuner, FloatArray, SettingResult

__all__ = ["RULES", "ExpertRulesTuner"]

#: phase -> (window start %, window end %, feature, (K, θe, C) change per degree of error).
RULES: Mapping[str, tuple[int, int, str, tuple[float, float, float]]] = {
    "stf": (0, 35, "max", (0.04, -0.05, 0.0)),
    "ste": (30, 60, "min", (0.04, -0.05, 0.0)),
    "swf": (55, 85, "max", (0.04, 0.0, 0.04)),
    "swe": (85, 100, "mean", (0.04, -0.05, -0.04)),
}
#: Largest change of any component in one setting that counts as standing still.
CONVERGED_STEP = 0.01
#: Settings in a row that must stand still to count as converged.
CONVERGED_SETTINGS = 3


def phase_error_deg(curve_deg: np.ndarray, target_deg: np.ndarray, phase: str) -> float:
    """The rule's error of ``phase``: the feature of ``curve_deg`` minus the target's, deg.

    Args:
        curve_deg: the mean knee curve, shape ``(101,)``, deg.
        target_deg: the target curve, shape ``(101,)``, deg.
        phase: one of :data:`RULES`.
    """
    start, end, feature, _ = RULES[phase]
    window = slice(start, end + 1)
    if feature == "mean":
        return float(np.mean(curve_deg[window] - target_deg[window]))
    pick = np.max if feature == "max" else np.min
    return float(pick(curve_deg[window]) - pick(target_deg[window]))


class ExpertRulesTuner(AskTellTuner):
    """Proportional expert rules on each tuned phase's peak error (see the module docstring).

    Args:
        gain: multiplier of every rule (1: the table's).
        max_step: largest change of one component per setting, scaled units.
        **common: see :class:`~learning.tuners.base.AskTellTuner`.
    """

    name = "expert_rules"

    def __init__(self, *, gain: float = 1.0, max_step: float = 0.2, **common: Any) -> None:
        self.gain = gain
        self.max_step = max_step
        super().__init__(**common)

    def _check_params(self) -> None:
        """The common parameters, then ``gain`` and ``max_step`` > 0."""
        super()._check_params()
        for name in ("gain", "max_step"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or value <= 0:
                raise InputError(f"must be a number > 0, got {value!r}", field=name)

    def _derive_params(self) -> None:
        """``gain_``, ``max_step_``: ``gain`` and ``max_step`` as floats."""
        super()._derive_params()
        self.gain_ = float(self.gain)
        self.max_step_ = float(self.max_step)

    def start(self) -> None:
        """Start at the naive setting."""
        self._setting = self.naive_action()
        self._still = 0
        self.errors_deg: dict[str, float] = {}

    def ask(self) -> FloatArray:
        """The current setting."""
        return self._setting

    def tell(self, action: FloatArray, result: SettingResult) -> None:
        """Apply every tuned phase's rule to the setting's mean curve (no change after a fall)."""
        if np.any(result.fell):
            self._still = 0
            return
        curve = result.mean_curve_deg
        step = np.zeros(self.scaling.dim)
        for i, phase in enumerate(self.phases_):
            error = phase_error_deg(curve, result.target_deg, phase)
            self.errors_deg[phase] = error
            step[3 * i : 3 * i + 3] = self.gain_ * error * np.asarray(RULES[phase][3])
        step = np.clip(step, -self.max_step_, self.max_step_)
        moved = self.clip(action + step)
        self._still = self._still + 1 if np.max(np.abs(moved - action)) <= CONVERGED_STEP else 0
        self._setting = moved

    def recommend(self) -> FloatArray:
        """The current setting."""
        return self._setting

    @property
    def converged(self) -> bool:
        """Three settings in a row moved no component by more than 0.01."""
        return self._still >= CONVERGED_SETTINGS

    def details(self) -> dict[str, Any]:
        """The last error of every tuned phase, deg."""
        return {"errors_deg": dict(self.errors_deg)}
