"""gait.responses: the shipped knee response directions load, each with its basis; a mechanics
row gives its reasoning and claims no published size, and the report reads the same table."""

from __future__ import annotations

import dataclasses

import pytest

from kneestudy.gait.prosthesis import PHASES
from kneestudy.gait.responses import (
    BASES,
    PARAMETERS,
    RESPONSE_COLUMNS,
    ResponseDirection,
    knee_response_directions,
)
from kneestudy.gait.stride_features import FEATURE_NAMES
from kneestudy.reports.kinds import walker_validation as validation


def test_every_shipped_direction_names_a_phase_parameter_feature_and_basis():
    rows = knee_response_directions()
    assert len(rows) >= 10
    for row in rows:
        assert row.phase in PHASES
        assert row.parameter in PARAMETERS
        assert row.change == "increase"
        assert row.feature in FEATURE_NAMES
        assert row.expected_direction in (-1, 1)
        assert row.basis in BASES
    # Every phase's stiffness, equilibrium and damping has at least one stated direction.
    for phase in PHASES:
        assert {r.parameter for r in rows if r.phase == phase} == set(PARAMETERS), phase


def test_a_mechanics_row_gives_reasoning_not_a_finding():
    for row in knee_response_directions():
        if row.basis == "mechanics":
            assert row.source.startswith("mechanics"), row
            assert not row.size_note, row
        else:
            assert row.source and not row.source.lower().startswith("mechanics"), row


def test_the_loader_refuses_rows_that_misstate_their_basis():
    row = knee_response_directions()[0]
    with pytest.raises(ValueError, match="reasoning"):
        dataclasses.replace(row, basis="mechanics", source="Wang et al. 2013")
    with pytest.raises(ValueError, match="published size"):
        dataclasses.replace(row, basis="mechanics", size_note="5 deg per N m/deg")
    with pytest.raises(ValueError, match="cites the text"):
        dataclasses.replace(row, basis="published", source="mechanics: a spring")
    with pytest.raises(ValueError, match="per-stride feature"):
        dataclasses.replace(row, feature="knee_angle")
    with pytest.raises(ValueError, match=r"\+1 or -1"):
        dataclasses.replace(row, expected_direction=0)
    assert isinstance(row, ResponseDirection)


def test_the_report_reads_the_same_table_without_importing_gait():
    assert validation.RESPONSE_COLUMNS == RESPONSE_COLUMNS
    path = validation.shipped_response_directions_path()
    assert path is not None
    table = validation.read_response_directions(path)
    rows = knee_response_directions()
    assert len(table) == len(rows)
    for read, row in zip(table.itertuples(index=False), rows, strict=True):
        assert (read.phase, read.parameter, read.feature, int(read.expected_direction)) == (
            row.phase,
            row.parameter,
            row.feature,
            row.expected_direction,
        )
