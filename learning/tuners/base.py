"""The tuner interface: what every knee-tuning algorithm implements, and an ask/tell base for most.

A *tuner* picks the impedance of the knee phases it tunes while a subject walks. The protocols
drive any object with the :class:`Tuner` shape: ``fit(walker, n_strides)`` walks and learns for
``n_strides`` strides, ``evaluate(walker, n_strides)`` walks its current best setting without
learning, and its ``stride_log_`` / ``iteration_log_`` record every learning stride and every
batch in one agreed shape (:data:`STRIDE_LOG_KEYS`, :data:`ITERATION_LOG_KEYS`).
:class:`learning.HarmonicQAgent` is one such tuner (its own loop, unchanged).

Most tuning methods of the field — CMA-ES and Bayesian optimisation as in human-in-the-loop
optimisation, rule-based expert tuning, a fixed setting — propose one setting, watch the subject
walk it for a few strides, then propose the next: *ask/tell*. :class:`AskTellTuner` runs that loop
for them, so that a method is four small methods (``start``, ``ask``, ``tell``, ``recommend``):

1. ``ask()`` returns the next setting as a scaled action (:mod:`learning.actions`: per tuned
   phase ``[log2(K/K0), (θe-θ0)/10°, log2(C/C0)]``, 0 = naive, inside ``self.low .. self.high``);
2. the base class walks it for ``strides_per_setting`` strides (``1``: a per-stride tuner);
3. ``tell(action, result)`` gets the strides (:class:`SettingResult`: per-stride RMSE, falls,
   curves, and the score ``score_deg``, lower is better);
4. ``recommend()`` names the setting :meth:`AskTellTuner.evaluate` walks.

Every stride is walked and priced like the agent's (:func:`learning.strides.walk_stride`: the
state and stage cost of the protocol's representation, so that a study's ``state_*`` and ``cost``
columns mean the same for every tuner), with the same naive warm-up after a start or a fall.
Randomness comes only from ``random_state`` (``self.rng``, a generator on its first child), so
one seed gives the same strides. Saving is plain data (:meth:`AskTellTuner.save` writes JSON,
never pickle): the parameters and every told result; loading replays them through ``ask``/``tell``,
which restores any deterministic tuner exactly.
"""

from __future__ import annotations

import inspect
import json
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kneestudy.gait.prosthesis import KneeImpedance
from kneestudy.gait.targets import normative_knee_deg
from kneestudy.infra.errors import InputError
from kneestudy.learning.actions import ActionScaling, check_phases
from kneestudy.learning.parameters import set_checked_params
from kneestudy.learning.representation import StrideRepresentation, check_target
from kneestudy.learning.strides import FALL_COST, walk_stride, warm_up
from kneestudy.learning.threads import single_blas_thread
from kneestudy.learning.walking import BodyLike, StrideRecordLike, StrideWalker, WeighedWalker

__all__ = [
    "FALL_SCORE_DEG",
    "ITERATION_LOG_KEYS",
    "STRIDE_LOG_KEYS",
    "AskTellTuner",
    "BodyLike",
    "SettingResult",
    "StrideRecordLike",
    "StrideWalker",
    "Tuner",
    "TunerDiagnostics",
    "WeighedWalker",
    "check_common_params",
    "check_count",
    "check_random_state",
    "is_tuner_class",
    "set_checked_params",
]

FloatArray = NDArray[np.float64]

#: Keys of every stride-log entry: of ``HarmonicQAgent.stride_log_`` and of every tuner's.
STRIDE_LOG_KEYS: tuple[str, ...] = (
    "stride",
    "knee_rmse_deg",
    "cost",
    "fell",
    "speed_m_s",
    "duration_s",
    "exploring",
    "state",
    "action",
    "knee",
    "curve_deg",
)
#: Keys every iteration-log entry has (a tuner may add its own).
ITERATION_LOG_KEYS: tuple[str, ...] = (
    "iteration",
    "strides_seen",
    "mean_rmse_deg",
    "falls",
    "bellman_error",
)

