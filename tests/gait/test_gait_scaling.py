"""ScaledGait's explicit scaling table: every healthy-gait parameter has a stated rule that
agrees with its unit, and scaling to a body gives the analytic factors."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from kneestudy.gait.controller import (
    GAIT_SCALING,
    REFERENCE_HEIGHT_M,
    REFERENCE_LEG_LENGTH_M,
    REFERENCE_MASS_KG,
    GaitParameters,
    GaitScale,
    ScaledGait,
)


def _rule_from_unit(name: str) -> GaitScale:
    """The rule a parameter's name implies (the balance gains are named without a unit)."""
    if name.endswith("_kp"):
        return GaitScale.STIFFNESS
    if name.endswith("_kd"):
        return GaitScale.DAMPING
    if name.endswith("_m_s"):
        return GaitScale.SPEED
    if name.endswith("_s"):
        return GaitScale.TIME
    return {"balance_cd": GaitScale.PER_LENGTH, "balance_cv": GaitScale.PER_SPEED}.get(
        name, GaitScale.NONE
    )


def test_every_parameter_has_a_rule_that_agrees_with_its_unit():
    assert list(GAIT_SCALING) == GaitParameters.names()
    assert {name: _rule_from_unit(name) for name in GAIT_SCALING} == GAIT_SCALING


def test_scaling_gives_the_analytic_factors():
    # Twice the reference mass at the reference height, legs four times as long: stiffness
    # x2, time and speed x2 (sqrt 4), damping x4, the balance gains / 4 and / 2.
    body = SimpleNamespace(
        mass_kg=2 * REFERENCE_MASS_KG,
        height_m=REFERENCE_HEIGHT_M,
        leg_length_m=4 * REFERENCE_LEG_LENGTH_M,
    )
    factor = {
        GaitScale.NONE: 1.0,
        GaitScale.STIFFNESS: 2.0,
        GaitScale.DAMPING: 4.0,
        GaitScale.TIME: 2.0,
        GaitScale.SPEED: 2.0,
        GaitScale.PER_LENGTH: 0.25,
        GaitScale.PER_SPEED: 0.5,
    }
    reference = GaitParameters()
    scaled = ScaledGait.for_body(reference, body).params  # type: ignore[arg-type]
    for name, rule in GAIT_SCALING.items():
        expected = getattr(reference, name) * factor[rule]
        assert getattr(scaled, name) == pytest.approx(expected, rel=1e-12), name
    same = SimpleNamespace(
        mass_kg=REFERENCE_MASS_KG, height_m=REFERENCE_HEIGHT_M, leg_length_m=REFERENCE_LEG_LENGTH_M
    )
    assert ScaledGait.for_body(reference, same).params == reference  # type: ignore[arg-type]
