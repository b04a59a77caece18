"""Walking: the default subject walks like a person, every body walks, the knee matters."""

from __future__ import annotations

import numpy as np
import pytest

from cohort import CohortSpec, Subject, generate
from gait import KneeImpedance, Walker, naive_knee, scaled_bounds
from gait.metrics import summarise
from gait.prosthesis import PHASES


def _random_knee(rng: np.random.Generator, mass_kg: float) -> dict[str, KneeImpedance]:
    knee = {}
    for phase, (low, high) in scaled_bounds(mass_kg).items():
        knee[phase] = KneeImpedance(
            rng.uniform(low.stiffness_nm_per_rad, high.stiffness_nm_per_rad),
            rng.uniform(low.equilibrium_deg, high.equilibrium_deg),
            rng.uniform(low.damping_nms_per_rad, high.damping_nms_per_rad),
        )
    return knee


@pytest.fixture(scope="module")
def default_walk(default_subject):
    walker = Walker(default_subject, seed=0)
    return walker.walk(200)


@pytest.mark.slow
def test_default_subject_walks_like_a_person(default_walk):
    summary = summarise(default_walk)
    assert summary["falls"] == 0
    assert 0.95 <= summary["stride_time_s"]["mean"] <= 1.20
    assert 1.0 <= summary["speed_m_s"] <= 1.4
    assert summary["grf_peak_bw"] <= 1.4
    healthy = summary["healthy_knee"]
    assert 5.0 <= healthy["stance_peak_deg"] <= 25.0
    assert 50.0 <= healthy["swing_peak_deg"] <= 70.0
    assert abs(healthy["heel_strike_deg"]) <= 8.0
    assert summary["healthy_knee_corr_normative"] >= 0.85


def test_one_kind_of_stride_without_noise(default_subject):
    quiet = default_subject.replace(stride_time_cv=0.0, speed_day_sd_m_s=0.0, knee_noise_sd_deg=0.0)
    records = Walker(quiet, seed=0).walk(30)
    heel_strike = np.array([r.heel_strike_healthy_knee_deg for r in records])
    assert not any(r.fell for r in records)
    assert np.max(np.abs(np.diff(heel_strike))) < 2.0


def test_stride_time_variability_follows_the_subject(default_walk, default_subject):
    durations = np.array([r.duration_s for r in default_walk if not r.fell])
    cv = durations.std(ddof=1) / durations.mean()
    assert cv == pytest.approx(default_subject.stride_time_cv, rel=0.35)


@pytest.mark.slow
@pytest.mark.parametrize(("height_m", "mass_kg"), [(1.50, 45.0), (2.00, 130.0)])
def test_extreme_bodies_walk(height_m, mass_kg):
    subject = Subject.from_anthropometry(height_m, mass_kg, "male")
    records = Walker(subject, seed=1).walk(100)
    assert sum(r.fell for r in records) == 0


@pytest.mark.slow
def test_a_default_cohort_walks():
    cohort = generate(CohortSpec(), 30, seed=2026)
    fallers = []
    for subject in cohort:
        records = Walker(subject, seed=3).walk(200)
        if any(r.fell for r in records):
            fallers.append(subject.subject_id)
    assert len(fallers) <= 1, fallers


def test_the_knee_responds_to_swing_extension(default_subject):
    # A stiff, lightly damped extension spring against a soft one with a flexed set-point,
    # both inside the bounds.
    low, high = scaled_bounds(default_subject.mass_kg)["swe"]
    naive = naive_knee(default_subject)["swe"]
    stiff = KneeImpedance(high.stiffness_nm_per_rad, low.equilibrium_deg, low.damping_nms_per_rad)
    soft = KneeImpedance(low.stiffness_nm_per_rad, 12.0, naive.damping_nms_per_rad)
    curves = {}
    for name, swe in (("stiff", stiff), ("soft", soft)):
        walker = Walker(default_subject, seed=5)
        records = [r for r in walker.walk(20, knee={"swe": swe}) if not r.fell]
        assert len(records) >= 18
        curves[name] = np.mean([r.prosthetic_knee_deg for r in records], axis=0)
    late_swing = slice(85, 100)
    difference = np.abs(curves["stiff"][late_swing] - curves["soft"][late_swing]).max()
    assert difference > 3 * default_subject.knee_noise_sd_deg


@pytest.mark.slow
@pytest.mark.parametrize(("height_m", "mass_kg"), [(1.75, 75.0), (1.50, 45.0), (2.00, 130.0)])
def test_robust_user_with_random_knee_every_stride(height_m, mass_kg):
    subject = Subject.from_anthropometry(height_m, mass_kg, "male")
    walker = Walker(subject, seed=7)
    rng = np.random.default_rng(11)
    falls = sum(walker.step_stride(_random_knee(rng, walker.body.mass_kg)).fell for _ in range(200))
    assert falls <= 1


def test_same_subject_and_seed_give_identical_records(default_subject):
    first = Walker(default_subject, seed=42).walk(5)
    second = Walker(default_subject, seed=42).walk(5)
    other = Walker(default_subject, seed=43).walk(5)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a.prosthetic_knee_deg, b.prosthetic_knee_deg)
        assert a.duration_s == b.duration_s
    assert any(
        not np.array_equal(a.prosthetic_knee_deg, c.prosthetic_knee_deg)
        for a, c in zip(first, other, strict=True)
    )


def test_a_forced_divergence_is_recorded_not_raised(default_subject):
    walker = Walker(default_subject, seed=0)
    walker.data.qvel[:] = np.nan
    record = walker.step_stride()
    assert record.fell and record.diverged
    after = walker.walk(5)
    assert not any(r.fell for r in after)


def test_unknown_phase_is_rejected(default_subject):
    walker = Walker(default_subject, seed=0, warmup_strides=1)
    with pytest.raises(ValueError, match="unknown knee phase"):
        walker.step_stride({"swing": KneeImpedance(1.0, 0.0, 1.0)})


def test_record_shapes_and_phase_events(default_subject):
    record = Walker(default_subject, seed=0).step_stride()
    assert record.prosthetic_knee_deg.shape == (101,)
    assert record.grf_healthy_bw.shape == (101,)
    assert 50.0 < record.toe_off_pct < 75.0
    assert record.toe_off_pct < record.swe_onset_pct < 100.0
    assert set(record.knee) == set(PHASES)
