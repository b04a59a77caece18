"""Tests of infra.criteria: the words of the cohort's inclusion criteria."""

from __future__ import annotations

from kneestudy.infra.criteria import criterion_label, exclusion_reason


def test_exclusions_read_with_their_range_and_unit():
    assert exclusion_reason("age_y", 18, 80) == "age outside [18, 80] y"
    assert exclusion_reason("bmi", 18.5, 35.0) == "BMI outside [18.5, 35] kg/m²"
    assert exclusion_reason("mass_kg", 45.0, 150.0) == "mass outside [45, 150] kg"


def test_an_unknown_criterion_reads_as_its_name_with_no_unit():
    assert criterion_label("grip_n") == ("grip_n", "")
    assert exclusion_reason("grip_n", 1, 2) == "grip_n outside [1, 2]"
