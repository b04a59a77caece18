"""Job functions: one pure function per protocol kind, ``(design entry, seed) -> plain data``.

A job builds its own walkers and agent from its entry, never reads global state, and returns
JSON-ready plain data (dicts, lists, str, int, float, bool), so any executor can run it and the
result does not depend on where it ran. Every job returns a dict with the keys

* ``sessions``: rows of ``sessions.csv``;
* ``strides``: columns of ``strides.parquet`` (``{name: [values]}``);
* ``learning_curves``, ``knee_curves``, ``targets``: rows of those tables;
* ``strides_walked``, ``discontinued`` (bool) and ``reason``;

and the pretraining job also ``pretraining`` (rows of ``pretraining.csv``) and ``agent`` (the
pretrained agent's files, base64). Rows carry arm *codes* only: the arm an entry stands for
never leaves the job.

Both arms of a study are measured alike: per-stride RMSE with :func:`gait.metrics.knee_rmse_deg`
on the stride's (101,) prosthetic-knee curve (NaN for a stride that fell, as the agent logs it),
the same discontinuation rule checked after every learning batch, and the state features and
stage cost of the agent's own :class:`learning.representation.StrideRepresentation`.
"""

from __future__ import annotations

import base64
import math
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gait import PHASES, Walker, WalkerError
from gait.cycle import CYCLE_POINTS
from gait.metrics import knee_rmse_deg
from gait.targets import contralateral_knee_deg, normative_knee_deg
from learning.representation import state_width
from learning.session import Batch, train_and_evaluate, train_in_batches
from learning.strides import stride_fell
from protocols.design import (
    CrossoverArmEntry,
    Job,
    PretrainedRunEntry,
    PretrainEntry,
    RepresentationEntry,
    RunSettings,
    StepBudgetEntry,
    SubjectPlan,
)
from protocols.outcomes import convergence, outcome_strides, window_mean


def parameter_phases(phases: Sequence[str]) -> tuple[str, ...]:
    """Phases whose impedance goes into ``strides.parquet``: swing extension and those tuned."""
    wanted = {"swe", *phases}
    return tuple(p for p in PHASES if p in wanted)


