"""Shared fixtures of the gait tests: nominal subjects and one compiled model."""

from __future__ import annotations

import pytest

from cohort import Subject


@pytest.fixture(scope="session")
def default_subject() -> Subject:
    """The default nominal subject: 1.75 m, 75 kg, male, right-side prosthesis."""
    return Subject.from_anthropometry(1.75, 75.0, "male")


@pytest.fixture(scope="session")
def left_subject() -> Subject:
    """A nominal female subject with a left-side prosthesis."""
    return Subject.from_anthropometry(1.62, 64.0, "female", amputation_side="left")
