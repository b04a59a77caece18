"""A Q-function linear in a quadratic basis, fitted by the projected Bellman equation (Section III).

``Q(s, u) = ⟨Ψ(s, u), r⟩ = zᵀ H z`` with ``z = [s; u; 1]`` and ``Ψ`` the upper triangle of ``z zᵀ``
(eq. 14), so a weight vector ``r`` and a symmetric matrix ``H`` describe the same function
(``H_ii = r_ii``, ``H_ij = H_ji = r_ij / 2``). The weights solve the projected Bellman equation (13)
by batch gradient descent with momentum (eqs. 15-16); :class:`LinearQ` documents the numerical
choices.

Shapes: ``n`` = ``state_dim``, ``m`` = ``action_dim``, ``d = n + m + 1``, ``p = d (d + 1) / 2``
features; batches of ``K`` transitions. Units are whatever the caller's states, actions and costs
use (the agent uses angles in units of 10° and scaled actions, so that costs are O(1)).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from kneestudy.infra.errors import InputError
from kneestudy.learning.moments import (
    BellmanMoments,
    quadratic_features,
    triangle_indices,
    triangle_weights,
)

__all__ = ["LinearQ", "box_qp", "naive_q_matrix"]

FloatArray = NDArray[np.float64]
Preconditioner = Literal["gauss-newton", "diagonal", "none"]
_PRECONDITIONERS: tuple[str, ...] = ("gauss-newton", "diagonal", "none")


def naive_q_matrix(
    state_cost_matrix: ArrayLike, action_cost_matrix: ArrayLike, *, gamma: float
) -> FloatArray:
    """The paper's "naive" initial Q: ``Q0(s, u) = sᵀ (S / (1 - γ)) s + uᵀ (R_u + I) u``.

    ``S / (1 - γ)`` is the discounted cost of staying in ``s`` forever, and the action block is
    positive definite with no ``s``-``u`` coupling, so ``u = 0`` (the naive controller) is greedy.

    Args:
        state_cost_matrix: ``S`` with stage cost ``sᵀ S s + ...``, shape ``(n, n)`` (e.g.
            :func:`learning.features.fourier_cost_matrix` or ``R_s``).
        action_cost_matrix: ``R_u``, shape ``(m, m)``.
        gamma: discount factor in ``[0, 1)``.

    Returns:
        ``H``, shape ``(n + m + 1, n + m + 1)``, for :class:`LinearQ`'s ``initial_q_matrix``.
    """
    s = np.atleast_2d(np.asarray(state_cost_matrix, dtype=np.float64))
    r = np.atleast_2d(np.asarray(action_cost_matrix, dtype=np.float64))
    if not 0.0 <= gamma < 1.0:
        raise InputError(f"must lie in [0, 1), got {gamma!r}", field="gamma")
    n, m = s.shape[0], r.shape[0]
    if s.shape != (n, n) or r.shape != (m, m):
        raise InputError(f"cost matrices must be square, got {s.shape} and {r.shape}")
    h = np.zeros((n + m + 1, n + m + 1))
    h[:n, :n] = 0.5 * (s + s.T) / (1.0 - gamma)
    h[n : n + m, n : n + m] = 0.5 * (r + r.T) + np.eye(m)
    return h


def box_qp(
    hessian: ArrayLike,
    linear: ArrayLike,
    low: ArrayLike,
    high: ArrayLike,
    *,
    start: ArrayLike | None = None,
) -> FloatArray:
    """Exact minimisers of ``½ uᵀ G u + cₖᵀ u`` over the box ``low <= u <= high``, row by row.

    ``G`` is shared by all rows and must be symmetric positive definite. Rows whose unconstrained
    minimiser ``-G⁻¹ cₖ`` lies in the box are done by one linear solve. The others are first
    solved on the active pattern of their guess (``start``, else the clipped unconstrained
    minimiser): one inverse per distinct pattern, kept for the rows whose result the KKT
    conditions certify. The rest go through a vectorised primal-dual active-set iteration (a
    semismooth Newton method on ``u = clip(u - ∇/diag G)``), and any row it does not certify is
    solved by bounded-variable least squares (``scipy.optimize.lsq_linear``, method ``"bvls"``,
    on the Cholesky factor), which is exact.

    Args:
        hessian: ``G``, shape ``(m, m)``.
        linear: ``c``, shape ``(K, m)``.
        low: lower bounds, shape ``(m,)``.
        high: upper bounds, shape ``(m,)``, ``high > low``.
        start: optional guesses, shape ``(K, m)`` (e.g. the minimisers of a nearby problem):
            the pattern solve and the active-set iteration start from them instead of from the
            clipped unconstrained minimisers. The answer is the same; a good guess needs fewer
            steps.

    Returns:
        The minimisers, shape ``(K, m)``.
    """
    g = np.asarray(hessian, dtype=np.float64)
    c = np.atleast_2d(np.asarray(linear, dtype=np.float64))
    lo = np.asarray(low, dtype=np.float64)
    hi = np.asarray(high, dtype=np.float64)
    m = g.shape[0]
    # One small inverse and a matrix product: much faster than K right-hand sides to potrs.
    inverse = scipy.linalg.cho_solve(scipy.linalg.cho_factor(g), np.eye(m))
    u = -c @ inverse
    outside = np.any((u < lo) | (u > hi), axis=1)
    if not np.any(outside):
        return u
    rows = np.flatnonzero(outside)
    cc = c[rows]
    guess = u if start is None else np.asarray(start, dtype=np.float64)
    uu = np.clip(guess[rows], lo, hi)
    # The guess's active pattern (the clipped unconstrained minimiser's, without a start) is
    # usually right: rows it certifies are done; only the others iterate.
    done = _solve_on_patterns(g, cc, uu, lo, hi)
    if np.all(done):
        u[rows] = uu
        return u
    u[rows[done]] = uu[done]
    rows, cc, uu = rows[~done], cc[~done], uu[~done]
    diagonal = np.diag(g)
    eye = np.eye(m, dtype=bool)
    # Rows iterate independently; a row whose active pattern repeats sits at a fixed point (the
    # same pattern gives the same solve), so it leaves the batch and only the others go on.
    moving = np.arange(rows.size)
    previous = np.zeros((rows.size, 2 * m), dtype=bool)
    for iteration in range(5 * m + 10):
        u_moving, c_moving = uu[moving], cc[moving]
        trial = u_moving - (u_moving @ g + c_moving) / diagonal
        at_low, at_high = trial <= lo, trial >= hi
        pattern = np.concatenate([at_low, at_high], axis=1)
        if iteration:
            changed = np.any(pattern != previous[moving], axis=1)
            moving, c_moving = moving[changed], c_moving[changed]
            at_low, at_high, pattern = at_low[changed], at_high[changed], pattern[changed]
            if not moving.size:
                break
        previous[moving] = pattern
        free = ~(at_low | at_high)
        bound = np.where(at_low, lo, np.where(at_high, hi, 0.0))
        matrix = np.where(free[:, :, None] & free[:, None, :], g, 0.0)
        matrix = np.where(eye & ~free[:, :, None], 1.0, matrix)
        rhs = np.where(free, -c_moving - bound @ g, bound)
        uu[moving] = np.linalg.solve(matrix, rhs[..., None])[..., 0]
    uu = np.clip(uu, lo, hi)
    failed = ~_kkt_holds(g, cc, uu, lo, hi)
    if np.any(failed):
        from scipy.optimize import lsq_linear  # here: a rare fallback, not worth a worker's import

        lower = scipy.linalg.cholesky(g, lower=True)
        for k in np.flatnonzero(failed):
            target = -scipy.linalg.solve_triangular(lower, cc[k], lower=True)
            result = lsq_linear(lower.T, target, bounds=(lo, hi), method="bvls")
            uu[k] = result.x
    u[rows] = uu
    return u


#: :func:`_solve_on_patterns` loops over the distinct active patterns in Python: it takes up to
#: this many, or more where there are at least 4 rows per pattern; past that the vectorised
#: active-set iteration is faster.
_MAX_PATTERNS = 64


def _solve_on_patterns(
    g: FloatArray, c: FloatArray, u: FloatArray, lo: FloatArray, hi: FloatArray
) -> NDArray[np.bool_]:
    """Solve each row on the active pattern of its guess ``u`` (in place) and certify it.

    A row's pattern (which coordinates sit at which bound) fixes its minimiser in closed form:
    the free coordinates solve ``G_FF u_F = -(c_F + G_FA u_A)``. Rows of one pattern share one
    inverse (all patterns' inverses in one batched call), so a warm start whose patterns are
    mostly right (the fit's gradient steps move the weights little) costs a matrix product per
    pattern instead of a linear solve per row. ``u`` takes the solution of every row whose result
    is feasible and satisfies the KKT conditions; the others keep their guess.

    Returns:
        The rows solved, shape ``(K,)``.
    """
    m = u.shape[1]
    width = 1e-12 * (1.0 + hi - lo)
    at_low, at_high = u <= lo + width, u >= hi - width
    codes = (at_low.astype(np.int64) + 2 * at_high.astype(np.int64)) @ (3 ** np.arange(m))
    order = np.argsort(codes, kind="stable")
    starts = np.flatnonzero(np.diff(codes[order], prepend=-1))
    if starts.size > max(_MAX_PATTERNS, u.shape[0] // 4):
        return np.zeros(u.shape[0], dtype=bool)
    ends = np.append(starts[1:], order.size)
    first = order[starts]
    free = ~(at_low[first] | at_high[first])
    bound = np.where(at_low[first], lo, np.where(at_high[first], hi, 0.0))
    # With the bound coordinates' rows and columns replaced by the identity, one solve gives the
    # free coordinates and returns the bound ones unchanged.
    matrices = np.where(free[:, :, None] & free[:, None, :], g, 0.0)
    matrices[:, np.arange(m), np.arange(m)] += ~free
    inverses = np.linalg.inv(matrices)
    pattern_of_sorted = np.repeat(np.arange(starts.size), ends - starts)
    row_free = free[pattern_of_sorted]
    row_bound = bound[pattern_of_sorted]
    c_sorted = c[order]
    rhs = np.where(row_free, -(c_sorted + row_bound @ g), row_bound)
    trial = np.empty_like(rhs)
    for index, (a, b) in enumerate(zip(starts, ends, strict=True)):
        trial[a:b] = rhs[a:b] @ inverses[index]  # symmetric: row @ inverse = inverse @ row
    feasible = np.all((trial >= lo - width) & (trial <= hi + width), axis=1)
    trial = np.clip(trial, lo, hi)
    solved_sorted = feasible & _kkt_holds(g, c_sorted, trial, lo, hi)
    solved = np.zeros(u.shape[0], dtype=bool)
    solved[order[solved_sorted]] = True
    u[order[solved_sorted]] = trial[solved_sorted]
    return solved


def _kkt_holds(
    g: FloatArray, c: FloatArray, u: FloatArray, lo: FloatArray, hi: FloatArray
) -> NDArray[np.bool_]:
    """Rows where ``u`` (inside the box) satisfies the box-QP optimality conditions."""
    gradient = u @ g + c
    scale = 1e-8 * (
        1.0 + np.abs(c).max(axis=1, keepdims=True) + np.abs(u @ g).max(axis=1, keepdims=True)
    )
    width = 1e-12 * (1.0 + hi - lo)
    at_low = u <= lo + width
    at_high = u >= hi - width
    ok = np.where(
        at_low, gradient >= -scale, np.where(at_high, gradient <= scale, np.abs(gradient) <= scale)
    )
    return np.all(ok, axis=1)


@dataclass(frozen=True, slots=True)
class _ClosedForm:
    """A Q's matrix and its minimum over ``u`` in closed form, for ``y = [s; 1]``.

    ``Q(s, u) = yᵀ H_yy y + 2 uᵀ H_uy y + uᵀ F u`` with ``F`` the floored ``H_uu``, so the
    unconstrained minimiser is ``u* = -W y`` with ``W = F⁻¹ H_uy`` and the minimum is ``yᵀ M y``
    with ``M = H_yy - H_uyᵀ W``; at any ``u`` the floored Q is ``yᵀ M y + (u - u*)ᵀ F (u - u*)``.

    Attributes:
        h: ``H`` ``(d, d)``; floored: ``F`` ``(m, m)``; coupling: ``H_uy`` ``(m, n + 1)``;
        gain: ``W`` ``(m, n + 1)``; reduced: ``M`` ``(n + 1, n + 1)``.
    """

    h: FloatArray
    floored: FloatArray
    coupling: FloatArray
    gain: FloatArray
    reduced: FloatArray


class LinearQ:
    """Quadratic Q-function ``Q(s, u) = zᵀ H z``, ``z = [s; u; 1]``, fitted by projected Bellman.

    **Fit** (:meth:`fit`). Each step computes the temporal-difference residuals on the batch
    ``δ_k = Q_r(s_k, u_k) - g_k - γ min_{u ∈ U} Q_r(s⁺_k, u)`` and moves ``r`` against the
    semi-gradient of eq. (15), normalised by the batch size: ``∇ = Ψᵀ δ / K`` (+ the optional ridge
    term). Changes from the paper, all deliberate, none of which moves the fixed point:

    * *Momentum*: heavy-ball, ``v ← μ v - (1 - μ) η_i P ∇``, ``r ← r + v``. Eq. (16) as printed adds
      ``- μ (r_i - r_{i-1})``, which opposes the last step, i.e. damps rather than accelerates; the
      cited acceleration [16] adds ``+ μ (r_i - r_{i-1})``, which is what this does. The step is
      normalised by ``(1 - μ)`` so that ``η`` keeps its meaning with momentum: the long-run step is
      ``η P ∇`` rather than ``η P ∇ / (1 - μ)``, i.e. 0.7 rather than 7 fitted-Q-iteration steps at
      the paper's ``η = 0.7``, ``μ = 0.9``. Unnormalised, the Gauss-Newton heavy-ball overshot on
      linear-quadratic problems until ``H_uu`` turned indefinite, the greedy action jumped to the
      box's corners and the fit diverged.
    * *Adaptive restart* (``restart``, default on; O'Donoghue & Candès 2015): the velocity is reset
      to 0 whenever it points uphill (``⟨P ∇, v⟩ > 0``), which removes the overshoot of an
      underdamped ``μ = 0.9``; with it the linear-quadratic tests converge in 100-300 steps, and
      without it some of them diverged.
    * *Step size*: ``η_i = learning_rate / (1 + (i - 1) / decay_steps)``, ``i = 1, 2, ...`` counted
      from each :meth:`fit` call (the velocity also starts at 0 there). This decays like ``1 / i``
      as the paper asks, after ``decay_steps`` (default 10) near-full steps; ``decay_steps = 1`` is
      exactly ``η / i``, which converges much more slowly.
    * *Preconditioning* (``preconditioner``): the raw features (products such as ``s_1²`` and ``1``)
      differ in scale by orders of magnitude, so plain gradient descent at ``η = 0.7`` diverges.
      ``"gauss-newton"`` (default) multiplies the gradient by
      ``P = (G + damping · diag G + ridge · I)⁻¹`` with ``G = ΨᵀΨ / K``: the update becomes
      invariant to the scaling of the features, and one undamped step with ``η = 1`` and no
      momentum is exactly one fitted-Q-iteration (least-squares) step. ``"diagonal"`` uses
      ``P = ((1 + damping) diag G + ridge)⁻¹`` (each feature normalised by its mean square);
      ``"none"`` is the paper's raw gradient (``P = I``).

    **Stabilisers** for data that a quadratic cannot represent exactly (the walker), each a
    documented option whose default leaves the fixed point of an exactly representable problem
    (such as linear-quadratic control) unchanged:

    * ``ridge`` (default 0): adds ``ridge · (r - r0)`` to the gradient, pulling toward the initial
      weights ``r0`` (those of ``initial_q_matrix``, not of a warm start). Biases the fixed point
      when positive.
    * ``clip_target`` (default off): bootstraps with ``max(0, min_{u ∈ U} Q(s⁺, u))``, valid when
      costs are non-negative (then so is the true Q); it binds only where the model is wrong.
    * ``curvature_floor`` (default 1e-8): the minimisation over ``U`` (greedy action and
      bootstrap) uses ``H_uu`` with its eigenvalues raised to at least this value, so it is always a
      convex problem with a unique answer; when ``H_uu`` is already that convex it is the exact
      minimum of the fitted Q. Where it binds, the floored Q lies above the fitted one, which keeps
      an indefinite ``H_uu`` from bootstrapping ever more negative values from the box's corners. A
      floor near the scale of ``R_u`` keeps a poorly fitted ``H_uu`` from sending the policy to the
      corners at all.

    **Before the first fit** the model is its initial Q (``initial_q_matrix``; default ``H_uu = I``
    and zeros elsewhere, so the greedy action is ``u = 0`` clipped to the box): :meth:`greedy`,
    :meth:`value` and :meth:`bellman_error` use it, as the first batch of an online learner needs.

    Args:
        state_dim: ``n``.
        action_dim: ``m``.
        gamma: discount factor in ``[0, 1)``.
        action_low: lower bounds of the action box, shape ``(m,)`` or a scalar.
        action_high: upper bounds, shape ``(m,)`` or a scalar, each above its lower bound.
        initial_q_matrix: ``H`` of the initial Q, shape ``(d, d)`` (symmetrised), e.g.
            :func:`naive_q_matrix`.
        preconditioner: ``"gauss-newton"``, ``"diagonal"`` or ``"none"``, see above.
        damping: relative damping of the preconditioner (>= 0).
        ridge: weight of the pull toward the initial weights (>= 0), per unit of mean squared TD
            residual.
        clip_target: clip the bootstrapped value at 0.
        curvature_floor: lowest eigenvalue of ``H_uu`` used to minimise over ``U`` (> 0).
        decay_steps: ``τ`` of the step-size decay ``η / (1 + (i - 1) / τ)`` (> 0).
        restart: reset the momentum when it points uphill.

    Attributes:
        weights_: fitted ``r``, shape ``(p,)`` (after :meth:`fit`).
        bellman_errors_: mean squared TD residual on the batch of the last :meth:`fit` call, before
            each step and after the last, shape ``(n_iter + 1,)``.
        n_steps_: gradient steps taken over all :meth:`fit` calls.
        n_restarts_: momentum restarts in the last :meth:`fit` call.
    """

    def __init__(
        self,
        state_dim: int,
        action_dim: int,
        *,
        gamma: float,
        action_low: ArrayLike,
        action_high: ArrayLike,
        initial_q_matrix: ArrayLike | None = None,
        preconditioner: Preconditioner = "gauss-newton",
        damping: float = 1e-3,
        ridge: float = 0.0,
        clip_target: bool = False,
        curvature_floor: float = 1e-8,
        decay_steps: float = 10.0,
        restart: bool = True,
    ) -> None:
        self.state_dim = state_dim
        self.action_dim = action_dim
        self.gamma = gamma
        self.action_low = action_low
        self.action_high = action_high
        self.initial_q_matrix = initial_q_matrix
        self.preconditioner = preconditioner
        self.damping = damping
        self.ridge = ridge
        self.clip_target = clip_target
        self.curvature_floor = curvature_floor
        self.decay_steps = decay_steps
        self.restart = restart

    # ---------------------------------------------------------------------------------------------
    # Parameters and shapes
    # ---------------------------------------------------------------------------------------------

    def get_params(self) -> dict[str, Any]:
        """The constructor's parameters, as given."""
        return {
            "state_dim": self.state_dim,
            "action_dim": self.action_dim,
            "gamma": self.gamma,
            "action_low": self.action_low,
            "action_high": self.action_high,
            "initial_q_matrix": self.initial_q_matrix,
            "preconditioner": self.preconditioner,
            "damping": self.damping,
            "ridge": self.ridge,
            "clip_target": self.clip_target,
            "curvature_floor": self.curvature_floor,
            "decay_steps": self.decay_steps,
            "restart": self.restart,
        }

    @property
    def n_features(self) -> int:
        """``p = d (d + 1) / 2`` with ``d = n + m + 1``."""
        d = self.state_dim + self.action_dim + 1
        return d * (d + 1) // 2

    def _validate(self) -> tuple[FloatArray, FloatArray]:
        for name in ("state_dim", "action_dim"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise InputError(f"must be a positive integer, got {value!r}", field=name)
        if not 0.0 <= self.gamma < 1.0:
            raise InputError(f"must lie in [0, 1), got {self.gamma!r}", field="gamma")
        m = self.action_dim
        low = np.broadcast_to(np.asarray(self.action_low, dtype=np.float64), (m,))
        high = np.broadcast_to(np.asarray(self.action_high, dtype=np.float64), (m,))
        if not np.all(np.isfinite(low) & np.isfinite(high) & (high > low)):
            raise InputError(
                f"action box must be finite with high > low, got low={low}, high={high}",
                field="action_high",
            )
        if self.preconditioner not in _PRECONDITIONERS:
            raise InputError(
                f"must be one of {_PRECONDITIONERS}, got {self.preconditioner!r}",
                field="preconditioner",
            )
        for name in ("damping", "ridge"):
            if not getattr(self, name) >= 0.0:
                raise InputError(f"must be >= 0, got {getattr(self, name)!r}", field=name)
        for name in ("curvature_floor", "decay_steps"):
            if not getattr(self, name) > 0.0:
                raise InputError(f"must be > 0, got {getattr(self, name)!r}", field=name)
        return low.copy(), high.copy()

    def _initial_weights(self) -> FloatArray:
        n, m = self.state_dim, self.action_dim
        d = n + m + 1
        if self.initial_q_matrix is None:
            h = np.zeros((d, d))
            h[n : n + m, n : n + m] = np.eye(m)
        else:
            h = np.asarray(self.initial_q_matrix, dtype=np.float64)
            if h.shape != (d, d):
                raise InputError(
                    f"must have shape ({d}, {d}) for state_dim={n}, action_dim={m}, got {h.shape}",
                    field="initial_q_matrix",
                )
        return self.weights_from_q_matrix(h)

    def _weights(self) -> FloatArray:
        return self.weights_ if hasattr(self, "weights_") else self._initial_weights()

    def _check_batch(self, name: str, array: ArrayLike, width: int) -> FloatArray:
        x = np.asarray(array, dtype=np.float64)
        if x.ndim == 1:
            x = x[None, :]
        if x.ndim != 2 or x.shape[1] != width:
            raise InputError(f"must have shape (K, {width}), got {np.shape(array)}", field=name)
        if not np.all(np.isfinite(x)):
            raise InputError("holds a non-finite value", field=name)
        return x

    # ---------------------------------------------------------------------------------------------
    # Basis and weights
    # ---------------------------------------------------------------------------------------------

    def features(self, states: ArrayLike, actions: ArrayLike) -> FloatArray:
        """The quadratic basis ``Ψ(s, u)``: the upper triangle (row-major) of ``z zᵀ`` (eq. 14).

        Args:
            states: shape ``(K, n)`` or ``(n,)``.
            actions: shape ``(K, m)`` or ``(m,)``.

        Returns:
            ``Ψ``, shape ``(K, p)``.
        """
        s = self._check_batch("states", states, self.state_dim)
        u = self._check_batch("actions", actions, self.action_dim)
        if s.shape[0] != u.shape[0]:
            raise InputError(f"has {u.shape[0]} rows but states has {s.shape[0]}", field="actions")
        return quadratic_features(np.concatenate([s, u, np.ones((s.shape[0], 1))], axis=1))

    def q_matrix(self, weights: ArrayLike | None = None) -> FloatArray:
        """The symmetric ``H`` with ``Q = zᵀ H z`` for ``weights`` (default: the current ones).

        Returns:
            ``H``, shape ``(d, d)``.
        """
        r = self._weights() if weights is None else np.asarray(weights, dtype=np.float64)
        d = self.state_dim + self.action_dim + 1
        rows, cols = triangle_indices(d)
        h = np.zeros((d, d))
        h[rows, cols] = r
        return 0.5 * (h + h.T)

    def weights_from_q_matrix(self, q_matrix: ArrayLike) -> FloatArray:
        """The weights ``r`` of a matrix ``H`` (symmetrised), shape ``(p,)``."""
        h = np.asarray(q_matrix, dtype=np.float64)
        return triangle_weights(0.5 * (h + h.T))

    @property
    def q_matrix_(self) -> FloatArray:
        """``H`` of the fitted weights, shape ``(d, d)``."""
        return self.q_matrix(self.weights_)

    def gain(self) -> tuple[FloatArray, FloatArray]:
        """The unconstrained greedy policy ``u = K s + k`` of the current Q (floored ``H_uu``).

        Returns:
            ``K``, shape ``(m, n)``, and ``k``, shape ``(m,)``; :meth:`greedy` clips to the box
            exactly, which this affine law does not.
        """
        h = self.q_matrix()
        n, m = self.state_dim, self.action_dim
        h_uu = self._floored(h[n : n + m, n : n + m])
        solution = -np.linalg.solve(h_uu, h[n : n + m, [*range(n), n + m]])
        return solution[:, :n], solution[:, n]

    def _floored(self, h_uu: FloatArray) -> FloatArray:
        eigenvalues, vectors = np.linalg.eigh(h_uu)
        return (vectors * np.maximum(eigenvalues, self.curvature_floor)) @ vectors.T

    # ---------------------------------------------------------------------------------------------
    # Evaluation
    # ---------------------------------------------------------------------------------------------

    def value(self, states: ArrayLike, actions: ArrayLike) -> FloatArray | float:
        """``Q(s, u)``, shape ``(K,)`` (a float for a single state and action)."""
        self._validate()
        values = self.features(states, actions) @ self._weights()
        return float(values[0]) if np.ndim(states) == 1 else values

    def _closed_form(self, weights: FloatArray) -> _ClosedForm:
        """``H`` of ``weights`` and Q minimised over ``u`` in closed form (floored ``H_uu``).

        Kept for the last weights (and curvature floor) asked for: the agent's greedy step asks
        for the same weights a whole batch long.
        """
        key = (weights.tobytes(), self.curvature_floor)
        cached = getattr(self, "_closed_form_cache", None)
        if cached is None or cached[0] != key:
            n, m = self.state_dim, self.action_dim
            keep = [*range(n), n + m]
            h = self.q_matrix(weights)
            floored = self._floored(h[n : n + m, n : n + m])
            coupling = h[n : n + m][:, keep]
            gain = np.linalg.solve(floored, coupling)
            reduced = h[np.ix_(keep, keep)] - coupling.T @ gain
            cached = (key, _ClosedForm(h, floored, coupling, gain, 0.5 * (reduced + reduced.T)))
            self._closed_form_cache = cached
        return cached[1]

    def _minimum(
        self,
        y: FloatArray,
        form: _ClosedForm,
        low: FloatArray,
        high: FloatArray,
        start: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """The floored Q of ``form`` minimised over the box ``[low, high]`` at each state
        ``y = [s; 1]`` (shape ``(K, n + 1)``).

        Rows whose unconstrained minimiser lies in the box are done in closed form; only the
        others go to :func:`box_qp` (from ``start``, shape ``(K, m)``, if given).

        Returns:
            The minimisers ``(K, m)``, the minima ``(K,)``, the unconstrained minima ``yᵀ M y``
            ``(K,)`` and ``M``'s weights (:func:`learning.moments.triangle_weights`) ``(q,)``.
        """
        n = self.state_dim
        projected = y @ np.concatenate([form.reduced, -form.gain.T], axis=1)
        unconstrained = np.einsum("ki,ki->k", projected[:, : n + 1], y)
        u = projected[:, n + 1 :].copy()
        minima = unconstrained.copy()
        rows = np.flatnonzero(np.any((u < low) | (u > high), axis=1))
        if rows.size:
            inside = u[rows]
            # Q in u: ½ uᵀ (2F) u + (2 H_uy y)ᵀ u + const.
            linear = 2.0 * y[rows] @ form.coupling.T
            guess = None if start is None else start[rows]
            u[rows] = box_qp(2.0 * form.floored, linear, low, high, start=guess)
            step = u[rows] - inside
            minima[rows] += np.einsum("ki,ki->k", step @ form.floored, step)
        return u, minima, unconstrained, triangle_weights(form.reduced)

    def _minimise(
        self,
        s: FloatArray,
        weights: FloatArray,
        within: tuple[FloatArray, FloatArray] | None = None,
        start: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """Greedy actions and the floored Q's minimum over the box (or the sub-box ``within``),
        shapes ``(K, m)``, ``(K,)``."""
        low, high = self._validate() if within is None else within
        y = np.concatenate([s, np.ones((s.shape[0], 1))], axis=1)
        u, minima, _, _ = self._minimum(y, self._closed_form(weights), low, high, start)
        return u, minima

    def greedy(
        self, states: ArrayLike, *, within: tuple[ArrayLike, ArrayLike] | None = None
    ) -> FloatArray:
        """``argmin_{u ∈ U} Q(s, u)`` over the action box, exactly (see :func:`box_qp`).

        Args:
            states: shape ``(K, n)`` or ``(n,)``.
            within: optional ``(low, high)``, each shape ``(m,)``: minimise over this sub-box of
                the action box instead (e.g. a trust region; :mod:`learning.safety`).

        Returns:
            Greedy actions, shape ``(K, m)`` (``(m,)`` for a single state).
        """
        single = np.ndim(states) == 1
        s = self._check_batch("states", states, self.state_dim)
        box = None
        if within is not None:
            low, high = self._validate()
            lo = np.broadcast_to(np.asarray(within[0], dtype=np.float64), low.shape)
            hi = np.broadcast_to(np.asarray(within[1], dtype=np.float64), high.shape)
            if not np.all((lo >= low - 1e-12) & (hi <= high + 1e-12) & (hi >= lo)):
                raise InputError(
                    f"must be a sub-box of [{low.tolist()}, {high.tolist()}], "
                    f"got [{lo.tolist()}, {hi.tolist()}]",
                    field="within",
                )
            box = (lo, hi)
        u = self._minimise(s, self._weights(), box)[0]
        return u[0] if single else u

    def state_value(self, states: ArrayLike) -> FloatArray | float:
        """``min_{u ∈ U} Q(s, u)`` (with the curvature floor), shape ``(K,)`` (or a float)."""
        s = self._check_batch("states", states, self.state_dim)
        values = self._minimise(s, self._weights())[1]
        return float(values[0]) if np.ndim(states) == 1 else values

    def _targets(
        self,
        y_live: FloatArray,
        weights: FloatArray,
        box: tuple[FloatArray, FloatArray],
        start: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """The bootstrap ``b_k = min_u Q(s⁺_k, u)`` of ``weights`` over the action ``box``
        (clipped at 0 with ``clip_target``) of the live transitions, ``y_live = [s⁺, 1]``
        (shape ``(L, n + 1)``), and what :meth:`fit` needs besides.

        Returns:
            ``b`` ``(L,)``; the minimisers ``(L, m)``; ``b - yᵀ M y`` ``(L,)`` (0 where the
            bootstrap is the closed-form quadratic); ``M``'s weights.
        """
        form = self._closed_form(weights)
        u, minima, unconstrained, reduced = self._minimum(y_live, form, *box, start)
        if self.clip_target:
            minima = np.maximum(minima, 0.0)
        return minima, u, minima - unconstrained, reduced

    @staticmethod
    def _spread(values: FloatArray, live: NDArray[np.bool_] | None, n_rows: int) -> FloatArray:
        """Live rows' values in place, 0 for terminal ones: a terminal transition's cost already
        holds its whole cost-to-go, so nothing is bootstrapped."""
        if live is None:
            return values
        full = np.zeros(n_rows)
        full[live] = values
        return full

    def td_residuals(
        self,
        states: ArrayLike,
        actions: ArrayLike,
        costs: ArrayLike,
        next_states: ArrayLike,
        *,
        terminal: ArrayLike | None = None,
    ) -> FloatArray:
        """``δ_k = Q(s_k, u_k) - g_k - γ min_{u⁺ ∈ U} Q(s⁺_k, u⁺)``, shape ``(K,)``.

        The minimum is that of :meth:`state_value` (curvature floor), clipped at 0 with
        ``clip_target``, exactly as :meth:`fit` bootstraps; it is left out where ``terminal``
        is true (see :meth:`fit`).
        """
        z, g, y_next, live = self._batch(states, actions, costs, next_states, terminal)
        r = self._weights()
        y_live = y_next if live is None else y_next[live]
        bootstrap = self._spread(self._targets(y_live, r, self._validate())[0], live, z.shape[0])
        h = self._closed_form(r).h
        return np.einsum("ki,ki->k", z @ h, z) - g - self.gamma * bootstrap

    def bellman_error(
        self,
        states: ArrayLike,
        actions: ArrayLike,
        costs: ArrayLike,
        next_states: ArrayLike,
        *,
        terminal: ArrayLike | None = None,
    ) -> float:
        """The paper's average Bellman error: the mean of ``δ_k²`` (Section IV-C)."""
        residuals = self.td_residuals(states, actions, costs, next_states, terminal=terminal)
        return float(np.mean(residuals**2))

    def _batch(
        self,
        states: ArrayLike,
        actions: ArrayLike,
        costs: ArrayLike,
        next_states: ArrayLike,
        terminal: ArrayLike | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_] | None]:
        """Checked rows: ``z = [s, u, 1]`` ``(K, d)``, costs ``(K,)``, ``y = [s⁺, 1]``
        ``(K, n + 1)`` and the live mask (None: no terminal transitions)."""
        self._validate()
        s = self._check_batch("states", states, self.state_dim)
        u = self._check_batch("actions", actions, self.action_dim)
        if s.shape[0] != u.shape[0]:
            raise InputError(f"has {u.shape[0]} rows but states has {s.shape[0]}", field="actions")
        z = np.concatenate([s, u, np.ones((s.shape[0], 1))], axis=1)
        s_next = self._check_batch("next_states", next_states, self.state_dim)
        g = np.asarray(costs, dtype=np.float64).reshape(-1)
        if g.shape[0] != z.shape[0] or s_next.shape[0] != z.shape[0]:
            raise InputError(
                f"batch sizes differ: {z.shape[0]} states, {g.shape[0]} costs, "
                f"{s_next.shape[0]} next states",
                field="costs",
            )
        if not np.all(np.isfinite(g)):
            raise InputError("holds a non-finite value", field="costs")
        y_next = np.concatenate([s_next, np.ones((s_next.shape[0], 1))], axis=1)
        if terminal is None:
            return z, g, y_next, None
        done = np.asarray(terminal).reshape(-1)
        if done.shape[0] != z.shape[0] or done.dtype != np.bool_:
            raise InputError(
                f"must be {z.shape[0]} booleans, got shape {np.shape(terminal)} of {done.dtype}",
                field="terminal",
            )
        return z, g, y_next, ~done

    # ---------------------------------------------------------------------------------------------
    # Fitting
    # ---------------------------------------------------------------------------------------------

    def _preconditioner(self, gram: FloatArray):
        """``P`` of the fit from ``G = ΨᵀΨ / K`` ``(p, p)``."""
        diagonal = np.diag(gram).copy()
        # A feature constant at 0 on the batch (an action never varied) gets a unit diagonal.
        diagonal[diagonal <= 1e-300] = 1.0
        # The ridge adds ridge·I to the curvature of the objective, so it joins the preconditioner
        # (otherwise a strong ridge, amplified by P, would overshoot).
        if self.preconditioner == "gauss-newton":
            damped = gram + np.diag(self.damping * diagonal + self.ridge + 1e-12 * diagonal.mean())
            factor = scipy.linalg.cho_factor(damped)
            return lambda gradient: scipy.linalg.cho_solve(factor, gradient)
        if self.preconditioner == "diagonal":
            scale = 1.0 / ((1.0 + self.damping) * diagonal + self.ridge)
            return lambda gradient: scale * gradient
        return lambda gradient: gradient

    def _moments_for(
        self, moments: BellmanMoments | None, z: FloatArray, g, s_next, live
    ) -> BellmanMoments:
        n, m = self.state_dim, self.action_dim
        if moments is None:
            terminal = None if live is None else ~live
            return BellmanMoments.of(z[:, :n], z[:, n : n + m], g, s_next, terminal=terminal)
        if not isinstance(moments, BellmanMoments):
            raise InputError(
                f"must be a BellmanMoments, got {type(moments).__name__}", field="moments"
            )
        if (moments.state_dim, moments.action_dim) != (n, m):
            raise InputError(
                f"are of state_dim={moments.state_dim}, action_dim={moments.action_dim}; "
                f"this Q has {n} and {m}",
                field="moments",
            )
        if moments.n_transitions != z.shape[0]:
            raise InputError(
                f"sum {moments.n_transitions} transitions, but the batch has {z.shape[0]}",
                field="moments",
            )
        return moments

    def fit(
        self,
        states: ArrayLike,
        actions: ArrayLike,
        costs: ArrayLike,
        next_states: ArrayLike,
        *,
        n_iter: int,
        learning_rate: float,
        momentum: float,
        warm_start: bool = False,
        terminal: ArrayLike | None = None,
        moments: BellmanMoments | None = None,
    ) -> LinearQ:
        """Solve the projected Bellman equation (13) on one batch by ``n_iter`` momentum steps.

        Each step costs ``O(p²)`` plus the rows whose bootstrap is not the closed-form quadratic
        of :mod:`learning.moments` (the box or the clip at 0 binds), not ``O(K p)``: the
        semi-gradient ``Ψᵀ δ / K`` is formed from the sums of ``moments``
        (``G r - Ψᵀ g - γ (C m(r) + Ψ_Eᵀ Δ_E)``, ``E`` those rows, ``Δ`` their bootstrap's
        departure from the quadratic). The mean squared residuals before each step come from the
        same sums; the last one is computed row by row.

        Args:
            states: ``s_k``, shape ``(K, n)``.
            actions: ``u_k``, shape ``(K, m)``.
            costs: stage costs ``g_k``, shape ``(K,)``.
            next_states: ``s⁺_k``, shape ``(K, n)``.
            n_iter: gradient steps (>= 1).
            learning_rate: ``η`` (the paper: 0.7).
            momentum: ``μ`` in ``[0, 1)`` (the paper: 0.9).
            warm_start: start from the current ``weights_`` (if fitted) instead of the initial Q.
            terminal: optional booleans, shape ``(K,)``: transitions that end an episode (the
                agent's falls). Their target is ``g_k`` alone, the cost being the transition's
                whole cost-to-go, and ``s⁺_k`` is ignored (any finite values). Default: none.
            moments: the :class:`learning.moments.BellmanMoments` of exactly these transitions,
                kept by a caller whose data change a batch at a time (the agent); default:
                computed here, ``O(K p²)``.

        Returns:
            ``self``.

        Raises:
            InputError: for bad shapes or values.
            FloatingPointError: if the weights stop being finite (divergence), naming the step.
        """
        z, g, y_next, live = self._batch(states, actions, costs, next_states, terminal)
        if isinstance(n_iter, bool) or not isinstance(n_iter, int | np.integer) or n_iter < 1:
            raise InputError(f"must be a positive integer, got {n_iter!r}", field="n_iter")
        if not learning_rate > 0.0:
            raise InputError(f"must be > 0, got {learning_rate!r}", field="learning_rate")
        if not 0.0 <= momentum < 1.0:
            raise InputError(f"must lie in [0, 1), got {momentum!r}", field="momentum")
        sums = self._moments_for(moments, z, g, y_next[:, :-1], live)
        n_rows = z.shape[0]
        gram = sums.gram / n_rows
        cost_features = sums.cost_features / n_rows
        next_cross = sums.next_cross / n_rows
        z_live = z if live is None else z[live]
        y_live = y_next if live is None else y_next[live]
        box = self._validate()
        initial = self._initial_weights()
        r = self.weights_.copy() if warm_start and hasattr(self, "weights_") else initial.copy()
        precondition = self._preconditioner(gram)
        velocity = np.zeros_like(r)
        minimisers = None
        errors = np.empty(n_iter + 1)
        n_restarts = 0
        gamma = self.gamma
        triangle = triangle_indices(z.shape[1])
        # Divergence is detected and reported below; numpy need not warn on the way there.
        with np.errstate(over="ignore", invalid="ignore"):
            for i in range(1, n_iter + 1):
                try:
                    # The previous step's minimisers start this step's (the weights moved little).
                    live_bootstrap, minimisers, departure, reduced = self._targets(
                        y_live, r, box, minimisers
                    )
                except np.linalg.LinAlgError as error:
                    raise self._diverged(i, n_iter, learning_rate, momentum) from error
                # Σ ψ b / K: the closed-form quadratic through the sums, plus the rows where the
                # bootstrap departs from it, row by row.
                target = next_cross @ reduced
                rows = np.flatnonzero(departure)
                if rows.size:
                    # Σ ψ_k Δ_k is the upper triangle of Zᵀ diag(Δ) Z: one product, no Ψ.
                    z_rows = z_live[rows]
                    outer = (z_rows * departure[rows, None]).T @ z_rows
                    target = target + outer[triangle] / n_rows
                fitted = gram @ r
                # The mean of δ² = (Ψr - g - γb)², expanded so that Ψ is never formed.
                errors[i - 1] = (
                    r @ fitted
                    - 2.0 * r @ (cost_features + gamma * target)
                    + np.mean((g + gamma * self._spread(live_bootstrap, live, n_rows)) ** 2)
                )
                if not np.isfinite(errors[i - 1]):
                    raise self._diverged(i, n_iter, learning_rate, momentum)
                gradient = fitted - cost_features - gamma * target
                if self.ridge > 0.0:
                    gradient = gradient + self.ridge * (r - initial)
                direction = precondition(gradient)
                if self.restart and direction @ velocity > 0.0:
                    velocity = np.zeros_like(r)
                    n_restarts += 1
                step_size = learning_rate / (1.0 + (i - 1) / self.decay_steps)
                velocity = momentum * velocity - (1.0 - momentum) * step_size * direction
                r = r + velocity
                if not np.all(np.isfinite(r)):
                    raise self._diverged(i, n_iter, learning_rate, momentum)
            try:
                final = self._spread(self._targets(y_live, r, box, minimisers)[0], live, n_rows)
            except np.linalg.LinAlgError as error:
                raise self._diverged(n_iter, n_iter, learning_rate, momentum) from error
        h = self._closed_form(r).h
        residual = np.einsum("ki,ki->k", z @ h, z) - g - gamma * final
        errors[n_iter] = np.mean(residual**2)
        # The expansion can round a near-zero mean square below 0.
        errors[:n_iter] = np.maximum(errors[:n_iter], 0.0)
        self.weights_ = r
        self.bellman_errors_ = errors
        self.n_steps_ = getattr(self, "n_steps_", 0) + n_iter
        self.n_restarts_ = n_restarts
        return self

    def _diverged(
        self, step: int, n_iter: int, learning_rate: float, momentum: float
    ) -> FloatingPointError:
        return FloatingPointError(
            f"LinearQ.fit diverged at step {step} of {n_iter} (learning_rate={learning_rate}, "
            f"momentum={momentum}, preconditioner={self.preconditioner!r}); try the "
            f"'gauss-newton' preconditioner, a smaller learning_rate or a curvature_floor"
        )

    # ---------------------------------------------------------------------------------------------
    # Persistence (plain data, no pickle)
    # ---------------------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Parameters and fitted state as JSON-ready plain data (lists, floats, strings).

        Floats survive a JSON round trip exactly (Python writes the shortest repr), so
        :meth:`from_dict` restores identical predictions.
        """
        params = self.get_params()
        for key in ("action_low", "action_high", "initial_q_matrix"):
            if params[key] is not None:
                params[key] = np.asarray(params[key], dtype=np.float64).tolist()
        for key in ("state_dim", "action_dim"):
            params[key] = int(params[key])
        params["gamma"] = float(params["gamma"])
        fitted: dict[str, Any] = {}
        if hasattr(self, "weights_"):
            fitted = {
                "weights": self.weights_.tolist(),
                "bellman_errors": self.bellman_errors_.tolist(),
                "n_steps": int(self.n_steps_),
                "n_restarts": int(self.n_restarts_),
            }
        return {"type": "LinearQ", "params": params, "fitted": fitted}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LinearQ:
        """Rebuild a :class:`LinearQ` written by :meth:`to_dict`.

        Raises:
            InputError: if ``data`` is not a LinearQ dictionary or its weights have the wrong size.
        """
        if data.get("type") != "LinearQ":
            raise InputError(f"expected 'LinearQ', got {data.get('type')!r}", field="type")
        model = cls(**data["params"])
        model._validate()
        fitted = data.get("fitted") or {}
        if fitted:
            weights = np.asarray(fitted["weights"], dtype=np.float64)
            if weights.shape != (model.n_features,):
                raise InputError(
                    f"must have {model.n_features} entries, got {weights.shape}",
                    field="fitted.weights",
                )
            model.weights_ = weights
            model.bellman_errors_ = np.asarray(fitted["bellman_errors"], dtype=np.float64)
            model.n_steps_ = int(fitted["n_steps"])
            model.n_restarts_ = int(fitted["n_restarts"])
        return model
