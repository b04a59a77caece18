"""The session machinery of the protocol jobs: opening a subject's session, recording it,
training and walking in it, the agent and its files.

Every job of a subject opens its session the same way (:class:`SubjectSessions`): the subject's
target curve, then its walker; a subject who cannot walk ends the job with one discontinued row
per session (:class:`NotWalkedError`, turned into the job's result by :func:`subject_job`). The
strides then go into a :class:`protocols.session_log.SessionLog`, from the agent's log
(:func:`train`) or walked with the naive controller (:func:`walk_naive`).

Both arms of a study are measured alike: per-stride RMSE with :func:`gait.metrics.knee_rmse_deg`
on the stride's (101,) prosthetic-knee curve (NaN for a stride that fell, as the agent logs it),
the same discontinuation rule checked after every learning batch, and the state features and
stage cost of the agent's own :class:`learning.representation.StrideRepresentation`.
"""

from __future__ import annotations

import base64
import functools
import math
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from kneestudy.gait import PHASES, Walker, WalkerError
from kneestudy.gait.targets import contralateral_knee_deg, normative_knee_deg
from kneestudy.learning.session import Batch, train_in_batches
from kneestudy.learning.strides import stride_fell
from kneestudy.protocols.job_results import not_walked_result
from kneestudy.protocols.plan import RunSettings, SubjectPlan
from kneestudy.protocols.session_log import SessionLog

#: A job function: ``(design entry, seed[, result of the job it needs]) -> plain data``.
JobFunction = Callable[..., dict[str, Any]]


def parameter_phases(phases: Sequence[str]) -> tuple[str, ...]:
    """Phases whose impedance goes into ``strides.parquet``: swing extension and those tuned."""
    wanted = {"swe", *phases}
    return tuple(p for p in PHASES if p in wanted)


# ------------------------------------------------------------------------- naive-arm features
class NaiveFeatures:
    """State features and stage costs of naive strides, computed as the agent computes its own.

    The state of a stride is that of its curve under the agent's
    :class:`learning.representation.StrideRepresentation` (NaN after a fall); its cost, as in
    the agent's log, is the transition's ``g(s, u)`` with ``s`` the *previous* stride's state and
    ``u = 0`` (the naive controller's action), ``learning.strides.FALL_COST`` for a fall, and NaN
    when no state precedes (a session's first stride, a stride after a fall).

    Args:
        representation: ``fourier`` or ``time``.
        n_harmonics: ``N`` of the Fourier state.
        phases: the phases the agent tunes (they set the action's length).
        target_deg: the target curve, shape ``(101,)``, degrees.
    """

    def __init__(
        self, representation: str, n_harmonics: int, phases: Sequence[str], target_deg: np.ndarray
    ) -> None:
        from kneestudy.learning.representation import StrideRepresentation
        from kneestudy.learning.strides import FALL_COST

        action_dim = 3 * len(phases)
        self._representation = StrideRepresentation(
            representation, action_dim=action_dim, n_harmonics=n_harmonics, target_deg=target_deg
        )
        self._no_action = np.zeros(action_dim)
        self._fall_cost = float(FALL_COST)
        self._previous: np.ndarray | None = None

    def __call__(self, record: Any) -> tuple[list[float], float]:
        """``(state, cost)`` of the next naive stride ``record``."""
        size = self._representation.state_dim
        if stride_fell(record):
            self._previous = None
            return [math.nan] * size, self._fall_cost
        state = self._representation.state(record.prosthetic_knee_deg)
        cost = math.nan
        if self._previous is not None:
            cost = float(self._representation.cost(self._previous, self._no_action))
        self._previous = state
        return [float(v) for v in state], cost


