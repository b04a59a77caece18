"""Sufficient statistics of a transition set for :meth:`learning.qfunction.LinearQ.fit`.

The fit's semi-gradient on ``K`` transitions is ``Ψᵀ δ / K`` with residuals
``δ_k = ψ_kᵀ r - g_k - γ b_k(r)``. Everything in it but the bootstrap ``b`` is linear in second
moments of the data: ``Ψᵀ Ψ r`` and ``Ψᵀ g``. The bootstrap ``b_k = min_u Q(s⁺_k, u)`` is, where
the minimiser lies inside the action box (and the clip at 0 does not bind), the quadratic form
``y_kᵀ M(r) y_k`` of ``y = [s⁺; 1]``, i.e. ``⟨φ(y_k), m(r)⟩`` with ``φ`` the upper triangle of
``y yᵀ``; so ``Σ_k ψ_k b_k = C m(r)`` with ``C = Σ_k ψ_k φ_kᵀ`` over transitions that are not
terminal. The fit then costs ``O(p²)`` per gradient step plus the rows where the box or the clip
binds, instead of ``O(K p)``; the three sums are kept here, updated as transitions arrive and
leave (:meth:`BellmanMoments.add`, :meth:`BellmanMoments.remove`).

Shapes: ``n`` = state dimension, ``m`` = action dimension, ``d = n + m + 1``,
``p = d (d + 1) / 2``, ``q = (n + 1) (n + 2) / 2``. Units are those of the states, actions and
costs.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kneestudy.infra.errors import InputError

__all__ = ["BellmanMoments", "quadratic_features", "triangle_indices", "triangle_weights"]

FloatArray = NDArray[np.float64]


@lru_cache(maxsize=32)
def triangle_indices(size: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Row and column indices of the upper triangle (row-major) of a ``size x size`` matrix.

    Cached and read-only: the fit and the greedy step ask for the same few sizes many times.
    """
    rows, cols = np.triu_indices(size)
    rows.setflags(write=False)
    cols.setflags(write=False)
    return rows, cols


def quadratic_features(z: FloatArray) -> FloatArray:
    """The upper triangle (row-major) of ``z_k z_kᵀ`` for each row: shape ``(K, w (w + 1) / 2)``
    for ``z`` of shape ``(K, w)``, so that ``⟨features, triangle_weights(A)⟩ = zᵀ A z``."""
    rows, cols = triangle_indices(z.shape[1])
    return z[:, rows] * z[:, cols]


def triangle_weights(matrix: FloatArray) -> FloatArray:
    """The weights ``w`` of a symmetric matrix ``A`` with ``⟨quadratic_features(z), w⟩ = zᵀ A z``:
    the diagonal once, each off-diagonal pair twice; shape ``(w (w + 1) / 2,)``."""
    rows, cols = triangle_indices(matrix.shape[0])
    return np.where(rows == cols, 1.0, 2.0) * matrix[rows, cols]


