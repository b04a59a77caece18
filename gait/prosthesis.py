"""The prosthetic knee: a 4-phase finite-state impedance controller (Open Source Leg style).

Phases and the events that start them:

=====  ==============================  ===========================================
phase  meaning                         starts at
=====  ==============================  ===========================================
stf    early stance (loading)          heel strike of the prosthetic foot
ste    late stance (push-off)          the loaded prosthetic ankle dorsiflexing past 6 deg
swf    swing flexion                   toe-off of the prosthetic foot
swe    swing extension                 peak knee flexion in swing
=====  ==============================  ===========================================

Late stance starts on the Open Source Leg example controller's own event, the loaded ankle
dorsiflexing past 6 deg (``gait.controller.STE_ONSET_DORSIFLEXION_RAD``): the onset of push-off,
so the late-stance equilibrium is the pre-swing one a powered knee sets (Sup et al. 2009's
push-off phase), and mid-stance is early stance's.

Each phase is an impedance ``tau = -K (theta - theta_e) - B theta_dot``. The naive
controller is the per-state knee impedance of the Open Source Leg's example walking
controller (the ``opensourceleg`` library from release 1.2.8; the device: Azocar et al.
2020, "Design and clinical implementation of an open-source bionic leg", Nat Biomed Eng
4:941-953). The library documents these values as "roughly tuned for a moderately paced
walking gait" and names no user mass; this project takes them as a 60 kg user's
(:data:`OSL_REFERENCE_MASS_KG`, an assumption) and scales stiffness and damping linearly
with body mass (equilibria unchanged), the standard practice of normalising impedance by
body proportions, with one adjustment for all subjects (``SWF_DAMPING_ADJUSTMENT``).

The range a tuner may choose in (``KNEE_PARAMETER_BOUNDS``) is the table
``gait/data/knee_parameter_bounds.csv``, each side with its basis (published clinical
settings of powered knees, a measured safety limit, or a project choice) and reason
(:mod:`gait.knee_bounds`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from enum import IntEnum

from kneestudy.gait.knee_bounds import (
    BOUNDS_REFERENCE_MASS_KG,
    OSL_REFERENCE_MASS_KG,
    PARAMETERS,
    parameter_bounds,
)

PHASES: tuple[str, ...] = ("stf", "ste", "swf", "swe")


class KneePhase(IntEnum):
    """The prosthetic knee's phases in gait order; the value indexes :data:`PHASES`."""

    STF = 0  #: stance flexion (loading response), from the prosthetic heel strike
    STE = 1  #: stance extension (late stance), from push-off onset
    SWF = 2  #: swing flexion, from toe-off
    SWE = 3  #: swing extension, from peak swing flexion


@dataclass(frozen=True, slots=True)
class KneeImpedance:
    """Impedance of the prosthetic knee in one phase.

    Attributes:
        stiffness_nm_per_rad: K, N·m/rad.
        equilibrium_deg: theta_e (the set-point theta_s of the paper), degrees of flexion.
        damping_nms_per_rad: B (the paper's C), N·m·s/rad.
    """

    stiffness_nm_per_rad: float
    equilibrium_deg: float
    damping_nms_per_rad: float

    def scaled(self, factor: float) -> KneeImpedance:
        """Stiffness and damping multiplied by ``factor`` (equilibrium unchanged)."""
        return replace(
            self,
            stiffness_nm_per_rad=self.stiffness_nm_per_rad * factor,
            damping_nms_per_rad=self.damping_nms_per_rad * factor,
        )


#: The OSL example controller's knee impedance (K N·m/rad, theta_e deg, B N·m·s/rad), taken as
#: a 60 kg user's.
OSL_DEFAULTS_60KG: Mapping[str, KneeImpedance] = {
    "stf": KneeImpedance(99.372, 5.0, 3.180),
    "ste": KneeImpedance(99.372, 8.0, 1.272),
    "swf": KneeImpedance(39.749, 60.0, 0.063),
    "swe": KneeImpedance(15.899, 5.0, 3.816),
}


