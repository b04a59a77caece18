"""Figures of a walk: knee curves (mean ± SD) against the normative curve, and the GRF.

The figures show what :func:`gait.metrics.summarise` reports: the stance and swing of the
prosthetic cycle, the knees' stance and swing peaks, each foot's loading and push-off GRF
peaks and the scuff threshold in the prosthetic swing.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from kneestudy.gait.cycle import CYCLE_PCT
from kneestudy.gait.metrics import SCUFF_THRESHOLD_BW, summarise
from kneestudy.gait.targets import normative_knee_deg, rolled_to_heel_strike
from kneestudy.gait.walker import SWING_MARGIN_PCT

PROSTHETIC_COLOUR = "tab:green"
HEALTHY_COLOUR = "tab:blue"
NORMATIVE_COLOUR = "0.3"
SCUFF_COLOUR = "tab:red"
STANCE_SHADE = "0.93"
#: Human vertical GRF peaks (loading and push-off), body weights, drawn for reference.
HUMAN_GRF_PEAKS_BW = (1.0, 1.35)


def _band(ax: Any, curves: np.ndarray, colour: str, label: str) -> None:
    mean, sd = curves.mean(axis=0), curves.std(axis=0)
    ax.plot(CYCLE_PCT, mean, color=colour, label=label)
    ax.fill_between(CYCLE_PCT, mean - sd, mean + sd, color=colour, alpha=0.25, linewidth=0)


def _summary(records: Sequence[Any], summary: Mapping[str, Any] | None) -> Mapping[str, Any]:
    return summary if summary is not None else summarise(records)


def _legend_below(ax: Any) -> None:
    ax.legend(
        loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2, frameon=False, fontsize="small"
    )


def _nothing_walked(ax: Any, records: Sequence[Any]) -> bool:
    """Say so on ``ax`` if every stride fell (there is no curve to draw)."""
    if any(not r.fell for r in records):
        return False
    ax.text(0.5, 0.5, "every stride fell", transform=ax.transAxes, ha="center")
    return True


def _walked(
    records: Sequence[Any], ax: Any, summary: Mapping[str, Any] | None
) -> tuple[Any, tuple[Mapping[str, Any], list[Any], float] | None]:
    """The Axes to draw on (``ax``, else the current one) and, unless every stride fell (then
    said on it), the summary, the strides that did not fall and the median intact heel strike
    (% of the prosthetic cycle)."""
    import matplotlib.pyplot as plt

    ax = ax or plt.gca()
    if _nothing_walked(ax, records):
        return ax, None
    ok = [r for r in records if not r.fell]
    hs_pct = float(np.nanmedian([r.healthy_heel_strike_pct for r in ok]))
    return ax, (_summary(records, summary), ok, hs_pct)


def _stance_and_swing(ax: Any, toe_off_pct: float) -> None:
    """Shade the prosthetic stance, label both phases and draw the toe-off line."""
    if not math.isfinite(toe_off_pct):
        return
    ax.axvspan(0.0, toe_off_pct, color=STANCE_SHADE, zorder=0)
    ax.axvline(toe_off_pct, color="0.5", linewidth=0.8, zorder=1)
    labels = (
        (0.5 * toe_off_pct, "prosthetic stance"),
        (50.0 + 0.5 * toe_off_pct, f"swing (toe-off {toe_off_pct:.0f}%)"),
    )
    for x, text in labels:
        ax.text(
            x, 0.98, text, transform=ax.get_xaxis_transform(), ha="center", va="top", color="0.4"
        )


def plot_knees(
    records: Sequence[Any], ax: Any = None, *, summary: Mapping[str, Any] | None = None
) -> Any:
    """Prosthetic and healthy knee flexion (each over its own gait cycle) vs the normative curve.

    Args:
        records: ``gait.StrideRecord``s; fallen strides are left out.
        ax: the Axes to draw on (default: the current one).
        summary: :func:`gait.metrics.summarise` of ``records`` (computed if not given).

    Returns:
        The Axes.
    """
    ax, walked = _walked(records, ax, summary)
    if walked is None:
        return ax
    summary, ok, hs_pct = walked
    _stance_and_swing(ax, summary["toe_off_pct"])
    _band(ax, np.array([r.prosthetic_knee_deg for r in ok]), PROSTHETIC_COLOUR, "prosthetic knee")
    healthy = np.array([rolled_to_heel_strike(r.healthy_knee_deg, hs_pct) for r in ok])
    _band(ax, healthy, HEALTHY_COLOUR, "healthy knee")
    # The shipped normative curve is one subject's trial: there is no SD to draw.
    ax.plot(
        CYCLE_PCT,
        normative_knee_deg(),
        "--",
        color=NORMATIVE_COLOUR,
        label="normative (Winter 2009; one trial, no SD)",
    )
    for key, colour in (("prosthetic_knee", PROSTHETIC_COLOUR), ("healthy_knee", HEALTHY_COLOUR)):
        knee = summary[key]
        ax.plot(knee["swing_peak_pct"], knee["swing_peak_deg"], "^", color=colour, ms=6)
        if math.isfinite(knee["stance_peak_pct"]):
            ax.plot(knee["stance_peak_pct"], knee["stance_peak_deg"], "v", color=colour, ms=6)
    healthy_stance = summary["healthy_foot"]["stance_pct"]
    if math.isfinite(healthy_stance):
        ax.axvline(healthy_stance, color=HEALTHY_COLOUR, linestyle=":", linewidth=1.0)
    ax.plot([], [], "kv", ms=5, label="stance peak (▲ swing peak)")
    ax.plot([], [], ":", color=HEALTHY_COLOUR, label="healthy toe-off (own cycle)")
    ax.set_xlabel("gait cycle (% from each knee's heel strike)")
    ax.set_ylabel("knee flexion (deg)")
    ax.set_xlim(0, 100)
    low, high = ax.get_ylim()
    ax.set_ylim(min(-5.0, low), max(75.0, high + 8.0))  # room for the phase labels
    _legend_below(ax)
    return ax


def _grf_peaks(ax: Any, foot: Mapping[str, Any], heel_strike_pct: float, colour: str) -> None:
    """Mark a foot's loading and push-off peaks on the prosthetic cycle."""
    for key, marker in (("grf_loading_peak", "o"), ("grf_pushoff_peak", "s")):
        pct, bw = foot[f"{key}_pct"], foot[f"{key}_bw"]
        if math.isfinite(pct) and math.isfinite(heel_strike_pct):
            x = (pct + heel_strike_pct) % 100.0
            ax.plot(x, bw, marker, color=colour, ms=7, mfc="white", mew=1.5, zorder=5)


