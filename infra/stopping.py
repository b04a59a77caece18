"""The study-level stopping rule for harm: ``safety.stop_fall_rate_ratio`` of a blinded crossover.

Shared by the runner (``protocols.runner``, which applies it) and the reports (which restate
it); stdlib only, like the rest of ``infra``.

At the end of every day ``d`` the rule pools each arm's falls and strides over every subject's
sessions of days ``1..d`` and computes the fall-rate ratio RL / naive (falls per stride; infinite
when the naive arm has not fallen). It fires on the first day whose ratio is at least
``stop_fall_rate_ratio`` with at least ``stop_min_falls`` RL falls by then (a guard against
firing on one or two falls); the study then stops after that day, and every session of a later
day is recorded as not walked.

The jobs of a crossover walk all of one subject's days in one arm, so the day-end checks are
made when every job has finished, from the sessions they recorded: a session of day ``d`` does
not depend on any session of a later day, so the data kept are exactly those a study stopped
after day ``d`` would have collected (the later days' simulation is discarded, never shown).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["DayCheck", "StoppingOutcome", "apply_stop", "check_days", "stop_reason"]


@dataclass(frozen=True)
class DayCheck:
    """One day-end check of the rule.

    Attributes:
        day: the day whose end it is (1-based).
        falls_rl, strides_rl: the RL arm's falls and strides over days ``1..day``.
        falls_naive, strides_naive: the naive arm's.
        ratio: ``(falls_rl / strides_rl) / (falls_naive / strides_naive)``; ``inf`` when the
            naive arm has no fall and the RL arm has, NaN when neither has or an arm has no
            strides.
        fired: whether the rule fired at this check.
    """

    day: int
    falls_rl: int
    strides_rl: int
    falls_naive: int
    strides_naive: int
    ratio: float
    fired: bool


@dataclass(frozen=True)
class StoppingOutcome:
    """The checks of a study and where it stopped.

    Attributes:
        threshold: ``safety.stop_fall_rate_ratio``.
        min_falls: ``safety.stop_min_falls``.
        checks: one per day, up to and including the day it fired.
        stopped_after_day: the day after which the study stopped, ``None`` if it never fired.
    """

    threshold: float
    min_falls: int
    checks: tuple[DayCheck, ...]
    stopped_after_day: int | None

    def manifest_entry(self) -> dict[str, Any]:
        """What the open manifest records: the rule, whether and when it fired (no arm data)."""
        return {
            "rule": "stop_fall_rate_ratio",
            "stop_fall_rate_ratio": self.threshold,
            "stop_min_falls": self.min_falls,
            "days_checked": [check.day for check in self.checks],
            "fired": self.stopped_after_day is not None,
            "stopped_after_day": self.stopped_after_day,
        }


def check_days(
    sessions: Iterable[Mapping[str, Any]],
    key: Mapping[str, str],
    *,
    days: int,
    threshold: float,
    min_falls: int,
) -> StoppingOutcome:
    """Run the day-end checks on a crossover's sessions.

    Args:
        sessions: ``sessions.csv`` rows (``session`` is the day, ``arm_code``, ``strides``,
            ``falls``).
        key: the allocation key, ``{"A": "rl" | "naive", "B": ...}``.
        days: the protocol's days.
        threshold: the ratio at or above which the rule fires.
        min_falls: the RL falls needed by a day's end for the rule to fire.

    Returns:
        The checks of days ``1..d`` where ``d`` fired, or of every day.
    """
    rows = list(sessions)
    checks = []
    for day in range(1, days + 1):
        totals = {"rl": [0, 0], "naive": [0, 0]}
        for row in rows:
            if int(row["session"]) <= day:
                arm = totals[key[str(row["arm_code"])]]
                arm[0] += int(row["falls"])
                arm[1] += int(row["strides"])
        (falls_rl, strides_rl), (falls_naive, strides_naive) = totals["rl"], totals["naive"]
        ratio = _ratio(falls_rl, strides_rl, falls_naive, strides_naive)
        fired = falls_rl >= min_falls and ratio >= threshold  # False for NaN
        checks.append(DayCheck(day, falls_rl, strides_rl, falls_naive, strides_naive, ratio, fired))
        if fired:
            return StoppingOutcome(threshold, min_falls, tuple(checks), day)
    return StoppingOutcome(threshold, min_falls, tuple(checks), None)


def _ratio(falls_rl: int, strides_rl: int, falls_naive: int, strides_naive: int) -> float:
    if strides_rl == 0 or strides_naive == 0 or (falls_rl == 0 and falls_naive == 0):
        return math.nan
    if falls_naive == 0:
        return math.inf
    return (falls_rl / strides_rl) / (falls_naive / strides_naive)


def stop_reason(day: int) -> str:
    """The discontinuation reason of a session the stopped study did not walk."""
    return (
        f"not walked: the study stopped after day {day} (safety.stop_fall_rate_ratio: the "
        "fall-rate ratio RL / naive reached the stopping threshold)"
    )


def apply_stop(result: Mapping[str, Any], day: int) -> dict[str, Any]:
    """A job's result as a study stopped after ``day`` would have recorded it.

    Sessions of later days become not-walked rows (no strides, falls or outcome; discontinued
    with :func:`stop_reason`); their strides, learning-curve and knee-curve rows are dropped.
    """
    reason = stop_reason(day)
    sessions = []
    for row in result["sessions"]:
        if int(row["session"]) <= day:
            sessions.append(row)
            continue
        sessions.append(
            {
                **row,
                "strides": 0,
                "falls": 0,
                "knee_rmse_deg": math.nan,
                "speed_m_s": math.nan,
                "discontinued": True,
                "discontinuation_reason": reason,
            }
        )
    strides = result["strides"]
    keep = [i for i, session in enumerate(strides.get("session", [])) if int(session) <= day]
    return {
        **result,
        "sessions": sessions,
        "strides": {name: [values[i] for i in keep] for name, values in strides.items()},
        "learning_curves": [r for r in result["learning_curves"] if int(r["session"]) <= day],
        "knee_curves": [r for r in result["knee_curves"] if int(r["session"]) <= day],
    }
