"""gait.perturbation: each parameter group moves what it names, and factor 1 is the nominal walk."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kneestudy.gait import Walker
from kneestudy.gait.model import FOOT_SOLREF, FOOT_SPHERES, SIDES, foot_sphere_name
from kneestudy.gait.perturbation import PARAMETERS, Perturbation


def _knees(walker: Walker, n: int) -> np.ndarray:
    return np.array([r.prosthetic_knee_deg for r in walker.walk(n)])


@pytest.mark.parametrize("parameter", list(PARAMETERS))
def test_a_factor_of_one_walks_the_nominal_strides_exactly(default_subject, parameter):
    nominal = _knees(Walker(default_subject, seed=3), 3)
    same = _knees(Walker(default_subject, seed=3, perturbation=Perturbation(parameter, 1.0)), 3)
    np.testing.assert_array_equal(same, nominal)


@pytest.mark.parametrize("parameter", list(PARAMETERS))
def test_a_factor_other_than_one_changes_the_walk(default_subject, parameter):
    nominal = _knees(Walker(default_subject, seed=3), 3)
    moved = _knees(Walker(default_subject, seed=3, perturbation=Perturbation(parameter, 1.5)), 3)
    assert np.max(np.abs(moved - nominal)) > 0.01


def _contact_stiffness_and_damping(model) -> tuple[float, float]:
    """MuJoCo's spring-damper of a solref (timeconst, dampratio), up to common constants:
    stiffness 1 / (timeconst² dampratio²), damping 1 / timeconst."""
    geom = model.geom(foot_sphere_name(FOOT_SPHERES[0], SIDES[0]))
    timeconst, dampratio = (float(v) for v in geom.solref)
    return 1.0 / (timeconst * dampratio) ** 2, 1.0 / timeconst


@pytest.mark.parametrize(("parameter", "stiffness", "damping"), [
    ("contact_stiffness", 4.0, 1.0),
    ("contact_damping", 1.0, 4.0),
])  # fmt: skip
def test_contact_perturbations_scale_one_of_stiffness_and_damping(
    default_subject, parameter, stiffness, damping
):
    k0, b0 = 1.0 / (FOOT_SOLREF[0] * FOOT_SOLREF[1]) ** 2, 1.0 / FOOT_SOLREF[0]
    walker = Walker(default_subject, seed=0, perturbation=Perturbation(parameter, 4.0))
    k, b = _contact_stiffness_and_damping(walker.model)
    assert k / k0 == pytest.approx(stiffness)
    assert b / b0 == pytest.approx(damping)


def test_prosthesis_mass_scales_the_prosthetic_links_and_the_total(default_subject):
    nominal = Walker(default_subject, seed=0)
    heavy = Walker(default_subject, seed=0, perturbation=Perturbation("prosthesis_mass", 2.0))
    side = nominal.body.prosthetic_side
    for link in ("shank", "foot"):
        before = nominal.model.body(f"{link}_{side}").mass[0]
        after = heavy.model.body(f"{link}_{side}").mass[0]
        assert after == pytest.approx(2.0 * before)
    added = nominal.body.prosthetic_shank.mass_kg + nominal.body.prosthetic_foot.mass_kg
    assert heavy.body.mass_kg == pytest.approx(nominal.body.mass_kg + added)
    assert sum(heavy.model.body_mass) == pytest.approx(heavy.body.mass_kg)


def test_subject_and_controller_groups_scale_their_fields(default_subject):
    p = Perturbation("gait_noise", 2.0)
    noisy = p.subject(default_subject)
    assert noisy.knee_noise_sd_deg == pytest.approx(2.0 * default_subject.knee_noise_sd_deg)
    assert noisy.stride_time_cv == pytest.approx(2.0 * default_subject.stride_time_cv)
    ankle = Perturbation("prosthetic_ankle_stiffness", 0.5).subject(default_subject)
    assert ankle.prosthetic_ankle_stiffness_nm_per_rad == pytest.approx(
        0.5 * default_subject.prosthetic_ankle_stiffness_nm_per_rad
    )
    walker = Walker(default_subject, seed=0, perturbation=Perturbation("balance_gains", 2.0))
    nominal = Walker(default_subject, seed=0)
    assert walker.controller.gait.balance_cd == pytest.approx(
        2.0 * nominal.controller.gait.balance_cd
    )


@pytest.mark.parametrize(("parameter", "factor", "message"), [
    ("contact_friction", 2.0, "unknown walker parameter 'contact_friction'"),
    ("gait_noise", 0.0, r"factor must lie in \[0.1, 10.0\]"),
    ("gait_noise", math.nan, "factor must lie in"),
])  # fmt: skip
def test_bad_perturbations_are_refused(parameter, factor, message):
    with pytest.raises(ValueError, match=message):
        Perturbation(parameter, factor)
