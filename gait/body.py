"""Link parameters of the 7-link walker, derived from a subject.

The walker needs, per link, a length, a mass, a centre-of-mass position and a
radius of gyration. They come from the subject's own segment parameters (drawn by
``cohort``); the prosthetic shank and foot replace the biological ones on the
amputated side.

Prosthesis inertial properties (documented choice, not fitted):
    A powered transfemoral prosthesis (knee unit, pylon, foot and shoe) weighs
    about 3-5 kg, less than the intact shank and foot of an adult (about 4.6 kg at
    75 kg body mass). Prosthetic segments are commonly reported at 35-80% of the
    intact segment mass with the centre of mass shifted proximally, towards the
    knee unit (e.g. Mattes, Martin & Bowker 2000, Arch Phys Med Rehabil
    81:561-568, for transtibial limbs). We use 75% of the
    intact shank mass with the COM at 30% of the shank length from the knee and a
    radius of gyration of 0.30 L about the COM, and 70% of the intact foot mass
    with the foot's own geometry.

Prosthetic foot geometry (documented choice, not fitted; the lever that moves the ground
reaction force behind the knee in loading response):
    The pylon of a prosthetic foot stands over the keel, and the heel of foot and
    shoe reaches further behind it than the calcaneus reaches behind the intact
    ankle; the shoe's heel also sits lower than the forefoot. We put the prosthetic
    heel contact 0.37 foot lengths behind the ankle (intact: 0.22) and 0.038 foot
    lengths (about 1 cm) below the sole. With the intact geometry the walker's ground
    reaction force passes 3-4.5 cm in front of the knee through loading response
    and the knee sits on its extension stop from heel strike to toe-off, which is
    not how users of powered impedance knees walk (they flex about 5-15 degrees in
    loading response; Azocar et al. 2020, Nat Biomed Eng 4:941-953). With this heel
    and the shipped gait, whose intact pre-swing hip cap
    (``GaitParameters.healthy_preswing_hip_nm_per_kg``) keeps the intact swing hip from
    pushing the prosthetic foot back, the default subject's naive knee yields about 6
    degrees at 11% of the cycle (``kneestudy walk``; how earlier gaits fared with this heel:
    ``gait/tuning_candidates/README.md``).
    The heel extension is a light keel: the foot's COM stays where the intact foot's is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from kneestudy.cohort.subject import SegmentParameters

#: Prosthetic shank mass as a fraction of the intact shank mass.
PROSTHETIC_SHANK_MASS_FRACTION = 0.75
#: Prosthetic shank COM from the knee, as a fraction of shank length.
PROSTHETIC_SHANK_COM_FRACTION = 0.30
#: Prosthetic shank radius of gyration about its COM, as a fraction of shank length.
PROSTHETIC_SHANK_GYRATION_FRACTION = 0.30
#: Prosthetic foot mass as a fraction of the intact foot mass.
PROSTHETIC_FOOT_MASS_FRACTION = 0.70

#: Winter (2009) Table 4.1 / Fig. 4.1: ankle height and foot geometry as fractions of stature.
ANKLE_HEIGHT_FRACTION = 0.039
#: Heel contact behind the ankle and ball-of-foot contact ahead of it, in foot lengths.
HEEL_BEHIND_ANKLE_FRACTION = 0.22
TOE_AHEAD_OF_ANKLE_FRACTION = 0.60
#: Prosthetic foot: heel contact behind the pylon and its drop below the sole, in foot
#: lengths (see the module docstring).
PROSTHETIC_HEEL_BEHIND_ANKLE_FRACTION = 0.37
PROSTHETIC_HEEL_DROP_FRACTION = 0.038


#: One rigid link: length, mass, COM from the proximal joint (foot: from the heel) and
#: radius of gyration about the COM; the subject's own segment type.
Link = SegmentParameters


@dataclass(frozen=True, slots=True)
class BodyParameters:
    """Everything the model builder needs to know about one subject's body.

    Attributes:
        height_m: stature.
        mass_kg: total body mass including the prosthesis (the prosthesis replaces
            the intact shank and foot, so the total is slightly below the subject's
            intact-equivalent mass).
        hat, thigh, shank, foot: intact links; HAT COM is measured up from the hips.
        prosthetic_shank, prosthetic_foot: the prosthesis links.
        ankle_height_m: ankle joint above the sole.
        prosthetic_side: ``"left"`` or ``"right"``.
        ankle_stiffness_nm_per_rad, ankle_damping_nms_per_rad: passive prosthetic ankle.
        prosthetic_heel_behind_ankle_m: prosthetic heel contact behind the ankle (pylon), m.
        prosthetic_heel_drop_m: prosthetic heel contact below the intact sole level, m.
    """

    height_m: float
    mass_kg: float
    hat: Link
    thigh: Link
    shank: Link
    foot: Link
    prosthetic_shank: Link
    prosthetic_foot: Link
    ankle_height_m: float
    prosthetic_side: str
    ankle_stiffness_nm_per_rad: float
    ankle_damping_nms_per_rad: float
    prosthetic_heel_behind_ankle_m: float
    prosthetic_heel_drop_m: float

    @property
    def leg_length_m(self) -> float:
        """Hip joint to the sole with a straight leg, in metres."""
        return self.thigh.length_m + self.shank.length_m + self.ankle_height_m


def body_parameters(subject: Any) -> BodyParameters:
    """Derive the walker's link parameters from a ``cohort.Subject``."""
    shank = subject.segment("shank")
    foot = subject.segment("foot")
    prosthetic_shank = Link(
        length_m=shank.length_m,
        mass_kg=shank.mass_kg * PROSTHETIC_SHANK_MASS_FRACTION,
        com_from_proximal_m=shank.length_m * PROSTHETIC_SHANK_COM_FRACTION,
        radius_of_gyration_m=shank.length_m * PROSTHETIC_SHANK_GYRATION_FRACTION,
    )
    prosthetic_foot = Link(
        length_m=foot.length_m,
        mass_kg=foot.mass_kg * PROSTHETIC_FOOT_MASS_FRACTION,
        com_from_proximal_m=foot.com_from_proximal_m,
        radius_of_gyration_m=foot.radius_of_gyration_m,
    )
    hat = subject.segment("hat")
    thigh = subject.segment("thigh")
    total = (
        hat.mass_kg
        + 2 * thigh.mass_kg
        + shank.mass_kg
        + foot.mass_kg
        + prosthetic_shank.mass_kg
        + prosthetic_foot.mass_kg
    )
    return BodyParameters(
        height_m=float(subject.height_m),
        mass_kg=total,
        hat=hat,
        thigh=thigh,
        shank=shank,
        foot=foot,
        prosthetic_shank=prosthetic_shank,
        prosthetic_foot=prosthetic_foot,
        ankle_height_m=ANKLE_HEIGHT_FRACTION * float(subject.height_m),
        prosthetic_side=str(subject.amputation_side),
        ankle_stiffness_nm_per_rad=float(subject.prosthetic_ankle_stiffness_nm_per_rad),
        ankle_damping_nms_per_rad=float(subject.prosthetic_ankle_damping_nms_per_rad),
        prosthetic_heel_behind_ankle_m=PROSTHETIC_HEEL_BEHIND_ANKLE_FRACTION * foot.length_m,
        prosthetic_heel_drop_m=PROSTHETIC_HEEL_DROP_FRACTION * foot.length_m,
    )