class BellmanMoments:
    """Running sums over a set of transitions, enough to fit :class:`LinearQ` without the rows.

    Mutable: :meth:`add` and :meth:`remove` keep the sums of exactly the transitions a learner
    holds (a sliding window adds each new batch and removes what falls out of it). Sums, not
    means: a transition added and removed again leaves the sums as they were, up to rounding.

    Args:
        state_dim: ``n``.
        action_dim: ``m``.

    Attributes:
        n_transitions: transitions in the sums.
        gram: ``Σ ψ ψᵀ``, shape ``(p, p)``.
        cost_features: ``Σ g ψ``, shape ``(p,)``.
        cost_squares: ``Σ g²``.
        next_cross: ``Σ ψ φᵀ`` over transitions that are not terminal, shape ``(p, q)``.
    """

    def __init__(self, state_dim: int, action_dim: int) -> None:
        for name, value in (("state_dim", state_dim), ("action_dim", action_dim)):
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise InputError(f"must be a positive integer, got {value!r}", field=name)
        self.state_dim = int(state_dim)
        self.action_dim = int(action_dim)
        d = self.state_dim + self.action_dim + 1
        p, q = d * (d + 1) // 2, (self.state_dim + 1) * (self.state_dim + 2) // 2
        self.n_transitions = 0
        self.gram = np.zeros((p, p))
        self.cost_features = np.zeros(p)
        self.cost_squares = 0.0
        self.next_cross = np.zeros((p, q))

    @classmethod
    def of(
        cls,
        states: ArrayLike,
        actions: ArrayLike,
        costs: ArrayLike,
        next_states: ArrayLike,
        *,
        terminal: ArrayLike | None = None,
    ) -> BellmanMoments:
        """The sums of one set of transitions (shapes as in :meth:`add`)."""
        s = np.atleast_2d(np.asarray(states, dtype=np.float64))
        u = np.atleast_2d(np.asarray(actions, dtype=np.float64))
        moments = cls(s.shape[1], u.shape[1])
        return moments.add(s, u, costs, next_states, terminal=terminal)

    def add(
        self,
        states: ArrayLike,
        actions: ArrayLike,
        costs: ArrayLike,
        next_states: ArrayLike,
        *,
        terminal: ArrayLike | None = None,
    ) -> BellmanMoments:
        """Add transitions: states ``(K, n)``, actions ``(K, m)``, costs ``(K,)``, next states
        ``(K, n)``, terminal ``(K,)`` booleans (default none). Returns ``self``."""
        return self._update(1.0, states, actions, costs, next_states, terminal)

    def remove(
        self,
        states: ArrayLike,
        actions: ArrayLike,
        costs: ArrayLike,
        next_states: ArrayLike,
        *,
        terminal: ArrayLike | None = None,
    ) -> BellmanMoments:
        """Remove transitions that were added before (same shapes as :meth:`add`)."""
        return self._update(-1.0, states, actions, costs, next_states, terminal)

    def _update(
        self,
        sign: float,
        states: ArrayLike,
        actions: ArrayLike,
        costs: ArrayLike,
        next_states: ArrayLike,
        terminal: ArrayLike | None,
    ) -> BellmanMoments:
        n, m = self.state_dim, self.action_dim
        s = np.asarray(states, dtype=np.float64).reshape(-1, n)
        u = np.asarray(actions, dtype=np.float64).reshape(-1, m)
        g = np.asarray(costs, dtype=np.float64).reshape(-1)
        s_next = np.asarray(next_states, dtype=np.float64).reshape(-1, n)
        k = s.shape[0]
        live = np.ones(k, dtype=bool) if terminal is None else ~np.asarray(terminal, dtype=bool)
        if not (u.shape[0] == g.shape[0] == s_next.shape[0] == live.shape[0] == k):
            raise InputError(
                f"batch sizes differ: {k} states, {u.shape[0]} actions, {g.shape[0]} costs, "
                f"{s_next.shape[0]} next states, {live.shape[0]} terminal flags",
                field="costs",
            )
        if sign < 0 and k > self.n_transitions:
            raise InputError(
                f"cannot remove {k} transitions from {self.n_transitions}", field="states"
            )
        psi = quadratic_features(np.concatenate([s, u, np.ones((k, 1))], axis=1))
        phi = quadratic_features(np.concatenate([s_next[live], np.ones((int(live.sum()), 1))], 1))
        self.gram += sign * (psi.T @ psi)
        self.cost_features += sign * (psi.T @ g)
        self.cost_squares += sign * float(g @ g)
        self.next_cross += sign * (psi[live].T @ phi)
        self.n_transitions += int(sign) * k
        return self

    def to_arrays(self) -> dict[str, Any]:
        """The sums as arrays (for an ``.npz``); :meth:`from_arrays` restores them exactly."""
        return {
            "n_transitions": np.array(self.n_transitions),
            "gram": self.gram,
            "cost_features": self.cost_features,
            "cost_squares": np.array(self.cost_squares),
            "next_cross": self.next_cross,
        }

    @classmethod
    def from_arrays(cls, arrays: dict[str, Any], state_dim: int, action_dim: int) -> BellmanMoments:
        """Rebuild the sums written by :meth:`to_arrays`.

        Raises:
            InputError: if an array has the wrong shape for these dimensions.
        """
        moments = cls(state_dim, action_dim)
        for name in ("gram", "cost_features", "next_cross"):
            value = np.asarray(arrays[name], dtype=np.float64)
            expected = getattr(moments, name).shape
            if value.shape != expected:
                raise InputError(f"must have shape {expected}, got {value.shape}", field=name)
            setattr(moments, name, value.copy())
        moments.cost_squares = float(arrays["cost_squares"])
        moments.n_transitions = int(arrays["n_transitions"])
        return moments
