"""``KneeStrideEnv``: knee-impedance tuning as a Gymnasium environment, one stride per step.

Registered as ``kneestudy/KneeStride-v0`` (see :data:`ENV_ID`) when :mod:`learning` is imported
with gymnasium installed (the ``rl`` extra). The agent of :mod:`learning.agent` and this environment
share the action scaling (:mod:`learning.actions`), the state and cost
(:mod:`learning.representation`) and the stride and warm-up logic (:mod:`learning.strides`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, SupportsFloat

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike, NDArray

from cohort.errors import InputError
from gait.metrics import knee_rmse_deg
from learning.actions import ActionScaling, check_phases
from learning.representation import CURVE_POINTS, StrideRepresentation
from learning.strides import FALL_COST, walk_stride, warm_up

__all__ = ["DEFAULT_MAX_EPISODE_STEPS", "ENV_ID", "OBSERVATIONS", "KneeStrideEnv"]

#: The registered id.
ENV_ID = "kneestudy/KneeStride-v0"
#: Episode length (strides) of the registered environment, before truncation.
DEFAULT_MAX_EPISODE_STEPS = 200
#: What an observation may be.
OBSERVATIONS: tuple[str, ...] = ("features", "curve")

WalkerFactory = Callable[[Any, int, int], Any]


def _default_walker(subject: Any, seed: int, day: int) -> Any:
    from gait import Walker

    return Walker(subject, seed=seed, day=day)


class KneeStrideEnv(gymnasium.Env[NDArray[np.float64], NDArray[np.float32]]):
    r"""
    ## Description
    A transfemoral amputee walks in MuJoCo (:class:`gait.Walker`) with a 4-phase impedance
    controller in the prosthetic knee. Before every stride the agent adjusts the impedance
    (stiffness, set-point, damping) of the tuned phases — by default swing extension (SWE), as in
    the Harmonic-RL paper — so that the prosthetic knee follows a target curve (Winter's normative
    knee by default). One step is one stride, heel strike to heel strike of the prosthetic foot.

    ## Action Space
    `Box(low, high, (3 k,), float32)` for `k` tuned phases: per phase, in the order of `phases`,
    the scaled deviation from the subject's naive (body-mass normalised) impedance
    (:mod:`learning.actions`):

    | Num | Action                              | Min (SWE) | Max (SWE) | Unit                 |
    |-----|-------------------------------------|-----------|-----------|----------------------|
    | 0   | log2 of stiffness / naive stiffness | -1        | 1         | octaves              |
    | 1   | (set-point - naive set-point) / 10° | -0.5      | 1.5       | 10°                  |
    | 2   | log2 of damping / naive damping     | -1        | 1         | octaves              |

    The box is `gait.scaled_bounds` (K and C from half to twice naive, the phase's set-point band);
    actions outside it are clipped. `0` is the naive controller. Untuned phases stay naive.

    ## Observation Space
    With `observation="features"` (default), the state of the last stride's prosthetic knee curve
    against the target, angles in units of 10°: for `representation="fourier"`
    `Box(-inf, inf, (2N + 1,), float64)`, `[Δa0, Δa1, Δb1, ..., ΔaN, ΔbN]` (Fourier coefficient
    differences, eq. 8); for `representation="time"` `Box(-inf, inf, (8,), float64)`,
    `[ΔP1, ΔD1, ..., ΔP4, ΔD4]` (value, in 10°, and timing, in fractions of the cycle, of the four
    knee extrema). With `observation="curve"`, the raw curve itself:
    `Box(-inf, inf, (101,), float64)`, knee flexion in degrees at 0, 1, ..., 100 % of the cycle
    (measurement noise included).

    ## Rewards
    `reward = -g(s, a)`, the stage cost of eq. (13) for the state `s` the action was taken in (the
    previous stride's features) and the action `a`: eq. (9) `½‖s‖²` (with the `a0` term corrected)
    for `"fourier"`, eq. (7) `sᵀ R_s s` for `"time"`, plus `aᵀ R_u a` with `R_u = r_u I`. The
    tracking consequence of an action therefore shows in the *next* step's reward (the standard
    `g(s_k, u_k)` convention of the paper's Q-learning); `info["knee_rmse_deg"]` reports the
    stride just walked. A fall ends the episode with `reward = -fall_cost`, a fixed cost-to-go.
    `info` holds the parts: `cost_tracking`, `cost_action`, `cost_fall`.

    ## Starting State
    `reset` builds a fresh walker whose seed is drawn from `self.np_random` (so `reset(seed=...)`
    fixes the gait noise of the whole episode), walks `warmup_strides` naive strides (at least one)
    and observes the last.

    ## Episode End
    ### Termination
    The stride fell (the walker's HAT dropped or pitched too far), stalled or diverged, or gave a
    non-finite curve. The walker has restarted; the observation returned is all zeros (it carries
    nothing) and `step` refuses to continue until `reset`.
    ### Truncation
    By the `TimeLimit` wrapper: `max_episode_steps` strides (200 for the registered id; pass
    `max_episode_steps=` to `gymnasium.make` to change it).

    ## Arguments
    ```python
    import gymnasium as gym
    import learning  # registers the id
    env = gym.make("kneestudy/KneeStride-v0", representation="time", max_episode_steps=100)
    ```

    | Parameter        | Type         | Default      | Description                              |
    |------------------|--------------|--------------|------------------------------------------|
    | `subject`        | Subject      | nominal      | the user (default 1.75 m, 75 kg, male)   |
    | `day`            | **int**      | `0`          | session day (the day's speed offset)     |
    | `representation` | **str**      | `"fourier"`  | `"fourier"` or `"time"`: state and cost  |
    | `n_harmonics`    | **int**      | `6`          | `N` of the Fourier state                 |
    | `phases`         | **tuple**    | `("swe",)`   | tuned phases, of `stf, ste, swf, swe`    |
    | `r_u`            | **float**    | `0.01`       | action cost weight (`R_u = r_u I`)       |
    | `observation`    | **str**      | `"features"` | `"features"` or `"curve"`                |
    | `target_deg`     | **array**    | Winter       | target knee curve, (101,), deg           |
    | `fall_cost`      | **float**    | `30`         | fixed cost-to-go of a fall               |
    | `warmup_strides` | **int**      | `6`          | naive strides walked at reset            |
    | `walker_factory` | **callable** | `Walker`     | `(subject, seed, day) -> walker`         |

    ## Version History
    * v0: initial version.
    """

    metadata = {"render_modes": []}  # noqa: RUF012 (Gymnasium's class attribute)

    def __init__(
        self,
        subject: Any | None = None,
        *,
        day: int = 0,
        representation: str = "fourier",
        n_harmonics: int = 6,
        phases: Sequence[str] = ("swe",),
        r_u: float | ArrayLike = 0.01,
        observation: str = "features",
        target_deg: ArrayLike | None = None,
        fall_cost: float = FALL_COST,
        warmup_strides: int = 6,
        walker_factory: WalkerFactory | None = None,
        render_mode: str | None = None,
    ) -> None:
        if subject is None:
            from cohort import Subject

            subject = Subject.from_anthropometry(1.75, 75.0, "male")
        if observation not in OBSERVATIONS:
            raise InputError(
                f"must be one of {list(OBSERVATIONS)}, got {observation!r}", field="observation"
            )
        if render_mode is not None:
            raise InputError(
                f"must be None (no rendering), got {render_mode!r}", field="render_mode"
            )
        if not (np.isfinite(fall_cost) and fall_cost >= 0):
            raise InputError(f"must be a finite number >= 0, got {fall_cost!r}", field="fall_cost")
        if (
            isinstance(warmup_strides, bool)
            or not isinstance(warmup_strides, int)
            or warmup_strides < 0
        ):
            raise InputError(
                f"must be an integer >= 0, got {warmup_strides!r}", field="warmup_strides"
            )
        self.subject = subject
        self.day = int(day)
        self.phases = check_phases(phases)
        self.observation = observation
        self.fall_cost = float(fall_cost)
        self.warmup_strides = warmup_strides
        self.render_mode = render_mode
        self._make_walker = walker_factory or _default_walker
        self.representation = StrideRepresentation(
            representation,
            action_dim=3 * len(self.phases),
            n_harmonics=n_harmonics,
            r_u=r_u,
            target_deg=target_deg,
        )
        box = ActionScaling(self.phases, 75.0)  # the scaled box does not depend on the mass
        self.action_space = spaces.Box(
            low=box.low.astype(np.float32), high=box.high.astype(np.float32), dtype=np.float32
        )
        width = self.representation.state_dim if observation == "features" else CURVE_POINTS
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(width,), dtype=np.float64)
        self._low, self._high = box.low, box.high
        self.walker: Any = None
        self.scaling: ActionScaling | None = None
        self._state: NDArray[np.float64] | None = None

    def _observe(
        self, state: NDArray[np.float64], curve: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        return (state if self.observation == "features" else curve).astype(np.float64)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float64], dict[str, Any]]:
        """Start an episode on a fresh walker seeded from ``self.np_random``.

        Args:
            seed: seeds ``self.np_random`` (Gymnasium's convention).
            options: unused.

        Returns:
            The first observation and an ``info`` dict (``walker_seed``, ``warmup_strides``,
            ``knee_rmse_deg`` of the last warm-up stride).
        """
        super().reset(seed=seed)
        walker_seed = int(self.np_random.integers(0, 2**63 - 1))
        self.walker = self._make_walker(self.subject, walker_seed, self.day)
        self.scaling = ActionScaling(self.phases, float(self.walker.body.mass_kg))
        start = warm_up(self.walker, self.representation, self.warmup_strides)
        self._state = start.state
        info = {
            "walker_seed": walker_seed,
            "warmup_strides": start.n_strides,
            "knee_rmse_deg": float(knee_rmse_deg(start.curve_deg, self.representation.target_deg)),
        }
        return self._observe(start.state, start.curve_deg), info

    def step(
        self, action: ArrayLike
    ) -> tuple[NDArray[np.float64], SupportsFloat, bool, bool, dict[str, Any]]:
        """Walk one stride with ``action`` (clipped to the box).

        Returns:
            ``(observation, reward, terminated, truncated, info)``; ``info`` holds
            ``knee_rmse_deg`` (deg, the stride just walked; NaN on a fall), ``knee`` (phase ->
            ``gait.KneeImpedance``, all phases), ``action`` (the clipped scaled action, float64),
            ``duration_s``, ``speed_m_s``, ``fell``, ``cost_tracking``, ``cost_action`` and
            ``cost_fall``.

        Raises:
            RuntimeError: before ``reset`` or after a fall without ``reset``.
            InputError: for an action of the wrong shape or with a non-finite value.
        """
        if self.walker is None or self._state is None or self.scaling is None:
            raise RuntimeError("call reset() first (before the first step and after a fall)")
        raw = np.asarray(action, dtype=np.float64)
        if raw.shape != self.action_space.shape or not np.all(np.isfinite(raw)):
            raise InputError(
                f"must be {self.action_space.shape[0]} finite numbers, got {raw.tolist()!r}",
                field="action",
            )
        clipped = np.clip(raw, self._low, self._high)
        outcome = walk_stride(
            self.walker,
            self.scaling,
            self.representation,
            self._state,
            clipped,
            fall_cost=self.fall_cost,
        )
        info = {
            "knee_rmse_deg": outcome.knee_rmse_deg,
            "knee": outcome.knee,
            "action": outcome.action,
            "duration_s": outcome.duration_s,
            "speed_m_s": outcome.speed_m_s,
            "fell": outcome.fell,
            "cost_tracking": outcome.tracking_cost,
            "cost_action": outcome.effort_cost,
            "cost_fall": self.fall_cost if outcome.fell else 0.0,
        }
        if outcome.fell:
            self._state = None
            width = self.observation_space.shape[0]
            return np.zeros(width), -outcome.cost, True, False, info
        self._state = outcome.next_state
        return (
            self._observe(outcome.next_state, outcome.curve_deg),
            -outcome.cost,
            False,
            False,
            info,
        )


def register() -> None:
    """Register :data:`ENV_ID` with Gymnasium (once; a second call does nothing)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point="learning.env:KneeStrideEnv",
            max_episode_steps=DEFAULT_MAX_EPISODE_STEPS,
        )
