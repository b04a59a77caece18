"""``best_fixed``: the offline ceiling (:func:`learning.best_fixed`) walked as a tuner.

Not a method a subject could use: before its first stride it searches the best fixed setting
of the tuned phases with CMA-ES under common random numbers on a walker of its own (the same
subject), spending ``search_strides`` strides that are *not* part of the study's budget, then
walks that setting on every stride. In a tuner comparison it is the ceiling each tuner's gain
is measured against (the fraction of the best-fixed gain reached).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from kneestudy.infra.errors import InputError
from kneestudy.learning.actions import check_phases
from kneestudy.learning.ceiling import BestFixed, best_fixed, minimum_budget_strides
from kneestudy.learning.tuners.base import AskTellTuner, FloatArray, SettingResult, StrideWalker

__all__ = ["BestFixedTuner"]


class BestFixedTuner(AskTellTuner):
    """The best fixed setting, searched offline, then walked on every stride.

    Args:
        search_strides: strides of the offline search (``learning.best_fixed``'s budget;
            ``None``: ``learning.ceiling.default_budget_strides`` of the tuned phases, which a
            converged search does not use up).
        walker_factory: builds the search's walker as ``walker_factory(subject, seed=...)``
            (Python only; default ``gait.Walker`` on the fitted walker's ``subject``).
        **common: see :class:`~learning.tuners.base.AskTellTuner`.
    """

    name = "best_fixed"
    #: Its search is not a told history: it cannot be saved and replayed.
    supports_saving = False

    def __init__(
        self,
        *,
        search_strides: int | None = None,
        walker_factory: Callable[..., Any] | None = None,
        **common: Any,
    ) -> None:
        self.search_strides = search_strides
        self.walker_factory = walker_factory
        self.search: BestFixed | None = None
        super().__init__(**common)

    def _check_params(self) -> None:
        """The common parameters, then ``search_strides``: None or at least the search's
        minimum for the phases; ``walker_factory``: None or callable."""
        super()._check_params()
        phases = check_phases(self.phases)
        needed = minimum_budget_strides(phases)
        search_strides = self.search_strides
        if search_strides is not None and (
            isinstance(search_strides, bool)
            or not isinstance(search_strides, int)
            or search_strides < needed
        ):
            raise InputError(
                f"must be an integer >= {needed} (the search's warm-up, 2 CMA-ES generations and "
                f"the re-evaluation for phases {list(phases)}) or null (the default budget "
                f"for the phases), got {search_strides!r}",
                field="search_strides",
            )
        if self.walker_factory is not None and not callable(self.walker_factory):
            raise InputError(
                f"must be callable as walker_factory(subject, seed=...) or null, "
                f"got {self.walker_factory!r}",
                field="walker_factory",
            )

    def start(self) -> None:
        """Nothing before the search (it needs the walker's subject)."""

    def fit(self, walker: StrideWalker, n_strides: int) -> BestFixedTuner:
        """Search once (on the first call), then walk the found setting."""
        if self.search is None:
            subject = getattr(walker, "subject", None)
            self._begin(walker)
            self.search = best_fixed(
                subject,
                phases=self.phases_,
                seed=self.seed_int(),
                day=int(getattr(walker, "day", 0)),  # the day the subject walks it
                budget_strides=self.search_strides,
                target_deg=self.target_deg_,
                walker_factory=self.walker_factory,
            )
        super().fit(walker, n_strides)
        return self

    def _setting(self) -> FloatArray:
        return self.naive_action() if self.search is None else self.clip(self.search.action)

    def ask(self) -> FloatArray:
        """The searched setting."""
        return self._setting()

    def tell(self, action: FloatArray, result: SettingResult) -> None:
        """Learns nothing."""

    def recommend(self) -> FloatArray:
        """The searched setting."""
        return self._setting()

    @property
    def converged(self) -> bool:
        """Always, once searched."""
        return self.search is not None

    def details(self) -> dict[str, Any]:
        """The search's summary (``learning.BestFixed.to_dict``)."""
        return {} if self.search is None else self.search.to_dict()
