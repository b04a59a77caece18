"""Adverse events: falls by arm (or condition), with strides at risk and discontinuations."""

from __future__ import annotations

import pandas as pd


def falls_by_arm(sessions: pd.DataFrame, arm: str) -> pd.DataFrame:
    """Return falls per arm: counts, rate per 100 strides, sessions and subjects with a fall.

    Args:
        sessions: the test subjects' sessions (all of them: discontinued ones too).
        arm: the column naming each session's arm or condition.

    Returns:
        One row per arm: ``sessions, subjects, strides, falls, falls_per_100_strides,
        sessions_with_fall, subjects_with_fall, discontinued_sessions``.
    """
    rows = []
    for level, group in sessions.groupby(arm, sort=True):
        fell = group[group["falls"] > 0]
        strides = int(group["strides"].sum())
        falls = int(group["falls"].sum())
        rows.append(
            {
                "arm": level,
                "sessions": len(group),
                "subjects": group["subject_id"].nunique(),
                "strides": strides,
                "falls": falls,
                "falls_per_100_strides": 100.0 * falls / strides if strides else float("nan"),
                "sessions_with_fall": len(fell),
                "subjects_with_fall": fell["subject_id"].nunique(),
                "discontinued_sessions": int(group["discontinued"].sum()),
            }
        )
    return pd.DataFrame(rows)
