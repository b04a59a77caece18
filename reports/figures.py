"""Report figures every protocol kind shares (a kind's own are in :mod:`reports.kinds`). Every plot
function takes ``ax=None`` and returns the Axes it drew on.

No pyplot: a missing ``ax`` gets a new ``matplotlib.figure.Figure`` (Agg canvas), so library
code holds no global figure state. Arms keep one colour across every figure
(:data:`ARM_COLOURS`, Okabe–Ito); numeric conditions (budgets) take viridis shades.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from kneestudy.infra.messages import counted
from kneestudy.reports.consort import ConsortFlow

#: One colour per arm or condition label, the same in every figure.
ARM_COLOURS: dict[str, str] = {
    "A": "#0072B2",
    "B": "#E69F00",
    "naive": "#7F7F7F",
    "rl": "#D55E00",
    "pretrained": "#009E73",
    "scratch": "#CC79A7",
    "fourier": "#0072B2",
    "time": "#E69F00",
}
TARGET_COLOUR = "black"
#: Up to this many subjects, each per-subject line is labelled with its subject id.
MAX_LABELLED_SUBJECTS = 30
_NAMES = {"rl": "RL", "naive": "naive", "fourier": "Fourier", "time": "time-domain"}


def arm_name(label: object) -> str:
    """Return how figures name an arm: ``arm A``, ``RL``, ``800 strides``, ..."""
    text = str(label)
    if text in ("A", "B"):
        return f"arm {text}"
    if isinstance(label, int | np.integer) or text.isdigit():
        return f"{text} strides"
    return _NAMES.get(text, text)


def arm_colour(label: object, levels: Sequence[object] = ()) -> str:
    """Return the colour of arm ``label``; unnamed labels take a viridis shade by rank.

    Args:
        label: the arm or condition.
        levels: every level of the condition, in order (for unnamed labels).
    """
    if str(label) in ARM_COLOURS:
        return ARM_COLOURS[str(label)]
    ordered = list(levels) or [label]
    rank = ordered.index(label) if label in ordered else 0
    shade = 0.1 + 0.8 * rank / max(len(ordered) - 1, 1)
    return matplotlib.colors.to_hex(matplotlib.colormaps["viridis"](shade))


def new_axes(width_in: float = 7.0, height_in: float = 4.2) -> Axes:
    """Return the Axes of a new stand-alone figure (constrained layout)."""
    return Figure(figsize=(width_in, height_in), layout="constrained").subplots()


#: Formats :func:`save` writes, by file suffix; SVG and PDF are vector formats for publication.
FIGURE_FORMATS: tuple[str, ...] = ("png", "svg", "pdf")
#: The vector formats a report may add beside its PNGs.
VECTOR_FORMATS: tuple[str, ...] = ("svg", "pdf")
#: Metadata that would change the bytes from run to run (dates), left out.
_STABLE_METADATA: dict[str, dict[str, None]] = {
    "png": {},
    "svg": {"Date": None},
    "pdf": {"CreationDate": None, "ModDate": None},
}


def save(ax: Axes, path: Path, *, dpi: int = 110) -> Path:
    """Save the figure holding ``ax`` in the format of ``path``'s suffix (``.png``, ``.svg``,
    ``.pdf``; the same figure gives the same bytes) and return ``path``."""
    kind = path.suffix.lstrip(".").lower()
    if kind not in FIGURE_FORMATS:
        raise ValueError(f"cannot save a figure as {path.suffix!r}: one of {FIGURE_FORMATS}")
    # SVG element ids are random unless salted.
    with matplotlib.rc_context({"svg.hashsalt": "kneestudy"}):
        ax.figure.savefig(path, dpi=dpi, format=kind, metadata=_STABLE_METADATA[kind])
    return path


def plot_knee_trajectory(
    trajectories: pd.DataFrame, target: pd.DataFrame, *, arm: str, ax: Axes | None = None
) -> Axes:
    """Prosthetic knee angle over the gait cycle per arm (mean ± SD) against the target.

    Args:
        trajectories: :func:`reports.trajectories.arm_trajectories` output.
        target: ``cycle_pct, knee_deg`` of the target curve.
        arm: the column naming the arm.
        ax: where to draw (a new figure if ``None``).
    """
    ax = ax or new_axes()
    levels = list(dict.fromkeys(trajectories[arm]))
    bands = len(levels) <= 3  # more SD bands than that hide one another
    for level in levels:
        curve = trajectories[trajectories[arm] == level].sort_values("cycle_pct")
        colour = arm_colour(level, levels)
        x = curve["cycle_pct"].to_numpy(float)
        mean = curve["knee_mean_deg"].to_numpy(float)
        sd = curve["knee_sd_deg"].to_numpy(float)
        band = bands and bool(np.isfinite(sd).any())  # a blinded study's SDs are sealed
        if band:
            ax.fill_between(x, mean - sd, mean + sd, color=colour, alpha=0.18, linewidth=0)
        label = f"{arm_name(level)} (mean ± SD)" if band else f"{arm_name(level)} (mean)"
        ax.plot(x, mean, color=colour, linewidth=2, label=label)
    ax.plot(
        target["cycle_pct"],
        target["knee_deg"],
        color=TARGET_COLOUR,
        linestyle="--",
        linewidth=1.5,
        label="target",
    )
    ax.set_xlabel("gait cycle (%)")
    ax.set_ylabel("prosthetic knee flexion (deg)")
    ax.set_xlim(0, 100)
    ax.set_title("Prosthetic knee trajectory over the outcome window")
    ax.legend(frameon=False, fontsize=8)
    return ax


def plot_subject_outcomes(
    sessions: pd.DataFrame,
    *,
    arm: str,
    x: str,
    outcome: str = "knee_rmse_deg",
    ax: Axes | None = None,
) -> Axes:
    """Each subject's outcome across periods or conditions (spaghetti), points by arm; each
    line labelled with its subject id at its last point (up to :data:`MAX_LABELLED_SUBJECTS`).

    Args:
        sessions: outcome sessions with ``subject_id``, ``x``, ``arm`` and ``outcome``.
        arm: the column colouring the points.
        x: the column along the horizontal axis (``period`` or the condition).
        outcome: the outcome column (deg).
        ax: where to draw (a new figure if ``None``).
    """
    ax = ax or new_axes()
    levels = sorted(sessions[arm].unique())
    positions = {value: k for k, value in enumerate(sorted(sessions[x].unique()))}
    numeric_budget = x == "budget_strides"
    label_lines = sessions["subject_id"].nunique() <= MAX_LABELLED_SUBJECTS
    for subject_id, subject in sessions.groupby("subject_id", sort=False):
        subject = subject.sort_values(x)
        xs = subject[x].to_numpy(float) if numeric_budget else subject[x].map(positions)
        ax.plot(xs, subject[outcome], color="0.6", linewidth=0.7, alpha=0.7, zorder=1)
        if label_lines and len(subject):
            ax.annotate(
                str(subject_id),
                (float(np.asarray(xs)[-1]), float(subject[outcome].iloc[-1])),
                xytext=(4, 0),
                textcoords="offset points",
                fontsize=6,
                color="0.4",
                va="center",
            )
    for level in levels:
        chosen = sessions[sessions[arm] == level]
        xs = chosen[x].to_numpy(float) if numeric_budget else chosen[x].map(positions)
        ax.scatter(
            xs,
            chosen[outcome],
            s=18,
            color=arm_colour(level, levels),
            zorder=2,
            label=arm_name(level),
        )
    if numeric_budget:
        ax.set_xscale("log", base=2)
        ax.set_xticks(sorted(positions), [str(int(v)) for v in sorted(positions)])
        ax.set_xlabel("learning budget (strides)")
    else:
        ax.set_xticks(list(positions.values()), [_tick(x, v) for v in positions])
        ax.set_xlabel("period" if x == "period" else "condition")
    ax.set_ylabel("knee RMSE vs target (deg)")
    ax.set_title("Per-subject outcome")
    ax.legend(frameon=False, fontsize=8)
    return ax


def plot_fall_rates(
    rates: pd.DataFrame, by_subject: pd.DataFrame, *, ax: Axes | None = None
) -> Axes:
    """Falls per 1000 strides: each arm's rate with its exact 95 % CI, and each subject's rate.

    Args:
        rates: :func:`reports.adverse_events.fall_rates` (``arm``, ``falls_per_1000_strides``,
            ``ci_low``, ``ci_high``).
        by_subject: :func:`reports.adverse_events.falls_by_subject` (``falls_<arm>``,
            ``strides_<arm>``).
        ax: where to draw (a new figure if ``None``).
    """
    ax = ax or new_axes(6.0, 4.0)
    levels = list(rates["arm"])
    per_subject = np.array(
        [
            1000.0
            * by_subject[f"falls_{level}"].to_numpy(float)
            / np.maximum(by_subject[f"strides_{level}"].to_numpy(float), 1.0)
            for level in levels
        ]
    )
    positions = np.arange(len(levels))
    for column in per_subject.T:  # one grey line per subject, across the arms
        ax.plot(positions, column, color="0.6", linewidth=0.7, alpha=0.7, zorder=1)
    for k, row in rates.iterrows():
        rate = row["falls_per_1000_strides"]
        error = [[rate - row["ci_low"]], [row["ci_high"] - rate]]
        ax.errorbar(
            [positions[k]],
            [rate],
            yerr=error,
            fmt="o",
            capsize=5,
            color=arm_colour(row["arm"], levels),
            zorder=2,
            label=f"{arm_name(row['arm'])}: {rate:.1f} ({counted(int(row['falls']), 'fall')})",
        )
    ax.set_xticks(positions, [arm_name(level) for level in levels])
    ax.set_xlim(-0.5, len(levels) - 0.5)
    ax.set_ylabel("falls per 1000 strides")
    ax.set_title("Falls: arm rate with exact 95% CI; grey: each subject")
    ax.legend(frameon=False, fontsize=8)
    return ax


def _tick(column: str, value: object) -> str:
    return f"period {value}" if column == "period" else arm_name(value)


def plot_convergence(
    km_curves: pd.DataFrame, *, group: str = "init", ax: Axes | None = None
) -> Axes:
    """Kaplan–Meier curves of the fraction not yet converged against strides, per group.

    Args:
        km_curves: table ``km_curves`` of
            :func:`reports.kinds.pretrained_vs_scratch.convergence` (or of
            :func:`reports.kinds.tuner_comparison.convergence`, ``group="tuner"``).
        group: the column naming each curve's group.
        ax: where to draw (a new figure if ``None``).
    """
    ax = ax or new_axes()
    levels = list(dict.fromkeys(km_curves[group])) if len(km_curves) else []
    for label, curve in km_curves.groupby(group, sort=False):
        colour = arm_colour(label, levels)
        x = curve["strides"].to_numpy(float)
        y = curve["not_converged"].to_numpy(float)
        se = curve["se"].to_numpy(float)
        ax.step(x, y, where="post", color=colour, linewidth=2, label=arm_name(label))
        ax.fill_between(
            x,
            np.clip(y - 1.96 * se, 0, 1),
            np.clip(y + 1.96 * se, 0, 1),
            step="post",
            color=colour,
            alpha=0.15,
            linewidth=0,
        )
    ax.axhline(0.5, color="0.5", linestyle=":", linewidth=1)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("strides")
    ax.set_ylabel("fraction not yet converged")
    ax.set_title("Strides to convergence (Kaplan–Meier, pointwise 95% band)")
    if levels:
        ax.legend(frameon=False, fontsize=8)
    return ax


def plot_learning_curve(
    curve: pd.DataFrame, *, naive_rmse_deg: float = float("nan"), ax: Axes | None = None
) -> Axes:
    """The agent arm's knee RMSE per learning iteration against strides learnt (unblinded).

    Args:
        curve: :func:`reports.unsealed.learning_curve` output.
        naive_rmse_deg: the naive arm's mean session outcome, drawn as a reference line.
        ax: where to draw (a new figure if ``None``).
    """
    ax = ax or new_axes()
    x = curve["strides_seen"].to_numpy(float)
    colour = arm_colour("rl")
    ax.fill_between(
        x,
        curve["rmse_ci_low_deg"].to_numpy(float),
        curve["rmse_ci_high_deg"].to_numpy(float),
        color=colour,
        alpha=0.2,
        linewidth=0,
    )
    ax.plot(
        x,
        curve["rmse_mean_deg"],
        color=colour,
        linewidth=2,
        marker="o",
        markersize=3,
        label=f"{arm_name('rl')} (mean ± 95% CI across subjects)",
    )
    if np.isfinite(naive_rmse_deg):
        ax.axhline(
            naive_rmse_deg,
            color=arm_colour("naive"),
            linestyle="--",
            linewidth=1.5,
            label=f"{arm_name('naive')} (mean session outcome)",
        )
    ax.set_xlabel("strides learnt by the agent (all its sessions)")
    ax.set_ylabel("mean knee RMSE per iteration (deg)")
    ax.set_title("Learning curve of the RL arm")
    ax.margins(y=0.2)
    ax.legend(frameon=False, fontsize=8)
    return ax


def plot_consort(flow: ConsortFlow, *, ax: Axes | None = None) -> Axes:
    """Draw the CONSORT flow: one column per allocation group below enrolment.

    Args:
        flow: the counts (:func:`reports.consort.consort_flow`).
        ax: where to draw (a new figure if ``None``).
    """
    groups = flow.groups or ("none",)
    ax = ax or new_axes(width_in=max(7.0, 2.6 * len(groups) + 1.5), height_in=7.0)
    ax.set_axis_off()
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    box = {"boxstyle": "round,pad=0.4", "facecolor": "white", "edgecolor": "#333333"}

    def text(x: float, y: float, content: str, *, ha: str = "center") -> None:
        ax.text(x, y, content, ha=ha, va="center", fontsize=8.5, bbox=box)

    def arrow(x0: float, y0: float, x1: float, y1: float) -> None:
        ax.annotate("", xy=(x1, y1), xytext=(x0, y0), arrowprops={"arrowstyle": "->"})

    excluded = sum(flow.excluded.values())
    reasons = "\n".join(f"{r}: {n}" for r, n in flow.excluded.items() if n)
    text(0.5, 0.94, f"Screened (n = {flow.screened})")
    text(0.62, 0.86, f"Excluded (n = {excluded})" + (f"\n{reasons}" if reasons else ""), ha="left")
    arrow(0.5, 0.91, 0.5, 0.80)
    arrow(0.5, 0.86, 0.605, 0.86)
    enrolled = f"Enrolled (n = {flow.enrolled})"
    if flow.pretrain_pool:
        enrolled += (
            f"\npretraining pool: {flow.pretrain_pool}; trial: {flow.enrolled - flow.pretrain_pool}"
        )
    text(0.5, 0.76, enrolled)
    stage = "Randomised to" if flow.randomised else "Allocated to"
    xs = np.linspace(0.5 / len(groups), 1 - 0.5 / len(groups), len(groups))
    for x, group in zip(xs, groups, strict=True):
        arrow(0.5, 0.72, x, 0.62)
        text(x, 0.58, f"{stage} {group}\n(n = {flow.allocated.get(group, 0)})")
        arrow(x, 0.54, x, 0.46)
        stopped = flow.discontinued.get(group, 0)
        lines = [f"Completed (n = {flow.completed.get(group, 0)})", f"Discontinued (n = {stopped})"]
        lines += [f"  {r}: {n}" for r, n in flow.reasons.get(group, {}).items()]
        text(x, 0.38, "\n".join(lines))
        arrow(x, 0.29, x, 0.20)
        text(
            x,
            0.14,
            f"Analysed (n = {flow.analysed.get(group, 0)})\n"
            f"{flow.complete.get(group, 0)} with every condition",
        )
    ax.set_title("Flow of subjects (CONSORT)")
    return ax
