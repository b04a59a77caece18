"""Figures of the tuner-comparison report: the ranking and the learning curves per tuner."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from matplotlib.axes import Axes

from kneestudy.reports.figures import arm_colour, arm_name, new_axes


def plot_tuner_ranking(ranking: pd.DataFrame, *, ax: Axes | None = None) -> Axes:
    """Mean final knee RMSE per tuner with its 95% CI, best at the top.

    Args:
        ranking: table ``tuner_ranking`` of :func:`reports.kinds.tuner_comparison.ranking`.
        ax: where to draw (a new figure if ``None``).
    """
    ax = ax or new_axes(height_in=1.0 + 0.45 * len(ranking))
    ys = np.arange(len(ranking))[::-1]
    levels = list(ranking["tuner"])
    for y, (_, row) in zip(ys, ranking.iterrows(), strict=True):
        colour = arm_colour(row["tuner"], levels)
        low, high = row["rmse_ci_low_deg"], row["rmse_ci_high_deg"]
        if np.isfinite(low) and np.isfinite(high):
            ax.plot([low, high], [y, y], color=colour, linewidth=2)
        ax.plot(row["rmse_mean_deg"], y, "o", color=colour)
    ax.set_yticks(ys, [arm_name(t) for t in ranking["tuner"]])
    ax.set_xlabel("final knee RMSE (deg), mean and t 95% CI across subjects")
    ax.set_title("Tuners ranked by final knee RMSE")
    ax.set_ylim(-0.7, len(ranking) - 0.3)
    return ax


def plot_tuner_learning_curves(
    curves: pd.DataFrame, tuners: Sequence[str], *, ax: Axes | None = None
) -> Axes:
    """Each tuner's batch-mean knee RMSE against learning strides: median and IQR band.

    Args:
        curves: :func:`reports.kinds.tuner_comparison.learning_curves` output.
        tuners: the tuners, in legend order.
        ax: where to draw (a new figure if ``None``).
    """
    ax = ax or new_axes()
    for tuner in tuners:
        curve = curves[curves["tuner"] == tuner]
        if curve.empty:
            continue
        colour = arm_colour(tuner, list(tuners))
        x = curve["strides_seen"].to_numpy(float)
        ax.fill_between(
            x,
            curve["rmse_q25_deg"].to_numpy(float),
            curve["rmse_q75_deg"].to_numpy(float),
            color=colour,
            alpha=0.15,
            linewidth=0,
        )
        ax.plot(x, curve["rmse_median_deg"], color=colour, linewidth=2, label=arm_name(tuner))
    ax.set_xlabel("learning strides")
    ax.set_ylabel("batch mean knee RMSE (deg)")
    ax.set_title("Learning curves (median and IQR across subjects)")
    if len(curves):
        ax.legend(frameon=False, fontsize=8)
    return ax
