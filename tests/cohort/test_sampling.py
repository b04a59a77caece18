"""Tests of cohort.sampling: distributions, screening, determinism, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy import stats

from kneestudy.cohort import Cohort, CohortSpec, InputError, generate
from kneestudy.cohort.spec import CRITERIA
from tests.cohort.specs import open_spec

N = 5000


def column(cohort: Cohort, name: str) -> np.ndarray:
    """Return field ``name`` of every subject, ``(n_subjects,)``."""
    return np.array([getattr(subject, name) for subject in cohort])


def assert_moments(values: np.ndarray, mean: float, sd: float, label: str) -> None:
    """Sample mean within 3 standard errors of ``mean``; sample SD within 5% of ``sd``."""
    standard_error = sd / math.sqrt(len(values))
    assert abs(values.mean() - mean) < 3 * standard_error, (label, values.mean(), mean)
    assert values.std(ddof=1) == pytest.approx(sd, rel=0.05), (label, values.std(ddof=1), sd)


@pytest.fixture(scope="module")
def males() -> Cohort:
    """5000 men, open body criteria (only age is screened, independently of the body)."""
    return generate(open_spec(male_fraction=1.0), N, seed=101)


@pytest.fixture(scope="module")
def females() -> Cohort:
    """5000 women, open body criteria."""
    return generate(open_spec(male_fraction=0.0), N, seed=102)


@pytest.fixture(scope="module")
def mixed() -> Cohort:
    """5000 subjects with the default sex ratio, open body criteria."""
    return generate(open_spec(), N, seed=103)


@pytest.mark.parametrize("sex", ["male", "female"])
def test_stature_and_mass_match_ansur_moments(sex, males, females):
    cohort = males if sex == "male" else females
    body = getattr(CohortSpec().body, sex)
    assert {s.sex for s in cohort} == {sex}
    height, mass = column(cohort, "height_m"), column(cohort, "mass_kg")
    assert_moments(height, body.height_mean_m, body.height_sd_m, "height")
    assert_moments(mass, body.mass_mean_kg, body.mass_sd_kg, "mass")
    correlation = np.corrcoef(height, mass)[0, 1]
    assert abs(correlation - body.height_mass_correlation) < 0.03


def test_sex_and_side_ratios(mixed):
    spec = CohortSpec()
    for field, value, p in [
        ("sex", "male", spec.male_fraction),
        ("amputation_side", "right", spec.right_side_fraction),
    ]:
        share = np.mean([getattr(s, field) == value for s in mixed])
        assert abs(share - p) < 3 * math.sqrt(p * (1 - p) / N), (field, share)


def test_age_is_the_normal_truncated_by_the_age_criterion(mixed):
    # The oracle is scipy's truncated normal: age is drawn independently of everything else
    # and only the age criterion can exclude anyone under open body criteria.
    age, criterion = CohortSpec().age, CohortSpec().inclusion.age_y
    a, b = (criterion.min - age.mean_y) / age.sd_y, (criterion.max - age.mean_y) / age.sd_y
    truncated = stats.truncnorm(a, b, loc=age.mean_y, scale=age.sd_y)
    ages = column(mixed, "age_y")
    assert ages.min() >= criterion.min and ages.max() <= criterion.max
    assert_moments(ages, truncated.mean(), truncated.std(), "age")

    screening = mixed.screening
    p_out = 1.0 - (stats.norm.cdf(b) - stats.norm.cdf(a))
    expected = screening.screened * p_out
    assert abs(screening.excluded["age_y"] - expected) < 3 * math.sqrt(expected * (1 - p_out))


def test_gait_and_ankle_parameters_match_their_lognormals(males):
    spec = CohortSpec()
    for name in ("stride_time_cv", "speed_day_sd_m_s", "knee_noise_sd_deg", "preferred_speed_m_s"):
        distribution = getattr(spec.gait, name)
        values = column(males, name)
        assert values.min() > 0
        assert_moments(values, distribution.mean, distribution.sd, name)
    mass = column(males, "mass_kg")
    for name, distribution in [
        ("prosthetic_ankle_stiffness_nm_per_rad", spec.ankle.stiffness_nm_per_rad_per_kg),
        ("prosthetic_ankle_damping_nms_per_rad", spec.ankle.damping_nms_per_rad_per_kg),
    ]:
        assert_moments(column(males, name) / mass, distribution.mean, distribution.sd, name)


@pytest.mark.parametrize("segment", ["foot", "shank", "thigh", "hat"])
def test_segment_fractions_vary_around_winter_with_the_spec_cv(segment, males):
    segments = CohortSpec().segments
    fractions, cv = getattr(segments, segment), segments.individual_cv
    height, mass = column(males, "height_m"), column(males, "mass_kg")
    length = column(males, f"{segment}_length_m")
    ratios = {
        "length": (length / height, fractions.length),
        "com_from_proximal": (
            column(males, f"{segment}_com_from_proximal_m") / length,
            fractions.com_from_proximal,
        ),
        "radius_of_gyration": (
            column(males, f"{segment}_radius_of_gyration_m") / length,
            fractions.radius_of_gyration,
        ),
    }
    if segment != "hat":
        ratios["mass"] = (column(males, f"{segment}_mass_kg") / mass, fractions.mass)
    for name, (values, nominal) in ratios.items():
        assert_moments(values, nominal, nominal * cv, f"{segment}.{name}")
    if segment == "hat":
        # HAT takes what the legs leave: SD from the three independent leg fractions.
        legs = [segments.foot.mass, segments.shank.mass, segments.thigh.mass]
        sd = 2 * cv * math.sqrt(sum(m * m for m in legs))
        assert_moments(column(males, "hat_mass_kg") / mass, segments.hat_mass, sd, "hat.mass")


def test_segment_masses_add_up_to_body_mass(small_cohort):
    for s in small_cohort:
        total = s.hat_mass_kg + 2 * (s.foot_mass_kg + s.shank_mass_kg + s.thigh_mass_kg)
        assert total == pytest.approx(s.mass_kg, rel=1e-12)


def test_default_criteria_truncate_and_are_counted(small_cohort):
    screening = small_cohort.screening
    assert tuple(screening.excluded) == CRITERIA
    assert screening.screened == screening.enrolled + sum(screening.excluded.values())
    assert screening.enrolled == len(small_cohort) == 25
    assert [s.subject_id for s in small_cohort] == [f"S{k:03d}" for k in range(1, 26)]


def test_same_seed_same_cohort_other_seed_different():
    assert generate(CohortSpec(), 30, seed=5) == generate(CohortSpec(), 30, seed=5)
    other = generate(CohortSpec(), 30, seed=6)
    assert [s.height_m for s in other] != [s.height_m for s in generate(None, 30, seed=5)]


def test_subject_k_does_not_depend_on_n():
    small, large = generate(CohortSpec(), 10, seed=9), generate(CohortSpec(), 60, seed=9)
    assert large.subjects[:10] == small.subjects
    assert large.screening.screened > small.screening.screened


@pytest.mark.parametrize("n", [0, -3, 2.5, True, "10"])
def test_n_must_be_a_positive_integer(n):
    with pytest.raises(InputError, match=r"^n must be an integer >= 1, got "):
        generate(CohortSpec(), n, seed=1)


def test_seed_must_be_a_non_negative_integer():
    with pytest.raises(InputError, match=r"^seed must be an integer >= 0, got -1$"):
        generate(CohortSpec(), 3, seed=-1)


def test_criteria_that_cannot_be_met_stop_with_a_clear_error():
    spec = CohortSpec.from_dict({"inclusion": {"height_m": {"min": 2.4, "max": 2.5}}})
    with pytest.raises(InputError) as caught:
        generate(spec, 5, seed=1)
    message = str(caught.value)
    assert message.startswith("inclusion cannot be met: 0 of 10000 candidates were eligible")
    assert "widen the criteria" in message


@st.composite
def valid_specs(draw: st.DrawFn) -> CohortSpec:
    """Random valid specs whose criteria contain the distributions' centres."""
    floats = st.floats

    def body() -> dict[str, float]:
        return {
            "height_mean_m": draw(floats(1.5, 1.9)),
            "height_sd_m": draw(floats(0.0, 0.1)),
            "mass_mean_kg": draw(floats(50.0, 100.0)),
            "mass_sd_kg": draw(floats(0.0, 20.0)),
            "height_mass_correlation": draw(floats(-0.3, 0.8)),
        }

    def around(low: float, high: float, scale: float, bounds: tuple[float, float]) -> dict:
        return {
            "min": draw(floats(bounds[0], max(bounds[0], low - 0.5 * scale))),
            "max": draw(floats(min(bounds[1], high + 0.5 * scale), bounds[1])),
        }

    male, female = body(), body()
    age = {"mean_y": draw(floats(25.0, 75.0)), "sd_y": draw(floats(0.0, 20.0))}
    heights = [male["height_mean_m"], female["height_mean_m"]]
    masses = [male["mass_mean_kg"], female["mass_mean_kg"]]
    bmis = [m / h**2 for m, h in zip(masses, heights, strict=True)]
    data = {
        "male_fraction": draw(floats(0.0, 1.0)),
        "right_side_fraction": draw(floats(0.0, 1.0)),
        "body": {"male": male, "female": female},
        "age": age,
        "segments": {"individual_cv": draw(floats(0.0, 0.1))},
        "inclusion": {
            "age_y": around(age["mean_y"], age["mean_y"], 10.0, (0.0, 120.0)),
            "height_m": around(min(heights), max(heights), 0.05, (1.0, 2.5)),
            "mass_kg": around(min(masses), max(masses), 10.0, (20.0, 250.0)),
            "bmi": around(min(bmis), max(bmis), 3.0, (12.0, 60.0)),
        },
    }
    try:
        return CohortSpec.from_dict(data)
    except InputError as error:  # e.g. a correlation no lognormal with these CVs reaches
        assume(False)
        raise AssertionError from error


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(spec=valid_specs(), n=st.integers(1, 12), seed=st.integers(0, 2**32))
def test_every_enrolled_subject_meets_the_inclusion_criteria(spec, n, seed):
    try:
        cohort = generate(spec, n, seed=seed)
    except InputError as error:
        assume("cannot be met" not in str(error))
        raise
    criteria = spec.inclusion
    assert len(cohort) == n
    for subject in cohort:
        assert criteria.age_y.min <= subject.age_y <= criteria.age_y.max
        assert criteria.height_m.min <= subject.height_m <= criteria.height_m.max
        assert criteria.mass_kg.min <= subject.mass_kg <= criteria.mass_kg.max
        assert criteria.bmi.min <= subject.bmi <= criteria.bmi.max
    screening = cohort.screening
    assert screening.screened == n + sum(screening.excluded.values())
