"""The tuners that do not learn: ``naive`` (the body-mass normalised impedance) and ``fixed``."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from kneestudy.infra.errors import InputError
from kneestudy.learning.actions import check_phases
from kneestudy.learning.tuners.base import AskTellTuner, FloatArray, SettingResult

__all__ = ["FixedTuner", "NaiveTuner"]


class NaiveTuner(AskTellTuner):
    """The naive controller as a tuner: every stride at the naive impedance (action 0).

    The reference of a tuner comparison: walked, recorded and evaluated exactly as every other
    tuner, so that differences from it measure the tuning, not the bookkeeping.
    """

    name = "naive"

    def start(self) -> None:
        """Nothing to set up."""

    def ask(self) -> FloatArray:
        """Always the naive setting."""
        return self.naive_action()

    def tell(self, action: FloatArray, result: SettingResult) -> None:
        """Learns nothing."""

    def recommend(self) -> FloatArray:
        """The naive setting."""
        return self.naive_action()


class FixedTuner(AskTellTuner):
    """One given setting on every stride, learning nothing.

    Args:
        action: the setting as a scaled action (:mod:`learning.actions`: per tuned phase
            ``[log2(K/K0), (θe-θ0)/10°, log2(C/C0)]``), length ``3 × len(phases)``; the same for
            every body, since naive values and bounds scale with mass. Default: naive (zeros).
        **common: see :class:`~learning.tuners.base.AskTellTuner`.
    """

    name = "fixed"

    def __init__(self, *, action: Sequence[float] | None = None, **common: Any) -> None:
        self.action = action
        super().__init__(**common)

    def _check_params(self) -> None:
        """The common parameters, then ``action``: None or 3 finite numbers per tuned phase."""
        super()._check_params()
        action = self.action
        if action is not None:
            phases = check_phases(self.phases)
            try:
                values = np.asarray(action, dtype=np.float64)
            except (TypeError, ValueError):
                values = np.full(0, np.nan)
            if values.shape != (3 * len(phases),) or not np.all(np.isfinite(values)):
                raise InputError(
                    f"must be {3 * len(phases)} finite numbers (3 per tuned phase "
                    f"{list(phases)}), got {action!r}",
                    field="action",
                )

    def _derive_params(self) -> None:
        """``action_``: ``action`` as a list of floats (None: naive)."""
        super()._derive_params()
        self.action_ = None if self.action is None else [float(x) for x in self.action]

    def start(self) -> None:
        """Check the setting lies in the box."""
        if self.action_ is not None:
            self.scaling.to_knee(np.asarray(self.action_))

    def _setting(self) -> ArrayLike:
        return self.naive_action() if self.action_ is None else np.asarray(self.action_)

    def ask(self) -> ArrayLike:
        """Always the given setting."""
        return self._setting()

    def tell(self, action: FloatArray, result: SettingResult) -> None:
        """Learns nothing."""

    def recommend(self) -> ArrayLike:
        """The given setting."""
        return self._setting()