# ------------------------------------------------------------------------------ session logs
class SessionLog:
    """The strides of one session as they are walked, and what is computed from them.

    Args:
        target_deg: the session's target curve, shape ``(101,)``.
        phases: phases whose impedance is recorded.
        width: number of state columns (NaN-padded).
    """

    def __init__(self, target_deg: np.ndarray, phases: Sequence[str], width: int) -> None:
        self.target_deg = target_deg
        self.phases = tuple(phases)
        self.width = width
        self.rows: list[dict[str, Any]] = []
        self.curves: list[np.ndarray] = []
        self.fell: list[bool] = []
        self.diverged: list[bool] = []

    def __len__(self) -> int:
        return len(self.rows)

    def add(
        self,
        *,
        curve_deg: np.ndarray,
        fell: bool,
        diverged: bool,
        speed_m_s: float,
        duration_s: float,
        knee: Mapping[str, Any],
        exploring: bool,
        state: Sequence[float] | None,
        cost: float,
        extra: Mapping[str, Any] | None = None,
    ) -> None:
        """Record one stride."""
        curve = np.asarray(curve_deg, dtype=float)
        rmse = math.nan if fell else _float(knee_rmse_deg(curve, self.target_deg))
        row: dict[str, Any] = {
            "stride": len(self.rows),
            "knee_rmse_deg": rmse,
            "fell": bool(fell),
            "cost": _float(cost),
            "speed_m_s": _float(speed_m_s),
            "duration_s": _float(duration_s),
        }
        for phase in self.phases:
            impedance = knee[phase]
            row[f"{phase}_stiffness_nm_per_rad"] = _float(impedance.stiffness_nm_per_rad)
            row[f"{phase}_equilibrium_deg"] = _float(impedance.equilibrium_deg)
            row[f"{phase}_damping_nms_per_rad"] = _float(impedance.damping_nms_per_rad)
        row["exploring"] = bool(exploring)
        if extra:
            row.update(extra)
        values = [] if state is None else [_float(v) for v in np.ravel(state)]
        values += [math.nan] * (self.width - len(values))
        for i, value in enumerate(values[: self.width]):
            row[f"state_{i}"] = value
        self.rows.append(row)
        self.curves.append(curve)
        self.fell.append(bool(fell))
        self.diverged.append(bool(diverged))

    def add_record(self, record: Any, *, state: Sequence[float] | None, cost: float) -> None:
        """Record a ``gait.StrideRecord`` walked with the naive controller.

        As for the agent's strides, a stride whose curve is not finite counts as a fall.
        """
        self.add(
            curve_deg=record.prosthetic_knee_deg,
            fell=stride_fell(record),
            diverged=record.diverged,
            speed_m_s=record.speed_m_s,
            duration_s=record.duration_s,
            knee=record.knee,
            exploring=False,
            state=state,
            cost=cost,
        )

    def add_agent_row(
        self, entry: Mapping[str, Any], extra: Mapping[str, Any] | None = None
    ) -> None:
        """Record one stride of the agent's ``stride_log_`` or ``evaluate`` output."""
        fell = bool(entry["fell"])
        duration_s = float(entry["duration_s"])
        self.add(
            curve_deg=entry["curve_deg"],
            fell=fell,
            # The walker marks a diverged stride as fallen with no duration.
            diverged=bool(entry.get("diverged", fell and not math.isfinite(duration_s))),
            speed_m_s=entry["speed_m_s"],
            duration_s=duration_s,
            knee=entry["knee"],
            exploring=bool(entry["exploring"]),
            state=entry["state"],
            cost=entry["cost"],
            extra=extra,
        )

    def stop_reason(self, max_consecutive_falls: int, max_divergences: int) -> str:
        """Why the session must stop now (``""``: it may go on)."""
        divergences = sum(self.diverged)
        if divergences >= max_divergences:
            return f"the simulation diverged {divergences} time(s)"
        run = longest = 0
        for fell in self.fell:
            run = run + 1 if fell else 0
            longest = max(longest, run)
        if longest >= max_consecutive_falls:
            return f"{longest} consecutive falls"
        return ""

    def outcome(self, window: int, start: int = 0) -> dict[str, float]:
        """``knee_rmse_deg`` and ``speed_m_s``: means over the last ``window`` non-fallen strides
        from stride ``start`` on."""
        rmse = [row["knee_rmse_deg"] for row in self.rows[start:]]
        speed = [row["speed_m_s"] for row in self.rows[start:]]
        fell = self.fell[start:]
        return {
            "knee_rmse_deg": window_mean(rmse, fell, window),
            "speed_m_s": window_mean(speed, fell, window),
        }

    def knee_curve(self, window: int, start: int = 0) -> list[dict[str, Any]]:
        """Mean and SD of the knee curve over the outcome strides, one row per cycle percent."""
        chosen = [start + int(i) for i in outcome_strides(self.fell[start:], window)]
        curves = (
            np.array([self.curves[i] for i in chosen])
            if chosen
            else np.full((0, CYCLE_POINTS), 0.0)
        )
        n = len(chosen)
        mean = curves.mean(axis=0) if n else np.full(CYCLE_POINTS, np.nan)
        sd = curves.std(axis=0, ddof=1) if n > 1 else np.full(CYCLE_POINTS, np.nan)
        return [
            {
                "cycle_pct": pct,
                "knee_mean_deg": _float(mean[pct]),
                "knee_sd_deg": _float(sd[pct]),
                "n_strides": n,
            }
            for pct in range(CYCLE_POINTS)
        ]

    def columns(self, identity: Mapping[str, Any]) -> dict[str, list[Any]]:
        """The strides as columns, each row prefixed with ``identity`` (subject, session, ...)."""
        if not self.rows:
            return {}
        names = [*identity, *self.rows[0]]
        return {
            name: [identity[name] if name in identity else row[name] for row in self.rows]
            for name in names
        }


def _float(value: Any) -> float:
    return float(value)


