"""One learning stride and the naive warm-up, shared by the agent and the Gymnasium environment.

:func:`walk_stride` walks one stride with a scaled action from a state and prices the transition;
:func:`warm_up` walks naive strides after a (re)start until the walker is walking again. Both work
with any walker that has ``gait.Walker``'s ``step_stride(knee) -> StrideRecord`` (the record's
``prosthetic_knee_deg`` (101,), ``fell``, ``speed_m_s`` and ``duration_s`` are read).

Pricing (:func:`walk_stride`): a stride that stands gives the transition cost ``g(s, u)`` of the
state the action was chosen in (eq. 13's ``g_k = g(s_k, u_k)``; eq. 9 or eq. 7 through
:class:`learning.representation.StrideRepresentation`); a stride that falls (the walker's ``fell``:
a fall, stall or divergence, after which the walker has restarted itself) or whose curve is not
finite ends the episode with the fixed cost-to-go ``fall_cost`` instead (:func:`stride_fell`, the
one home of that rule: the ceiling's search and the studies' naive strides apply it too).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kneestudy.gait.cycle import CYCLE_POINTS
from kneestudy.gait.metrics import knee_rmse_deg
from kneestudy.gait.prosthesis import PHASES, KneeImpedance
from kneestudy.learning.actions import ActionScaling
from kneestudy.learning.representation import StrideRepresentation
from kneestudy.learning.walking import StrideWalker

__all__ = ["FALL_COST", "StrideOutcome", "WarmUp", "stride_fell", "walk_stride", "warm_up"]

#: Default fixed cost-to-go of a fall, stage-cost units: about 3.5 times the naive controller's
#: discounted cost-to-go on the default subject (stage cost ≈ 2.4 at γ = 0.7, i.e. ≈ 8), so that
#: falling costs more than walking badly for ever.
FALL_COST = 30.0

#: Strides tried per required standing warm-up stride (plus 5) before the walker is given up.
WARMUP_ATTEMPTS_PER_STRIDE = 5

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True, eq=False)
class StrideOutcome:
    """What one learning stride did.

    Attributes:
        action: the scaled action walked, shape ``(m,)``.
        knee: the impedance of every phase (phase -> ``KneeImpedance``, all four).
        curve_deg: the prosthetic knee curve, shape ``(101,)``, deg (a partial stride if it fell).
        fell: the stride ended the episode (fall, stall, divergence or a non-finite curve).
        next_state: the state of this stride's curve, shape ``(n,)`` (all NaN if it fell).
        cost: ``g(s, u)`` of the transition, or ``fall_cost`` if it fell.
        tracking_cost: the state term of ``g`` (``sᵀ S s`` of the state the action was chosen in;
            0 if it fell).
        effort_cost: ``uᵀ R_u u`` (0 if it fell).
        knee_rmse_deg: the stride's tracking RMSE vs the target, deg (NaN if it fell).
        speed_m_s: mean forward speed over the stride, m/s.
        duration_s: stride time, s.
    """

    action: FloatArray
    knee: Mapping[str, KneeImpedance]
    curve_deg: FloatArray
    fell: bool
    next_state: FloatArray
    cost: float
    tracking_cost: float
    effort_cost: float
    knee_rmse_deg: float
    speed_m_s: float
    duration_s: float


@dataclass(frozen=True, slots=True, eq=False)
class WarmUp:
    """The end of a naive warm-up.

    Attributes:
        state: the state of the last warm-up stride, shape ``(n,)``.
        curve_deg: its knee curve, shape ``(101,)``, deg.
        n_strides: strides walked, falls included.
    """

    state: FloatArray
    curve_deg: FloatArray
    n_strides: int


def stride_fell(record: Any) -> bool:
    """Whether a stride ended the episode: the walker's ``fell`` (a fall, stall or divergence)
    or a prosthetic knee curve that is not ``(101,)`` finite degrees (nothing to compute a state
    or an RMSE from).

    Args:
        record: a ``gait.StrideRecord`` (``fell`` and ``prosthetic_knee_deg`` are read).
    """
    curve = np.asarray(record.prosthetic_knee_deg, dtype=np.float64)
    ok = curve.shape == (CYCLE_POINTS,) and bool(np.all(np.isfinite(curve)))
    return bool(record.fell) or not ok


def _curve(record: Any) -> tuple[FloatArray, bool]:
    return np.array(record.prosthetic_knee_deg, dtype=np.float64), stride_fell(record)


def warm_up(
    walker: StrideWalker, representation: StrideRepresentation | None, n_strides: int
) -> WarmUp:
    """Walk naive strides until ``max(1, n_strides)`` in a row stand.

    Args:
        walker: the walker (it restarts itself after a fall).
        representation: gives the state of the last stride (``None``: no state, an empty one).
        n_strides: standing naive strides wanted in a row (>= 0; at least one is walked).

    Returns:
        The final state and the strides walked.

    Raises:
        RuntimeError: if the walker keeps falling under the naive controller (more than
            ``5 n + 5`` strides without ``n`` standing in a row).
    """
    needed = max(1, int(n_strides))
    standing = walked = 0
    curve = np.empty(0)
    while standing < needed:
        if walked >= WARMUP_ATTEMPTS_PER_STRIDE * needed + 5:
            raise RuntimeError(
                f"the walker did not walk {needed} naive strides in a row within {walked} strides; "
                "it cannot walk with the naive controller"
            )
        curve, fell = _curve(walker.step_stride(None))
        walked += 1
        standing = 0 if fell else standing + 1
    state = np.empty(0) if representation is None else representation.state(curve)
    return WarmUp(state, curve, walked)


def walk_stride(
    walker: StrideWalker,
    scaling: ActionScaling,
    representation: StrideRepresentation,
    state: FloatArray,
    action: FloatArray,
    *,
    fall_cost: float,
) -> StrideOutcome:
    """Walk one stride with scaled action ``action`` chosen in ``state``, and price it.

    Args:
        walker: the walker.
        scaling: maps ``action`` to the tuned phases' impedances (other phases run naive).
        representation: the state and the stage cost.
        state: ``s``, shape ``(n,)``, the state the action was chosen in.
        action: ``u``, shape ``(m,)``, inside the scaling's box.
        fall_cost: fixed cost-to-go of a fall.

    Returns:
        The outcome (see :class:`StrideOutcome`).
    """
    tuned = scaling.to_knee(action)
    knee = {phase: tuned.get(phase, scaling.naive[phase]) for phase in PHASES}
    record = walker.step_stride(tuned)
    curve, fell = _curve(record)
    if fell:
        nan = float("nan")
        next_state = np.full(representation.state_dim, np.nan)
        cost, tracking, effort, rmse = float(fall_cost), 0.0, 0.0, nan
    else:
        next_state = representation.state(curve)
        tracking, effort = representation.cost_parts(state, action)
        cost = float(representation.cost(state, action))
        rmse = float(knee_rmse_deg(curve, representation.target_deg))
    return StrideOutcome(
        action=np.array(action, dtype=np.float64),
        knee=knee,
        curve_deg=curve,
        fell=fell,
        next_state=next_state,
        cost=cost,
        tracking_cost=tracking,
        effort_cost=effort,
        knee_rmse_deg=rmse,
        speed_m_s=float(record.speed_m_s),
        duration_s=float(record.duration_s),
    )
