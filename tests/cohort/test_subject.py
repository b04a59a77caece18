"""Tests of cohort.subject: the nominal subject, segment access and body bounds."""

from __future__ import annotations

import dataclasses

import pytest

from kneestudy.cohort import CohortSpec, InputError, SegmentParameters, Subject
from kneestudy.cohort.subject import SEGMENTS


def test_from_anthropometry_uses_winter_fractions_and_spec_means():
    subject = Subject.from_anthropometry(1.80, 80.0, "male")
    assert subject.subject_id == "S001" and subject.amputation_side == "right"
    assert subject.bmi == pytest.approx(80.0 / 1.80**2)
    assert subject.thigh_length_m == pytest.approx(0.245 * 1.80)
    assert subject.thigh_mass_kg == pytest.approx(0.100 * 80.0)
    assert subject.shank_com_from_proximal_m == pytest.approx(0.433 * 0.246 * 1.80)
    assert subject.foot_radius_of_gyration_m == pytest.approx(0.475 * 0.152 * 1.80)
    assert subject.hat_mass_kg == pytest.approx(0.678 * 80.0)
    spec = CohortSpec()
    assert subject.age_y == spec.age.mean_y
    assert subject.prosthetic_ankle_stiffness_nm_per_rad == pytest.approx(5.0 * 80.0)
    assert subject.stride_time_cv == spec.gait.stride_time_cv.mean
    assert subject.knee_noise_sd_deg == spec.gait.knee_noise_sd_deg.mean
    assert subject.preferred_speed_m_s == spec.gait.preferred_speed_m_s.mean


def test_segment_groups_the_flat_fields():
    subject = Subject.from_anthropometry(1.65, 60.0, "female", amputation_side="left")
    thigh = subject.segment("thigh")
    assert thigh == SegmentParameters(
        subject.thigh_length_m,
        subject.thigh_mass_kg,
        subject.thigh_com_from_proximal_m,
        subject.thigh_radius_of_gyration_m,
    )
    assert thigh.inertia_kg_m2 == pytest.approx(thigh.mass_kg * thigh.radius_of_gyration_m**2)
    assert subject.intact_side == "right"
    with pytest.raises(KeyError, match="unknown segment 'arm'"):
        subject.segment("arm")


def test_fields_are_si_named_and_flat():
    names = [f.name for f in dataclasses.fields(Subject)]
    assert names[:7] == [
        "subject_id",
        "sex",
        "age_y",
        "height_m",
        "mass_kg",
        "bmi",
        "amputation_side",
    ]
    for segment in SEGMENTS:
        for quantity in ("length_m", "mass_kg", "com_from_proximal_m", "radius_of_gyration_m"):
            assert f"{segment}_{quantity}" in names


@pytest.mark.parametrize(
    ("height_m", "mass_kg", "message"),
    [
        (0.5, 20.0, r"^height_m must be in \[1\.0, 2\.5\] \(a plausible stature\), got 0\.5$"),
        (1.7, 300.0, r"^mass_kg must be in \[20\.0, 250\.0\] \(a plausible body mass\), got 300"),
        (2.0, 30.0, r"^mass_kg 30\.0 kg at 2\.0 m gives BMI 7\.5; expected a body with BMI in"),
        ("tall", 70.0, r"^height_m must be a number, got 'tall'$"),
    ],
)
def test_impossible_bodies_are_input_errors(height_m, mass_kg, message):
    with pytest.raises(InputError, match=message):
        Subject.from_anthropometry(height_m, mass_kg, "male")


def test_invalid_categories_and_inconsistent_bmi():
    with pytest.raises(InputError, match=r"^sex must be 'female' or 'male', got 'm'$"):
        Subject.from_anthropometry(1.7, 70.0, "m")
    with pytest.raises(InputError, match=r"^amputation_side must be 'left' or 'right'"):
        Subject.from_anthropometry(1.7, 70.0, "male", amputation_side="both")
    subject = Subject.from_anthropometry(1.7, 70.0, "male")
    with pytest.raises(InputError, match=r"^bmi must equal mass_kg / height_m²"):
        subject.replace(mass_kg=71.0)
    with pytest.raises(InputError, match=r"^thigh_com_from_proximal_m must lie within the segment"):
        subject.replace(thigh_com_from_proximal_m=1.0)
