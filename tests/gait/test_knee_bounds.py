"""Tests of gait.knee_bounds: every bound has its basis and source; published sides are the
published settings' envelope; the naive setting lies inside."""

from __future__ import annotations

import math

import pytest

from kneestudy.gait import KNEE_PARAMETER_BOUNDS, PHASES
from kneestudy.gait.knee_bounds import (
    BASES,
    BOUNDS_REFERENCE_MASS_KG,
    PARAMETERS,
    bound_basis,
    parameter_bounds,
    published_envelope,
    published_settings,
    sources,
)
from kneestudy.gait.prosthesis import naive_knee_for_mass, scaled_bounds


def test_every_bound_has_a_basis_and_a_note() -> None:
    bounds = parameter_bounds()
    assert set(bounds) == {(p, q) for p in PHASES for q in PARAMETERS}
    for bound in bounds.values():
        assert bound.low_basis in BASES and bound.high_basis in BASES
        assert bound.low < bound.high and len(bound.note) > 20


def test_every_published_setting_cites_its_source() -> None:
    cited = sources()
    settings = published_settings()
    assert {s.source_id for s in settings} == set(cited)
    for row in cited.values():
        assert row["citation"] and row["table"] and row["population"]
    for setting in settings:
        assert setting.printed and setting.phase in PHASES
        assert setting.stiffness_nm_per_rad >= 0 and setting.damping_nms_per_rad >= 0


def test_a_published_side_is_the_published_envelope() -> None:
    published = 0
    for (phase, parameter), bound in parameter_bounds().items():
        low, high = published_envelope(phase, parameter)
        if bound.low_basis == "published":
            assert bound.low == pytest.approx(low, rel=1e-4)
            published += 1
        if bound.high_basis == "published":
            assert bound.high == pytest.approx(high, rel=1e-4)
            published += 1
    # The stance stiffness and equilibrium caps (Sup et al. 2009).
    assert published == 4
    assert bound_basis("stf", "equilibrium_deg", "high") == "published"
    assert bound_basis("swf", "damping_nms_per_rad", "high") == "safety"


def test_the_envelope_converts_the_printed_units() -> None:
    # Sup et al. 2009: 5.0 N·m/deg in mid-stance, the largest stance stiffness published.
    assert published_envelope("stf", "stiffness_nm_per_rad")[1] == pytest.approx(
        5.0 * 180.0 / math.pi, rel=1e-5
    )
    assert published_envelope("ste", "equilibrium_deg") == (8.0, 16.0)


@pytest.mark.parametrize("mass_kg", [45.0, 75.0, 130.0])
def test_the_naive_setting_lies_inside_the_bounds(mass_kg: float) -> None:
    naive = naive_knee_for_mass(mass_kg)
    for phase, (low, high) in scaled_bounds(mass_kg).items():
        for name in PARAMETERS:
            assert getattr(low, name) <= getattr(naive[phase], name) <= getattr(high, name)
    assert scaled_bounds(BOUNDS_REFERENCE_MASS_KG) == KNEE_PARAMETER_BOUNDS
