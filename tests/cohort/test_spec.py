"""Tests of cohort.spec: defaults, loading, and the exact text of every validation error."""

from __future__ import annotations

import copy
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from kneestudy.cohort import CohortSpec, InputError
from kneestudy.cohort.distributions import (
    lognormal_correlation,
    lognormal_log_correlation,
    lognormal_log_params,
)


def write(tmp_path, text: str, name: str = "spec.yaml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def error_of(path) -> str:
    with pytest.raises(InputError) as caught:
        CohortSpec.from_yaml(path)
    return str(caught.value)


def test_defaults_are_the_documented_population():
    spec = CohortSpec()
    assert spec.male_fraction == 0.82
    male, female = spec.body.male, spec.body.female
    assert (male.height_mean_m, male.height_sd_m, male.mass_mean_kg, male.mass_sd_kg) == (
        1.756,
        0.069,
        85.5,
        14.2,
    )
    assert male.height_mass_correlation == 0.47
    assert (female.height_mean_m, female.mass_mean_kg, female.height_mass_correlation) == (
        1.629,
        67.8,
        0.53,
    )
    assert (spec.age.mean_y, spec.age.sd_y) == (51.0, 15.0)
    assert spec.segments.thigh.mass == 0.100
    assert spec.segments.hat_mass == pytest.approx(0.678)
    assert spec.segments.individual_cv == 0.03


def test_lognormal_parameters_reproduce_the_variable_moments():
    # Oracle: scipy's lognormal with the derived log-parameters has the requested moments.
    mu, sigma = lognormal_log_params(85.5, 14.2)
    distribution = stats.lognorm(s=sigma, scale=math.exp(mu))
    assert distribution.mean() == pytest.approx(85.5, rel=1e-12)
    assert distribution.std() == pytest.approx(14.2, rel=1e-12)


def test_log_correlation_inverts_the_lognormal_correlation():
    sigma_h = lognormal_log_params(1.756, 0.069)[1]
    sigma_m = lognormal_log_params(85.5, 14.2)[1]
    rho = lognormal_log_correlation(0.47, sigma_h, sigma_m)
    assert rho > 0.47  # the logs must correlate a little more than the variables
    assert lognormal_correlation(rho, sigma_h, sigma_m) == pytest.approx(0.47, rel=1e-12)


def test_dict_round_trip_and_partial_override():
    spec = CohortSpec.from_dict({"body": {"male": {"height_sd_m": 0.07}}, "male_fraction": 0.5})
    assert spec.body.male.height_sd_m == 0.07
    assert spec.body.male.height_mean_m == 1.756  # untouched siblings keep defaults
    assert spec.body.female == CohortSpec().body.female
    assert CohortSpec.from_dict(spec.to_dict()) == spec
    assert CohortSpec.from_dict(None) == CohortSpec.from_dict({}) == CohortSpec()


def test_yaml_spec_and_empty_file(tmp_path):
    path = write(tmp_path, "inclusion:\n  bmi: {min: 18.5, max: 35}\n")
    assert CohortSpec.from_yaml(path).inclusion.bmi.max == 35.0
    assert CohortSpec.from_yaml(write(tmp_path, "", "empty.yaml")) == CohortSpec()


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (
            "male_fraction: 0.5\nbody:\n  male:\n    heigth_mean_m: 1.8\n",
            "spec.yaml:4: body.male.heigth_mean_m is not a known field; did you mean "
            "'height_mean_m'? (expected one of: height_mean_m, height_sd_m, mass_mean_kg, "
            "mass_sd_kg, height_mass_correlation)",
        ),
        (
            "body:\n  female:\n    mass_sd_kg: -11.0\n",
            "spec.yaml:3: body.female.mass_sd_kg must be >= 0 (a standard deviation), got -11.0",
        ),
        (
            "age:\n  mean_y: 51\n  sd_y: -2\n",
            "spec.yaml:3: age.sd_y must be >= 0 (a standard deviation), got -2.0",
        ),
        (
            "\nmale_fraction: 1.2\n",
            "spec.yaml:2: male_fraction must be a fraction in [0, 1] (a probability), got 1.2",
        ),
        (
            "age:\n  mean_y: fifty\n",
            "spec.yaml:2: age.mean_y must be a number, got 'fifty' (str)",
        ),
        (
            "gait:\n  stride_time_cv: 0.03\n",
            "spec.yaml:2: gait.stride_time_cv must be a mapping of field names to values, "
            "got 0.03 (float)",
        ),
        (
            "inclusion:\n  bmi:\n    min: 30\n    max: 20\n",
            "spec.yaml:4: inclusion.bmi.max must be > min (30.0), got 20.0",
        ),
        (
            "inclusion:\n  height_m: {min: 0.5, max: 2.0}\n",
            "spec.yaml:2: inclusion.height_m.min must lie within the plausible range "
            "[1.0, 2.5], got 0.5",
        ),
        (
            "age: {mean_y: 40}\nage: {sd_y: 10}\n",
            "spec.yaml:2: age appears twice; each key may be given once",
        ),
        (
            "- 1\n- 2\n",
            "spec.yaml:1: must be a mapping of field names to values at the top level, "
            "got [1, 2] (list)",
        ),
        (
            "age:\n  mean_y: 5\n  sd_y: [1\n",
            "spec.yaml:4: invalid YAML: expected ',' or ']', but got '<stream end>'",
        ),
        (
            "male_fraction: 0.5\nbody: {male: {height_sd_m: 1\n",
            "spec.yaml:3: invalid YAML: expected ',' or '}', but got '<stream end>'",
        ),
    ],
    ids=[
        "unknown-field",
        "negative-sd",
        "negative-age-sd",
        "fraction",
        "wrong-type",
        "not-a-mapping",
        "empty-range",
        "implausible-criterion",
        "duplicate-key",
        "top-level-list",
        "yaml-syntax",
        "yaml-flow-syntax",
    ],
)
def test_yaml_errors_name_file_line_field_and_expectation(tmp_path, text, expected):
    path = write(tmp_path, text)
    assert error_of(path) == f"{tmp_path}/{expected}"


