"""Tests of gait.days: the day's speed offset follows (subject, day), not the walker's seed."""

from __future__ import annotations

import numpy as np
import pytest

from kneestudy.cohort import CohortSpec, Subject, generate
from kneestudy.gait import Walker
from kneestudy.gait.days import day_speed_offset_m_s, day_speed_z, subject_entropy
from kneestudy.gait.perturbation import Perturbation


@pytest.fixture(scope="module")
def subject() -> Subject:
    return Subject.from_anthropometry(1.75, 75.0, "male")


def test_the_same_subject_and_day_walk_the_same_day_whatever_the_walker_seed(subject) -> None:
    offsets = {Walker(subject, seed=seed, day=2).day_speed_offset_m_s for seed in (0, 1, 99)}
    assert len(offsets) == 1
    (offset,) = offsets
    assert offset == day_speed_offset_m_s(subject, 2) != 0.0
    walker = Walker(subject, seed=5, day=2)
    assert walker.speed_ref_m_s == pytest.approx(
        Walker(subject, seed=6, day=2).speed_ref_m_s, abs=0.0
    )


def test_days_and_subjects_differ(subject) -> None:
    days = [day_speed_z(subject, day) for day in range(5)]
    assert len(set(days)) == 5
    other = subject.replace(mass_kg=76.0, bmi=76.0 / 1.75**2)
    assert day_speed_z(other, 0) != day_speed_z(subject, 0)
    assert subject_entropy(subject) == subject_entropy(subject.replace())


def test_the_draws_are_standard_normal_across_a_cohort() -> None:
    cohort = generate(CohortSpec(), 400, seed=7)
    z = np.array([day_speed_z(s, day) for s in cohort for day in range(3)])
    # 1200 draws: the mean within 4 SEs (0.115) of 0, the SD within 10 % of 1.
    assert abs(z.mean()) < 0.115 and 0.9 < z.std() < 1.1
    # Days of one subject are independent: no correlation between day 0 and day 1.
    assert abs(np.corrcoef(z[0::3], z[1::3])[0, 1]) < 0.2


def test_the_offset_is_the_subjects_sd_times_its_draw(subject) -> None:
    assert day_speed_offset_m_s(subject, 1) == pytest.approx(
        subject.speed_day_sd_m_s * day_speed_z(subject, 1)
    )
    assert day_speed_offset_m_s(subject, 1, speed_day_sd_m_s=0.0) == 0.0
    still = subject.replace(speed_day_sd_m_s=0.0)
    assert Walker(still, seed=0, day=3).day_speed_offset_m_s == 0.0


def test_a_perturbed_walker_walks_the_subjects_day(subject) -> None:
    # A sensitivity condition scales the subject's noise SDs; the day's draw stays the subject's.
    noisier = Perturbation("gait_noise", 1.25)
    walker = Walker(subject, seed=0, day=1, perturbation=noisier)
    expected = 1.25 * subject.speed_day_sd_m_s * day_speed_z(subject, 1)
    assert walker.day_speed_offset_m_s == pytest.approx(expected)


def test_a_bad_day_is_refused(subject) -> None:
    with pytest.raises(ValueError, match="day must be an integer >= 0, got -1"):
        Walker(subject, seed=0, day=-1)
    with pytest.raises(TypeError, match="expected a dataclass subject"):
        subject_entropy(object())
