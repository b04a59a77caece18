"""``bayesopt``: Gaussian-process Bayesian optimisation of the tuned phases' scaled impedances.

Ding et al. 2018 ("Human-in-the-loop optimization of hip assistance with a soft exosuit during
walking", Sci Robot 3:eaar5438) tune assistance with GP Bayesian optimisation, each setting
walked for a short block. Here a setting is walked ``strides_per_setting`` strides and scored by
its mean knee RMSE (:attr:`~learning.tuners.base.SettingResult.score_deg`).

Library: ``bayesian-optimization`` (``bayes_opt``, maintained, ask/tell through ``suggest`` and
``register``, a scikit-learn GP with a Matérn 5/2 kernel; no torch). Chosen over optuna, whose
GP sampler needs torch (its default TPE is not a GP), and scikit-optimize, which is no longer
maintained. The GP's noise term ``alpha`` is the score's variance, ``noise_deg²``: the per-stride
knee RMSE varies by about 0.75° on the default subject, so a 9-stride score by about 0.25°
(``learning.ceiling``'s measurement); without it the GP would interpolate noise.

The first ``n_initial`` settings are the naive one, then uniform draws in the box from the
tuner's generator; after them the acquisition (upper confidence bound, ``kappa``) is maximised
by ``bayes_opt`` with a seed drawn from the same generator. :meth:`BayesOptTuner.recommend` is
the told setting with the best GP posterior mean (not the best noisy score).
"""

from __future__ import annotations

import copy
import warnings
from typing import Any

import numpy as np

from kneestudy.infra.errors import InputError
from kneestudy.learning.tuners.base import AskTellTuner, FloatArray, SettingResult

__all__ = ["BayesOptTuner"]


def _import_bayes_opt() -> Any:
    try:
        import bayes_opt
    except ModuleNotFoundError as error:
        raise ModuleNotFoundError(
            "tuner 'bayesopt' needs the bayesian-optimization package: "
            "pip install 'kneestudy[bayesopt]'",
            name=error.name,
        ) from error
    return bayes_opt


class BayesOptTuner(AskTellTuner):
    """GP Bayesian optimisation with ``bayes_opt`` (ask = ``suggest``, tell = ``register``).

    Args:
        n_initial: settings before the GP is used (the naive one first, then uniform draws).
        kappa: exploration weight of the upper-confidence-bound acquisition.
        noise_deg: SD of a setting's score, deg (the GP's noise term is its square).
        **common: see :class:`~learning.tuners.base.AskTellTuner`.
    """

    name = "bayesopt"

    def __init__(
        self, *, n_initial: int = 5, kappa: float = 2.0, noise_deg: float = 0.25, **common: Any
    ) -> None:
        self.n_initial = n_initial
        self.kappa = kappa
        self.noise_deg = noise_deg
        super().__init__(**common)

    def _check_params(self) -> None:
        """The common parameters, then ``n_initial`` >= 1 and ``kappa``, ``noise_deg`` > 0."""
        super()._check_params()
        n_initial = self.n_initial
        if isinstance(n_initial, bool) or not isinstance(n_initial, int) or n_initial < 1:
            raise InputError(f"must be an integer >= 1, got {n_initial!r}", field="n_initial")
        for name in ("kappa", "noise_deg"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or value <= 0:
                raise InputError(f"must be a number > 0, got {value!r}", field=name)

    def _derive_params(self) -> None:
        """``kappa_``, ``noise_deg_``: ``kappa`` and ``noise_deg`` as floats."""
        super()._derive_params()
        self.kappa_ = float(self.kappa)
        self.noise_deg_ = float(self.noise_deg)

    @classmethod
    def check_available(cls) -> None:
        """``bayes_opt`` must be installed (the ``bayesopt`` extra)."""
        _import_bayes_opt()

    def _keys(self) -> list[str]:
        # bayes_opt orders parameters by name: zero-padded indices keep the action's order.
        return [f"u{i:02d}" for i in range(self.scaling.dim)]

    def start(self) -> None:
        """Build the optimiser over the box."""
        bayes_opt = _import_bayes_opt()
        from bayes_opt.acquisition import UpperConfidenceBound

        keys = self._keys()
        bounds = {
            k: (float(lo), float(hi)) for k, lo, hi in zip(keys, self.low, self.high, strict=True)
        }
        seed = self.seed_int()
        self._optimizer = bayes_opt.BayesianOptimization(
            f=None,
            pbounds=bounds,
            acquisition_function=UpperConfidenceBound(kappa=self.kappa_),
            random_state=seed,
            verbose=0,
            allow_duplicate_points=True,
        )
        self._optimizer.set_gp_params(alpha=self.noise_deg_**2)
        self._told = 0

    def _as_params(self, action: FloatArray) -> dict[str, float]:
        return dict(zip(self._keys(), (float(x) for x in action), strict=True))

    def ask(self) -> FloatArray:
        """Naive, then ``n_initial - 1`` uniform draws, then the acquisition's maximiser."""
        if self._told == 0:
            return self.naive_action()
        if self._told < self.n_initial:
            return self.rng.uniform(self.low, self.high)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # scikit-learn's GP convergence warnings
            suggestion = self._optimizer.suggest()
        return self.clip([suggestion[k] for k in self._keys()])

    def tell(self, action: FloatArray, result: SettingResult) -> None:
        """Register the setting's score (``bayes_opt`` maximises: the target is ``-score``)."""
        self._optimizer.register(params=self._as_params(action), target=-result.score_deg)
        self._told += 1

    def recommend(self) -> FloatArray:
        """The told setting with the best GP posterior mean (naive if none told).

        The posterior comes from a copy of the optimiser: fitting its GP draws from the GP's
        random state, and a recommendation (an evaluation) must not change what the search
        asks next.
        """
        if self._told == 0:
            return self.naive_action()
        actions = [action for action, _ in self.history]
        optimizer = copy.deepcopy(self._optimizer)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mean = np.atleast_1d(optimizer.predict([self._as_params(a) for a in actions]))
        return self.clip(actions[int(np.argmax(mean))])

    def details(self) -> dict[str, Any]:
        """Settings registered with the GP."""
        return {"registered": self._told}
