"""How much a learned Q explains beyond "no control": the like-for-like Bellman-error metric.

The paper's eq. (18), ``ΔBE% = 100 (BE_i - BE_f) / BE_i``, compares the *initial* weights on the
first batch with the final weights on the final dataset. The initial weights
(:func:`learning.qfunction.naive_q_matrix`: ``S / (1 - γ)`` on the state block, ``R_u + I`` on the
action block) charge ``|u|²``, 100 times the real action cost ``R_u = 0.01 I``, so ``BE_i`` is
large whatever is learned afterwards, and eq. (18) is above 95 % even for a Q that knows nothing
about control (see ``delta_be_paper_pct`` in :mod:`learning.agent`).

The headline metric here compares the learned Q with a **no-control baseline** on **held-out**
transitions (a batch that neither was fitted on):

* the baseline is ``Q_nc(s, u) = g(s, u) + c``, the stage cost plus one constant, with ``c``
  fitted to minimise the mean squared TD residual on the *training* transitions
  (:func:`no_control_q`). It is the best Q that says "the action only costs its effort and the
  future costs a constant": no knowledge of how an action changes the next stride;
* ``ΔBE% = 100 (BE(Q_nc; H) - BE(Q; H)) / BE(Q_nc; H)`` on the held-out transitions ``H``
  (:func:`delta_be_pct`). It is about 0 for a Q with no control knowledge (a no-control Q fitted on
  other data of the same process), high for one that predicts the consequences of actions (the
  optimal Q of a linear-quadratic system), and negative for a Q that is worse than no knowledge.

``BE`` is the mean squared TD residual ``δ = Q(s, u) - g - γ min_{u'} Q(s', u')`` of
:meth:`learning.qfunction.LinearQ.bellman_error` (the paper's "average Bellman error"), with the
same bootstrap, clipping and curvature floor as the fit, terminal transitions not bootstrapped.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kneestudy.infra.errors import InputError
from kneestudy.learning.qfunction import LinearQ

__all__ = ["Transitions", "bellman_error", "delta_be_pct", "no_control_q"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True, eq=False)
class Transitions:
    """A batch of transitions ``(s_k, u_k, g_k, s⁺_k, terminal_k)``.

    Attributes:
        states: ``s``, shape ``(K, n)``.
        actions: ``u``, shape ``(K, m)``.
        costs: ``g``, shape ``(K,)`` (a fall's fixed cost-to-go where terminal).
        next_states: ``s⁺``, shape ``(K, n)`` (any finite values where terminal).
        terminal: shape ``(K,)``, bool: the transition ended the episode (not bootstrapped).
    """

    states: FloatArray
    actions: FloatArray
    costs: FloatArray
    next_states: FloatArray
    terminal: NDArray[np.bool_]

    @classmethod
    def from_arrays(cls, data: Mapping[str, ArrayLike]) -> Transitions:
        """From a mapping with keys ``states, actions, costs, next_states, terminal``."""
        return cls(
            np.asarray(data["states"], dtype=np.float64),
            np.asarray(data["actions"], dtype=np.float64),
            np.asarray(data["costs"], dtype=np.float64),
            np.asarray(data["next_states"], dtype=np.float64),
            np.asarray(data["terminal"], dtype=bool),
        )

    def __len__(self) -> int:
        return int(self.costs.shape[0])


def bellman_error(model: LinearQ, transitions: Transitions) -> float:
    """The mean squared TD residual of ``model`` on ``transitions`` (the paper's ``BE``)."""
    if len(transitions) == 0:
        raise InputError("needs at least one transition", field="transitions")
    return model.bellman_error(
        transitions.states,
        transitions.actions,
        transitions.costs,
        transitions.next_states,
        terminal=transitions.terminal,
    )


def no_control_q(
    model: LinearQ,
    state_cost_matrix: ArrayLike,
    action_cost_matrix: ArrayLike,
    training: Transitions,
) -> LinearQ:
    """The no-control baseline ``Q_nc(s, u) = sᵀ S s + uᵀ R_u u + c`` fitted on ``training``.

    ``c`` minimises the mean squared TD residual on ``training``: by least squares in closed form
    when it is >= 0 (then every residual is affine in ``c``), else by a bounded Brent search
    (:func:`scipy.optimize.minimize_scalar`; each residual is monotone in ``c``, so the objective
    is unimodal). The baseline inherits ``model``'s discount, action box and bootstrap options.

    Args:
        model: the Q it will be compared with (its parameters are copied, its weights ignored).
        state_cost_matrix: ``S``, shape ``(n, n)``.
        action_cost_matrix: ``R_u``, shape ``(m, m)``.
        training: the transitions ``c`` is fitted on (at least one).

    Returns:
        A fitted :class:`LinearQ` holding ``Q_nc`` (its ``weights_`` set, no gradient steps).
    """
    n, m = model.state_dim, model.action_dim
    s = np.asarray(state_cost_matrix, dtype=np.float64)
    r = np.asarray(action_cost_matrix, dtype=np.float64)
    if s.shape != (n, n) or r.shape != (m, m):
        raise InputError(
            f"cost matrices must have shapes ({n}, {n}) and ({m}, {m}), got {s.shape}, {r.shape}"
        )
    if len(training) == 0:
        raise InputError("needs at least one transition to fit the constant", field="training")
    h = np.zeros((n + m + 1, n + m + 1))
    h[:n, :n] = 0.5 * (s + s.T)
    h[n : n + m, n : n + m] = 0.5 * (r + r.T)
    baseline = LinearQ(**{**model.get_params(), "initial_q_matrix": h})
    base_weights = baseline.weights_from_q_matrix(h)
    constant_index = baseline.n_features - 1  # the ``1 · 1`` feature, last of the triangle

    def residuals(constant: float) -> FloatArray:
        weights = base_weights.copy()
        weights[constant_index] = constant
        baseline.weights_ = weights
        return baseline.td_residuals(
            training.states,
            training.actions,
            training.costs,
            training.next_states,
            terminal=training.terminal,
        )

    # S and R_u are positive semi-definite, so min_u Q_nc(s⁺, u) - c >= 0 and, for c >= 0, every
    # residual is affine in c (slope 1 - γ, or 1 where terminal): least squares in closed form.
    at_zero = residuals(0.0)
    slope = residuals(1.0) - at_zero
    constant = float(-(slope @ at_zero) / (slope @ slope))
    best = float(np.mean(residuals(constant) ** 2))
    if constant < 0.0:  # the clip at 0 may bind: search the (unimodal) objective instead
        from scipy.optimize import minimize_scalar  # here: rare, not worth a worker's import

        bound = 10.0 * (float(np.max(np.abs(at_zero))) + 1.0) / (1.0 - model.gamma)
        result = minimize_scalar(
            lambda c: float(np.mean(residuals(c) ** 2)),
            bounds=(-bound, bound),
            method="bounded",
            options={"xatol": 1e-10 * bound},
        )
        constant, best = float(result.x), float(result.fun)
    residuals(constant)
    baseline.bellman_errors_ = np.array([best])
    baseline.n_steps_ = 0
    baseline.n_restarts_ = 0
    return baseline


def delta_be_pct(model: LinearQ, baseline: LinearQ, heldout: Transitions) -> float:
    """``100 (BE(baseline; H) - BE(model; H)) / BE(baseline; H)`` on held-out transitions ``H``.

    Returns:
        Percent; NaN if the baseline's Bellman error on ``H`` is 0.
    """
    be_baseline = bellman_error(baseline, heldout)
    be_model = bellman_error(model, heldout)
    if not be_baseline > 0.0:
        return float("nan")
    return float(100.0 * (be_baseline - be_model) / be_baseline)
