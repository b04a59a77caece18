"""Figures of the blinded-crossover report: the forest plot of the arm-effect estimates."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes

from kneestudy.reports.figures import new_axes
from kneestudy.reports.results import Estimate

#: How the estimates figure names an analysis (others: the name with spaces).
ESTIMATE_LABELS: dict[str, str] = {
    "arm_effect": "primary: t-test of\nper-subject differences",
    "arm_effect_mixedlm": "linear mixed model\n(period, sequence)",
    "paired_t": "paired t-test",
    "wilcoxon": "Wilcoxon signed-rank,\nHodges-Lehmann",
}


def plot_estimates(
    estimates: Sequence[Estimate], *, unit: str = "deg", ax: Axes | None = None
) -> Axes:
    """Forest plot: each estimate with its 95% CI, and the line of no difference.

    Args:
        estimates: estimates on one scale (same contrast and unit).
        unit: the unit of the estimates, for the axis label.
        ax: where to draw (a new figure if ``None``).
    """
    ax = ax or new_axes(height_in=0.6 + 0.5 * len(estimates))
    ys = np.arange(len(estimates))[::-1]
    ends = [v for e in estimates for v in (e.estimate, e.ci_low, e.ci_high, 0.0) if np.isfinite(v)]
    pad = 0.1 * (max(ends) - min(ends) or 1.0)
    left, right = min(ends) - pad, max(ends) + pad
    for y, e in zip(ys, estimates, strict=True):
        low = e.ci_low if np.isfinite(e.ci_low) else left
        high = e.ci_high if np.isfinite(e.ci_high) else right
        unbounded = not (np.isfinite(e.ci_low) and np.isfinite(e.ci_high))
        ax.plot(
            [low, high], [y, y], color="#333333", linewidth=2, linestyle="--" if unbounded else "-"
        )
        ax.plot(e.estimate, y, "o", color="#333333")
        if unbounded:
            ax.annotate(
                "CI unbounded",
                (e.estimate, y),
                xytext=(0, 6),
                textcoords="offset points",
                ha="center",
                fontsize=7,
            )
    ax.set_xlim(left, right)
    ax.axvline(0.0, color="0.5", linestyle=":", linewidth=1)
    ax.set_yticks(ys, [ESTIMATE_LABELS.get(e.name, e.name.replace("_", " ")) for e in estimates])
    contrast = estimates[0].contrast if estimates else ""
    ax.set_xlabel(f"{contrast} ({unit}), estimate and 95% CI")
    ax.set_title("Arm effect on knee RMSE")
    ax.set_ylim(-0.7, len(estimates) - 0.3)
    return ax
