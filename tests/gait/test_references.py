"""gait.references: the shipped reference ranges load, each with its source and basis."""

from __future__ import annotations

import math

import pytest

from gait.references import ReferenceRange, reference_ranges, reference_rows
from gait.stride_features import FEATURE_NAMES


def test_every_shipped_range_names_a_measured_feature_and_its_source():
    ranges = reference_ranges()
    assert len(ranges) >= 15
    assert {r.population for r in ranges} == {"healthy", "prosthetic"}
    for r in ranges:
        assert r.feature in FEATURE_NAMES
        assert r.source and r.basis and r.source_value
        assert r.low <= r.high and not math.isnan(r.low)
    assert len(reference_rows()) == len(ranges)


@pytest.mark.parametrize(("changes", "message"), [
    ({"feature": "walking_joy"}, "not a per-stride feature"),
    ({"population": "elderly"}, "population must be one of"),
    ({"low": 2.0, "high": 1.0}, "needs low <= high"),
    ({"source": " "}, "names no source"),
])  # fmt: skip
def test_a_malformed_range_is_refused(changes, message):
    row = {**reference_rows()[0], **changes}
    with pytest.raises(ValueError, match=message):
        ReferenceRange(**row)
