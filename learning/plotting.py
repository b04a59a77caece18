"""Figures of a learning run: the normalised Bellman error (paper Fig. 4) and knee curves.

Each function takes ``ax=None`` (a new figure's axes) and returns the Axes; no global pyplot state.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.ticker import MaxNLocator
from numpy.typing import ArrayLike

from kneestudy.gait.cycle import CYCLE_PCT


def _axes(ax: Any) -> Any:
    if ax is not None:
        return ax
    from matplotlib.figure import Figure

    return Figure(figsize=(6.0, 4.0)).add_subplot()


def plot_bellman_error(
    iteration_log: Sequence[Mapping[str, Any]],
    be_initial: float,
    *,
    label: str | None = None,
    ax: Any = None,
) -> Any:
    """Normalised average Bellman error ``BE / BE_i`` against iteration (the paper's Fig. 4).

    Iteration 0 is the initial weights on the first batch (1 by definition).

    Args:
        iteration_log: an agent's ``iteration_log_``.
        be_initial: its ``be_initial_``.
        label: legend label of the curve.
        ax: matplotlib Axes to draw on (default: a new figure's).

    Returns:
        The Axes.
    """
    ax = _axes(ax)
    iterations = [0] + [row["iteration"] for row in iteration_log]
    normalised = [1.0] + [row["bellman_error"] / be_initial for row in iteration_log]
    ax.plot(iterations, normalised, marker=".", label=label)
    ax.set_yscale("log")
    ax.set_xlabel("iteration")
    ax.set_ylabel("normalised average Bellman error, BE / BE$_i$")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.grid(True, which="both", alpha=0.3)
    if label is not None:
        ax.legend()
    return ax


def plot_knee_curves(
    curves_deg: Mapping[str, ArrayLike],
    target_deg: ArrayLike,
    *,
    ax: Any = None,
) -> Any:
    """Mean (± SD band) prosthetic knee curves of several controllers against the target.

    Args:
        curves_deg: label -> curves, shape ``(n_strides, 101)``, deg.
        target_deg: target curve, shape ``(101,)``, deg.
        ax: matplotlib Axes to draw on (default: a new figure's).

    Returns:
        The Axes.
    """
    ax = _axes(ax)
    pct = CYCLE_PCT
    ax.plot(pct, np.asarray(target_deg), color="black", linestyle="--", label="target")
    for label, curves in curves_deg.items():
        x = np.atleast_2d(np.asarray(curves, dtype=np.float64))
        mean, sd = x.mean(axis=0), x.std(axis=0)
        (line,) = ax.plot(pct, mean, label=f"{label} (mean ± SD over strides)")
        ax.fill_between(pct, mean - sd, mean + sd, color=line.get_color(), alpha=0.2)
    ax.set_xlabel("gait cycle (%)")
    ax.set_ylabel("knee flexion (deg)")
    ax.legend()
    return ax
