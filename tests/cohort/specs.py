"""Spec helpers shared by the cohort tests."""

from __future__ import annotations

from kneestudy.cohort import CohortSpec

#: Inclusion criteria as wide as the plausible-body bounds: they exclude (almost) nobody, so
#: the enrolled bodies follow the spec's distributions untruncated. Age criteria stay default.
OPEN_BODY_CRITERIA = {
    "height_m": {"min": 1.0, "max": 2.5},
    "mass_kg": {"min": 20.0, "max": 250.0},
    "bmi": {"min": 12.0, "max": 60.0},
}


def open_spec(**changes: object) -> CohortSpec:
    """Return the default spec with open body criteria and the top-level ``changes``."""
    return CohortSpec.from_dict({"inclusion": dict(OPEN_BODY_CRITERIA), **changes})
