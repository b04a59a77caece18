"""gait.references: the shipped reference ranges load, each with its source and basis; every
row cites a publication (with its sample size and population) or says it is an assumption."""

from __future__ import annotations

import math
import re

import pytest

from kneestudy.gait.references import (
    ASSUMPTION_PREFIX,
    ReferenceRange,
    reference_kind,
    reference_ranges,
    reference_rows,
)
from kneestudy.gait.stride_features import FEATURE_NAMES

#: Words that name a population of able-bodied people or of prosthesis users in a source.
ABLE_BODIED = re.compile(r"able-bodied", re.IGNORECASE)
PROSTHESIS_USERS = re.compile(r"transfemoral|above-knee|amput", re.IGNORECASE)
#: Words that name the device of prosthesis users (or say none is recorded).
DEVICE = re.compile(r"knee|prosthesis|device", re.IGNORECASE)


def test_every_shipped_range_names_a_measured_feature_and_its_source():
    ranges = reference_ranges()
    assert len(ranges) >= 15
    assert {r.population for r in ranges} == {"healthy", "prosthetic"}
    for r in ranges:
        assert r.feature in FEATURE_NAMES
        assert r.source and r.basis and r.source_value
        assert r.low <= r.high and not math.isnan(r.low)
    assert len(reference_rows()) == len(ranges)


def test_no_row_cites_a_project_issue():
    for r in reference_ranges():
        for text in (r.source, r.basis, r.source_value):
            assert not re.search(r"\bissues?\b", text, re.IGNORECASE), (r.feature, text)


def test_every_row_has_its_sample_and_population_or_is_labelled_an_assumption():
    ranges = reference_ranges()
    for r in ranges:
        if r.kind == "assumption":
            assert r.basis.startswith(ASSUMPTION_PREFIX), r.feature
            continue
        where = f"{r.feature} ({r.population})"
        assert re.match(r"^[1-9][0-9]*$", r.n), f"{where}: n {r.n!r} is not a sample size"
        assert f"{r.n} " in r.source, f"{where}: the source does not restate n = {r.n}"
        if r.population == "healthy":
            assert ABLE_BODIED.search(r.source), where
        else:
            assert PROSTHESIS_USERS.search(r.source), where
            assert DEVICE.search(r.source), f"{where}: no device type"
    kinds = {r.kind for r in ranges}
    assert kinds == {"published", "assumption"}


def test_an_assumption_is_named_by_its_basis():
    assert reference_kind("assumption: the band is the project's") == "assumption"
    assert reference_kind("  Assumption: a target") == "assumption"
    assert reference_kind("the lower mean - 2 SD to the higher mean + 2 SD") == "published"


@pytest.mark.parametrize(("changes", "message"), [
    ({"feature": "walking_joy"}, "not a per-stride feature"),
    ({"population": "elderly"}, "population must be one of"),
    ({"low": 2.0, "high": 1.0}, "needs low <= high"),
    ({"source": " "}, "names no source"),
    ({"n": "", "basis": "the stated range"}, "a published range gives its sample size n"),
])  # fmt: skip
def test_a_malformed_range_is_refused(changes, message):
    row = {**reference_rows()[0], **changes}
    with pytest.raises(ValueError, match=message):
        ReferenceRange(**row)