def test_missing_file(tmp_path):
    assert error_of(tmp_path / "nope.yaml") == f"{tmp_path}/nope.yaml: file not found"


def test_correlation_a_lognormal_cannot_reach(tmp_path):
    path = write(tmp_path, "body:\n  female:\n    height_mass_correlation: 0.999\n")
    assert error_of(path) == (
        f"{path}:3: body.female.height_mass_correlation 0.999 cannot be reached: a lognormal "
        "with these CVs reaches correlations only up to 0.996"
    )


def test_segment_fractions_must_stay_inside_the_segment():
    with pytest.raises(InputError, match=r"^segments\.hat\.com_from_proximal 0\.9 can reach"):
        CohortSpec.from_dict(
            {"segments": {"individual_cv": 0.1, "hat": {"com_from_proximal": 0.9}}}
        )
    with pytest.raises(InputError, match=r"^segments\.individual_cv must be in \[0\.0, 0\.1\]"):
        CohortSpec.from_dict({"segments": {"individual_cv": 0.5}})


def test_dict_errors_have_no_file():
    with pytest.raises(InputError) as caught:
        CohortSpec.from_dict({"mal_fraction": 0.5})
    assert str(caught.value).startswith(
        "mal_fraction is not a known field; did you mean 'male_fraction'?"
    )
    assert caught.value.field == "mal_fraction" and caught.value.source is None


def _leaf_paths(data: dict, prefix: tuple = ()) -> list[tuple]:
    paths = []
    for key, value in data.items():
        path = (*prefix, key)
        paths.append(path)
        if isinstance(value, dict):
            paths.extend(_leaf_paths(value, path))
    return paths


_DEFAULT = CohortSpec().to_dict()
_JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=4),
    st.lists(st.integers(), max_size=2),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


@settings(max_examples=150, deadline=None)
@given(path=st.sampled_from(_leaf_paths(_DEFAULT)), value=_JUNK, extra_key=st.booleans())
def test_any_malformed_spec_gives_an_input_error_never_another_exception(path, value, extra_key):
    data = copy.deepcopy(_DEFAULT)
    target = data
    for key in path[:-1]:
        target = target[key]
    if extra_key:
        target[path[-1] + "x"] = value
    else:
        target[path[-1]] = value
    try:
        CohortSpec.from_dict(data)
    except InputError as error:
        # One line per error: several bad keys of one mapping are all listed.
        for each in getattr(error, "errors", (error,)):
            assert "\n" not in InputError.__str__(each)
            assert each.field is not None
        assert len(str(error).splitlines()) == len(getattr(error, "errors", (error,)))


def test_every_inclusion_criterion_has_its_words():
    from kneestudy.cohort.spec import CRITERIA
    from kneestudy.infra.criteria import CRITERION_LABELS

    assert tuple(CRITERION_LABELS) == CRITERIA


@pytest.mark.parametrize(
    ("data", "field", "bound"),
    [
        ({"gait": {"knee_noise_sd_deg": {"mean": 1e10, "sd": 0.3}}}, "gait.knee_noise_sd_deg.mean",
         "[0, 10]"),
        ({"gait": {"stride_time_cv": {"mean": 1e10, "sd": 0.01}}}, "gait.stride_time_cv.mean",
         "[0, 0.2]"),
        ({"gait": {"preferred_speed_m_s": {"mean": 5.0, "sd": 0.2}}},
         "gait.preferred_speed_m_s.mean", "[0.2, 2.5]"),
        ({"age": {"mean_y": -1}}, "age.mean_y", "[18, 100]"),
        ({"ankle": {"damping_nms_per_rad_per_kg": {"mean": 0.05, "sd": 5.0}}},
         "ankle.damping_nms_per_rad_per_kg.sd", "[0, 1]"),
    ],
)  # fmt: skip
def test_implausible_population_parameters_are_refused_with_their_range(data, field, bound):
    with pytest.raises(InputError) as caught:
        CohortSpec.from_dict(data)
    assert caught.value.field == field or str(caught.value).startswith(field), str(caught.value)
    assert bound in str(caught.value)


def test_the_default_population_is_plausible():
    CohortSpec()  # every default inside its range (the ranges cannot exclude the defaults)
