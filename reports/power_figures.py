"""The figure of ``kneestudy power``: simulated power per number of subjects over the analytic
curve. Its own module because it reads :mod:`reports.kinds.blinded_crossover`'s target power, and
:mod:`reports.figures` is imported by the analyses, not the other way round."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes

from kneestudy.reports.figures import ARM_COLOURS, new_axes
from kneestudy.reports.kinds.blinded_crossover import TARGET_POWER
from kneestudy.reports.power import PowerCurve


def plot_power_curve(curve: PowerCurve, *, ax: Axes | None = None) -> Axes:
    """Simulated power per number of subjects (95 % Monte-Carlo CIs) over the analytic curve.

    Args:
        curve: :func:`reports.power.simulate_power`'s result.
        ax: where to draw (a new figure if ``None``).
    """
    ax = ax or new_axes(6.0, 4.0)
    table = curve.table()
    n = table["n_subjects"].to_numpy(int)
    grid = np.arange(2, max(int(n.max()), 2) + 1)
    ax.plot(
        grid,
        [curve.analytic(int(k)) for k in grid],
        color="0.4",
        linestyle="--",
        label=f"analytic: {curve.analysis} (noncentral t, scipy)",
    )
    ax.plot(
        grid,
        [curve.analytic(int(k), sd_deg=curve.sd_upper80_deg) for k in grid],
        color="0.6",
        linestyle=":",
        label="analytic, SD at its 80% upper confidence limit",
    )
    power = table["power"].to_numpy(float)
    ax.errorbar(
        n,
        power,
        yerr=[power - table["ci_low"].to_numpy(float), table["ci_high"].to_numpy(float) - power],
        fmt="o",
        capsize=4,
        color=ARM_COLOURS["rl"],
        label=f"simulated: {curve.analysis} analysis, {int(table['reps'].iloc[0])} replicates",
    )
    ax.axhline(TARGET_POWER, color="0.7", linewidth=0.8, label=f"target power {TARGET_POWER:g}")
    ax.set_ylim(0.0, 1.02)
    ax.set_xlabel("subjects")
    ax.set_ylabel(f"power (two-sided alpha {curve.alpha:g})")
    what = "injected" if curve.injected else "observed, post hoc"
    ax.set_title(
        f"Power for {curve.contrast} = {curve.effect_deg:+.2f} deg ({what}); "
        f"pilot of {curve.pilot_subjects}, within-sequence SD(d) "
        f"{curve.sd_within_sequence_deg:.2f} deg",
        fontsize=9,
    )
    ax.legend(frameon=False, fontsize=8, loc="lower right")
    return ax
