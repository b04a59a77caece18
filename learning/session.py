"""One learning session on one subject: train in batches, then evaluate against naive.

:func:`train_and_evaluate` is the session of ``kneestudy train`` and of the ``step_budget``
protocol's job: train an agent for a stride budget on a walker with the training seed, then walk
the learned greedy controller and the naive controller for the same evaluation strides on two
fresh walkers with one evaluation seed, so both meet the same gait noise (common random numbers)
and their difference measures the controller. :func:`train_in_batches` is its training loop, also
used on its own by the protocol jobs that only train (crossover days, pretraining, the
representation comparison).

Neither prints or records anything: a caller sees every batch through the ``on_batch`` hook (a
progress display, a session log, a discontinuation rule that stops the training by returning a
reason). A documented failure of the agent (:func:`agent_call`) stops a session with its reason
instead of raising, so a study records it as a discontinuation.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from kneestudy.gait.walker import Walker, WalkerError
from kneestudy.learning.agent import HarmonicQAgent
from kneestudy.learning.walking import StrideWalker

__all__ = [
    "Batch",
    "Checkpoint",
    "SessionResult",
    "agent_call",
    "naive_evaluation",
    "train_and_evaluate",
    "train_at_checkpoints",
    "train_in_batches",
]


@dataclass(frozen=True, slots=True)
class Batch:
    """One learning batch, as :func:`train_in_batches` shows it to its ``on_batch`` hook.

    Attributes:
        strides_done: learning strides this training has asked for so far, this batch's
            included (those walked, unless a failure cut the batch short).
        strides_total: learning strides the training was asked for.
        strides: this batch's new entries of the agent's ``stride_log_`` (one dict per learning
            stride; also those of a batch a failure cut short).
        iteration: this batch's entry of the agent's ``iteration_log_`` (``None`` if a failure
            cut the batch short before its update).
        failure: ``""``, or the documented failure that cut the batch short (see
            :func:`agent_call`); the training stops after it whatever the hook returns.
    """

    strides_done: int
    strides_total: int
    strides: Sequence[Mapping[str, Any]]
    iteration: Mapping[str, Any] | None
    failure: str


@dataclass(frozen=True, slots=True)
class SessionResult:
    """What :func:`train_and_evaluate` did.

    Attributes:
        iterations: the agent's ``iteration_log_`` entries of this training, one per batch.
        reason: ``""``, or why the session stopped early: a documented failure of the agent
            (training or evaluation), the ``on_batch`` hook's stop reason, or an evaluation
            walker that cannot walk (``"cannot walk for the evaluation: ..."``).
        train_s: wall time of the training, s (the hook's time included).
        learned: the learned controller's evaluation strides (``agent.evaluate``'s dicts), or
            ``None`` when it was not evaluated (``reason`` says why).
        naive: what the ``naive`` evaluation returned (``None`` if it raised ``WalkerError``).
        naive_error: ``""``, or ``"cannot walk for the naive evaluation: ..."``. The naive
            controller is evaluated even after an early stop, so a stopped session still has its
            reference.
    """

    iterations: tuple[Mapping[str, Any], ...]
    reason: str
    train_s: float
    learned: tuple[Mapping[str, Any], ...] | None
    naive: Any
    naive_error: str


def agent_call(method: Callable[..., Any], *args: Any) -> str:
    """Call an agent method; return ``""``, or the reason of a documented failure.

    The documented failures are a walker that cannot walk naively (a plain ``RuntimeError`` or a
    ``gait.WalkerError``: ``"cannot walk: ..."``) and diverging weights (``FloatingPointError``:
    ``"the agent's weights diverged (...)"``). Other errors are bugs and propagate.
    """
    try:
        method(*args)
    except FloatingPointError as error:
        return f"the agent's weights diverged ({error})"
    except RuntimeError as error:
        if type(error) is not RuntimeError and not isinstance(error, WalkerError):
            raise
        return f"cannot walk: {error}"
    return ""


def _log(agent: Any, name: str) -> list[dict[str, Any]]:
    # Before its first fit an agent has no logs yet.
    return getattr(agent, name, None) or []


def train_in_batches(
    agent: Any,
    walker: StrideWalker,
    n_strides: int,
    *,
    on_batch: Callable[[Batch], str | None] | None = None,
) -> tuple[tuple[Mapping[str, Any], ...], str]:
    """Train ``agent`` on ``walker`` for ``n_strides`` learning strides, one batch at a time.

    Each batch is one ``agent.fit(walker, size)`` call (one iteration: ``size`` exploring strides,
    then a weight update) with ``size = agent.batch_size``, the last one shorter if that does not
    divide ``n_strides``; the agent continues across calls. After every batch ``on_batch`` sees
    it (:class:`Batch`); a non-empty string it returns stops the training with that reason. A
    documented failure (:func:`agent_call`) stops it too, after the hook has seen the batch.

    Args:
        agent: a ``learning.HarmonicQAgent`` (or a learner with its ``fit``, ``batch_size``,
            ``stride_log_`` and ``iteration_log_``).
        walker: the walker to learn on.
        n_strides: learning strides (0: no training).
        on_batch: called after every batch; returns a stop reason, or ``""``/``None`` to go on.

    Returns:
        The agent's iteration-log entries of this training, and the stop reason (``""`` if it
        walked every stride).
    """
    strides_before = len(_log(agent, "stride_log_"))
    iterations_before = len(_log(agent, "iteration_log_"))
    done = recorded = 0
    reason = ""
    while done < n_strides and not reason:
        size = min(int(agent.batch_size), n_strides - done)
        iterations = len(_log(agent, "iteration_log_"))
        failure = agent_call(agent.fit, walker, size)
        done += size
        new = _log(agent, "stride_log_")[strides_before + recorded :]
        recorded += len(new)
        logged = _log(agent, "iteration_log_")
        batch = Batch(
            strides_done=done,
            strides_total=n_strides,
            strides=new,
            iteration=logged[-1] if len(logged) > iterations else None,
            failure=failure,
        )
        stop = on_batch(batch) if on_batch is not None else None
        reason = failure or stop or ""
    return tuple(_log(agent, "iteration_log_")[iterations_before:]), reason


def naive_evaluation(agent: Any) -> Callable[[Any, int], list[dict[str, Any]]]:
    """The default naive evaluation of :func:`train_and_evaluate` for ``agent``.

    An unfitted ``HarmonicQAgent`` with ``agent``'s representation and tuned phases walks the
    strides greedily: its greedy action is 0, the naive impedance, with the same warm-up as the
    learned agent's evaluation (also after a fall) and the same log entries.
    """

    def evaluate(walker: StrideWalker, n_strides: int) -> list[dict[str, Any]]:
        naive = HarmonicQAgent(representation=agent.representation, phases=agent.phases)
        return naive.evaluate(walker, n_strides)

    return evaluate


def train_and_evaluate(
    agent: Any,
    subject: Any,
    *,
    strides: int,
    eval_strides: int,
    train_seed: int,
    eval_seed: int,
    on_batch: Callable[[Batch], str | None] | None = None,
    naive: Callable[[Any, int], Any] | None = None,
    walker_factory: Callable[..., Any] | None = None,
) -> SessionResult:
    """Train ``agent`` on ``subject``, then evaluate it and the naive controller alike.

    1. Train on a walker with ``train_seed`` for ``strides`` learning strides
       (:func:`train_in_batches`, with ``on_batch``).
    2. Unless the training stopped early, walk ``eval_strides`` greedy strides of the learned
       agent (``agent.evaluate``: no exploration, no learning) on a fresh walker with
       ``eval_seed``.
    3. Always walk the naive controller, ``naive(walker, eval_strides)``, on another fresh
       walker with ``eval_seed``: the same gait noise as step 2.

    Args:
        agent: the learner (see :func:`train_in_batches`), with ``evaluate(walker, n)``.
        subject: a ``cohort.Subject``.
        strides: learning strides (0: evaluate the agent as it is).
        eval_strides: evaluation strides per controller (>= 1).
        train_seed: seed of the training walker's gait noise.
        eval_seed: seed of both evaluation walkers' gait noise.
        on_batch: see :func:`train_in_batches`.
        naive: walks the naive controller on the walker it is given for the strides asked and
            returns what it recorded; default :func:`naive_evaluation` of ``agent``.
        walker_factory: builds each walker as ``walker_factory(subject, seed=...)``; default
            :class:`gait.Walker` (a ``WalkerError`` it raises means the subject cannot walk).

    Returns:
        The session (:class:`SessionResult`).

    Raises:
        gait.WalkerError: the training walker cannot walk the subject (nothing was walked).
    """
    (checkpoint,), naive_result, naive_error = train_at_checkpoints(
        agent,
        subject,
        checkpoints=[strides],
        eval_strides=eval_strides,
        train_seed=train_seed,
        eval_seed=eval_seed,
        on_batch=on_batch,
        naive=naive,
        walker_factory=walker_factory,
    )
    return SessionResult(
        iterations=checkpoint.iterations,
        reason=checkpoint.reason,
        train_s=checkpoint.train_s,
        learned=checkpoint.learned,
        naive=naive_result,
        naive_error=naive_error,
    )


@dataclass(frozen=True, slots=True)
class Checkpoint:
    """One checkpoint of :func:`train_at_checkpoints`: the agent after ``strides`` strides.

    Attributes:
        strides: the learning strides asked for up to this checkpoint.
        strides_walked: learning strides walked up to it (fewer once the training stopped).
        iterations: the agent's ``iteration_log_`` entries up to it.
        reason: ``""``, or why this checkpoint has no evaluation: the training stopped before it
            (the stop's reason), or its evaluation failed as in :func:`train_and_evaluate`.
        learned: the evaluation strides of the agent at this checkpoint, or ``None``.
        train_s: wall time of the training up to this checkpoint, s (the hook's time included,
            the evaluations' not).
    """

    strides: int
    strides_walked: int
    iterations: tuple[Mapping[str, Any], ...]
    reason: str
    learned: tuple[Mapping[str, Any], ...] | None
    train_s: float


def train_at_checkpoints(
    agent: Any,
    subject: Any,
    *,
    checkpoints: Sequence[int],
    eval_strides: int,
    train_seed: int,
    eval_seed: int,
    on_batch: Callable[[Batch], str | None] | None = None,
    naive: Callable[[Any, int], Any] | None = None,
    walker_factory: Callable[..., Any] | None = None,
) -> tuple[tuple[Checkpoint, ...], Any, str]:
    """Train once and evaluate the agent at every checkpoint: :func:`train_and_evaluate` for
    each budget in ``checkpoints``, at the cost of the largest.

    The training walks one walker with ``train_seed`` up to the largest checkpoint; at each
    checkpoint (in increasing order) the agent walks ``eval_strides`` greedy strides on a fresh
    walker with ``eval_seed``, then training goes on. Training is the same whatever the total
    (whole batches, one ``fit`` per batch), and an agent's ``evaluate`` draws no random numbers
    and leaves its learning state alone, so each checkpoint's strides, iterations and evaluation
    are those of a training of exactly that budget from scratch (tested for harmonic_q, cmaes,
    expert_rules and bayesopt in ``tests/protocols/test_step_budget.py``).
    The naive controller is walked once (its evaluation is the same for every budget).

    Args:
        checkpoints: learning-stride budgets, each a multiple of ``agent.batch_size`` (any
            order; the result follows it).
        Others: as for :func:`train_and_evaluate`.

    Returns:
        The checkpoints (in the order given), the naive evaluation's result (``None`` if its
        walker cannot walk) and its error (``""`` or ``"cannot walk for the naive evaluation:
        ..."``).

    Raises:
        gait.WalkerError: the training walker cannot walk the subject (nothing was walked).
    """
    make_walker = Walker if walker_factory is None else walker_factory
    walker = make_walker(subject, seed=train_seed)
    walked = 0

    def count(batch: Batch) -> str | None:
        nonlocal walked
        walked += len(batch.strides)
        return on_batch(batch) if on_batch is not None else None

    results: dict[int, Checkpoint] = {}
    iterations: list[Mapping[str, Any]] = []
    done, stop, train_s = 0, "", 0.0
    for budget in sorted(set(checkpoints)):
        if not stop:  # (a 0-stride segment trains nothing)
            started = time.perf_counter()
            new, stop = train_in_batches(agent, walker, budget - done, on_batch=count)
            train_s += time.perf_counter() - started
            iterations.extend(new)
            done = budget
        reason, learned = stop, None
        if not reason:
            reason, learned = _evaluate(agent, make_walker, subject, eval_seed, eval_strides)
        results[budget] = Checkpoint(budget, walked, tuple(iterations), reason, learned, train_s)
    naive_result, naive_error = _evaluate_naive(
        agent, naive, make_walker, subject, eval_seed, eval_strides
    )
    return tuple(results[b] for b in checkpoints), naive_result, naive_error


def _evaluate(
    agent: Any, make_walker: Callable[..., Any], subject: Any, eval_seed: int, eval_strides: int
) -> tuple[str, tuple[Mapping[str, Any], ...] | None]:
    """The agent's greedy evaluation on a fresh walker: ``(reason, strides)``."""
    try:
        eval_walker = make_walker(subject, seed=eval_seed)
    except WalkerError as error:
        return f"cannot walk for the evaluation: {error}", None
    walked: list[Mapping[str, Any]] = []
    reason = agent_call(lambda: walked.extend(agent.evaluate(eval_walker, eval_strides)))
    return reason, None if reason else tuple(walked)


def _evaluate_naive(
    agent: Any,
    naive: Callable[[Any, int], Any] | None,
    make_walker: Callable[..., Any],
    subject: Any,
    eval_seed: int,
    eval_strides: int,
) -> tuple[Any, str]:
    """The naive controller's evaluation on a fresh walker: ``(result, error)``."""
    walk_naive = naive_evaluation(agent) if naive is None else naive
    try:
        return walk_naive(make_walker(subject, seed=eval_seed), eval_strides), ""
    except WalkerError as error:
        return None, f"cannot walk for the naive evaluation: {error}"