def plot_grf(
    records: Sequence[Any], ax: Any = None, *, summary: Mapping[str, Any] | None = None
) -> Any:
    """Vertical GRF per foot (20 ms moving average, mean ± SD) over the prosthetic gait cycle.

    Marks each foot's loading (○) and push-off (□) peaks, the human range of those peaks,
    and the scuff threshold over the prosthetic swing window, with an inset of that window.

    Args:
        records: ``gait.StrideRecord``s; fallen strides are left out.
        ax: the Axes to draw on (default: the current one).
        summary: :func:`gait.metrics.summarise` of ``records`` (computed if not given).

    Returns:
        The Axes.
    """
    ax, walked = _walked(records, ax, summary)
    if walked is None:
        return ax
    summary, ok, hs_pct = walked
    toe_off_pct = summary["toe_off_pct"]
    _stance_and_swing(ax, toe_off_pct)
    ax.axhspan(
        *HUMAN_GRF_PEAKS_BW,
        color="0.5",
        alpha=0.12,
        linewidth=0,
        label=f"human peaks {HUMAN_GRF_PEAKS_BW[0]}–{HUMAN_GRF_PEAKS_BW[1]} BW",
    )
    prosthetic = np.array([r.grf_prosthetic_smooth_bw for r in ok])
    healthy = np.array([r.grf_healthy_smooth_bw for r in ok])
    _band(ax, prosthetic, PROSTHETIC_COLOUR, "prosthetic foot")
    _band(ax, healthy, HEALTHY_COLOUR, "healthy foot")
    _grf_peaks(ax, summary["prosthetic_foot"], 0.0, PROSTHETIC_COLOUR)
    _grf_peaks(ax, summary["healthy_foot"], hs_pct, HEALTHY_COLOUR)
    ax.plot([], [], "o", color="k", mfc="white", label="loading peak (□ push-off)")
    swing = (toe_off_pct + SWING_MARGIN_PCT, 100.0 - SWING_MARGIN_PCT)
    if math.isfinite(toe_off_pct) and swing[0] < swing[1]:
        scuffs = summary["swing_foot_scuff_fraction"]
        label = f"scuff threshold {SCUFF_THRESHOLD_BW} BW ({100 * scuffs:.0f}% of strides over)"
        ax.hlines(SCUFF_THRESHOLD_BW, *swing, color=SCUFF_COLOUR, linestyle="--", label=label)
        inset = ax.inset_axes([0.68, 0.1, 0.3, 0.25])
        inset.plot(CYCLE_PCT, prosthetic.mean(axis=0), color=PROSTHETIC_COLOUR)
        inset.plot(CYCLE_PCT, prosthetic.max(axis=0), color=PROSTHETIC_COLOUR, linewidth=0.6)
        inset.hlines(SCUFF_THRESHOLD_BW, *swing, color=SCUFF_COLOUR, linestyle="--")
        inset.set_xlim(*swing)
        inset.set_ylim(0.0, max(0.1, 1.2 * float(prosthetic.max(axis=0)[int(swing[0]) :].max())))
        inset.set_title("prosthetic swing: mean, max", fontsize="x-small")
        inset.tick_params(labelsize="x-small")
    ax.set_xlabel("prosthetic gait cycle (%)")
    ax.set_ylabel("vertical GRF, 20 ms moving average (body weights)")
    ax.set_xlim(0, 100)
    ax.set_ylim(0.0, max(1.6, ax.get_ylim()[1] + 0.2))  # room for the phase labels
    _legend_below(ax)
    return ax


def walk_title(subject: Any, n_strides: int) -> str:
    """``S001: 60 strides — 1.75 m, 75 kg, male, prosthesis right`` for a ``cohort.Subject``."""
    return (
        f"{subject.subject_id}: {n_strides} strides — {subject.height_m:.2f} m, "
        f"{subject.mass_kg:.0f} kg, {subject.sex}, prosthesis {subject.amputation_side}"
    )


def plot_walk(
    records: Sequence[Any],
    path: str | Path,
    *,
    title: str = "",
    summary: Mapping[str, Any] | None = None,
) -> Path:
    """Knees and GRF side by side, saved as a PNG at ``path``.

    Args:
        records: ``gait.StrideRecord``s of one walk.
        path: the PNG to write.
        title: the figure's title (e.g. :func:`walk_title`).
        summary: :func:`gait.metrics.summarise` of ``records`` (computed if not given).

    Returns:
        ``path``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    summary = _summary(records, summary)
    fig, (knees, grf) = plt.subplots(1, 2, figsize=(14, 5.6), constrained_layout=True)
    plot_knees(records, knees, summary=summary)
    plot_grf(records, grf, summary=summary)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