def _merge_columns(parts: Sequence[dict[str, list[Any]]]) -> dict[str, list[Any]]:
    merged: dict[str, list[Any]] = {}
    for part in parts:
        for name, values in part.items():
            merged.setdefault(name, []).extend(values)
    return merged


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
        from learning.representation import StrideRepresentation
        from learning.strides import FALL_COST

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
    from learning import HarmonicQAgent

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


def exploration_safety(block: Any) -> Any:
    """The ``learning.safety.SafetyRule`` of a ``learning.safety`` block (None if disabled)."""
    from learning.safety import SafetyRule

    if not block.enabled:
        return None
    return SafetyRule(
        trust_radius=block.trust_radius,
        growth_per_100_strides=block.growth_per_100_strides,
        max_radius=float("inf") if block.max_radius is None else block.max_radius,
        fall_setback_strides=block.fall_setback_strides,
        max_step=block.max_step,
    )


def save_agent(agent: Any) -> dict[str, str]:
    """The agent's saved files as ``{file name: base64 text}`` (plain data, no pickle)."""
    with tempfile.TemporaryDirectory(prefix="kneestudy-agent-") as folder:
        agent.save(Path(folder) / "agent.npz")
        return {
            path.name: base64.b64encode(path.read_bytes()).decode("ascii")
            for path in sorted(Path(folder).iterdir())
        }


def load_agent(files: Mapping[str, str], *, seed: int | None = None) -> Any:
    """The agent :func:`save_agent` saved, ready to continue learning (``warm_start``).

    Args:
        files: what :func:`save_agent` returned.
        seed: reseed the agent's exploration noise with this ``random_state``
            (``HarmonicQAgent.load(..., random_state=seed)``); None keeps the saved stream.
    """
    from learning import HarmonicQAgent

    with tempfile.TemporaryDirectory(prefix="kneestudy-agent-") as folder:
        for name, text in files.items():
            (Path(folder) / name).write_bytes(base64.b64decode(text))
        return HarmonicQAgent.load(Path(folder) / "agent.npz", warm_start=True, random_state=seed)


def train(
    agent: Any,
    walker: Walker,
    n_strides: int,
    log: SessionLog,
    settings: RunSettings,
    *,
    extra: Mapping[str, Any] | None = None,
) -> tuple[tuple[Mapping[str, Any], ...], str]:
    """Train ``agent`` on ``walker`` for ``n_strides`` (whole batches), recording into ``log``.

    The batches of :func:`learning.session.train_in_batches`; after each, its strides go into
    ``log`` and the protocol's discontinuation rule (``safety``) may stop the session.

    Returns:
        The agent's iteration-log entries of this training and the stop reason (``""`` if it
        walked every stride).
    """
    whole = n_strides // settings.learning.batch_size * settings.learning.batch_size
    return train_in_batches(agent, walker, whole, on_batch=_recorder(log, settings, extra))


