"""Shared fixtures of the gait tests: nominal subjects and one compiled model."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import mujoco
import pytest

from kneestudy.cohort import Subject
from kneestudy.gait import build_spec

#: The class itself, for the stand-in that ``build_model_with_extras_ahead`` puts in its place.
_MJSPEC = mujoco.MjSpec


@pytest.fixture(scope="session")
def default_subject() -> Subject:
    """The default nominal subject: 1.75 m, 75 kg, male, right-side prosthesis."""
    return Subject.from_anthropometry(1.75, 75.0, "male")


@pytest.fixture(scope="session")
def left_subject() -> Subject:
    """A nominal female subject with a left-side prosthesis."""
    return Subject.from_anthropometry(1.62, 64.0, "female", amputation_side="left")


def _spec_with_extras_ahead() -> mujoco.MjSpec:
    """An ``MjSpec`` that already holds one element of every kind the walker addresses.

    A world geom, a body on a slide joint with a geom and a site, a motor and two sensors
    (1 + 3 values), all named ``extra_*``: built into first, they come ahead of the walker's
    elements in every array. They do not touch the walker (no contact, no coupling, zero
    control), so it walks as without them, up to rounding.
    """
    spec = _MJSPEC()
    inert = {"contype": 0, "conaffinity": 0}
    spec.worldbody.add_geom(
        name="extra_marker",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        pos=[0.0, 2.0, 0.5],
        size=[0.05, 0.0, 0.0],
        **inert,
    )
    cart = spec.worldbody.add_body(name="extra_cart", pos=[0.0, 2.0, 0.5])
    cart.explicitinertial = True
    cart.mass = 1.0
    cart.inertia = [0.01, 0.01, 0.01]
    cart.add_joint(name="extra_slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1.0, 0.0, 0.0])
    cart.add_geom(name="extra_cart_geom", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05] * 3, **inert)
    cart.add_site(name="extra_site")
    spec.add_actuator(name="extra_motor", target="extra_slide", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    spec.add_sensor(name="extra_clock", type=mujoco.mjtSensor.mjSENS_CLOCK)
    spec.add_sensor(
        name="extra_site_pos",
        type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname="extra_site",
    )
    return spec


@pytest.fixture(scope="session")
def build_model_with_extras_ahead() -> Callable[[Any], mujoco.MjModel]:
    """``gait.build_model`` with extra elements of every kind ahead of the walker's.

    ``build_spec`` is run with ``mujoco.MjSpec`` standing in for a spec that already holds
    the extras, so they come first in ``qpos``, ``qvel``, ``sensordata``, ``ctrl`` and the
    geom, body and site arrays (see ``_spec_with_extras_ahead``).
    """

    def build(subject: Any) -> mujoco.MjModel:
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(mujoco, "MjSpec", _spec_with_extras_ahead)
            spec = build_spec(subject)
        return spec.compile()

    return build
