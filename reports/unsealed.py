"""What a blinded crossover's sealed files show once unblinded: learning, impedances, reasons.

These tables exist only in the unblinded section: the learning curves, the per-stride impedances
and exploration, and the discontinuation reasons would each tell the arms apart, so the runner
seals them (``sealed/``) and :func:`reports.blinding.unseal` reads them after their hashes are
checked. Every function takes arms by name (``rl``/``naive``).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import scipy.stats

#: Two-sided alpha of the bands.
ALPHA = 0.05
_IMPEDANCE_SUFFIXES = ("_stiffness_nm_per_rad", "_equilibrium_deg", "_damping_nms_per_rad")


def learning_curve(learning_curves: pd.DataFrame, subjects: tuple[str, ...]) -> pd.DataFrame:
    """The agent arm's knee RMSE per learning iteration across subjects: mean and 95% band.

    In a crossover each subject's agent carries over between its days, so an iteration is
    placed by ``strides_seen`` (the agent's running total of strides) across sessions.

    Args:
        learning_curves: ``sealed/learning_curves.csv`` rows (the agent arm's only).
        subjects: the subjects analysed.

    Returns:
        One row per ``strides_seen``: ``n`` (subjects), ``rmse_mean_deg``, ``rmse_ci_low_deg``,
        ``rmse_ci_high_deg`` (t 95% CI of the mean across subjects, scipy) of each subject's
        ``mean_rmse_deg``, and ``be_normalised_mean`` (mean normalised Bellman error).
    """
    curves = learning_curves[learning_curves["subject_id"].isin(subjects)]
    records = []
    for seen, group in curves.groupby("strides_seen", sort=True):
        rmse = group["mean_rmse_deg"].to_numpy(float)
        rmse = rmse[np.isfinite(rmse)]
        low = high = np.nan
        if len(rmse) >= 2 and np.ptp(rmse) > 0:
            ci = scipy.stats.ttest_1samp(rmse, 0.0).confidence_interval(1 - ALPHA)
            low, high = float(ci.low), float(ci.high)
        records.append(
            {
                "strides_seen": int(seen),
                "n": len(rmse),
                "rmse_mean_deg": float(np.mean(rmse)) if len(rmse) else np.nan,
                "rmse_ci_low_deg": low,
                "rmse_ci_high_deg": high,
                "be_normalised_mean": float(np.nanmean(group["bellman_error_normalised"]))
                if group["bellman_error_normalised"].notna().any()
                else np.nan,
            }
        )
    columns = [
        "strides_seen",
        "n",
        "rmse_mean_deg",
        "rmse_ci_low_deg",
        "rmse_ci_high_deg",
        "be_normalised_mean",
    ]
    return pd.DataFrame(records, columns=columns)


def impedances(strides: pd.DataFrame, *, arm: str, window: int) -> pd.DataFrame:
    """Knee impedances per arm over each session's outcome window, and exploration.

    Args:
        strides: the strides with the sealed detail joined and an ``arm`` column.
        arm: the column naming the arm.
        window: the outcome window (a session's last ``window`` strides that neither fell nor
            stalled).

    Returns:
        One row per arm × impedance parameter: ``mean``, ``sd`` over the window's strides,
        ``n_strides``; plus a row ``exploring (fraction of strides)`` over every stride.
    """
    parameters = [c for c in strides.columns if c.endswith(_IMPEDANCE_SUFFIXES)]
    ordered = strides.sort_values(["subject_id", "session", "stride"])
    excluded = ordered["fell"] | ordered["stalled"] if "stalled" in ordered else ordered["fell"]
    standing = ordered[~excluded]
    windowed = standing.groupby(["subject_id", "session"], sort=False).tail(window)
    records = []
    for level, group in windowed.groupby(arm, sort=True):
        for name in parameters:
            values = group[name].to_numpy(float)
            values = values[np.isfinite(values)]
            records.append(
                {
                    "arm": level,
                    "parameter": name,
                    "mean": float(np.mean(values)) if len(values) else np.nan,
                    "sd": float(np.std(values, ddof=1)) if len(values) > 1 else np.nan,
                    "n_strides": len(values),
                }
            )
    if "exploring" in ordered.columns:
        for level, group in ordered.groupby(arm, sort=True):
            records.append(
                {
                    "arm": level,
                    "parameter": "exploring (fraction of strides)",
                    "mean": float(group["exploring"].mean()) if len(group) else np.nan,
                    "sd": np.nan,
                    "n_strides": len(group),
                }
            )
    return pd.DataFrame(records, columns=["arm", "parameter", "mean", "sd", "n_strides"])


def discontinuation_reasons(discontinuations: pd.DataFrame, *, arm: str) -> pd.DataFrame:
    """Discontinued sessions per arm and reason (``sealed/discontinuations.csv``).

    Args:
        discontinuations: rows with ``subject_id, session, discontinuation_reason`` and ``arm``.
        arm: the column naming the arm.

    Returns:
        One row per arm × reason: ``sessions`` and ``subjects`` with that reason.
    """
    columns = ["arm", "reason", "sessions", "subjects"]
    if discontinuations.empty:
        return pd.DataFrame(columns=columns)
    grouped = discontinuations.groupby([arm, "discontinuation_reason"], sort=True)
    table = grouped.agg(sessions=("session", "size"), subjects=("subject_id", "nunique"))
    table = table.reset_index().rename(columns={arm: "arm", "discontinuation_reason": "reason"})
    return table[columns]