def _recorder(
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


def learning_curve_rows(
    iterations: Sequence[Mapping[str, Any]],
    log: SessionLog,
    *,
    batch_size: int,
    first_bellman_error: float,
    start: int = 0,
) -> list[dict[str, Any]]:
    """Rows of ``learning_curves.csv`` for one session's iterations.

    ``mean_rmse_deg`` is recomputed from the session's strides (non-fallen), so both tables use
    one RMSE definition; iteration ``i`` covers the session's strides ``start + (i-1) K_b ..``.
    """
    rows = []
    for i, iteration in enumerate(iterations, start=1):
        lo, hi = start + (i - 1) * batch_size, start + i * batch_size
        rmse = [
            row["knee_rmse_deg"]
            for row, fell in zip(log.rows[lo:hi], log.fell[lo:hi], strict=True)
            if not fell and math.isfinite(row["knee_rmse_deg"])
        ]
        be = _float(iteration["bellman_error"])
        rows.append(
            {
                "iteration": i,
                "strides_seen": int(iteration["strides_seen"]),
                "bellman_error": be,
                "bellman_error_normalised": be / first_bellman_error
                if first_bellman_error
                else math.nan,
                "delta_be_pct": _float(iteration.get("delta_be_pct", math.nan)),
                "delta_be_paper_pct": _float(iteration.get("delta_be_paper_pct", math.nan)),
                "trust_radius": _float(iteration.get("trust_radius", math.inf)),
                "mean_rmse_deg": float(np.mean(rmse)) if rmse else math.nan,
            }
        )
    return rows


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


def _target_rows(subject_id: str, target_deg: np.ndarray | None) -> list[dict[str, Any]]:
    values = np.full(CYCLE_POINTS, np.nan) if target_deg is None else target_deg
    return [
        {"subject_id": subject_id, "cycle_pct": pct, "knee_deg": _float(values[pct])}
        for pct in range(CYCLE_POINTS)
    ]


def _agent_target(target: str, curve: np.ndarray) -> np.ndarray | None:
    """What the agent is given: ``None`` for the normative curve (its default)."""
    return None if target == "normative" else curve


# ------------------------------------------------------------------------------ job results
def _result(
    *,
    sessions: list[dict[str, Any]],
    strides: list[dict[str, list[Any]]],
    learning_curves: list[dict[str, Any]],
    knee_curves: list[dict[str, Any]],
    targets: list[dict[str, Any]],
    reason: str,
) -> dict[str, Any]:
    columns = _merge_columns(strides)
    walked = len(next(iter(columns.values()))) if columns else 0
    return {
        "sessions": sessions,
        "strides": columns,
        "learning_curves": learning_curves,
        "knee_curves": knee_curves,
        "targets": targets,
        "strides_walked": walked,
        "discontinued": bool(reason),
        "reason": reason,
    }


def _session_row(
    plan: SubjectPlan,
    *,
    session: int,
    period: int,
    arm_code: str,
    log: SessionLog | None,
    outcome: Mapping[str, float] | None,
    reason: str,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    row: dict[str, Any] = {
        "subject_id": plan.subject_id,
        "session": session,
        "period": period,
        "sequence": plan.sequence,
        "arm_code": arm_code,
        "strides": 0 if log is None else len(log),
        "falls": 0 if log is None else int(sum(log.fell)),
        "knee_rmse_deg": math.nan if outcome is None else outcome["knee_rmse_deg"],
        "speed_m_s": math.nan if outcome is None else outcome["speed_m_s"],
        "discontinued": bool(reason),
        "discontinuation_reason": reason,
    }
    if extra:
        row.update(extra)
    return row


def _identified(rows: list[dict[str, Any]], identity: Mapping[str, Any]) -> list[dict[str, Any]]:
    return [{**identity, **row} for row in rows]


def _not_walked(
    plan: SubjectPlan,
    *,
    sessions: Sequence[int],
    arm_code: str,
    reason: str,
    target: np.ndarray | None = None,
    extra: Mapping[str, Any] | None = None,
    crossover: bool = False,
) -> dict[str, Any]:
    """The result of a job that could not walk: one discontinued row per session, no data.

    ``crossover`` sessions are also their periods; other kinds have one period.
    """
    rows = [
        _session_row(
            plan,
            session=session,
            period=session if crossover else 1,
            arm_code=arm_code,
            log=None,
            outcome=None,
            reason=reason,
            extra=extra,
        )
        for session in sessions
    ]
    return _result(
        sessions=rows,
        strides=[],
        learning_curves=[],
        knee_curves=[],
        targets=_target_rows(plan.subject_id, target),
        reason=reason,
    )


def _trained_session_result(
    plan: SubjectPlan,
    *,
    row: dict[str, Any],
    log: SessionLog,
    identity: Mapping[str, Any],
    iterations: Sequence[Mapping[str, Any]],
    batch_size: int,
    knee_curves: list[dict[str, Any]],
    target: np.ndarray,
    reason: str,
) -> dict[str, Any]:
    """The result of a job that trained one session: its row, strides and learning curve."""
    first_be = float(iterations[0]["bellman_error"]) if iterations else math.nan
    return _result(
        sessions=[row],
        strides=[log.columns(identity)],
        learning_curves=_identified(
            learning_curve_rows(
                iterations, log, batch_size=batch_size, first_bellman_error=first_be
            ),
            identity,
        ),
        knee_curves=_identified(knee_curves, identity),
        targets=_target_rows(plan.subject_id, target),
        reason=reason,
    )


# ------------------------------------------------------------------------- the job functions
def crossover_arm(entry: CrossoverArmEntry, seed: int) -> dict[str, Any]:
    """All sessions of one subject in one crossover arm.

    The agent arm keeps one agent across its days, each day continuing where the last one
    stopped; the naive arm walks with the naive controller. Each day is a fresh walker on the
    subject's gait noise with ``day`` = session. After a discontinuation the arm's later
    sessions are recorded as not walked.
    """
    plan, settings = entry.subject, entry.settings
    learning, outcome = settings.learning, settings.outcome
    phases = parameter_phases(learning.phases)
    width = state_width([learning.representation], learning.n_harmonics)
    sessions, strides, curves_rows, knee_rows = [], [], [], []
    try:
        target = target_curve(plan, outcome.target)
    except WalkerError as error:
        return _not_walked(
            plan,
            sessions=entry.sessions,
            arm_code=entry.arm_code,
            reason=f"cannot walk: {error}",
            crossover=True,
        )
    agent = None
    if entry.arm == "rl":
        agent = make_agent(settings, seed=seed, target_deg=_agent_target(outcome.target, target))
    first_be = math.nan
    stopped = ""
    for session in entry.sessions:
        identity = {"subject_id": plan.subject_id, "session": session, "arm_code": entry.arm_code}
        if stopped:
            sessions.append(
                _session_row(
                    plan,
                    session=session,
                    period=session,
                    arm_code=entry.arm_code,
                    log=None,
                    outcome=None,
                    reason=f"not walked: {stopped}",
                )
            )
            continue
        log = SessionLog(target, phases, width)
        try:
            walker = Walker(plan.subject, seed=plan.walker_seed, day=session)
        except WalkerError as error:
            stopped = f"cannot walk on day {session}: {error}"
            sessions.append(
                _session_row(
                    plan,
                    session=session,
                    period=session,
                    arm_code=entry.arm_code,
                    log=None,
                    outcome=None,
                    reason=stopped,
                )
            )
            continue
        if agent is not None:
            iterations, reason = train(agent, walker, entry.strides_per_session, log, settings)
            if iterations and not math.isfinite(first_be):
                first_be = float(iterations[0]["bellman_error"])
            curves_rows += _identified(
                learning_curve_rows(
                    iterations, log, batch_size=learning.batch_size, first_bellman_error=first_be
                ),
                identity,
            )
        else:
            reason = walk_naive(
                walker,
                entry.strides_per_session,
                log,
                settings,
                representation=learning.representation,
            )
        if reason:
            stopped = f"day {session}: {reason}"
        sessions.append(
            _session_row(
                plan,
                session=session,
                period=session,
                arm_code=entry.arm_code,
                log=log,
                outcome=log.outcome(outcome.window_strides),
                reason=reason,
            )
        )
        strides.append(log.columns(identity))
        knee_rows += _identified(log.knee_curve(outcome.window_strides), identity)
    return _result(
        sessions=sessions,
        strides=strides,
        learning_curves=curves_rows,
        knee_curves=knee_rows,
        targets=_target_rows(plan.subject_id, target),
        reason=stopped,
    )


def pretrain(entry: PretrainEntry, seed: int) -> dict[str, Any]:
    """Pretrain one agent on the pool, round-robin: one learning batch per subject in turn.

    Pool subjects who cannot walk are left out (a ``pretraining.csv`` row says so); a subject
    whose walk triggers the safety rule stops contributing. The result carries the agent.
    """
    settings = entry.settings
    learning, outcome = settings.learning, settings.outcome
    batch = learning.batch_size
    phases = parameter_phases(learning.phases)
    width = state_width([learning.representation], learning.n_harmonics)
    targets: list[dict[str, Any]] = []
    members: list[tuple[SubjectPlan, Walker, SessionLog, np.ndarray]] = []
    log_rows: list[dict[str, Any]] = []
    for plan in entry.pool:
        try:
            target = target_curve(plan, outcome.target)
            walker = Walker(plan.subject, seed=plan.walker_seed)
        except WalkerError as error:
            targets += _target_rows(plan.subject_id, None)
            log_rows.append(_pool_row(plan, 0, None, None, f"left out, cannot walk: {error}"))
            continue
        targets += _target_rows(plan.subject_id, target)
        members.append((plan, walker, SessionLog(target, phases, width), target))
    if not members:
        return {
            **_result(
                sessions=[],
                strides=[],
                learning_curves=[],
                knee_curves=[],
                targets=targets,
                reason="no pool subject could walk",
            ),
            "pretraining": log_rows,
            "agent": None,
        }
    agent = make_agent(settings, seed=seed, target_deg=_agent_target(outcome.target, members[0][3]))
    active = list(range(len(members)))
    stopped: dict[int, str] = {}
    iteration = 0
    for _round in range(entry.strides_per_subject // batch):
        for m in list(active):
            plan, walker, log, target = members[m]
            if outcome.target != "normative":
                agent.set_params(target_deg=target)
            iterations, reason = train(agent, walker, batch, log, settings)
            for record in iterations:
                iteration += 1
                log_rows.append(_pool_row(plan, iteration, record, log, "", batch))
            if reason:
                log_rows.append(_pool_row(plan, iteration, None, log, f"stopped: {reason}"))
                stopped[m] = reason
                active.remove(m)
        if not active:
            break
    walked = sum(len(member[2]) for member in members)
    reason = (
        ""
        if active
        else "every pool subject stopped: "
        + "; ".join(f"{members[m][0].subject_id}: {why}" for m, why in stopped.items())
    )
    result = _result(
        sessions=[], strides=[], learning_curves=[], knee_curves=[], targets=targets, reason=reason
    )
    result["strides_walked"] = walked
    result["pretraining"] = log_rows
    result["agent"] = save_agent(agent) if walked else None
    return result


def _pool_row(
    plan: SubjectPlan,
    iteration: int,
    record: Mapping[str, Any] | None,
    log: SessionLog | None,
    note: str,
    batch: int = 0,
) -> dict[str, Any]:
    """A row of ``pretraining.csv``: one iteration on one pool subject, or a note about it."""
    recent = []
    if log is not None and record is not None:
        rows, falls = log.rows[-batch:], log.fell[-batch:]
        recent = [row["knee_rmse_deg"] for row, fell in zip(rows, falls, strict=True) if not fell]
    return {
        "iteration": iteration,
        "subject_id": plan.subject_id,
        "strides_seen": 0 if record is None else int(record["strides_seen"]),
        "bellman_error": math.nan if record is None else _float(record["bellman_error"]),
        "subject_strides": 0 if log is None else len(log),
        "subject_falls": 0 if log is None else int(sum(log.fell)),
        "mean_rmse_deg": float(np.nanmean(recent)) if recent else math.nan,
        "note": note,
    }


def pretrained_run(
    entry: PretrainedRunEntry, seed: int, pretrained: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """One test subject trained for the budget from the pretrained agent or from scratch.

    Args:
        entry: the run.
        seed: the agent's exploration seed (the same for both runs of the subject).
        pretrained: the result of the ``pretrain`` job (needed for ``init: pretrained``).
    """
    plan, settings = entry.subject, entry.settings
    learning, outcome = settings.learning, settings.outcome
    condition = {"init": entry.init, "budget_strides": entry.budget_strides}

    def not_run(reason: str, target: np.ndarray | None) -> dict[str, Any]:
        return _not_walked(
            plan,
            sessions=[entry.session],
            arm_code="",
            reason=reason,
            target=target,
            extra={**condition, "converged_stride": entry.budget_strides, "converged": False},
        )

    try:
        target = target_curve(plan, outcome.target)
        walker = Walker(plan.subject, seed=plan.walker_seed)
    except WalkerError as error:
        return not_run(f"cannot walk: {error}", None)
    if entry.init == "pretrained":
        files = None if pretrained is None else pretrained.get("agent")
        if not files:
            return not_run("pretraining failed: no pretrained agent", target)
        # Reseeded from this job's seed: without it every test subject would continue the
        # pretraining's exploration stream and draw the same noise. The scratch run of the
        # subject has the same seed (and walker seed), so the pair shares its random numbers.
        agent = load_agent(files, seed=seed)
        if outcome.target != "normative":
            agent.set_params(target_deg=target)
    else:
        agent = make_agent(settings, seed=seed, target_deg=_agent_target(outcome.target, target))
    phases = parameter_phases(learning.phases)
    log = SessionLog(target, phases, state_width([learning.representation], learning.n_harmonics))
    identity = {
        "subject_id": plan.subject_id,
        "session": entry.session,
        "arm_code": "",
        "init": entry.init,
    }
    iterations, reason = train(agent, walker, entry.budget_strides, log, settings)
    rmse = [row["knee_rmse_deg"] for row in log.rows]
    settled = convergence(
        rmse, log.fell, window=entry.convergence.window, tolerance=entry.convergence.tolerance
    )
    converged_stride = settled.converged_stride if settled.converged else entry.budget_strides
    row = _session_row(
        plan,
        session=entry.session,
        period=1,
        arm_code="",
        log=log,
        outcome=log.outcome(outcome.window_strides),
        reason=reason,
        extra={**condition, "converged_stride": converged_stride, "converged": settled.converged},
    )
    return _trained_session_result(
        plan,
        row=row,
        log=log,
        identity=identity,
        iterations=iterations,
        batch_size=learning.batch_size,
        knee_curves=log.knee_curve(outcome.window_strides),
        target=target,
        reason=reason,
    )


def step_budget_run(entry: StepBudgetEntry, seed: int) -> dict[str, Any]:
    """Train for the budget, then evaluate greedily on a fresh walker; the naive controller is
    evaluated on a walker with the same noise seed for ``rmse_naive_deg``.

    The session is :func:`learning.session.train_and_evaluate`'s; the protocol adds its
    discontinuation rule, records every stride (``phase`` ``train`` or ``eval``) and walks the
    naive reference with the naive controller itself (:func:`walk_naive`).
    """
    plan, settings = entry.subject, entry.settings
    learning, outcome = settings.learning, settings.outcome
    condition = {"budget_strides": entry.budget_strides, "eval_strides": entry.eval_strides}

    def not_walked(error: WalkerError) -> dict[str, Any]:
        return _not_walked(
            plan,
            sessions=[entry.session],
            arm_code="",
            reason=f"cannot walk: {error}",
            extra={**condition, "rmse_naive_deg": math.nan},
        )

    try:
        target = target_curve(plan, outcome.target)
    except WalkerError as error:
        return not_walked(error)
    phases = parameter_phases(learning.phases)
    width = state_width([learning.representation], learning.n_harmonics)
    log = SessionLog(target, phases, width)
    naive = SessionLog(target, phases, width)
    agent = make_agent(settings, seed=seed, target_deg=_agent_target(outcome.target, target))
    try:
        session = train_and_evaluate(
            agent,
            plan.subject,
            strides=entry.budget_strides // learning.batch_size * learning.batch_size,
            eval_strides=entry.eval_strides,
            train_seed=plan.walker_seed,
            eval_seed=plan.eval_seed,
            on_batch=_recorder(log, settings, {"phase": "train"}),
            naive=lambda walker, n_strides: walk_naive(
                walker,
                n_strides,
                naive,
                settings,
                representation=learning.representation,
                check_safety=False,
            ),
        )
    except WalkerError as error:
        return not_walked(error)
    iterations, reason = session.iterations, session.reason
    trained = len(log)
    for stride in session.learned or ():
        log.add_agent_row(stride, {"phase": "eval"})
    evaluated = None if reason else log.outcome(entry.eval_strides, start=trained)
    rmse_naive = (
        math.nan if session.naive_error else naive.outcome(entry.eval_strides)["knee_rmse_deg"]
    )
    identity = {
        "subject_id": plan.subject_id,
        "session": entry.session,
        "arm_code": "",
        "budget_strides": entry.budget_strides,
    }
    row = _session_row(
        plan,
        session=entry.session,
        period=1,
        arm_code="",
        log=log,
        outcome=evaluated,
        reason=reason,
        extra={**condition, "rmse_naive_deg": rmse_naive},
    )
    return _trained_session_result(
        plan,
        row=row,
        log=log,
        identity=identity,
        iterations=iterations,
        batch_size=learning.batch_size,
        knee_curves=log.knee_curve(entry.eval_strides, start=trained)
        if evaluated is not None
        else [],
        target=target,
        reason=reason,
    )


def representation_run(entry: RepresentationEntry, seed: int) -> dict[str, Any]:
    """Train one representation; record BE curves, ΔBE% (Table II) and the tracking outcome."""
    plan, settings = entry.subject, entry.settings
    learning, outcome = settings.learning, settings.outcome
    condition: dict[str, Any] = {"representation": entry.representation}
    be_missing = {
        "delta_be_pct": math.nan,
        "be_heldout": math.nan,
        "be_no_control_heldout": math.nan,
        "delta_be_paper_pct": math.nan,
        "be_initial": math.nan,
        "be_final": math.nan,
        "iterations": 0,
        "iterations_to_convergence": math.nan,
    }
    try:
        target = target_curve(plan, outcome.target)
        walker = Walker(plan.subject, seed=plan.walker_seed)
    except WalkerError as error:
        return _not_walked(
            plan,
            sessions=[entry.session],
            arm_code="",
            reason=f"cannot walk: {error}",
            extra={**condition, **be_missing},
        )
    agent = make_agent(
        settings,
        seed=seed,
        target_deg=_agent_target(outcome.target, target),
        representation=entry.representation,
    )
    phases = parameter_phases(learning.phases)
    # Every representation's rows have the same columns: pad to the widest of the two.
    width = state_width(("fourier", "time"), learning.n_harmonics)
    log = SessionLog(target, phases, width)
    iterations, reason = train(agent, walker, entry.strides, log, settings)
    identity = {
        "subject_id": plan.subject_id,
        "session": entry.session,
        "arm_code": "",
        "representation": entry.representation,
    }
    to_convergence = getattr(agent, "iterations_to_convergence_", None)
    be = {
        "delta_be_pct": _optional_float(getattr(agent, "delta_be_pct_", None)),
        "be_heldout": _optional_float(getattr(agent, "be_heldout_", None)),
        "be_no_control_heldout": _optional_float(getattr(agent, "be_no_control_heldout_", None)),
        "delta_be_paper_pct": _optional_float(getattr(agent, "delta_be_paper_pct_", None)),
        "be_initial": _optional_float(getattr(agent, "be_initial_", None)),
        "be_final": _optional_float(getattr(agent, "be_final_", None)),
        "iterations": len(iterations),
        "iterations_to_convergence": _optional_float(to_convergence),
    }
    row = _session_row(
        plan,
        session=entry.session,
        period=1,
        arm_code="",
        log=log,
        outcome=log.outcome(outcome.window_strides),
        reason=reason,
        extra={**condition, **be},
    )
    return _trained_session_result(
        plan,
        row=row,
        log=log,
        identity=identity,
        iterations=iterations,
        batch_size=learning.batch_size,
        knee_curves=log.knee_curve(outcome.window_strides),
        target=target,
        reason=reason,
    )


def _optional_float(value: Any) -> float:
    return math.nan if value is None else float(value)


#: The job functions by name (``Job.function``).
JOB_FUNCTIONS: dict[str, Callable[..., dict[str, Any]]] = {
    "crossover_arm": crossover_arm,
    "pretrain": pretrain,
    "pretrained_run": pretrained_run,
    "step_budget_run": step_budget_run,
    "representation_run": representation_run,
}


def run_job(job: Job, inputs: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """Run one job: its function on ``(entry, seed)`` and the results of the jobs it needs.

    BLAS runs single-threaded inside a job: OpenBLAS's results change in the last bits with its
    thread count, and the count differs between executors (a dask worker has one thread, this
    process one per core), so pinning it is what makes results byte-identical everywhere.
    Parallelism comes from running jobs side by side.

    Args:
        job: the job.
        inputs: results of ``job.needs``, by job id.

    Returns:
        The job's plain-data result.
    """
    from threadpoolctl import threadpool_limits

    function = JOB_FUNCTIONS[job.function]
    with threadpool_limits(limits=1, user_api="blas"):
        if job.needs:
            needed = (inputs or {}).get(job.needs[0])
            return function(job.entry, job.seed, needed)
        return function(job.entry, job.seed)