#: Score of a setting under which a stride fell, deg, plus 100 times the fraction that fell:
#: worse than the knee RMSE of any standing stride, and less bad the fewer fell.
FALL_SCORE_DEG = 100.0

#: Format of the JSON :meth:`AskTellTuner.save` writes.
SAVE_FORMAT = 1


@dataclass(frozen=True, slots=True)
class TunerDiagnostics:
    """What a tuner says about its own progress, in one shape for every tuner.

    Attributes:
        tuner: the tuner's registered name (``harmonic_q``, ``cmaes``, ...) or class name.
        iterations: learning batches run.
        strides: learning strides walked (warm-ups excluded).
        falls: learning strides that fell.
        settings_tried: settings told (ask/tell tuners; for the agent, its strides).
        converged: whether the tuner considers itself converged (its own criterion).
        best_score_deg: score of the best setting so far, deg (NaN if none).
        details: anything else the tuner reports (plain JSON-ready values).
    """

    tuner: str
    iterations: int
    strides: int
    falls: int
    settings_tried: int
    converged: bool
    best_score_deg: float = math.nan
    details: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (for JSON)."""
        return {
            "tuner": self.tuner,
            "iterations": self.iterations,
            "strides": self.strides,
            "falls": self.falls,
            "settings_tried": self.settings_tried,
            "converged": self.converged,
            "best_score_deg": self.best_score_deg,
            "details": dict(self.details),
        }


@runtime_checkable
class Tuner(Protocol):
    """The shape the protocols drive (``learning.session.train_in_batches``).

    Attributes:
        phases: the tuned phases, a subset of ``gait.PHASES``.
        batch_size: strides per learning batch (one ``iteration_log_`` entry each).
        representation: ``fourier`` or ``time``: the state recorded for every stride.
        stride_log_: one dict per learning stride, keys :data:`STRIDE_LOG_KEYS`.
        iteration_log_: one dict per batch, keys :data:`ITERATION_LOG_KEYS` at least.
    """

    phases: Sequence[str]
    batch_size: int
    representation: str

    def fit(self, walker: StrideWalker, n_strides: int) -> Any:
        """Walk and learn for ``n_strides`` learning strides; a second call continues."""
        ...

    def evaluate(self, walker: StrideWalker, n_strides: int) -> list[dict[str, Any]]:
        """Walk ``n_strides`` strides of the current best setting, without learning.

        It must leave the learning alone: no random draws the search uses, nothing a later
        ``fit`` reads (``step_budget`` evaluates a tuner between fits, and each budget must be
        the one a from-scratch training of that budget gives).
        """
        ...

    def diagnostics(self) -> TunerDiagnostics:
        """Its progress (:class:`TunerDiagnostics`)."""
        ...


#: Methods a tuner class must have (checked before a protocol runs).
TUNER_METHODS: tuple[str, ...] = ("fit", "evaluate", "diagnostics")


def is_tuner_class(cls: Any) -> bool:
    """Whether ``cls`` is a class with the methods of :class:`Tuner`."""
    return inspect.isclass(cls) and all(
        callable(getattr(cls, name, None)) for name in TUNER_METHODS
    )


@dataclass(frozen=True, slots=True, eq=False)
class SettingResult:
    """The strides one setting was walked for, as :meth:`AskTellTuner.tell` receives them.

    Attributes:
        action: the scaled action walked, shape ``(m,)``.
        knee: its impedance of the tuned phases (phase -> ``KneeImpedance``).
        rmse_deg: per-stride knee RMSE vs the target, shape ``(n,)``, deg (NaN where it fell).
        fell: per stride, whether it fell, shape ``(n,)``.
        curves_deg: the prosthetic knee curves, shape ``(n, 101)``, deg.
        target_deg: the target curve, shape ``(101,)``, deg.
        settle_strides: leading strides left out of the score (the first stride of a new
            setting starts from the previous one's gait and shows about half its effect).
    """

    action: FloatArray
    knee: Mapping[str, KneeImpedance]
    rmse_deg: FloatArray
    fell: NDArray[np.bool_]
    curves_deg: FloatArray
    target_deg: FloatArray
    settle_strides: int = 0

    @property
    def score_deg(self) -> float:
        """Mean RMSE of the scored strides, deg; with a fall, :data:`FALL_SCORE_DEG` + 100 ×
        the fraction that fell (worse than any standing setting)."""
        if np.any(self.fell):
            return FALL_SCORE_DEG * (1.0 + float(np.mean(self.fell)))
        scored = self.rmse_deg[min(self.settle_strides, len(self.rmse_deg) - 1) :]
        return float(np.mean(scored))

    @property
    def mean_curve_deg(self) -> FloatArray:
        """Mean knee curve of the standing strides, shape ``(101,)`` (NaN if all fell)."""
        standing = self.curves_deg[~self.fell]
        if len(standing) == 0:
            return np.full(self.target_deg.shape, np.nan)
        return standing.mean(axis=0)


class _MassOnly:
    """A stand-in walker that has only a body mass (to prepare a tuner without walking)."""

    def __init__(self, mass_kg: float) -> None:
        self.body = type("Body", (), {"mass_kg": mass_kg})()


def check_common_params(tuner: Any) -> None:
    """Check the parameters every tuner has (``phases``, ``batch_size``, ``representation``,
    ``n_harmonics``, ``target_deg``, ``random_state``), as its ``_check_params`` does.

    Raises:
        InputError: the first bad one, in one line naming it.
    """
    check_phases(tuner.phases)
    check_count(tuner.batch_size, "batch_size", 1)
    if tuner.representation not in ("fourier", "time"):
        raise InputError(
            f"must be 'fourier' or 'time', got {tuner.representation!r}",
            field="representation",
        )
    check_count(tuner.n_harmonics, "n_harmonics", 1)
    if tuner.target_deg is not None:
        check_target(tuner.target_deg)
    check_random_state(tuner.random_state)


def _plain(value: Any) -> Any:
    """``value`` as JSON data: arrays and tuples lists, numpy scalars Python ones (recursively)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def check_count(value: Any, name: str, minimum: int) -> int:
    """``value`` as an int; an ``InputError`` naming ``name`` unless an integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise InputError(f"must be an integer >= {minimum}, got {value!r}", field=name)
    return int(value)


def check_random_state(value: Any) -> None:
    """Refuse a seed other than an integer >= 0, a ``numpy.random.SeedSequence`` or None."""
    if value is None or isinstance(value, np.random.SeedSequence):
        return
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise InputError(
            f"must be an integer >= 0, a numpy.random.SeedSequence or null, got {value!r}",
            field="random_state",
        )


class AskTellTuner(ABC):
    """Base of the ask/tell tuners: propose a setting, walk it, tell its strides.

    Subclasses implement :meth:`start`, :meth:`ask`, :meth:`tell` and :meth:`recommend`, and take
    their own parameters as keyword arguments before ``**common`` (passed on to this constructor),
    each with a default and stored as an attribute of the same name (:meth:`save` reads them
    back); ``params`` of a protocol's ``tuner`` block are those keywords. A tuner's randomness
    must come from ``self.rng`` (or a seed drawn from it) for :meth:`load` to replay it.

    Parameters follow scikit-learn's estimator contract: the constructor stores every one as
    given (:meth:`get_params` returns exactly what was passed, so ``type(t)(**t.get_params())``
    is an equal tuner) and rewrites none. :meth:`_check_params` refuses a bad one in one line
    (an :class:`~infra.errors.InputError` naming it) and changes nothing; it runs when the tuner
    is built, at the start of every :meth:`fit`, :meth:`evaluate` and :meth:`load`, and in
    :meth:`set_params` (which then keeps the old values). What the methods use is derived from
    the parameters at those starts by :meth:`_derive_params`, as attributes with a trailing
    underscore (``phases_``, ``settle_strides_``, ``target_deg_``, ...). A subclass with
    parameters of its own extends both through ``super()`` and stores its parameters *before*
    calling ``super().__init__`` (the constructor checks them all).

    Args:
        phases: the tuned phases (3 scaled parameters each); the others run naive.
        batch_size: strides per learning batch (one ``iteration_log_`` entry each).
        strides_per_setting: strides each asked setting is walked before it is told.
        settle_strides: leading strides of a setting left out of its score (none when it is not
            below ``strides_per_setting``, e.g. when a setting is walked for one stride:
            ``settle_strides_``).
        representation: ``fourier`` or ``time``: the state and stage cost recorded per stride.
        n_harmonics: ``N`` of the Fourier state.
        target_deg: target knee curve, shape ``(101,)``, deg; default Winter's normative curve.
        warmup_strides: naive strides after every (re)start, not recorded (as the agent's).
        random_state: seed of ``self.rng``: an int, a ``numpy.random.SeedSequence`` or None.

    Attributes:
        name: the registered name (class attribute; the class name if unregistered).
        rng: the tuner's generator (``numpy.random.Generator``), set before :meth:`start`.
        scaling: the :class:`learning.actions.ActionScaling` of the walker's body mass.
        low, high: the action box, shape ``(m,)``, scaled units.
        history: every told ``(action, result)`` pair, in order.
        stride_log_, iteration_log_: see :class:`Tuner`.
        phases_, batch_size_, strides_per_setting_, n_harmonics_, warmup_strides_: the
            parameters as checked (a tuple; ints).
        settle_strides_: the leading strides each setting's score leaves out:
            ``settle_strides``, or 0 when that is not below ``strides_per_setting``.
        target_deg_: the target curve, shape ``(101,)``, deg (Winter's when ``target_deg``
            is None).
    """

    name: ClassVar[str] = ""
    #: Whether :meth:`save` and :meth:`load` restore the tuner (pretraining needs it).
    supports_saving: ClassVar[bool] = True

    def __init__(
        self,
        *,
        phases: Sequence[str] = ("swe",),
        batch_size: int = 100,
        strides_per_setting: int = 10,
        settle_strides: int = 1,
        representation: str = "fourier",
        n_harmonics: int = 6,
        target_deg: ArrayLike | None = None,
        warmup_strides: int = 6,
        random_state: int | np.random.SeedSequence | None = None,
    ) -> None:
        self.phases = phases
        self.batch_size = batch_size
        self.strides_per_setting = strides_per_setting
        self.settle_strides = settle_strides
        self.representation = representation
        self.n_harmonics = n_harmonics
        self.target_deg = target_deg
        self.warmup_strides = warmup_strides
        self.random_state = random_state
        self.stride_log_: list[dict[str, Any]] = []
        self.iteration_log_: list[dict[str, Any]] = []
        self.history: list[tuple[FloatArray, SettingResult]] = []
        self._started = False
        self._walker: StrideWalker | None = None
        self._walker_strides: Any = None
        self._state: FloatArray | None = None
        self._pending: FloatArray | None = None
        self._block: list[dict[str, Any]] = []
        self.n_strides_seen_ = 0
        self.n_falls_ = 0
        self.n_warmup_strides_ = 0
        self._check_params()

    # ------------------------------------------------------------------------------- parameters
    def _check_params(self) -> None:
        """Refuse a bad parameter: an ``InputError`` naming it, in one line; changes nothing.

        A subclass with parameters of its own extends it (``super()._check_params()`` first).
        """
        check_common_params(self)
        check_count(self.strides_per_setting, "strides_per_setting", 1)
        check_count(self.settle_strides, "settle_strides", 0)
        check_count(self.warmup_strides, "warmup_strides", 0)

    def _derive_params(self) -> None:
        """Set the derived (trailing-underscore) attributes from the checked parameters.

        A subclass with derived values of its own extends it (``super()._derive_params()``).
        """
        self.phases_ = check_phases(self.phases)
        self.batch_size_ = int(self.batch_size)
        self.strides_per_setting_ = int(self.strides_per_setting)
        settle = int(self.settle_strides)
        self.settle_strides_ = settle if settle < self.strides_per_setting_ else 0
        self.n_harmonics_ = int(self.n_harmonics)
        self.target_deg_ = check_target(
            normative_knee_deg() if self.target_deg is None else self.target_deg
        )
        self.warmup_strides_ = int(self.warmup_strides)

    def _fit_params(self) -> None:
        """Check the parameters, then derive from them (the start of a fit, evaluation or load)."""
        self._check_params()
        self._derive_params()

    # ---------------------------------------------------------------------------- subclass hooks
    @abstractmethod
    def start(self) -> None:
        """Set up the method (``self.rng``, ``self.scaling``, ``self.low``/``high`` are set)."""

    @abstractmethod
    def ask(self) -> ArrayLike:
        """The next setting to walk, scaled action of shape ``(m,)`` inside the box."""

    @abstractmethod
    def tell(self, action: FloatArray, result: SettingResult) -> None:
        """Learn from the strides of the setting last asked."""

    @abstractmethod
    def recommend(self) -> ArrayLike:
        """The setting :meth:`evaluate` walks (the best so far), scaled action ``(m,)``."""

    @classmethod  # noqa: B027 - an optional hook, a no-op by default
    def check_available(cls) -> None:
        """Raise ``ModuleNotFoundError`` (naming the extra) if an optional library is missing."""

    @property
    def converged(self) -> bool:
        """Whether the method considers itself converged (default: never)."""
        return False

    def details(self) -> dict[str, Any]:
        """Tuner-specific diagnostics (plain JSON-ready values); default none."""
        return {}

    # ----------------------------------------------------------------------------- for subclasses
    def naive_action(self) -> FloatArray:
        """The naive setting, ``zeros(m)``."""
        return np.zeros(self.scaling.dim)

    def clip(self, action: ArrayLike) -> FloatArray:
        """``action`` clipped into the box, shape ``(m,)``."""
        return self.scaling.clip(np.asarray(action, dtype=np.float64))

    def seed_int(self) -> int:
        """A 32-bit integer seed from ``self.rng``, for libraries that take an int."""
        return int(self.rng.integers(0, 2**31 - 1))

    def best_told(self) -> tuple[FloatArray, float]:
        """The told setting with the lowest score and that score (naive, inf if none told)."""
        if not self.history:
            return self.naive_action(), math.inf
        scores = [result.score_deg for _, result in self.history]
        best = int(np.argmin(scores))
        return self.history[best][0], float(scores[best])

    @property
    def low(self) -> FloatArray:
        """Lower corner of the action box, shape ``(m,)``."""
        return self.scaling.low

    @property
    def high(self) -> FloatArray:
        """Upper corner of the action box, shape ``(m,)``."""
        return self.scaling.high

    # ----------------------------------------------------------------------------------- walking
    def _prepare(self, walker: WeighedWalker) -> None:
        self.scaling = ActionScaling(self.phases_, float(walker.body.mass_kg))
        self.representation_ = StrideRepresentation(
            self.representation,
            action_dim=self.scaling.dim,
            n_harmonics=self.n_harmonics_,
            target_deg=self.target_deg_,
        )

    def _begin(self, walker: WeighedWalker) -> None:
        """The start of tuning (every fit, a load): check and derive the parameters, then set
        up the box, the generator and the method on the first call (again for a new body)."""
        self._fit_params()
        mass = float(walker.body.mass_kg)
        if self._started and mass != self.scaling.mass_kg:
            # A new body (pretraining pool, a test subject): scaled actions carry over.
            self._prepare(walker)
        if not self._started:
            self._prepare(walker)
            seed = self.random_state
            parent = (
                seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
            )
            self.rng = np.random.default_rng(
                np.random.SeedSequence(parent.entropy, spawn_key=(*parent.spawn_key, 0))
            )
            self.start()
            self._started = True

    def _warm_up(self, walker: StrideWalker) -> FloatArray:
        result = warm_up(walker, self.representation_, self.warmup_strides_)
        self._last_warmup = result.n_strides
        return result.state

    def _resume_state(self, walker: StrideWalker) -> FloatArray:
        same = (
            self._walker is walker
            and self._walker_strides == getattr(walker, "n_strides", None)
            and self._state is not None
        )
        if same:
            assert self._state is not None
            return self._state
        state = self._warm_up(walker)
        self.n_warmup_strides_ += self._last_warmup
        return state

    def _walk(self, walker: StrideWalker, state: FloatArray, action: FloatArray) -> dict[str, Any]:
        outcome = walk_stride(
            walker, self.scaling, self.representation_, state, action, fall_cost=FALL_COST
        )
        return {
            "knee_rmse_deg": outcome.knee_rmse_deg,
            "cost": outcome.cost,
            "fell": outcome.fell,
            "speed_m_s": outcome.speed_m_s,
            "duration_s": outcome.duration_s,
            "exploring": True,
            "state": outcome.next_state,
            "action": outcome.action,
            "knee": outcome.knee,
            "curve_deg": outcome.curve_deg,
        }

    def _ask_checked(self) -> FloatArray:
        action = np.asarray(self.ask(), dtype=np.float64)
        if action.shape != (self.scaling.dim,) or not np.all(np.isfinite(action)):
            raise InputError(
                f"{type(self).__name__}.ask must return {self.scaling.dim} finite scaled values "
                f"for phases {list(self.phases_)}, got {action.tolist()}",
                field="ask",
            )
        return self.clip(action)

    def _result(self, action: FloatArray, block: Sequence[Mapping[str, Any]]) -> SettingResult:
        return SettingResult(
            action=action,
            knee=self.scaling.to_knee(action),
            rmse_deg=np.array([e["knee_rmse_deg"] for e in block], dtype=np.float64),
            fell=np.array([e["fell"] for e in block], dtype=bool),
            curves_deg=np.array([e["curve_deg"] for e in block], dtype=np.float64),
            target_deg=self.target_deg_,
            settle_strides=self.settle_strides_,
        )

    def _tell(self, action: FloatArray, result: SettingResult) -> None:
        self.history.append((action, result))
        self.tell(action, result)

    def fit(self, walker: StrideWalker, n_strides: int) -> AskTellTuner:
        """Walk and learn for ``n_strides`` learning strides on ``walker``.

        Asked settings are walked ``strides_per_setting`` strides each and told when complete (a
        setting still incomplete at the end goes on in the next call). Every ``batch_size``
        strides (or at the end of the call) an ``iteration_log_`` entry is written.

        Args:
            walker: a ``gait.Walker`` (``step_stride``, ``body.mass_kg``).
            n_strides: learning strides (>= 1); warm-up strides come on top.

        Returns:
            ``self``.

        Raises:
            InputError: bad ``n_strides``, a bad parameter (:meth:`_check_params`), or an
                ``ask`` that returns a wrong shape.
            RuntimeError: the walker cannot walk with the naive controller.
        """
        remaining = check_count(n_strides, "n_strides", 1)
        self._begin(walker)
        state = self._resume_state(walker)
        with single_blas_thread():
            while remaining > 0:
                size = min(self.batch_size_, remaining)
                rmse, falls, told = [], 0, 0
                for _ in range(size):
                    if self._pending is None:
                        self._pending = self._ask_checked()
                        self._block = []
                    entry = {
                        "stride": self.n_strides_seen_,
                        **self._walk(walker, state, self._pending),
                    }
                    self.stride_log_.append(entry)
                    self._block.append(entry)
                    self.n_strides_seen_ += 1
                    if entry["fell"]:
                        falls += 1
                        state = self._warm_up(walker)
                        self.n_warmup_strides_ += self._last_warmup
                    else:
                        rmse.append(entry["knee_rmse_deg"])
                        state = entry["state"]
                    if len(self._block) == self.strides_per_setting_:
                        action, self._pending = self._pending, None
                        self._tell(action, self._result(action, self._block))
                        told += 1
                remaining -= size
                self.n_falls_ += falls
                _, best = self.best_told()
                self.iteration_log_.append(
                    {
                        "iteration": len(self.iteration_log_) + 1,
                        "strides_seen": self.n_strides_seen_,
                        "mean_rmse_deg": float(np.mean(rmse)) if rmse else math.nan,
                        "falls": falls,
                        "bellman_error": math.nan,
                        "settings_told": told,
                        "best_score_deg": best,
                    }
                )
        self._walker, self._state = walker, state
        self._walker_strides = getattr(walker, "n_strides", None)
        return self

    def evaluate(self, walker: StrideWalker, n_strides: int) -> list[dict[str, Any]]:
        """Walk ``n_strides`` strides of :meth:`recommend`'s setting: no asking, no telling.

        Starts with the naive warm-up (also after a fall); before any fit it walks the naive
        setting. Draws no random numbers.

        Returns:
            One dict per stride with the keys of ``stride_log_`` (``exploring`` False).

        Raises:
            InputError: bad ``n_strides`` or a bad parameter (:meth:`_check_params`).
        """
        count = check_count(n_strides, "n_strides", 1)
        self._fit_params()
        if not self._started:
            self._prepare(walker)
            action = self.naive_action()
        else:
            if float(walker.body.mass_kg) != self.scaling.mass_kg:
                self._prepare(walker)
            action = self.clip(np.asarray(self.recommend(), dtype=np.float64))
        if self._walker is walker:
            self._walker = None
        state = self._warm_up(walker)
        log = []
        with single_blas_thread():
            for index in range(count):
                entry = {"stride": index, **self._walk(walker, state, action), "exploring": False}
                log.append(entry)
                state = self._warm_up(walker) if entry["fell"] else entry["state"]
        return log

    def diagnostics(self) -> TunerDiagnostics:
        """Iterations, strides, falls, settings told, convergence and the best score."""
        best = self.best_told()[1] if self._started else math.nan
        return TunerDiagnostics(
            tuner=self.name or type(self).__name__,
            iterations=len(self.iteration_log_),
            strides=self.n_strides_seen_,
            falls=self.n_falls_,
            settings_tried=len(self.history),
            converged=bool(self.converged) if self._started else False,
            best_score_deg=best,
            details=self.details() if self._started else {},
        )

    def set_params(self, **params: Any) -> AskTellTuner:
        """Change constructor parameters, stored as given and checked as the constructor checks
        them; once tuning has started the derived attributes follow at once (``target_deg``
        applies from the next stride).

        Returns:
            ``self``.

        Raises:
            InputError: an unknown parameter, or a bad value (:meth:`_check_params`); the
                tuner then keeps its parameters as they were.
        """
        set_checked_params(self, params, self._check_params)
        if self._started:
            self._derive_params()
            if "target_deg" in params:
                self._prepare(_MassOnly(self.scaling.mass_kg))
        return self

    def reseed(self, random_state: int | np.random.SeedSequence) -> AskTellTuner:
        """A new ``self.rng`` from ``random_state`` (the next asks draw from it; a library's
        own state, such as a GP's seed, goes on). Used after :meth:`load` so that runs that
        continue one saved tuner draw different numbers.

        Returns:
            ``self``.

        Raises:
            InputError: a seed other than an integer >= 0 or a ``numpy.random.SeedSequence``.
        """
        check_random_state(random_state)
        self.random_state = random_state
        parent = (
            random_state
            if isinstance(random_state, np.random.SeedSequence)
            else np.random.SeedSequence(random_state)
        )
        self.rng = np.random.default_rng(
            np.random.SeedSequence(parent.entropy, spawn_key=(*parent.spawn_key, 0))
        )
        return self

    def knee_for(self, action: ArrayLike) -> dict[str, KneeImpedance]:
        """The impedance of the tuned phases for a scaled action (after a fit or evaluate)."""
        return self.scaling.to_knee(action)

    # ------------------------------------------------------------------------------ persistence
    def get_params(self) -> dict[str, Any]:
        """The constructor's arguments exactly as given (or set), from the signatures up the
        class tree: ``type(self)(**self.get_params())`` is a tuner with equal parameters."""
        params: dict[str, Any] = {}
        for klass in reversed(type(self).__mro__):
            init = klass.__dict__.get("__init__")
            if init is None or klass is object:
                continue
            for name, parameter in inspect.signature(init).parameters.items():
                if parameter.kind is parameter.KEYWORD_ONLY and hasattr(self, name):
                    params[name] = getattr(self, name)
        return params

    def _saved_params(self) -> dict[str, Any]:
        """:meth:`get_params` as JSON data: the phases a list, the target curve its 101 values
        (the normative curve when None), a ``SeedSequence`` its entropy and spawn key, arrays
        lists and numpy scalars Python numbers."""
        self._check_params()
        params = {name: _plain(value) for name, value in self.get_params().items()}
        params["phases"] = list(check_phases(self.phases))
        target = normative_knee_deg() if self.target_deg is None else self.target_deg
        params["target_deg"] = check_target(target).tolist()
        seed = self.random_state
        if isinstance(seed, np.random.SeedSequence):
            params["random_state"] = {"entropy": seed.entropy, "spawn_key": list(seed.spawn_key)}
        return params

    def save(self, path: str | Path) -> Path:
        """Write the tuner as JSON: its class, parameters, body mass and every told result.

        Returns:
            The path written (``.json`` appended if missing).
        """
        target = Path(path)
        if target.suffix != ".json":
            target = target.with_name(target.name + ".json")
        told = []
        for action, result in self.history:
            entry = {
                "action": action.tolist(),
                "rmse_deg": [None if not math.isfinite(x) else x for x in result.rmse_deg.tolist()],
                "fell": result.fell.tolist(),
                "curves_deg": result.curves_deg.tolist(),
            }
            # A result scored before a set_params(target_deg=...) keeps its own target, so
            # that load replays it as it was told.
            if self._started and not np.array_equal(result.target_deg, self.target_deg_):
                entry["target_deg"] = np.asarray(result.target_deg, dtype=np.float64).tolist()
            told.append(entry)
        document = {
            "format": SAVE_FORMAT,
            "class": f"{type(self).__module__}:{type(self).__qualname__}",
            "params": self._saved_params(),
            "mass_kg": self.scaling.mass_kg if self._started else None,
            "told": told,
        }
        target.write_text(json.dumps(document, allow_nan=False), encoding="utf-8")
        return target

    @classmethod
    def load(cls, path: str | Path) -> AskTellTuner:
        """Read a tuner :meth:`save` wrote, replaying its told results through ask/tell.

        Raises:
            InputError: not a saved tuner of this class, or a replay that asks differently (the
                tuner is not deterministic).
        """
        document = json.loads(Path(path).read_text(encoding="utf-8"))
        if document.get("format") != SAVE_FORMAT:
            raise InputError(
                f"is not a saved tuner (format {document.get('format')!r})", field="path"
            )
        params = dict(document["params"])
        seed = params.get("random_state")
        if isinstance(seed, dict):
            params["random_state"] = np.random.SeedSequence(
                seed["entropy"], spawn_key=tuple(seed["spawn_key"])
            )
        tuner = cls(**params)
        if document["mass_kg"] is None:
            return tuner
        tuner._begin(_MassOnly(float(document["mass_kg"])))
        for told in document["told"]:
            action = tuner._ask_checked()
            if not np.allclose(action, told["action"], rtol=0.0, atol=1e-12):
                raise InputError(
                    f"replays differently ({action.tolist()} asked, {told['action']} saved): "
                    f"{cls.__name__} is not deterministic given its seed",
                    field="path",
                )
            rmse = np.array([math.nan if x is None else x for x in told["rmse_deg"]])
            result = SettingResult(
                action=action,
                knee=tuner.scaling.to_knee(action),
                rmse_deg=rmse,
                fell=np.array(told["fell"], dtype=bool),
                curves_deg=np.array(told["curves_deg"], dtype=np.float64),
                target_deg=(
                    check_target(told["target_deg"]) if "target_deg" in told else tuner.target_deg_
                ),
                settle_strides=tuner.settle_strides_,
            )
            tuner._tell(action, result)
        return tuner
