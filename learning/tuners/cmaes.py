"""``cmaes``: CMA-ES over the tuned phases' scaled impedances, as human-in-the-loop optimisation.

Zhang et al. 2017 ("Human-in-the-loop optimization of exoskeleton assistance during walking",
Science 356:1280) tune assistance parameters with CMA-ES, each candidate walked for a short
block and scored by a measured cost; here a candidate is walked ``strides_per_setting`` strides
and scored by its mean knee RMSE (:attr:`~learning.tuners.base.SettingResult.score_deg`; a fall
scores worse than any standing setting). The search is the ``cma`` package's ask/tell, started
at the naive setting inside the action box, with CMA-ES's own draws taken from the tuner's
generator (its ``randn`` option), so one seed gives one search. :meth:`CMAESTuner.recommend` is
the distribution's mean (clipped to the box): with noisy scores the mean estimates the optimum
better than the best-scored candidate, which is optimistic.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from kneestudy.infra.errors import InputError
from kneestudy.learning.tuners.base import AskTellTuner, FloatArray, SettingResult

__all__ = ["CMAESTuner"]


class CMAESTuner(AskTellTuner):
    """CMA-ES ask/tell on the scaled action box (``cma``).

    Args:
        sigma0: initial SD in every coordinate as a fraction of the box's side there (the
            ceiling search's 0.25).
        popsize: candidates per generation (None: CMA-ES's ``4 + ⌊3 ln m⌋``, 7 for one phase).
        **common: see :class:`~learning.tuners.base.AskTellTuner` (``strides_per_setting``
            strides per candidate, default 10).
    """

    name = "cmaes"

    def __init__(self, *, sigma0: float = 0.25, popsize: int | None = None, **common: Any) -> None:
        self.sigma0 = sigma0
        self.popsize = popsize
        super().__init__(**common)

    def _check_params(self) -> None:
        """The common parameters, then ``sigma0`` in (0, 1] and ``popsize`` >= 2 or None."""
        super()._check_params()
        sigma0, popsize = self.sigma0, self.popsize
        if not (
            isinstance(sigma0, int | float)
            and not isinstance(sigma0, bool)
            and 0.0 < float(sigma0) <= 1.0
        ):
            raise InputError(f"must be in (0, 1], got {sigma0!r}", field="sigma0")
        if popsize is not None and (
            isinstance(popsize, bool) or not isinstance(popsize, int) or popsize < 2
        ):
            raise InputError(f"must be an integer >= 2 or null, got {popsize!r}", field="popsize")

    def _derive_params(self) -> None:
        """``sigma0_``: ``sigma0`` as a float."""
        super()._derive_params()
        self.sigma0_ = float(self.sigma0)

    def start(self) -> None:
        """Build the CMA-ES state at the naive setting (``popsize_``: the population used)."""
        import cma  # imported here: cma pulls in matplotlib.pyplot

        self.popsize_ = self.popsize or 4 + int(3 * math.log(self.scaling.dim))
        options = {
            "bounds": [self.low.tolist(), self.high.tolist()],
            "CMA_stds": (self.high - self.low).tolist(),
            "popsize": self.popsize_,
            # ``self.rng`` at each draw, so that a reseeded tuner draws from its new generator.
            "randn": lambda *shape: self.rng.standard_normal(shape),
            "seed": math.nan,  # "do not seed": draws come from ``randn``
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
        }
        self._es = cma.CMAEvolutionStrategy(self.naive_action(), self.sigma0_, options)
        self._generation: list[np.ndarray] = []
        self._scores: list[float] = []
        self.generations = 0

    def ask(self) -> FloatArray:
        """The next candidate of the current generation (a new generation when it is told)."""
        if len(self._scores) == len(self._generation):
            self._generation = [np.asarray(x, dtype=np.float64) for x in self._es.ask()]
            self._scores = []
        return self.clip(self._generation[len(self._scores)])

    def tell(self, action: FloatArray, result: SettingResult) -> None:
        """Record the candidate's score; tell CMA-ES a complete generation."""
        self._scores.append(result.score_deg)
        if len(self._scores) == len(self._generation):
            self._es.tell(self._generation, self._scores)
            self.generations += 1

    def recommend(self) -> FloatArray:
        """The distribution's mean, clipped to the box (naive before the first generation)."""
        if self.generations == 0:
            return self.naive_action()
        return self.clip(self._es.result.xfavorite)

    @property
    def converged(self) -> bool:
        """CMA-ES's own stopping criteria fired (e.g. its step size fell below tolerance)."""
        return bool(self._es.stop())

    def details(self) -> dict[str, Any]:
        """Generations told and the current step size."""
        return {"generations": self.generations, "sigma": float(self._es.sigma)}