# -------------------------------------------------------------------------------- the agent
def make_agent(
    settings: RunSettings,
    *,
    seed: int,
    target_deg: np.ndarray | None,
    representation: str | None = None,
) -> Any:
    """A fresh ``learning.HarmonicQAgent`` with the protocol's hyper-parameters."""
    from kneestudy.learning import HarmonicQAgent

    learning = settings.learning
    return HarmonicQAgent(
        representation=representation or learning.representation,
        n_harmonics=learning.n_harmonics,
        gamma=learning.gamma,
        learning_rate=learning.learning_rate,
        momentum=learning.momentum,
        batch_size=learning.batch_size,
        target_samples=learning.target_samples,
        exploration_sd=learning.exploration_sd,
        phases=tuple(learning.phases),
        target_deg=None if target_deg is None else np.asarray(target_deg, dtype=float),
        random_state=seed,
        safety=exploration_safety(learning.safety),
        warm_start=True,
    )


def tuner_context(settings: Any, *, seed: int, target_deg: Any = None) -> Any:
    """The :class:`learning.tuners.TunerContext` of a protocol's ``learning`` block."""
    from kneestudy.learning.tuners import TunerContext

    learning = settings.learning
    return TunerContext(
        phases=tuple(learning.phases),
        batch_size=learning.batch_size,
        representation=learning.representation,
        n_harmonics=learning.n_harmonics,
        target_deg=target_deg,
        random_state=seed,
        harmonic_q=harmonic_q_keywords(learning),
    )


def harmonic_q_keywords(learning: Any) -> dict[str, Any]:
    """The ``HarmonicQAgent`` keywords of the ``learning`` block beyond the common ones."""
    return {
        "gamma": learning.gamma,
        "learning_rate": learning.learning_rate,
        "momentum": learning.momentum,
        "target_samples": learning.target_samples,
        "exploration_sd": learning.exploration_sd,
        "safety": exploration_safety(learning.safety),
        "warm_start": True,
    }


def exploration_safety(block: Any) -> Any:
    """The ``learning.safety.SafetyRule`` of a ``learning.safety`` block (None if disabled)."""
    from kneestudy.learning.safety import SafetyRule

    if not block.enabled:
        return None
    return SafetyRule(
        trust_radius=block.trust_radius,
        growth_per_100_strides=block.growth_per_100_strides,
        max_radius=float("inf") if block.max_radius is None else block.max_radius,
        fall_setback_strides=block.fall_setback_strides,
        max_step=block.max_step,
    )


def make_tuner(
    settings: RunSettings,
    *,
    seed: int,
    target_deg: np.ndarray | None,
    block: Any = None,
) -> Any:
    """The tuner of a job: the protocol's ``tuner`` block (or ``block``), built for ``seed``.

    The default tuner (``harmonic_q`` with no ``params``) is :func:`make_agent`'s agent; any
    other is resolved by name or entry point (:mod:`learning.tuners`) and built with the
    ``learning`` block's phases, batch size, representation and harmonics, the target and
    ``seed``.
    """
    from kneestudy.learning.tuners import build_tuner, resolve_tuner

    block = settings.tuner if block is None else block
    if block.is_harmonic_q and not block.params:
        return make_agent(settings, seed=seed, target_deg=target_deg)
    cls = resolve_tuner(block.name, block.entry_point, search_path=settings.tuner_path or None)
    context = tuner_context(settings, seed=seed, target_deg=target_deg)
    return build_tuner(cls, block.params, context)


def save_agent(agent: Any) -> dict[str, str]:
    """The agent's saved files as ``{file name: base64 text}`` (plain data, no pickle)."""
    with tempfile.TemporaryDirectory(prefix="kneestudy-agent-") as folder:
        agent.save(Path(folder) / "agent.npz")
        return {
            path.name: base64.b64encode(path.read_bytes()).decode("ascii")
            for path in sorted(Path(folder).iterdir())
        }


