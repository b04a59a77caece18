"""Settings for the whole test suite."""

from __future__ import annotations

import pytest

from kneestudy.reports.writer import STRICT_ENV


@pytest.fixture(autouse=True)
def strict_reports(monkeypatch: pytest.MonkeyPatch) -> None:
    """A report part that fails raises instead of becoming a "Not estimable" note, so that a
    failure on valid data fails its test (the fuzz tests of damaged folders lift it)."""
    monkeypatch.setenv(STRICT_ENV, "1")
