"""The physics timestep: the gait converges when it is halved; a bad timestep is refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kneestudy.gait import Walker
from kneestudy.gait.metrics import knee_rmse_deg
from kneestudy.gait.targets import rolled_to_heel_strike
from kneestudy.gait.walker import steps_per_tick

STRIDES = 60
#: Convergence bounds when the 1 ms timestep is halved (same 200 Hz controller).
MAX_KNEE_RMS_DEG = 1.0
MAX_GRF_PEAK_BW = 0.05


def _mean_knees_and_grf_peak(records) -> tuple[np.ndarray, np.ndarray, float]:
    """Mean prosthetic and healthy knee (each on its own cycle), deg, and median GRF peak, BW."""
    ok = [r for r in records if not r.fell]
    healthy_hs_pct = float(np.nanmedian([r.healthy_heel_strike_pct for r in ok]))
    prosthetic = np.mean([r.prosthetic_knee_deg for r in ok], axis=0)
    healthy = np.mean([rolled_to_heel_strike(r.healthy_knee_deg, healthy_hs_pct) for r in ok], 0)
    return prosthetic, healthy, float(np.median([r.grf_peak_bw for r in ok]))


@pytest.mark.slow
def test_halving_the_timestep_barely_moves_the_gait(default_subject):
    coarse = Walker(default_subject, seed=0)
    fine = Walker(default_subject, seed=0, timestep_s=0.0005)
    assert (coarse.steps_per_tick, fine.steps_per_tick) == (5, 10)
    assert fine.model.opt.timestep == 0.0005
    coarse_records, fine_records = coarse.walk(STRIDES), fine.walk(STRIDES)
    assert not any(r.fell for r in coarse_records + fine_records)
    coarse_p, coarse_h, coarse_grf = _mean_knees_and_grf_peak(coarse_records)
    fine_p, fine_h, fine_grf = _mean_knees_and_grf_peak(fine_records)
    prosthetic_rms = knee_rmse_deg(fine_p, coarse_p)
    healthy_rms = knee_rmse_deg(fine_h, coarse_h)
    report = (
        f"prosthetic knee {prosthetic_rms:.2f} deg RMS, healthy knee {healthy_rms:.2f} deg RMS, "
        f"GRF peak {coarse_grf:.3f} -> {fine_grf:.3f} BW"
    )
    print(report)
    assert prosthetic_rms <= MAX_KNEE_RMS_DEG, report
    assert healthy_rms <= MAX_KNEE_RMS_DEG, report
    assert abs(fine_grf - coarse_grf) <= MAX_GRF_PEAK_BW, report


@pytest.mark.parametrize(
    ("timestep_s", "steps"), [(0.001, 5), (0.0005, 10), (0.005, 1), (0.00025, 20), (1 / 600, 3)]
)
def test_steps_per_tick_divide_the_controller_period(timestep_s, steps):
    assert steps_per_tick(timestep_s) == steps


@pytest.mark.parametrize("timestep_s", [0.0007, 0.002, 0.01, 0.0, -0.001, math.nan, math.inf])
def test_a_timestep_that_does_not_divide_5_ms_is_refused(default_subject, timestep_s):
    with pytest.raises(ValueError, match="divides the 5 ms controller period") as error:
        Walker(default_subject, seed=0, timestep_s=timestep_s)
    assert str(error.value).startswith(f"timestep_s = {timestep_s!r}: expected a timestep > 0 s")