def load_agent(
    files: Mapping[str, str], *, seed: int | None = None, settings: RunSettings | None = None
) -> Any:
    """The agent (or tuner) :func:`save_agent` saved, ready to continue learning.

    A ``HarmonicQAgent`` (its ``.npz`` files) continues with ``warm_start``; another tuner's
    JSON is read with its class's ``load`` (the class of ``settings.tuner``), which replays it.

    Args:
        files: what :func:`save_agent` returned.
        seed: reseed the exploration noise with this seed (``HarmonicQAgent.load(...,
            random_state=seed)``, an ask/tell tuner's ``reseed``); None keeps the saved stream.
        settings: the run's blocks (needed for a tuner other than the agent).
    """
    from kneestudy.learning import HarmonicQAgent

    with tempfile.TemporaryDirectory(prefix="kneestudy-agent-") as folder:
        for name, text in files.items():
            (Path(folder) / name).write_bytes(base64.b64decode(text))
        if any(name.endswith(".npz") for name in files):
            return HarmonicQAgent.load(
                Path(folder) / "agent.npz", warm_start=True, random_state=seed
            )
        from kneestudy.learning.tuners import resolve_tuner

        if settings is None:
            raise ValueError("loading a tuner other than the agent needs the run's settings")
        block = settings.tuner
        cls = resolve_tuner(block.name, block.entry_point, search_path=settings.tuner_path or None)
        (name,) = files
        tuner = cls.load(Path(folder) / name)
        return tuner if seed is None else tuner.reseed(seed)


def train(
    agent: Any,
    walker: Walker,
    n_strides: int,
    log: SessionLog,
    settings: RunSettings,
    *,
    extra: Mapping[str, Any] | None = None,
) -> tuple[tuple[Mapping[str, Any], ...], str]:
    """Train ``agent`` on ``walker`` for ``n_strides``, recording into ``log``.

    The batches of :func:`learning.session.train_in_batches` (the last one shorter where
    ``learning.batch_size`` does not divide ``n_strides``: the validation requires whole batches
    wherever a batch learner trains); after each, its strides go into ``log`` and the protocol's
    discontinuation rule (``safety``) may stop the session.

    Returns:
        The agent's iteration-log entries of this training and the stop reason (``""`` if it
        walked every stride).
    """
    return train_in_batches(agent, walker, n_strides, on_batch=recorder(log, settings, extra))


def recorder(
    log: SessionLog, settings: RunSettings, extra: Mapping[str, Any] | None = None
) -> Callable[[Batch], str]:
    """The ``on_batch`` hook that records a batch's strides into ``log``, then returns the
    discontinuation rule's reason (``""``: go on)."""
    safety = settings.safety

    def record(batch: Batch) -> str:
        for entry in batch.strides:
            log.add_agent_row(entry, extra)
        return log.stop_reason(safety.max_consecutive_falls, safety.max_divergences)

    return record


def walk_naive(
    walker: Walker,
    n_strides: int,
    log: SessionLog,
    settings: RunSettings,
    *,
    representation: str,
    check_safety: bool = True,
) -> str:
    """Walk ``n_strides`` with the naive controller, checking safety after every batch.

    Args:
        walker: the walker.
        n_strides: strides to walk.
        log: where the strides are recorded.
        settings: learning (batch size, features) and safety blocks.
        representation: the state representation of the features.
        check_safety: stop early by the safety rule (``False`` for reference walks).

    Returns:
        The stop reason (``""`` if it walked every stride).
    """
    safety = settings.safety
    learning = settings.learning
    batch = learning.batch_size
    features = NaiveFeatures(representation, learning.n_harmonics, learning.phases, log.target_deg)
    walked = 0
    while walked < n_strides:
        for _ in range(min(batch, n_strides - walked)):
            record = walker.step_stride()
            state, cost = features(record)
            log.add_record(record, state=state, cost=cost)
            walked += 1
        if check_safety:
            reason = log.stop_reason(safety.max_consecutive_falls, safety.max_divergences)
            if reason:
                return reason
    return ""


