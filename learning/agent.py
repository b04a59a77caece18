"""``HarmonicQAgent``: online Q-learning of prosthetic-knee impedances, one stride at a time.

The paper's method (Sections III-IV) as a scikit-learn-style learner: the constructor stores its
parameters, :meth:`HarmonicQAgent.fit` runs the online loop on a walker (anything with
``gait.Walker``'s ``step_stride(knee) -> StrideRecord`` and ``body.mass_kg``) and returns ``self``,
fitted attributes end in ``_``.

One iteration (:meth:`~HarmonicQAgent.partial_fit`) walks ``batch_size`` strides, each with the
greedy action of the current Q plus Gaussian exploration noise, adds the transitions to the dataset
(keeping the latest ``target_samples``) and moves the weights by ``n_gradient_steps`` momentum steps
on the projected Bellman equation (13) over the whole dataset (:class:`learning.qfunction.LinearQ`).

Transitions and costs. Stride ``t`` is walked with ``u_t``, chosen from ``s_t``, the state of the
previous stride's curve; it produces ``s_{t+1}``. The transition ``(s_t, u_t, g_t, s_{t+1})`` is
priced as in eq. (13), ``g_t = g(s_t, u_t)`` (eq. 9 for ``"fourier"``, eq. 7 for ``"time"``, see
:mod:`learning.representation`). A stride that falls (or stalls, diverges, or yields a non-finite
curve) ends the episode: its transition is terminal with the fixed cost-to-go ``fall_cost``
(Q's target there is ``fall_cost`` itself, nothing is bootstrapped), the walker has restarted from
its steady state, and the agent walks ``warmup_strides`` naive strides that it neither learns from
nor logs before it acts again (the last one gives the new state). The same naive warm-up precedes
the first stride on a walker. The default ``fall_cost = 30`` is about 3.5 times the naive
controller's discounted cost-to-go on the default subject (stage cost ≈ 2.4 at γ = 0.7, i.e. ≈ 8):
falling must cost more than walking badly for ever.

Actions are scaled deviations from the naive impedances (:mod:`learning.actions`); the initial
weights are :func:`learning.qfunction.naive_q_matrix` (``S / (1 - γ)`` on the state block,
``R_u + I`` on the action block), so ``u = 0``, the naive controller, is greedy before learning.

Stabilisers (:data:`Q_OPTIONS`, what keeps the learner stable on the walker): Gauss-Newton
gradient preconditioning, a small ridge pulling toward the initial weights (a prior of fixed
total weight, :data:`PRIOR_STRENGTH`), the bootstrapped
``min Q`` clipped at 0 (costs are non-negative), and a floor of 0.01 (the scale of ``R_u``) on the
eigenvalues of Q's action block before every minimisation, which keeps the policy off the box's
corners while ``H_uu`` is poorly fitted.

Safe exploration (``safety``, on by default, :mod:`learning.safety`): every walked action lies in a
trust box around the naive setting that grows only with fall-free strides, and the greedy action
moves at most ``max_step`` per batch. The greedy action is the exact minimiser of Q over that
window (:meth:`learning.qfunction.LinearQ.greedy` with ``within``); exploration noise is added to
it and clipped to the trust box. :meth:`act` and :meth:`evaluate` use the same window, so the
deployed policy is the one that was learned safely. ``safety=None`` gives the unconstrained
learner (the paper's), whose actions range over the whole physical box.

Bellman-error bookkeeping (Section IV-C): ``BE`` is the mean squared TD residual.

* ``delta_be_pct_``, the headline (:mod:`learning.bellman`): the learned Q against the fitted
  no-control baseline ``Q_nc = g(s, u) + c`` on held-out transitions,
  ``100 (BE(Q_nc; H) - BE(Q; H)) / BE(Q_nc; H)``. At every iteration after the first, the batch
  just walked is held out: the weights that walked it (fitted on the dataset before it) and the
  baseline (its constant fitted on that same dataset) are scored on it before it is learned from
  (progressive validation). ``delta_be_pct_`` pools the last :data:`HELDOUT_ITERATIONS` scored
  batches (their BEs weighted by their transitions): the weights of the last few updates, each
  on transitions it has not seen. About 0 means "no better than knowing nothing about control",
  and it can be negative (a Q that predicts worse than no control knowledge).
* ``delta_be_paper_pct_ = 100 (BE_i - BE_f) / BE_i``, eq. (18) as the paper prints it:
  ``be_initial_`` is the initial weights on the first batch, ``be_final_`` the final weights on
  the final dataset. The initial weights (:func:`learning.qfunction.naive_q_matrix`) are
  ``Q0(s, u) = sᵀ (S / (1 - γ)) s + uᵀ (R_u + I) u``: they charge ``|u|²``, 100 times the real
  action cost ``R_u = 0.01 I``, so ``BE_i`` is mostly their own error, and a Q with no control
  knowledge at all scores above 95 % on this formula. It is kept to compare with the paper's
  Table II, not to judge learning.
* ``iterations_to_convergence_``: the first iteration ``i`` after which the Bellman error stays
  within :data:`CONVERGENCE_BAND` (5 %) of its final value, ``|BE_j - BE_f| <= 0.05 BE_f`` for
  every ``j >= i`` (the same on the normalised curve ``BE_j / BE_i`` of the paper's Fig. 4). A band
  relative to ``BE_i`` instead would say "1" for almost every run, because the first update
  removes most of the naive weights' error (ΔBE% is typically > 90 % after one iteration).

Randomness: the exploration noise is the agent's only random draw, from
``numpy.random.default_rng(child)`` with ``child`` the first child of
``SeedSequence(random_state)`` (its ``spawn_key`` extended by 0, as ``spawn`` would, but without
mutating a ``SeedSequence`` passed in); the walker carries its own
seed. :meth:`~HarmonicQAgent.evaluate` draws nothing, so two evaluations on walkers with the same
seed see the same gait noise up to the controllers' effect on it (common random numbers).
:meth:`~HarmonicQAgent.load` restores the saved stream, so agents loaded from one file explore
alike unless ``load(..., random_state=...)`` reseeds them (same derivation as above).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kneestudy.gait.prosthesis import KneeImpedance
from kneestudy.infra.errors import InputError
from kneestudy.learning.actions import ActionScaling, check_phases
from kneestudy.learning.bellman import Transitions, bellman_error, delta_be_pct, no_control_q
from kneestudy.learning.moments import BellmanMoments
from kneestudy.learning.parameters import set_checked_params
from kneestudy.learning.persistence import DATA_KEYS, load_agent, save_agent
from kneestudy.learning.qfunction import LinearQ, naive_q_matrix
from kneestudy.learning.representation import REPRESENTATIONS, StrideRepresentation
from kneestudy.learning.safety import SafetyRule, SafetyState
from kneestudy.learning.strides import FALL_COST, walk_stride, warm_up
from kneestudy.learning.threads import single_blas_thread
from kneestudy.learning.tuners.base import STRIDE_LOG_KEYS, TunerDiagnostics
from kneestudy.learning.walking import StrideWalker

__all__ = [
    "CONVERGENCE_BAND",
    "DEFAULT_SAFETY",
    "FALL_COST",
    "HELDOUT_ITERATIONS",
    "PRIOR_STRENGTH",
    "Q_OPTIONS",
    "STRIDE_LOG_KEYS",
    "HarmonicQAgent",
    "iterations_to_convergence",
]

#: ``LinearQ`` options the agent uses (see :class:`learning.qfunction.LinearQ`); the ridge is set
#: before every update from :data:`PRIOR_STRENGTH`.
Q_OPTIONS: Mapping[str, Any] = {
    "preconditioner": "gauss-newton",
    "damping": 1e-3,
    "clip_target": True,
    "curvature_floor": 0.01,
    "decay_steps": 10.0,
    "restart": True,
}
#: Total weight of the pull toward the initial weights: LinearQ's ``ridge`` (a per-transition
#: weight) is ``PRIOR_STRENGTH / K`` on a dataset of ``K`` transitions, i.e. a Gaussian prior
#: centred on the naive Q whose weight stays fixed while the data grow (ridge 1e-3 on the first
#: batch of 100, 1.25e-5 on 8000 transitions). A fixed ridge either left the first,
#: under-determined update (100 transitions, 153 Fourier features) free to send the policy to the
#: box's corners (1e-4 on the walker) or kept the policy well short of a known optimum (1e-3, on
#: the fake walker of the tests: 1.6° vs 1.0° RMSE after 1500 strides).
PRIOR_STRENGTH = 0.1
#: Relative half-width of the band around the final BE that defines convergence.
CONVERGENCE_BAND = 0.05
#: The last scored batches the headline ``delta_be_pct_`` pools (500 held-out transitions at the
#: default batch size): one batch of 100 gave scores that swung by tens of percent between
#: neighbouring iterations on the walker.
HELDOUT_ITERATIONS = 5
#: Safe exploration is on by default (see :mod:`learning.safety`).
DEFAULT_SAFETY = SafetyRule()
#: Keys of each entry of ``iteration_log_``.
ITERATION_LOG_KEYS: tuple[str, ...] = (
    "iteration",
    "strides_seen",
    "bellman_error",
    "delta_be_pct",
    "bellman_error_heldout",
    "bellman_error_no_control_heldout",
    "delta_be_paper_pct",
    "mean_rmse_deg",
    "falls",
    "trust_radius",
)

FloatArray = NDArray[np.float64]


def iterations_to_convergence(bellman_errors: ArrayLike, *, band: float = CONVERGENCE_BAND) -> int:
    """The first iteration after which the Bellman error stays within ``band`` of its final value.

    Args:
        bellman_errors: ``BE`` after iterations ``1, 2, ..., I``, shape ``(I,)``.
        band: relative half-width of the band around the final value (0.05: 5 %).

    Returns:
        The smallest ``i`` in ``1..I`` with ``|BE_j - BE_I| <= band · BE_I`` for all ``j >= i``
        (``I`` if only the last is); 0 for no iterations.
    """
    errors = np.asarray(bellman_errors, dtype=np.float64)
    if errors.size == 0:
        return 0
    outside = np.flatnonzero(np.abs(errors - errors[-1]) > band * abs(errors[-1]))
    return int(outside[-1] + 2) if outside.size else 1


def _percent_drop(before: float, after: float) -> float:
    return float(100.0 * (before - after) / before) if before > 0 else float("nan")


class HarmonicQAgent:
    """Linear Q-learning of the knee's impedance adjustments on Fourier or extrema states.

    Args:
        representation: ``"fourier"`` (harmonic state, eq. 9 cost) or ``"time"`` (extrema state,
            eq. 7 cost); see :mod:`learning.representation`.
        n_harmonics: ``N`` of the Fourier state (length ``2N + 1``).
        gamma: discount factor γ.
        learning_rate: η of the gradient steps.
        momentum: μ (heavy-ball; see :class:`learning.qfunction.LinearQ`).
        batch_size: strides per iteration (``K_b``).
        target_samples: most recent transitions kept in the dataset (``N_s``).
        exploration_sd: SD of the Gaussian exploration noise added to the greedy action during
            :meth:`fit`, scaled units (0.2: a 15 % change of K or C, 2° of set-point).
        phases: the tuned phases, any non-empty subset of ``gait.PHASES`` (3 parameters each).
        r_u: ``R_u`` (scalar times ``I``, or an ``(m, m)`` matrix), per scaled unit squared.
        action_bounds: ``(low, high)``, each of length ``m = 3 len(phases)``, scaled units, inside
            the physical box of ``gait.scaled_bounds``; default that box.
        target_deg: target knee curve, shape ``(101,)``, deg; default Winter's normative curve.
        n_gradient_steps: gradient steps per iteration.
        warmup_strides: naive strides after every (re)start, not learned from (at least one is
            walked to obtain a state).
        fall_cost: fixed cost-to-go of a fall (stage-cost units, >= 0).
        random_state: seed of the exploration noise: an int, a ``numpy.random.SeedSequence`` or
            None (fresh entropy).
        safety: the :class:`learning.safety.SafetyRule` of safe exploration (default
            :data:`DEFAULT_SAFETY`), or None for none.
        warm_start: a :meth:`load`-ed agent continues from its saved weights, dataset and logs
            when it is fitted; without it, fitting a loaded agent starts again from the naive
            weights. (Successive :meth:`fit` calls on one agent always continue.)

    Attributes:
        q_: the :class:`learning.qfunction.LinearQ` being learned.
        scaling_: the :class:`learning.actions.ActionScaling` of the last walker's mass.
        representation_: the :class:`learning.representation.StrideRepresentation`.
        stride_log_: one dict per learning stride, keys :data:`STRIDE_LOG_KEYS`:
            ``stride`` (0-based learning-stride index), ``knee_rmse_deg`` (the stride's tracking
            RMSE, deg, :func:`gait.metrics.knee_rmse_deg`; NaN for a fall), ``cost`` (``g(s, u)``
            of the transition, or ``fall_cost``), ``fell``, ``speed_m_s``, ``duration_s``,
            ``exploring`` (exploration noise was added), ``state`` (the state of this stride's
            curve, shape ``(n,)``, from which the next action is chosen; NaN for a fall),
            ``action`` (the scaled action walked, shape ``(m,)``), ``knee`` (phase ->
            ``KneeImpedance``, all four phases) and ``curve_deg`` (shape ``(101,)``, deg).
        iteration_log_: one dict per iteration, keys ``ITERATION_LOG_KEYS``: ``iteration``
            (1-based), ``strides_seen``, ``bellman_error`` (the updated weights on the current
            dataset), ``delta_be_pct`` (held out, against no control; NaN at iteration 1),
            ``bellman_error_heldout`` and ``bellman_error_no_control_heldout`` (its two BEs),
            ``delta_be_paper_pct`` (eq. 18 against ``be_initial_``), ``mean_rmse_deg`` (the
            batch's mean tracking RMSE over strides that did not fall), ``falls`` (in the batch)
            and ``trust_radius`` (``ρ`` the batch was walked with; inf without safety).
        delta_be_pct_, be_heldout_, be_no_control_heldout_: the held-out metric and its two BEs,
            pooled over the last :data:`HELDOUT_ITERATIONS` scored batches (NaN until the second
            iteration); see the module docstring.
        delta_be_paper_pct_, be_initial_, be_final_: eq. (18) and its two BEs.
        safety_state_: the :class:`learning.safety.SafetyState` (evidence and greedy anchor).
        iterations_to_convergence_: see :func:`iterations_to_convergence`.
        n_iterations_: iterations run.
        n_strides_seen_: learning strides walked (warm-ups excluded).
        n_warmup_strides_: naive warm-up strides walked during fitting.
        n_falls_: learning strides that fell.
    """

    def __init__(
        self,
        representation: str = "fourier",
        *,
        n_harmonics: int = 6,
        gamma: float = 0.7,
        learning_rate: float = 0.7,
        momentum: float = 0.9,
        batch_size: int = 100,
        target_samples: int = 8000,
        exploration_sd: float = 0.2,
        phases: Sequence[str] = ("swe",),
        r_u: float | ArrayLike = 0.01,
        action_bounds: tuple[ArrayLike, ArrayLike] | None = None,
        target_deg: ArrayLike | None = None,
        n_gradient_steps: int = 50,
        warmup_strides: int = 6,
        fall_cost: float = FALL_COST,
        random_state: int | np.random.SeedSequence | None = None,
        safety: SafetyRule | None = DEFAULT_SAFETY,
        warm_start: bool = False,
    ) -> None:
        self.representation = representation
        self.n_harmonics = n_harmonics
        self.gamma = gamma
        self.learning_rate = learning_rate
        self.momentum = momentum
        self.batch_size = batch_size
        self.target_samples = target_samples
        self.exploration_sd = exploration_sd
        self.phases = phases
        self.r_u = r_u
        self.action_bounds = action_bounds
        self.target_deg = target_deg
        self.n_gradient_steps = n_gradient_steps
        self.warmup_strides = warmup_strides
        self.fall_cost = fall_cost
        self.random_state = random_state
        self.safety = safety
        self.warm_start = warm_start

    # ---------------------------------------------------------------------------------------------
    # Parameters
    # ---------------------------------------------------------------------------------------------

    _PARAM_NAMES: tuple[str, ...] = (
        "representation",
        "n_harmonics",
        "gamma",
        "learning_rate",
        "momentum",
        "batch_size",
        "target_samples",
        "exploration_sd",
        "phases",
        "r_u",
        "action_bounds",
        "target_deg",
        "n_gradient_steps",
        "warmup_strides",
        "fall_cost",
        "random_state",
        "safety",
        "warm_start",
    )

    def get_params(self) -> dict[str, Any]:
        """The constructor's parameters, as given."""
        return {name: getattr(self, name) for name in self._PARAM_NAMES}

    def set_params(self, **params: Any) -> HarmonicQAgent:
        """Set constructor parameters by name (e.g. ``warm_start=True``); returns ``self``.

        Raises:
            InputError: an unknown name (nothing set), or a value the agent refuses (checked as
                ``fit`` checks it; the old values are kept).
        """
        set_checked_params(self, params, self._validate)
        return self

    def _validate(self) -> tuple[StrideRepresentation, FloatArray, FloatArray]:
        """Check the parameters; return the representation and the action box."""
        if self.representation not in REPRESENTATIONS:
            raise InputError(
                f"must be one of {list(REPRESENTATIONS)}, got {self.representation!r}",
                field="representation",
            )
        phases = check_phases(self.phases)
        m = 3 * len(phases)
        for name in ("batch_size", "target_samples", "n_gradient_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise InputError(f"must be a positive integer, got {value!r}", field=name)
        if self.target_samples < self.batch_size:
            raise InputError(
                f"must be >= batch_size = {self.batch_size}, got {self.target_samples}",
                field="target_samples",
            )
        warmup = self.warmup_strides
        if isinstance(warmup, bool) or not isinstance(warmup, int | np.integer) or warmup < 0:
            raise InputError(f"must be an integer >= 0, got {warmup!r}", field="warmup_strides")
        for name in ("gamma", "learning_rate", "momentum", "exploration_sd", "fall_cost"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise InputError(f"must be a number, got {value!r}", field=name)
        if not 0.0 <= self.gamma < 1.0:
            raise InputError(f"must lie in [0, 1), got {self.gamma!r}", field="gamma")
        if not self.learning_rate > 0.0:
            raise InputError(f"must be > 0, got {self.learning_rate!r}", field="learning_rate")
        if not 0.0 <= self.momentum < 1.0:
            raise InputError(f"must lie in [0, 1), got {self.momentum!r}", field="momentum")
        if not (np.isfinite(self.exploration_sd) and self.exploration_sd >= 0.0):
            raise InputError(
                f"must be a finite number >= 0, got {self.exploration_sd!r}", field="exploration_sd"
            )
        if not (np.isfinite(self.fall_cost) and self.fall_cost >= 0.0):
            raise InputError(
                f"must be a finite number >= 0, got {self.fall_cost!r}", field="fall_cost"
            )
        if self.safety is not None and not isinstance(self.safety, SafetyRule):
            raise InputError(
                f"must be a kneestudy.learning.safety.SafetyRule or None, got {self.safety!r}",
                field="safety",
            )
        representation = StrideRepresentation(
            self.representation,
            action_dim=m,
            n_harmonics=self.n_harmonics,
            r_u=self.r_u,
            target_deg=self.target_deg,
        )
        box = ActionScaling(phases, 75.0)  # the scaled box does not depend on the mass
        if self.action_bounds is None:
            return representation, box.low, box.high
        low, high = box.sub_box(self.action_bounds, field="action_bounds")
        return representation, low, high

    def _new_q(self, representation: StrideRepresentation, low, high) -> LinearQ:
        initial = naive_q_matrix(
            representation.state_cost_matrix, representation.r_u_matrix, gamma=self.gamma
        )
        return LinearQ(
            representation.state_dim,
            representation.action_dim,
            gamma=self.gamma,
            action_low=low,
            action_high=high,
            initial_q_matrix=initial,
            ridge=PRIOR_STRENGTH / self.batch_size,
            **Q_OPTIONS,
        )

    def _model(self) -> LinearQ:
        """The fitted Q, or (before fitting) the initial one."""
        if hasattr(self, "q_"):
            return self.q_
        return self._new_q(*self._validate())

    # ---------------------------------------------------------------------------------------------
    # Policy
    # ---------------------------------------------------------------------------------------------

    def act(self, state: ArrayLike) -> FloatArray:
        """The greedy scaled action ``argmin_{u ∈ W} Q(s, u)`` (no exploration).

        ``W`` is the safety window (:meth:`greedy_window`), the whole action box without safety.

        Args:
            state: ``s``, shape ``(n,)`` or ``(K, n)``.

        Returns:
            ``u``, shape ``(m,)`` or ``(K, m)``; all zeros (naive) before fitting.
        """
        return self._model().greedy(state, within=self.greedy_window())

    def _safety_state(self) -> SafetyState:
        state = getattr(self, "safety_state_", None)
        if state is None:
            state = SafetyState.start(3 * len(check_phases(self.phases)))
        return state

    def _box(self) -> tuple[FloatArray, FloatArray]:
        if not hasattr(self, "_low"):
            _, self._low, self._high = self._validate()
        return self._low, self._high

    def trust_box(self) -> tuple[FloatArray, FloatArray]:
        """``(low, high)`` of the actions the agent may walk now (trust box within the box)."""
        return self._safety_state().box(self.safety, *self._box())

    def reset_trust(self, credit_strides: float = 0.0) -> HarmonicQAgent:
        """Start the safety rule's evidence over, for a new user; returns ``self``.

        Args:
            credit_strides: evidence, in fall-free strides, the new user starts with (>= 0;
                at most what the agent has earned, so a credit never widens a box). With the
                default rule (ρ = 0.25 + 0.05 per 100 strides) a credit of 300 strides starts
                the box at ρ = 0.40, a radius at which fixed four-phase settings fell 0 times
                in 180 strides (``benchmarks/trust_radius_falls.py``).

        The weights, the dataset and the greedy anchor are kept: the next batch explores the
        trust box of the credited evidence around naive, the policy clipped into it.
        Trust is earned per person. An agent pretrained on a pool of other bodies has earned a
        wide box on them. Walked on 12 new subjects (``pretrained_vs_scratch``: pool of 8 ×
        500 strides, batches of 50, trust radius 1.15 after the pool), that box fell 7 times
        in 3600 strides, against 0 from scratch; started over, it fell 0 times.
        """
        if not math.isfinite(credit_strides) or credit_strides < 0:
            raise InputError(
                f"must be a finite number of strides >= 0, got {credit_strides!r}",
                field="credit_strides",
            )
        if hasattr(self, "safety_state_"):
            earned = self.safety_state_.evidence_strides
            self.safety_state_ = SafetyState(
                float(min(credit_strides, earned)), self.safety_state_.anchor
            )
        return self

    def greedy_window(self) -> tuple[FloatArray, FloatArray]:
        """``(low, high)`` of the greedy action now: the trust box within the step limit."""
        return self._safety_state().greedy_window(self.safety, *self._box())

    def knee_for(self, action: ArrayLike) -> dict[str, KneeImpedance]:
        """The tuned phases' impedances for a scaled action (for the last walker's body mass).

        Args:
            action: ``u``, shape ``(m,)``, inside ``gait.scaled_bounds``.

        Returns:
            Phase -> ``KneeImpedance`` for the tuned phases.

        Raises:
            RuntimeError: before :meth:`fit` or :meth:`evaluate` has seen a walker (the naive
                impedances depend on the body mass).
            InputError: for an action of the wrong shape or outside the bounds.
        """
        if not hasattr(self, "scaling_"):
            raise RuntimeError(
                "knee_for needs the user's body mass: call fit or evaluate with a walker first"
            )
        return self.scaling_.to_knee(action)

    # ---------------------------------------------------------------------------------------------
    # Walking
    # ---------------------------------------------------------------------------------------------

    def _prepare(self, walker: StrideWalker) -> None:
        """Set the representation and the action scaling for ``walker``'s user."""
        representation, low, high = self._validate()
        self.representation_ = representation
        self.scaling_ = ActionScaling(check_phases(self.phases), float(walker.body.mass_kg))
        self._low, self._high = low, high

    def _warm_up(self, walker: StrideWalker) -> FloatArray:
        """Walk the naive warm-up; return the state to act from."""
        result = warm_up(walker, self.representation_, int(self.warmup_strides))
        self._last_warmup_count = result.n_strides
        return result.state

    def _stride(
        self,
        walker: StrideWalker,
        state: FloatArray,
        model: LinearQ,
        rng: np.random.Generator | None,
        window: tuple[FloatArray, FloatArray],
        box: tuple[FloatArray, FloatArray],
    ) -> tuple[dict[str, Any], tuple[FloatArray, FloatArray, float, FloatArray, bool], FloatArray]:
        """Walk one stride from ``state``: the greedy action within ``window``, plus exploration
        noise clipped to ``box``; return its log entry, its transition and the greedy action."""
        greedy = model.greedy(state, within=window)
        action = greedy
        exploring = rng is not None and self.exploration_sd > 0.0
        if exploring:
            noise = rng.normal(0.0, self.exploration_sd, action.shape)
            action = np.clip(action + noise, box[0], box[1])
        outcome = walk_stride(
            walker,
            self.scaling_,
            self.representation_,
            state,
            action,
            fall_cost=float(self.fall_cost),
        )
        entry = {
            "knee_rmse_deg": outcome.knee_rmse_deg,
            "cost": outcome.cost,
            "fell": outcome.fell,
            "speed_m_s": outcome.speed_m_s,
            "duration_s": outcome.duration_s,
            "exploring": bool(exploring),
            "state": outcome.next_state,
            "action": outcome.action,
            "knee": outcome.knee,
            "curve_deg": outcome.curve_deg,
        }
        # A terminal transition's next state is never bootstrapped; LinearQ needs finite values.
        stored_next = np.zeros_like(outcome.next_state) if outcome.fell else outcome.next_state
        return entry, (state, outcome.action, outcome.cost, stored_next, outcome.fell), greedy

    def _resume_state(self, walker: StrideWalker, *, count: bool) -> FloatArray:
        """The state to act from on ``walker``: the last one if still current, else warm up."""
        same = (
            getattr(self, "_walker", None) is walker
            and getattr(self, "_walker_strides", None) == getattr(walker, "n_strides", None)
            and getattr(self, "_state", None) is not None
        )
        if same:
            return self._state
        state = self._warm_up(walker)
        if count:
            self.n_warmup_strides_ += self._last_warmup_count
        return state

    # ---------------------------------------------------------------------------------------------
    # Learning
    # ---------------------------------------------------------------------------------------------

    def _reset(self) -> None:
        representation, low, high = self._validate()
        self.q_ = self._new_q(representation, low, high)
        self._rng = np.random.default_rng(self._exploration_seed())
        self._data = {
            "states": np.empty((0, representation.state_dim)),
            "actions": np.empty((0, representation.action_dim)),
            "costs": np.empty(0),
            "next_states": np.empty((0, representation.state_dim)),
            "terminal": np.empty(0, dtype=bool),
        }
        self._moments = BellmanMoments(representation.state_dim, representation.action_dim)
        self.stride_log_ = []
        self.iteration_log_ = []
        self.be_initial_ = float("nan")
        self.be_final_ = float("nan")
        self.delta_be_paper_pct_ = float("nan")
        self.delta_be_pct_ = float("nan")
        self.be_heldout_ = float("nan")
        self.be_no_control_heldout_ = float("nan")
        self.safety_state_ = SafetyState.start(representation.action_dim)
        self.iterations_to_convergence_ = 0
        self.n_iterations_ = 0
        self.n_strides_seen_ = 0
        self.n_warmup_strides_ = 0
        self.n_falls_ = 0
        self._walker = None
        self._state = None
        self._resumable = True

    def _exploration_seed(self) -> np.random.SeedSequence:
        """The first child of ``SeedSequence(random_state)``, without spawning (no side effect)."""
        seed = self.random_state
        parent = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        return np.random.SeedSequence(parent.entropy, spawn_key=(*parent.spawn_key, 0))

    def _begin(self, walker: StrideWalker) -> None:
        if not getattr(self, "_resumable", False):
            self._reset()
        self._prepare(walker)
        low, high = np.asarray(self.q_.action_low), np.asarray(self.q_.action_high)
        if not (np.array_equal(low, self._low) and np.array_equal(high, self._high)):
            raise InputError(
                "changed since the agent started learning; refit with warm_start=False",
                field="action_bounds",
            )

    def _iteration(self, walker: StrideWalker, n_strides: int) -> None:
        """Walk ``n_strides`` exploring strides, score them held out, then update the weights."""
        state = self._resume_state(walker, count=True)
        safety = self.safety_state_
        box = safety.box(self.safety, self._low, self._high)
        window = safety.greedy_window(self.safety, self._low, self._high)
        transitions, greedy_actions = [], []
        falls = 0
        rmse = []
        for _ in range(n_strides):
            entry, transition, greedy = self._stride(walker, state, self.q_, self._rng, window, box)
            entry = {"stride": self.n_strides_seen_, **entry}
            self.stride_log_.append(entry)
            self.n_strides_seen_ += 1
            transitions.append(transition)
            greedy_actions.append(greedy)
            if entry["fell"]:
                falls += 1
                state = self._warm_up(walker)
                self.n_warmup_strides_ += self._last_warmup_count
            else:
                state = entry["state"]
                rmse.append(entry["knee_rmse_deg"])
        self.n_falls_ += falls
        self._walker, self._state = walker, state
        self._walker_strides = getattr(walker, "n_strides", None)
        self.safety_state_ = safety.after_batch(
            self.safety, greedy_actions, n_strides - falls, falls
        )

        batch = {
            key: np.array([t[i] for t in transitions], dtype=bool if key == "terminal" else None)
            for i, key in enumerate(DATA_KEYS)
        }
        heldout = Transitions.from_arrays(batch)
        be_heldout = be_no_control = score = float("nan")
        if self._data["costs"].shape[0] > 0:  # score the batch before learning from it
            baseline = no_control_q(
                self.q_,
                self.representation_.state_cost_matrix,
                self.representation_.r_u_matrix,
                Transitions.from_arrays(self._data),
            )
            be_heldout = bellman_error(self.q_, heldout)
            be_no_control = bellman_error(baseline, heldout)
            score = delta_be_pct(self.q_, baseline, heldout)
        data = {
            key: np.concatenate([self._data[key], batch[key]])[-self.target_samples :]
            for key in DATA_KEYS
        }
        self._update_moments(batch)
        self._data = data
        if self.n_iterations_ == 0:
            initial = self._new_q(self.representation_, self._low, self._high)
            self.be_initial_ = bellman_error(initial, heldout)
        self.q_.ridge = PRIOR_STRENGTH / data["costs"].shape[0]
        self.q_.fit(
            data["states"],
            data["actions"],
            data["costs"],
            data["next_states"],
            terminal=data["terminal"],
            n_iter=int(self.n_gradient_steps),
            learning_rate=float(self.learning_rate),
            momentum=float(self.momentum),
            warm_start=True,
            moments=self._moments,
        )
        self.n_iterations_ += 1
        be = float(self.q_.bellman_errors_[-1])
        self.iteration_log_.append(
            {
                "iteration": self.n_iterations_,
                "strides_seen": self.n_strides_seen_,
                "bellman_error": be,
                "delta_be_pct": score,
                "bellman_error_heldout": be_heldout,
                "bellman_error_no_control_heldout": be_no_control,
                "delta_be_paper_pct": _percent_drop(self.be_initial_, be),
                "mean_rmse_deg": float(np.mean(rmse)) if rmse else float("nan"),
                "falls": falls,
                "trust_radius": self.safety.radius(safety.evidence_strides)
                if self.safety is not None
                else float("inf"),
            }
        )
        self._summarise()

    def _update_moments(self, batch: dict[str, np.ndarray]) -> None:
        """Keep :attr:`_moments` the sums of the dataset the next fit sees: add the batch, remove
        the oldest transitions that leave the window of ``target_samples``."""
        moments = self._moments
        moments.add(*(batch[key] for key in DATA_KEYS[:4]), terminal=batch["terminal"])
        leaving = moments.n_transitions - int(self.target_samples)
        if leaving > 0:
            old = [self._data[key][:leaving] for key in DATA_KEYS]
            moments.remove(*old[:4], terminal=old[4])

    def _summarise(self) -> None:
        last = self.iteration_log_[-1]
        self.be_final_ = last["bellman_error"]
        self.delta_be_paper_pct_ = last["delta_be_paper_pct"]
        self.be_heldout_, self.be_no_control_heldout_ = self._pooled_heldout()
        self.delta_be_pct_ = _percent_drop(self.be_no_control_heldout_, self.be_heldout_)
        self.iterations_to_convergence_ = iterations_to_convergence(
            [row["bellman_error"] for row in self.iteration_log_]
        )

    def _pooled_heldout(self) -> tuple[float, float]:
        """The held-out BEs of the learned Q and of no control over the last
        :data:`HELDOUT_ITERATIONS` scored batches, each weighted by its transitions."""
        rows, previous = [], 0
        for row in self.iteration_log_:
            rows.append((row, row["strides_seen"] - previous))
            previous = row["strides_seen"]
        scored = [(r, n) for r, n in rows if np.isfinite(r["bellman_error_heldout"])]
        scored = scored[-HELDOUT_ITERATIONS:]
        if not scored:
            return float("nan"), float("nan")
        weights = np.array([n for _, n in scored], dtype=np.float64)
        learned = np.array([r["bellman_error_heldout"] for r, _ in scored])
        baseline = np.array([r["bellman_error_no_control_heldout"] for r, _ in scored])
        return float(weights @ learned / weights.sum()), float(weights @ baseline / weights.sum())

    def fit(self, walker: StrideWalker, n_strides: int) -> HarmonicQAgent:
        """Learn online for ``n_strides`` learning strides on ``walker``.

        Runs ``ceil(n_strides / batch_size)`` iterations (the last one shorter if ``batch_size``
        does not divide ``n_strides``). A second call continues: same weights, dataset, logs and
        exploration stream, and, on the same walker, the same walking state.

        Args:
            walker: a ``gait.Walker`` (or any object with its ``step_stride`` and ``body.mass_kg``).
            n_strides: learning strides to walk (>= 1); warm-up strides come on top.

        Returns:
            ``self``.

        Raises:
            InputError: for bad parameters or ``n_strides``.
            RuntimeError: if the walker cannot walk with the naive controller.
            FloatingPointError: if the weights diverge.
        """
        if isinstance(n_strides, bool) or not isinstance(n_strides, int | np.integer):
            raise InputError(f"must be a positive integer, got {n_strides!r}", field="n_strides")
        if n_strides < 1:
            raise InputError(f"must be >= 1, got {n_strides}", field="n_strides")
        self._begin(walker)
        remaining = int(n_strides)
        with single_blas_thread():
            while remaining > 0:
                size = min(int(self.batch_size), remaining)
                self._iteration(walker, size)
                remaining -= size
        return self

    def partial_fit(self, walker: StrideWalker) -> HarmonicQAgent:
        """One iteration: ``batch_size`` exploring strides, then one weight update.

        Returns:
            ``self``.
        """
        self._begin(walker)
        with single_blas_thread():
            self._iteration(walker, int(self.batch_size))
        return self

    def evaluate(self, walker: StrideWalker, n_strides: int) -> list[dict[str, Any]]:
        """Walk ``n_strides`` greedy strides: no exploration, no learning.

        Starts with the naive warm-up (also after a fall); before fitting it walks the naive
        controller (the initial Q's greedy action is 0). Actions are :meth:`act`'s: the greedy
        action within the current safety window. Draws no random numbers, so evaluations
        on walkers with equal seeds compare controllers under common random numbers.

        Args:
            walker: as for :meth:`fit`.
            n_strides: strides to walk and report (>= 1).

        Returns:
            One dict per stride with the keys of ``stride_log_`` (``stride`` counts from 0 and
            ``exploring`` is False).
        """
        if isinstance(n_strides, bool) or not isinstance(n_strides, int | np.integer):
            raise InputError(f"must be a positive integer, got {n_strides!r}", field="n_strides")
        if n_strides < 1:
            raise InputError(f"must be >= 1, got {n_strides}", field="n_strides")
        self._prepare(walker)
        model = self._model()
        if getattr(self, "_walker", None) is walker:
            self._walker = None  # the learning state on this walker goes stale
        state = self._warm_up(walker)
        window = self.greedy_window()
        log = []
        with single_blas_thread():
            for index in range(int(n_strides)):
                entry, _, _ = self._stride(walker, state, model, None, window, window)
                log.append({"stride": index, **entry})
                state = self._warm_up(walker) if entry["fell"] else entry["state"]
        return log

    def diagnostics(self) -> TunerDiagnostics:
        """Progress in the tuners' shape (:class:`learning.tuners.TunerDiagnostics`).

        ``converged``: the Bellman error has stayed within the convergence band for at least one
        iteration before the last (:func:`iterations_to_convergence` below the iterations run);
        ``details`` holds the held-out and the paper's ΔBE% and the trust radius.
        """
        iterations = int(getattr(self, "n_iterations_", 0))
        to_convergence = int(getattr(self, "iterations_to_convergence_", 0))
        last = self.iteration_log_[-1] if getattr(self, "iteration_log_", None) else {}
        return TunerDiagnostics(
            tuner="harmonic_q",
            iterations=iterations,
            strides=int(getattr(self, "n_strides_seen_", 0)),
            falls=int(getattr(self, "n_falls_", 0)),
            settings_tried=int(getattr(self, "n_strides_seen_", 0)),
            converged=iterations > 1 and to_convergence < iterations,
            best_score_deg=float(last.get("mean_rmse_deg", float("nan"))),
            details={
                "representation": self.representation,
                "delta_be_pct": float(getattr(self, "delta_be_pct_", float("nan"))),
                "delta_be_paper_pct": float(getattr(self, "delta_be_paper_pct_", float("nan"))),
                "iterations_to_convergence": to_convergence,
                "trust_radius": float(last.get("trust_radius", float("inf"))),
            },
        )

    # ---------------------------------------------------------------------------------------------
    # Persistence (learning.persistence)
    # ---------------------------------------------------------------------------------------------

    def save(self, path: str | Path) -> Path:
        """Write the agent to ``path`` (``.npz`` appended if missing); see
        :func:`learning.persistence.save_agent`.

        Returns:
            The path written.
        """
        return save_agent(self, path)

    @classmethod
    def load(
        cls,
        path: str | Path,
        *,
        warm_start: bool | None = None,
        random_state: int | np.random.SeedSequence | None = None,
    ) -> HarmonicQAgent:
        """Read an agent written by :meth:`save`; see :func:`learning.persistence.load_agent`.

        Args:
            path: the ``.npz`` file.
            warm_start: override the saved ``warm_start`` parameter.
            random_state: reseed the exploration noise (None keeps the saved stream).
        """
        return load_agent(cls, path, warm_start=warm_start, random_state=random_state)
