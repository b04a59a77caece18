"""One-at-a-time perturbations of the walker's assumptions, for sensitivity analyses.

A :class:`Perturbation` multiplies one group of walker parameters by a factor: the foot-floor
contact's stiffness or damping, the passive prosthetic ankle's stiffness, the prosthesis'
masses, the controller's balance gains or the subject's gait-noise SDs. ``Walker(...,
perturbation=...)`` builds the perturbed subject's model; everything else (the seed, and so
every noise draw) stays the same, so a perturbed walk and the nominal one share their random
numbers.

Contact: MuJoCo's contact is a spring-damper whose ``solref = (timeconst, dampratio)`` gives
a stiffness proportional to ``1 / (timeconst² dampratio²)`` and a damping proportional to
``1 / timeconst`` (MuJoCo documentation, "Solver parameters"). Stiffness × f keeps the
damping: ``dampratio / √f``; damping × f keeps the stiffness: ``timeconst / f`` and
``dampratio × f``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Any

import mujoco

from kneestudy.gait.body import BodyParameters
from kneestudy.gait.controller import GaitParameters
from kneestudy.gait.model import FOOT_SPHERES, SIDES, foot_sphere_name

#: What each perturbable parameter group scales, by its name in protocols.
PARAMETERS = MappingProxyType(
    {
        "contact_stiffness": "foot-floor contact stiffness (both feet; damping kept)",
        "contact_damping": "foot-floor contact damping (both feet; stiffness kept)",
        "prosthetic_ankle_stiffness": "passive prosthetic ankle stiffness",
        "prosthesis_mass": "mass and inertia of the prosthetic shank and foot",
        "balance_gains": "the controller's foot-placement balance gains (balance_cd, balance_cv)",
        "gait_noise": "the subject's gait-noise SDs (stride-time CV, day speed SD, knee noise SD)",
    }
)
#: Smallest and largest factor a perturbation may apply.
FACTOR_RANGE = (0.1, 10.0)


@dataclass(frozen=True, slots=True)
class Perturbation:
    """Multiply one parameter group (:data:`PARAMETERS`) by ``factor``.

    Attributes:
        parameter: the group's name.
        factor: the multiplier, within :data:`FACTOR_RANGE` (1.0: the nominal walker).

    Raises:
        ValueError: an unknown group or a factor outside the range.
    """

    parameter: str
    factor: float

    def __post_init__(self) -> None:
        if self.parameter not in PARAMETERS:
            raise ValueError(
                f"unknown walker parameter {self.parameter!r}; expected one of "
                f"{', '.join(PARAMETERS)}"
            )
        low, high = FACTOR_RANGE
        if not (isinstance(self.factor, int | float) and low <= self.factor <= high):
            raise ValueError(f"factor must lie in [{low}, {high}], got {self.factor!r}")

    @property
    def label(self) -> str:
        """``contact_stiffness x0.5``."""
        return f"{self.parameter} x{self.factor:g}"

    def subject(self, subject: Any) -> Any:
        """The subject with its perturbed fields (a copy; the same object if none change)."""
        f = self.factor
        if self.parameter == "prosthetic_ankle_stiffness":
            return subject.replace(
                prosthetic_ankle_stiffness_nm_per_rad=subject.prosthetic_ankle_stiffness_nm_per_rad
                * f
            )
        if self.parameter == "gait_noise":
            return subject.replace(
                stride_time_cv=subject.stride_time_cv * f,
                speed_day_sd_m_s=subject.speed_day_sd_m_s * f,
                knee_noise_sd_deg=subject.knee_noise_sd_deg * f,
            )
        return subject

    def body(self, body: BodyParameters) -> BodyParameters:
        """The body with its perturbed links (prosthesis masses; total mass updated)."""
        if self.parameter != "prosthesis_mass":
            return body
        shank = replace(body.prosthetic_shank, mass_kg=body.prosthetic_shank.mass_kg * self.factor)
        foot = replace(body.prosthetic_foot, mass_kg=body.prosthetic_foot.mass_kg * self.factor)
        added = (shank.mass_kg - body.prosthetic_shank.mass_kg) + (
            foot.mass_kg - body.prosthetic_foot.mass_kg
        )
        return replace(
            body, prosthetic_shank=shank, prosthetic_foot=foot, mass_kg=body.mass_kg + added
        )

    def gait(self, params: GaitParameters) -> GaitParameters:
        """The controller's parameters, perturbed."""
        if self.parameter != "balance_gains":
            return params
        return params.with_values(
            balance_cd=params.balance_cd * self.factor, balance_cv=params.balance_cv * self.factor
        )

    def spec(self, spec: mujoco.MjSpec) -> None:
        """Perturb the uncompiled model in place (the feet's contact)."""
        if self.parameter not in ("contact_stiffness", "contact_damping"):
            return
        for side in SIDES:
            for sphere in FOOT_SPHERES:
                geom = spec.geom(foot_sphere_name(sphere, side))
                timeconst, dampratio = (float(v) for v in geom.solref)
                if self.parameter == "contact_stiffness":
                    geom.solref = [timeconst, dampratio / math.sqrt(self.factor)]
                else:
                    geom.solref = [timeconst / self.factor, dampratio * self.factor]