# ------------------------------------------------------------------------------- the targets
def target_curve(plan: SubjectPlan, target: str) -> np.ndarray:
    """The subject's target knee curve, shape ``(101,)``, degrees.

    Raises:
        WalkerError: a contralateral target of a subject who cannot walk.
    """
    if target == "normative":
        return normative_knee_deg()
    walker = Walker(plan.subject, seed=plan.target_seed)
    try:
        return contralateral_knee_deg(walker)
    except RuntimeError as error:
        raise WalkerError(f"no contralateral target: {error}", 0.0) from None


def agent_target(target: str, curve: np.ndarray) -> np.ndarray | None:
    """What the agent is given: ``None`` for the normative curve (its default)."""
    return None if target == "normative" else curve


# ---------------------------------------------------------------------- opening a session
def subject_walker(plan: SubjectPlan, *, day: int | None = None) -> Walker:
    """The subject's walker on its gait noise (``day``: that day's walker of a crossover).

    Raises:
        WalkerError: the subject cannot walk.
    """
    if day is None:
        return Walker(plan.subject, seed=plan.walker_seed)
    return Walker(plan.subject, seed=plan.walker_seed, day=day)


def open_subject(plan: SubjectPlan, target: str) -> tuple[np.ndarray, Walker]:
    """The subject's target curve (shape ``(101,)``, degrees) and walker, made in that order.

    Raises:
        WalkerError: the subject cannot walk (for a contralateral target, or at all).
    """
    target_deg = target_curve(plan, target)
    return target_deg, subject_walker(plan)


class NotWalkedError(Exception):
    """A job ends without walking; ``result`` is its result (:func:`subject_job` returns it).

    Args:
        result: the job's result, one discontinued row per session.
    """

    def __init__(self, result: dict[str, Any]) -> None:
        super().__init__(result.get("reason", ""))
        self.result = result


@dataclass(frozen=True, slots=True)
class SubjectSessions:
    """The subject and the sessions one job records, and their rows when none was walked.

    Attributes:
        plan: the subject.
        sessions: the 1-based sessions the job records.
        arm_code: the code its rows carry (``""`` outside a crossover).
        periods: its sessions are also its periods (a crossover); otherwise period 1.
        missing: the kind's columns of a row that was not walked (its condition, and its
            outcomes as NaN).
    """

    plan: SubjectPlan
    sessions: tuple[int, ...]
    arm_code: str = ""
    periods: bool = False
    missing: Mapping[str, Any] = field(default_factory=dict)

    def target(self, target: str) -> np.ndarray:
        """The session's target curve, shape ``(101,)``, degrees (:func:`target_curve`).

        Raises:
            NotWalkedError: a contralateral target of a subject who cannot walk.
        """
        try:
            return target_curve(self.plan, target)
        except WalkerError as error:
            raise self.cannot_walk(error) from None

    def open_walking(self, target: str) -> tuple[np.ndarray, Walker]:
        """The session's target curve and walker (:func:`open_subject`).

        Raises:
            NotWalkedError: the subject cannot walk (``cannot walk: ...``).
        """
        try:
            return open_subject(self.plan, target)
        except WalkerError as error:
            raise self.cannot_walk(error) from None

    def cannot_walk(self, error: WalkerError) -> NotWalkedError:
        """The :class:`NotWalkedError` of a subject who cannot walk."""
        return NotWalkedError(self.not_walked(f"cannot walk: {error}"))

    def not_walked(self, reason: str, target: np.ndarray | None = None) -> dict[str, Any]:
        """The job's result with no walking: one discontinued row per session."""
        return not_walked_result(
            self.plan,
            sessions=self.sessions,
            arm_code=self.arm_code,
            reason=reason,
            target=target,
            extra=self.missing,
            crossover=self.periods,
        )


def subject_job(function: JobFunction) -> JobFunction:
    """Mark a job function: a :class:`NotWalkedError` raised inside it returns its result."""

    @functools.wraps(function)
    def run(*args: Any) -> dict[str, Any]:
        try:
            return function(*args)
        except NotWalkedError as stop:
            return stop.result

    return run
