"""``KneeStrideEnv``: knee-impedance tuning as a Gymnasium environment, one stride per step.

Registered as ``kneestudy/KneeStride-v0`` (see :data:`ENV_ID`) and ``kneestudy/KneeStride-v1``
(:data:`ENV_ID_V1`: the symmetric ``Box(-1, 1)`` action space) when :mod:`kneestudy` or
:mod:`learning` is imported with gymnasium installed (the ``rl`` extra; :mod:`infra.envs`).
The agent of :mod:`learning.agent` and this environment
share the action scaling (:mod:`learning.actions`), the state and cost
(:mod:`learning.representation`) and the stride and warm-up logic (:mod:`learning.strides`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, SupportsFloat

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike, NDArray

from kneestudy.gait.cycle import CYCLE_PCT, CYCLE_POINTS
from kneestudy.gait.metrics import knee_rmse_deg
from kneestudy.infra.envs import MAX_EPISODE_STEPS, register_envs
from kneestudy.infra.errors import InputError
from kneestudy.learning.actions import ActionScaling, check_phases
from kneestudy.learning.representation import StrideRepresentation
from kneestudy.learning.strides import FALL_COST, walk_stride, warm_up
from kneestudy.learning.threads import single_blas_thread
from kneestudy.learning.walking import StrideWalker

__all__ = [
    "DEFAULT_MAX_EPISODE_STEPS",
    "ENV_ID",
    "ENV_ID_V1",
    "OBSERVATIONS",
    "RESET_OPTIONS",
    "KneeStrideEnv",
]

#: The registered id.
ENV_ID = "kneestudy/KneeStride-v0"
#: The same environment with the symmetric ``Box(-1, 1)`` action space (``normalize_actions``).
ENV_ID_V1 = "kneestudy/KneeStride-v1"
#: Episode length (strides) of the registered environment, before truncation.
DEFAULT_MAX_EPISODE_STEPS = MAX_EPISODE_STEPS
#: What an observation may be.
OBSERVATIONS: tuple[str, ...] = ("features", "curve")
#: The keys ``reset(options=...)`` accepts.
RESET_OPTIONS: tuple[str, ...] = ("day", "subject")
#: Size of a rendered frame, pixels, and the figure's resolution, dots per inch.
RENDER_WIDTH_PX, RENDER_HEIGHT_PX, RENDER_DPI = 480, 360, 80

WalkerFactory = Callable[[Any, int, int], Any]


def _default_walker(subject: Any, seed: int, day: int) -> Any:
    from kneestudy.gait import Walker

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

    | Num | Action                              | Min (SWE) | Max (SWE)            | Unit    |
    |-----|-------------------------------------|-----------|----------------------|---------|
    | 0   | log2 of stiffness / naive stiffness | -1        | 1                    | octaves |
    | 1   | (set-point - naive set-point) / 10° | -0.5      | 1.5                  | 10°     |
    | 2   | log2 of damping / naive damping     | -1        | log2 1.5 ≈ 0.585     | octaves |

    The box is `gait.scaled_bounds` in these units, the same for every body mass: stiffness from
    half to twice naive (`[-1, 1]`), damping from half to twice naive in stance (`[-1, 1]`) and to
    1.5 times naive in swing (`[-1, log2 1.5]`), the phase's set-point band (STF, STE
    `[-0.5, 0.5]`, SWF `[-1.5, 1.5]`, SWE `[-0.5, 1.5]`). Actions outside it are clipped. `0` is
    the naive controller. Untuned phases stay naive.

    With `normalize_actions=True` the action space is `Box(-1, 1, (3 k,), float32)` instead, mapped
    affinely onto the box above (`-1` to `low`, `+1` to `high`, per component) after clipping to
    `[-1, 1]`; policies that sample around 0 (SAC's tanh, PPO's N(0, 1)) then cover the whole box.
    The naive controller is not at the centre: it lies at :attr:`naive_action`, per phase

    | Phase     | log2 K | set-point | log2 C             |
    |-----------|--------|-----------|--------------------|
    | STF, STE  | 0      | 0         | 0                  |
    | SWF       | 0      | 0         | ≈ 0.26185950714292 |
    | SWE       | 0      | -0.5      | ≈ 0.26185950714292 |

    (`2 (0 - low) / (high - low) - 1`; the swing damping value is `2 / log2 3 - 1`).
    `info["action"]` is always the scaled action of the table above, whatever the action space.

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
    for `"fourier"`, eq. (7) `sᵀ R_s s` for `"time"`, plus `aᵀ R_u a` with `R_u = r_u I` (`a` the
    scaled action, also with `normalize_actions=True`). The tracking consequence of an action
    therefore shows in the *next* step's reward (the standard `g(s_k, u_k)` convention of the
    paper's Q-learning); `info["knee_rmse_deg"]` reports the stride just walked. A fall ends the
    episode with `reward = -fall_cost`, a fixed cost-to-go. `info` holds the parts:
    `cost_tracking`, `cost_action`, `cost_fall`.

    ## Starting State
    One walker serves many episodes. It is built (`walker_factory(subject, walker_seed, day)`,
    which for `gait.Walker` walks a standing start and 6 naive strides and saves the steady walking
    state) at the first reset, when `options` change the subject or the day, and when a seeded
    `reset(seed=...)` draws a walker seed other than the current walker's. Every reset then calls
    `walker.restart(seed=episode_seed)` — back to the saved steady state, with stride and
    measurement noise from a fresh stream — and walks `warmup_strides` naive strides (default 1;
    more if one falls) and observes the last. Both seeds are drawn from `self.np_random`, so
    `reset(seed=s)` gives the same episode whatever ran before, and unseeded resets reuse the
    walker. The day's speed offset follows the subject and the day (`gait.days`), so it is the
    same for every walker seed and every episode of that day.

    One naive stride after the restart is enough: on a noiseless subject the strides after
    `restart()` are bit-identical to a freshly built walker's first strides, and the first lies
    within the gait's own stride-to-stride variation (1.5° RMS from the mean curve, against
    0.4-2.2° over the next 20 strides); walking it gives the first observation the episode's own
    noise. Strides simulated per reset, measured on `gait.Walker` with the defaults: 1 on a reset
    that reuses the walker and 8 on one that builds it (standing start, 6 walker warm-up, 1 env
    warm-up). A factory walker without a `restart` method is built anew at every reset from
    `walker_seed` (the `episode_seed` of `info` is then that seed), followed by the same
    `warmup_strides`.

    `info` of `reset`: `walker_seed`, `episode_seed`, `walker_built` (this reset built the walker),
    `warmup_strides` (naive strides walked after the restart) and `knee_rmse_deg` (deg, of the
    observed stride).

    ## Episode End
    ### Termination
    The stride fell (the walker's HAT dropped or pitched too far), stalled or diverged, or gave a
    non-finite curve. The walker has restarted; the observation returned is all zeros (it carries
    nothing) and `step` refuses to continue until `reset`.
    ### Truncation
    By the `TimeLimit` wrapper: `max_episode_steps` strides (200 for the registered id; pass
    `max_episode_steps=` to `gymnasium.make` to change it).

    ## Rendering
    `render_mode="rgb_array"`: :meth:`render` returns a `(360, 480, 3)` `uint8` frame of the last
    stride's prosthetic knee curve (deg vs % of the cycle; the observed warm-up stride after a
    reset) against the target, labelled with the stride's number in the episode and its RMSE.
    It is drawn with matplotlib's Agg backend, without pyplot: one figure per environment, built
    at the first call, whose later frames redraw only the curve and the label (about 5 ms against
    30 ms for a full redraw). Before any stride it shows the target alone.
    `metadata["render_fps"]` is 1: a stride lasts about a second. `render_mode=None` (default):
    :meth:`render` returns `None`.

    ## Arguments
    ```python
    import gymnasium as gym
    import kneestudy  # registers the ids
    env = gym.make("kneestudy/KneeStride-v0", representation="time", max_episode_steps=100)
    env.reset(seed=0, options={"day": 1})  # another session day: a new walker
    ```

    | Parameter           | Type         | Default      | Description                           |
    |---------------------|--------------|--------------|---------------------------------------|
    | `subject`           | Subject      | nominal      | the user (default 1.75 m, 75 kg, male)|
    | `day`               | **int**      | `0`          | session day (the day's speed offset)  |
    | `representation`    | **str**      | `"fourier"`  | `"fourier"` or `"time"`: state, cost  |
    | `n_harmonics`       | **int**      | `6`          | `N` of the Fourier state              |
    | `phases`            | **tuple**    | `("swe",)`   | tuned phases, of `stf, ste, swf, swe` |
    | `r_u`               | **float**    | `0.01`       | action cost weight (`R_u = r_u I`)    |
    | `observation`       | **str**      | `"features"` | `"features"` or `"curve"`             |
    | `target_deg`        | **array**    | Winter       | target knee curve, (101,), deg        |
    | `fall_cost`         | **float**    | `30`         | fixed cost-to-go of a fall            |
    | `warmup_strides`    | **int**      | `1`          | naive strides at reset (0 walks 1)    |
    | `walker_factory`    | **callable** | `Walker`     | `(subject, seed, day) -> walker`      |
    | `normalize_actions` | **bool**     | `False`      | action space `[-1, 1]^(3k)`           |
    | `render_mode`       | **str**      | `None`       | `None` or `"rgb_array"`               |

    `reset(options=...)` takes `subject` and `day` (kept for later resets); other keys are refused.

    ## Version History
    * v0: initial version.
    * v0, revised (same id; a stride's dynamics and costs unchanged): `render_mode="rgb_array"`,
      `normalize_actions`, `reset(options={"subject": ..., "day": ...})`. `reset` restarts one
      walker instead of building one per episode (1 stride per reset instead of 13;
      `warmup_strides` default 6 → 1), so the starting strides, the seeds drawn from
      `np_random` and the day's speed offset (now per walker, not per episode) differ from the
      first version's for the same seed.
    * v1 (`kneestudy/KneeStride-v1`): the same environment with `normalize_actions=True`, the
      symmetric `Box(-1, 1)` action space RL libraries expect (v0 keeps the physical scaled box).
      Both ids: a subject's day-speed offset follows the subject and the day, not the walker's
      seed (`gait.days`).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}  # noqa: RUF012 (Gymnasium's)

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
        warmup_strides: int = 1,
        walker_factory: WalkerFactory | None = None,
        normalize_actions: bool = False,
        render_mode: str | None = None,
    ) -> None:
        if subject is None:
            from kneestudy.cohort import Subject

            subject = Subject.from_anthropometry(1.75, 75.0, "male")
        if observation not in OBSERVATIONS:
            raise InputError(
                f"must be one of {list(OBSERVATIONS)}, got {observation!r}", field="observation"
            )
        modes = self.metadata["render_modes"]
        if render_mode is not None and render_mode not in modes:
            raise InputError(
                f"must be None (no rendering) or one of {modes}, got {render_mode!r}",
                field="render_mode",
            )
        if not isinstance(normalize_actions, bool):
            raise InputError(
                f"must be True or False, got {normalize_actions!r}", field="normalize_actions"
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
        self.day = _check_day(day, "day")
        self.phases = check_phases(phases)
        self.observation = observation
        self.fall_cost = float(fall_cost)
        self.warmup_strides = warmup_strides
        self.normalize_actions = normalize_actions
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
        self._low, self._high = box.low, box.high
        if normalize_actions:
            ones = np.ones(box.dim, dtype=np.float32)
            self.action_space = spaces.Box(low=-ones, high=ones, dtype=np.float32)
            naive = 2.0 * (0.0 - box.low) / (box.high - box.low) - 1.0
        else:
            self.action_space = spaces.Box(
                low=box.low.astype(np.float32), high=box.high.astype(np.float32), dtype=np.float32
            )
            naive = np.zeros(box.dim)
        #: The naive controller in the action space's units, shape ``(3 k,)``, float64.
        self.naive_action: NDArray[np.float64] = naive
        width = self.representation.state_dim if observation == "features" else CYCLE_POINTS
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(width,), dtype=np.float64)
        self.walker: StrideWalker | None = None
        self.scaling: ActionScaling | None = None
        self._walker_seed: int | None = None
        self._state: NDArray[np.float64] | None = None
        self._last_curve: NDArray[np.float64] | None = None
        self._last_label = "no stride yet"
        self._episode_strides = 0
        self._plot: _CurvePlot | None = None

    # ------------------------------------------------------------------------------ actions
    def scaled_action(self, action: ArrayLike) -> NDArray[np.float64]:
        """The scaled action (the table's units) an action of the action space walks.

        Args:
            action: shape ``(3 k,)``, in the action space's units (finite).

        Returns:
            The action clipped to the action space and, with ``normalize_actions``, mapped from
            ``[-1, 1]`` onto ``[low, high]``; shape ``(3 k,)``, float64.
        """
        raw = np.asarray(action, dtype=np.float64)
        if not self.normalize_actions:
            return np.clip(raw, self._low, self._high)
        # The interpolation form hits low and high exactly at -1 and +1.
        t = (np.clip(raw, -1.0, 1.0) + 1.0) / 2.0
        return np.clip((1.0 - t) * self._low + t * self._high, self._low, self._high)

    # ------------------------------------------------------------------------------ episodes
    def _observe(
        self, state: NDArray[np.float64], curve: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        return (state if self.observation == "features" else curve).astype(np.float64)

    def _options(self, options: dict[str, Any] | None) -> tuple[Any, int]:
        """The subject and day of ``reset``'s options (the current ones where absent)."""
        if options is None:
            return self.subject, self.day
        if not isinstance(options, Mapping):
            raise InputError(
                f"must be a dict with keys among {list(RESET_OPTIONS)}, got {options!r}",
                field="options",
            )
        unknown = sorted(str(key) for key in options if key not in RESET_OPTIONS)
        if unknown:
            raise InputError(
                f"has unknown key(s) {unknown}; allowed: {list(RESET_OPTIONS)}", field="options"
            )
        subject = options.get("subject", self.subject)
        if subject is None:
            raise InputError("must be a subject, got None", field="options.subject")
        day = _check_day(options.get("day", self.day), "options.day")
        return subject, day

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float64], dict[str, Any]]:
        """Start an episode: restart the walker (building it if needed) and walk the warm-up.

        Args:
            seed: seeds ``self.np_random`` (Gymnasium's convention); fixes the episode.
            options: ``{"subject": subject, "day": int}``, either or both: the user and session
                day of this and later episodes (a new walker when they change).

        Returns:
            The first observation and an ``info`` dict (``walker_seed``, ``episode_seed``,
            ``walker_built``, ``warmup_strides``, ``knee_rmse_deg``; see "Starting State").

        Raises:
            InputError: for an unknown option key, a day that is not an integer >= 0, or a
                ``None`` subject.
        """
        super().reset(seed=seed)
        subject, day = self._options(options)
        walker_seed, episode_seed = (int(s) for s in self.np_random.integers(0, 2**63 - 1, 2))
        self._state = None
        restart = getattr(self.walker, "restart", None)
        build = (
            not callable(restart)
            or subject != self.subject
            or day != self.day
            or (seed is not None and walker_seed != self._walker_seed)
        )
        with single_blas_thread():
            if build:
                self.walker = None  # a failed build leaves no stale walker behind
                walker = self._make_walker(subject, walker_seed, day)
                self.scaling = ActionScaling(self.phases, float(walker.body.mass_kg))
                self.walker, self._walker_seed = walker, walker_seed
                self.subject, self.day = subject, day
                restart = getattr(walker, "restart", None)
            if callable(restart):
                restart(seed=episode_seed)
            else:
                episode_seed = walker_seed
            start = warm_up(self.walker, self.representation, self.warmup_strides)
            rmse = float(knee_rmse_deg(start.curve_deg, self.representation.target_deg))
        self._state = start.state
        self._last_curve = start.curve_deg
        self._episode_strides = 0
        self._last_label = f"reset (naive stride): RMSE {rmse:.1f}°"
        info = {
            "walker_seed": self._walker_seed,
            "episode_seed": episode_seed,
            "walker_built": build,
            "warmup_strides": start.n_strides,
            "knee_rmse_deg": rmse,
        }
        return self._observe(start.state, start.curve_deg), info

    def step(
        self, action: ArrayLike
    ) -> tuple[NDArray[np.float64], SupportsFloat, bool, bool, dict[str, Any]]:
        """Walk one stride with ``action`` (clipped to the action space).

        Args:
            action: shape ``(3 k,)``, in the action space's units.

        Returns:
            ``(observation, reward, terminated, truncated, info)``; ``info`` holds
            ``knee_rmse_deg`` (deg, the stride just walked; NaN on a fall), ``knee`` (phase ->
            ``gait.KneeImpedance``, all phases), ``action`` (the clipped scaled action walked,
            float64, in the units of the Action Space table also with ``normalize_actions``),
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
        with single_blas_thread():
            outcome = walk_stride(
                self.walker,
                self.scaling,
                self.representation,
                self._state,
                self.scaled_action(raw),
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
        self._episode_strides += 1
        self._last_curve = outcome.curve_deg
        result = "fell" if outcome.fell else f"RMSE {outcome.knee_rmse_deg:.1f}°"
        self._last_label = f"stride {self._episode_strides}: {result}"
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

    # ------------------------------------------------------------------------------ rendering
    def render(self) -> NDArray[np.uint8] | None:
        """The last stride as an image (see "Rendering"), or ``None`` without a render mode.

        Returns:
            For ``render_mode="rgb_array"`` a ``(360, 480, 3)`` ``uint8`` RGB frame; else ``None``.
        """
        if self.render_mode is None:
            return None
        if self._plot is None:
            self._plot = _CurvePlot(self.representation.target_deg)
        return self._plot.frame(self._last_curve, self._last_label)

    def close(self) -> None:
        """Release the rendering figure (the environment can still be reset and rendered)."""
        self._plot = None


def _check_day(day: Any, field: str) -> int:
    if isinstance(day, bool) or not isinstance(day, int | np.integer) or day < 0:
        raise InputError(f"must be an integer >= 0 (a session day), got {day!r}", field=field)
    return int(day)


class _CurvePlot:
    """One Agg figure of a knee curve against its target.

    The axes, the target and the legend (above the axes, where no curve passes) are drawn once and
    kept as a background; a frame restores it and draws only the curve and its label on top
    (blitting: about a sixth of the cost of a full redraw; text is the dearest part).
    """

    def __init__(self, target_deg: NDArray[np.float64]) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        figure = Figure(
            figsize=(RENDER_WIDTH_PX / RENDER_DPI, RENDER_HEIGHT_PX / RENDER_DPI), dpi=RENDER_DPI
        )
        self._figure = figure
        self._canvas = FigureCanvasAgg(figure)
        axes = figure.add_subplot()
        axes.plot(CYCLE_PCT, target_deg, color="0.4", linestyle="--", label="target")
        (self._line,) = axes.plot([], [], color="tab:blue", label="prosthetic knee", animated=True)
        self._cycle_pct = CYCLE_PCT
        # A fixed range keeps frames comparable and the background valid for every curve.
        axes.set_xlim(0.0, 100.0)
        axes.set_ylim(float(np.min(target_deg)) - 20.0, float(np.max(target_deg)) + 30.0)
        axes.set_xlabel("gait cycle (%)")
        axes.set_ylabel("knee flexion (deg)")
        axes.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncols=2, frameon=False)
        self._label = axes.text(
            1.0, 1.02, "", transform=axes.transAxes, ha="right", va="bottom", animated=True
        )
        figure.tight_layout()
        self._canvas.draw()
        self._background = self._canvas.copy_from_bbox(figure.bbox)

    def frame(self, curve_deg: NDArray[np.float64] | None, label: str) -> NDArray[np.uint8]:
        """The figure with ``curve_deg`` ((101,), deg; ``None``: target only), ``(H, W, 3)``."""
        if curve_deg is None:
            self._line.set_data([], [])
        else:
            self._line.set_data(self._cycle_pct, curve_deg)
        self._label.set_text(label)
        self._canvas.restore_region(self._background)
        self._figure.draw_artist(self._line)
        self._figure.draw_artist(self._label)
        return np.asarray(self._canvas.buffer_rgba())[:, :, :3].copy()


def register() -> None:
    """Register :data:`ENV_ID` and :data:`ENV_ID_V1` with Gymnasium (``infra.envs``; once)."""
    register_envs(gymnasium)
