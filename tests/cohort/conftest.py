"""Shared fixtures: a small default cohort."""

from __future__ import annotations

import pytest

from kneestudy.cohort import Cohort, CohortSpec, generate


@pytest.fixture(scope="session")
def small_cohort() -> Cohort:
    """A default-spec cohort of 25 subjects, seed 3."""
    return generate(CohortSpec(), 25, seed=3)
