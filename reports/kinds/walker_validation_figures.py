"""Figures of the walker-validation report: the cohort's mean curves and the tornado chart."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

#: Colours of the prosthetic and intact sides, and of the target curve.
SIDE_COLOURS = {"prosthetic": "#2c7fb8", "healthy": "#d95f0e"}
TARGET_COLOUR = "#333333"
#: Labels of the measures a tornado chart may show.
MEASURE_LABELS = {
    "knee_rmse_deg": "naive knee RMSE, deg",
    "falls_per_stride": "falls per stride",
}


def _cohort_band(curves: pd.DataFrame, column: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cycle percent, mean and SD across sessions of one column of ``gait_curves.csv``."""
    wide = curves.pivot_table(index="cycle_pct", columns="subject_id", values=column)
    # pandas skips NaN quietly (a session without intact heel strikes has no intact curve).
    mean = wide.mean(axis=1).to_numpy(float)
    sd = wide.std(axis=1, ddof=1).fillna(0.0).to_numpy(float)
    return wide.index.to_numpy(float), mean, sd


def _side_panels(curves: pd.DataFrame, columns: dict[str, str], ylabel: str) -> Sequence[Axes]:
    """A new figure with one panel per side: the column's cohort mean ± SD; its axes."""
    axes = Figure(figsize=(9.0, 3.8), layout="constrained").subplots(1, 2, sharey=True)
    for ax, (side, column) in zip(axes, columns.items(), strict=True):
        x, mean, sd = _cohort_band(curves, column)
        colour = SIDE_COLOURS[side]
        ax.fill_between(x, mean - sd, mean + sd, color=colour, alpha=0.25, linewidth=0)
        ax.plot(x, mean, color=colour, label=f"{side} side (cohort mean ± SD)")
        ax.set_xlabel("% of the side's own gait cycle")
        ax.set_ylabel(ylabel)
        ax.set_title(f"{side} side")
    return axes


def plot_knee_curves(curves: pd.DataFrame, target: pd.DataFrame) -> Axes:
    """Both knees' cohort mean ± SD over their own cycles, with the target curve.

    Args:
        curves: the nominal sessions of ``gait_curves.csv``.
        target: ``target_knee.csv`` (its first subject's curve is drawn).
    """
    axes = _side_panels(
        curves,
        {"prosthetic": "prosthetic_knee_deg", "healthy": "healthy_knee_deg"},
        "knee flexion, deg",
    )
    if len(target):
        first = target[target["subject_id"] == target["subject_id"].iloc[0]]
        first = first.sort_values("cycle_pct")
        for ax in axes:
            ax.plot(
                first["cycle_pct"],
                first["knee_deg"],
                color=TARGET_COLOUR,
                linestyle="--",
                label="target",
            )
            ax.legend(loc="upper left", fontsize=8)
    return axes[0]


#: The share of the gait cycle over which a GRF peak's reference range is drawn (stance).
STANCE_END_PCT = 60.0
#: The peaks whose reference rows the GRF figure draws, by row name suffix.
GRF_PEAKS: dict[str, str] = {"loading": "grf_loading_peak_bw", "push-off": "grf_pushoff_peak_bw"}


def plot_grf_curves(curves: pd.DataFrame, references: pd.DataFrame | None = None) -> Axes:
    """Both feet's vertical GRF, cohort mean ± SD over their own cycles, with the reference
    range of each side's loading and push-off peaks (``reference_ranges.csv`` rows
    ``<side>_grf_loading_peak_bw``, ``<side>_grf_pushoff_peak_bw``) drawn over stance.

    Args:
        curves: the nominal sessions of ``gait_curves.csv``.
        references: ``reference_ranges.csv`` (``feature, low, high``); none drawn without it.
    """
    sides = {"prosthetic": "prosthetic_grf_bw", "healthy": "healthy_grf_bw"}
    axes = _side_panels(curves, sides, "vertical GRF, BW")
    for ax, side in zip(axes, sides, strict=True):
        ranges: dict[tuple[float, float], list[str]] = {}
        for peak, suffix in GRF_PEAKS.items():
            if references is None:
                break
            rows = references[references["feature"] == f"{side}_{suffix}"]
            for row in rows.itertuples():
                ranges.setdefault((float(row.low), float(row.high)), []).append(peak)
        for (low, high), peaks in ranges.items():
            ax.fill_between(
                [0.0, STANCE_END_PCT],
                low,
                high,
                color="0.5",
                alpha=0.15,
                linewidth=0,
                label=f"reference range of the {' and '.join(peaks)} peaks ({low:g}-{high:g} BW)",
            )
        if ranges:  # room above the bands for the legend
            ax.set_ylim(top=max(ax.get_ylim()[1], max(h for _, h in ranges)) + 0.45)
        ax.legend(loc="upper right", fontsize=8)
    return axes[0]


def plot_tornado(sensitivity: pd.DataFrame, measures: Sequence[str]) -> Axes:
    """One panel per measure: each perturbation's change (mean, 95% CI), largest first.

    Args:
        sensitivity: :func:`reports.kinds.walker_validation.sensitivity_table` output.
        measures: the measures drawn, one panel each.
    """
    fig = Figure(
        figsize=(9.0, 0.9 + 0.32 * sensitivity["condition"].nunique()), layout="constrained"
    )
    axes = np.atleast_1d(fig.subplots(1, len(measures), sharey=True))
    first = sensitivity[sensitivity["measure"] == measures[0]].copy()
    first["size"] = first["delta"].abs()
    order = first.sort_values("size")["condition"].tolist()
    y = np.arange(len(order))
    for ax, measure in zip(axes, measures, strict=True):
        rows = sensitivity[sensitivity["measure"] == measure].set_index("condition").loc[order]
        delta = rows["delta"].to_numpy(float)
        low = delta - rows["ci_low"].to_numpy(float)
        high = rows["ci_high"].to_numpy(float) - delta
        colours = np.where(rows["factor"].to_numpy(float) < 1.0, "#2c7fb8", "#d95f0e")
        ax.barh(y, delta, color=colours, alpha=0.8)
        error = np.vstack([np.nan_to_num(low), np.nan_to_num(high)])
        ax.errorbar(delta, y, xerr=error, fmt="none", ecolor="#333333", capsize=2, linewidth=0.8)
        ax.axvline(0.0, color="#333333", linewidth=0.8)
        ax.set_xlabel(f"change of the {MEASURE_LABELS.get(measure, measure)}")
    axes[0].set_yticks(y, order, fontsize=8)
    axes[0].set_title("blue: factor < 1, orange: factor > 1", fontsize=8, loc="left")
    return axes[0]
