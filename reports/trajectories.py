"""Knee trajectories per arm over the outcome window, against the target curve."""

from __future__ import annotations

import numpy as np
import pandas as pd


def arm_trajectories(knee_curves: pd.DataFrame, arm: str) -> pd.DataFrame:
    """Pool each arm's per-session mean ± SD curves into one mean ± SD over all strides.

    Sessions are weighted by ``n_strides``; the pooled SD is that of all strides of the arm
    (within-session variance plus the spread of session means).

    Args:
        knee_curves: ``knee_curves.csv`` rows with an ``arm`` column.
        arm: the column naming the arm.

    Returns:
        One row per arm × ``cycle_pct``: ``knee_mean_deg, knee_sd_deg, n_strides, n_sessions``.
    """
    curves = knee_curves[knee_curves["n_strides"] > 0]
    records = []
    for (level, cycle), group in curves.groupby([arm, "cycle_pct"], sort=True):
        weights = group["n_strides"].to_numpy(float)
        means = group["knee_mean_deg"].to_numpy(float)
        variances = group["knee_sd_deg"].to_numpy(float) ** 2
        mean = float(np.average(means, weights=weights))
        variance = float(np.average(variances + (means - mean) ** 2, weights=weights))
        records.append(
            {
                arm: level,
                "cycle_pct": cycle,
                "knee_mean_deg": mean,
                "knee_sd_deg": float(np.sqrt(variance)),
                "n_strides": int(weights.sum()),
                "n_sessions": len(group),
            }
        )
    return pd.DataFrame(records)


def target_curve(target: pd.DataFrame, subject_ids: list[str] | tuple[str, ...]) -> pd.DataFrame:
    """Return the mean target curve of ``subject_ids``: ``cycle_pct, knee_deg``."""
    chosen = target[target["subject_id"].isin(list(subject_ids))]
    return chosen.groupby("cycle_pct", as_index=False)["knee_deg"].mean()
