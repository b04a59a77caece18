"""One session's record: its strides, rows and learning curve, as both arms measure them.

Per-stride RMSE with :func:`gait.metrics.knee_rmse_deg` on the stride's (101,) prosthetic-knee
curve (NaN for a stride that fell, as the agent logs it), stalls and falls, and the state
features of the agent's own representation; :mod:`protocols.sessions` fills it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from kneestudy.gait.cycle import CYCLE_POINTS
from kneestudy.gait.metrics import knee_rmse_deg, stride_stalled
from kneestudy.learning.strides import stride_fell
from kneestudy.protocols.outcomes import outcome_strides, window_mean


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
        # Strides kept out of outcomes: those that fell and those that stalled.
        self.excluded: list[bool] = []
        self.diverged: list[bool] = []

    def __len__(self) -> int:
        return len(self.rows)

    def head(self, n_strides: int) -> SessionLog:
        """A new log holding this log's first ``n_strides`` strides (the rows copied)."""
        head = SessionLog(self.target_deg, self.phases, self.width)
        head.rows = [dict(row) for row in self.rows[:n_strides]]
        head.curves = list(self.curves[:n_strides])
        head.fell = list(self.fell[:n_strides])
        head.excluded = list(self.excluded[:n_strides])
        head.diverged = list(self.diverged[:n_strides])
        return head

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
        """Record one stride.

        A stride that fell has no speed, duration or RMSE (NaN): it is not a stride walked. One
        that stalled (``gait.metrics.stride_stalled``) keeps its speed and duration, has no RMSE
        and is kept out of outcomes; it is not a fall.
        """
        curve = np.asarray(curve_deg, dtype=float)
        stalled = stride_stalled(float(speed_m_s), fell)
        excluded = fell or stalled
        rmse = math.nan if excluded else float(knee_rmse_deg(curve, self.target_deg))
        row: dict[str, Any] = {
            "stride": len(self.rows),
            "knee_rmse_deg": rmse,
            "fell": bool(fell),
            "stalled": stalled,
            "cost": float(cost),
            "speed_m_s": math.nan if fell else float(speed_m_s),
            "duration_s": math.nan if fell else float(duration_s),
        }
        for phase in self.phases:
            impedance = knee[phase]
            row[f"{phase}_stiffness_nm_per_rad"] = float(impedance.stiffness_nm_per_rad)
            row[f"{phase}_equilibrium_deg"] = float(impedance.equilibrium_deg)
            row[f"{phase}_damping_nms_per_rad"] = float(impedance.damping_nms_per_rad)
        row["exploring"] = bool(exploring)
        if extra:
            row.update(extra)
        values = [] if state is None else [float(v) for v in np.ravel(state)]
        values += [math.nan] * (self.width - len(values))
        for i, value in enumerate(values[: self.width]):
            row[f"state_{i}"] = value
        self.rows.append(row)
        self.curves.append(curve)
        self.fell.append(bool(fell))
        self.excluded.append(excluded)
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
        """``knee_rmse_deg`` and ``speed_m_s``: means over the last ``window`` strides from stride
        ``start`` on that neither fell nor stalled."""
        rmse = [row["knee_rmse_deg"] for row in self.rows[start:]]
        speed = [row["speed_m_s"] for row in self.rows[start:]]
        excluded = self.excluded[start:]
        return {
            "knee_rmse_deg": window_mean(rmse, excluded, window),
            "speed_m_s": window_mean(speed, excluded, window),
        }

    def knee_curve(self, window: int, start: int = 0) -> list[dict[str, Any]]:
        """Mean and SD of the knee curve over the outcome strides, one row per cycle percent."""
        chosen = [start + int(i) for i in outcome_strides(self.excluded[start:], window)]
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
                "knee_mean_deg": float(mean[pct]),
                "knee_sd_deg": float(sd[pct]),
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