#: The one adjustment of the OSL defaults, made once for every subject: swing-flexion
#: damping x20 (0.063 -> 1.26 N·m·s/rad at 60 kg). The OSL's published 0.063 is the
#: controller's share on top of a real knee actuator's transmission friction and
#: reflected inertia, which the model does not have; with it alone the modelled knee
#: swings through to 80 degrees (Winter: 60) and, with swing-flexion parameters drawn
#: within the bounds, to the 130-degree joint limit. x20 brought the naive swing peak
#: to about 70 degrees of the default subject when it was set; on the shipped gait it is
#: 72 degrees (``kneestudy walk``). It was not raised again to meet the 55-70 degree range:
#: x1.5 more (x30) gives 69 degrees but toe scuff on 65% of the 1.50 m body's strides (40 strides).
SWF_DAMPING_ADJUSTMENT = 20.0


def _naive_60kg() -> dict[str, KneeImpedance]:
    naive = dict(OSL_DEFAULTS_60KG)
    swf = naive["swf"]
    naive["swf"] = replace(
        swf, damping_nms_per_rad=swf.damping_nms_per_rad * SWF_DAMPING_ADJUSTMENT
    )
    return naive


#: The naive controller for a 60 kg user: the OSL defaults with the one adjustment above.
NAIVE_60KG: Mapping[str, KneeImpedance] = _naive_60kg()


def naive_knee_for_mass(mass_kg: float) -> dict[str, KneeImpedance]:
    """The naive (body-mass normalised) impedance of every phase for a user of ``mass_kg``."""
    factor = mass_kg / OSL_REFERENCE_MASS_KG
    return {phase: imp.scaled(factor) for phase, imp in NAIVE_60KG.items()}


def _load_bounds() -> dict[str, tuple[KneeImpedance, KneeImpedance]]:
    table = parameter_bounds()

    def corner(phase: str, side: str) -> KneeImpedance:
        return KneeImpedance(
            *(getattr(table[(phase, name)], side) for name in PARAMETERS)  # K, theta_e, B order
        )

    bounds = {phase: (corner(phase, "low"), corner(phase, "high")) for phase in PHASES}
    naive = {
        p: imp.scaled(BOUNDS_REFERENCE_MASS_KG / OSL_REFERENCE_MASS_KG)
        for p, imp in NAIVE_60KG.items()
    }
    for phase, (low, high) in bounds.items():
        for name in PARAMETERS:
            value = getattr(naive[phase], name)
            if not getattr(low, name) <= value <= getattr(high, name):
                raise ValueError(
                    f"knee_parameter_bounds.csv: the naive {phase} {name} {value} "
                    "lies outside its bounds"
                )
    return bounds


#: Per-phase (low, high) impedance a tuner may choose, for a 75 kg user (scale stiffness and
#: damping by mass/75 with ``scaled_bounds``): ``gait/data/knee_parameter_bounds.csv``. The
#: stance stiffness and equilibrium caps are the published clinical settings' (Sup et al. 2009:
#: 5.0 N·m/deg, 13 deg in mid-stance, 16 deg in push-off); both swing damping caps are measured
#: safety limits; every other side is a project choice around the naive setting, its reason in
#: the table. The naive setting lies inside (checked at import).
KNEE_PARAMETER_BOUNDS: Mapping[str, tuple[KneeImpedance, KneeImpedance]] = _load_bounds()


def scaled_bounds(mass_kg: float) -> dict[str, tuple[KneeImpedance, KneeImpedance]]:
    """``KNEE_PARAMETER_BOUNDS`` for a user of ``mass_kg``."""
    factor = mass_kg / BOUNDS_REFERENCE_MASS_KG
    return {
        p: (lo.scaled(factor), hi.scaled(factor)) for p, (lo, hi) in KNEE_PARAMETER_BOUNDS.items()
    }
