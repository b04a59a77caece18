"""Figures of a walk: knee curves (mean ± SD) against the normative curve, and the GRF."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gait.targets import CYCLE_PCT, normative_knee_deg, rolled_to_heel_strike

PROSTHETIC_COLOUR = "tab:green"
HEALTHY_COLOUR = "tab:blue"
NORMATIVE_COLOUR = "0.3"


def _band(ax: Any, curves: np.ndarray, colour: str, label: str) -> None:
    mean, sd = curves.mean(axis=0), curves.std(axis=0)
    ax.plot(CYCLE_PCT, mean, color=colour, label=label)
    ax.fill_between(CYCLE_PCT, mean - sd, mean + sd, color=colour, alpha=0.25, linewidth=0)


def plot_knees(records: Sequence[Any], ax: Any = None) -> Any:
    """Prosthetic and healthy knee flexion (each over its own gait cycle) vs the normative curve."""
    import matplotlib.pyplot as plt

    ax = ax or plt.gca()
    ok = [r for r in records if not r.fell]
    hs_pct = float(np.nanmedian([r.healthy_heel_strike_pct for r in ok]))
    _band(ax, np.array([r.prosthetic_knee_deg for r in ok]), PROSTHETIC_COLOUR, "prosthetic knee")
    healthy = np.array([rolled_to_heel_strike(r.healthy_knee_deg, hs_pct) for r in ok])
    _band(ax, healthy, HEALTHY_COLOUR, "healthy knee")
    ax.plot(
        CYCLE_PCT, normative_knee_deg(), "--", color=NORMATIVE_COLOUR, label="normative (Winter)"
    )
    ax.set_xlabel("gait cycle (% from heel strike)")
    ax.set_ylabel("knee flexion (deg)")
    ax.set_xlim(0, 100)
    ax.legend(loc="upper left", frameon=False)
    return ax


def plot_grf(records: Sequence[Any], ax: Any = None) -> Any:
    """Vertical GRF per foot over the prosthetic gait cycle (mean ± SD), body weights."""
    import matplotlib.pyplot as plt

    ax = ax or plt.gca()
    ok = [r for r in records if not r.fell]
    _band(ax, np.array([r.grf_prosthetic_bw for r in ok]), PROSTHETIC_COLOUR, "prosthetic foot")
    _band(ax, np.array([r.grf_healthy_bw for r in ok]), HEALTHY_COLOUR, "healthy foot")
    ax.set_xlabel("prosthetic gait cycle (%)")
    ax.set_ylabel("vertical GRF (body weights)")
    ax.set_xlim(0, 100)
    ax.legend(loc="upper right", frameon=False)
    return ax


def plot_walk(records: Sequence[Any], path: str | Path, *, title: str = "") -> Path:
    """Knees and GRF side by side, saved as a PNG at ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (knees, grf) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    plot_knees(records, knees)
    plot_grf(records, grf)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
