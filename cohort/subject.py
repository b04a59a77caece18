"""``Subject``: one virtual participant, plain frozen data in SI units."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

from kneestudy.cohort.spec import (
    PLAUSIBLE_AGE_Y,
    PLAUSIBLE_BMI,
    PLAUSIBLE_HEIGHT_M,
    PLAUSIBLE_MASS_KG,
    CohortSpec,
)
from kneestudy.infra.errors import InputError
from kneestudy.infra.validators import (
    require_between,
    require_non_negative,
    require_number,
    require_positive,
)

Sex = Literal["female", "male"]
Side = Literal["left", "right"]
SegmentName = Literal["foot", "shank", "thigh", "hat"]

SEXES: tuple[str, ...] = ("female", "male")
SIDES: tuple[str, ...] = ("left", "right")
#: Body segments of the 7-link model, distal to proximal; HAT is head-arms-trunk.
SEGMENTS: tuple[str, ...] = ("foot", "shank", "thigh", "hat")

# BMI is stored for convenience; it must agree with mass / height² to rounding.
_BMI_RELATIVE_TOLERANCE = 1e-9


@dataclass(frozen=True, slots=True)
class SegmentParameters:
    """Mass properties of one body segment.

    Attributes:
        length_m: segment length (m).
        mass_kg: segment mass (kg).
        com_from_proximal_m: distance of the centre of mass from the proximal end (m): heel for
            the foot, knee for the shank, hip for the thigh and for HAT.
        radius_of_gyration_m: radius of gyration about the centre of mass (m), for the
            transverse axes.
    """

    length_m: float
    mass_kg: float
    com_from_proximal_m: float
    radius_of_gyration_m: float

    @property
    def inertia_kg_m2(self) -> float:
        """Moment of inertia about a transverse axis through the centre of mass (kg·m²)."""
        return self.mass_kg * self.radius_of_gyration_m**2


@dataclass(frozen=True, slots=True)
class Subject:
    """One virtual participant with a unilateral transfemoral amputation.

    Fields are flat so that a cohort is one CSV row per subject; :meth:`segment` groups the
    four per-segment fields. Both legs share the same segment values.

    Attributes:
        subject_id: ``S001``, ``S002``, ... in enrolment order.
        sex: ``"female"`` or ``"male"``.
        age_y: age (years).
        height_m: stature (m).
        mass_kg: body mass (kg).
        bmi: body-mass index, ``mass_kg / height_m**2`` (kg/m²).
        amputation_side: ``"left"`` or ``"right"``: the prosthetic side.
        foot_length_m, foot_mass_kg, foot_com_from_proximal_m, foot_radius_of_gyration_m:
            the foot (see :class:`SegmentParameters`); likewise ``shank_*``, ``thigh_*`` and
            ``hat_*`` (head-arms-trunk).
        prosthetic_ankle_stiffness_nm_per_rad: passive prosthetic ankle stiffness (N·m/rad).
        prosthetic_ankle_damping_nms_per_rad: passive prosthetic ankle damping (N·m·s/rad).
        stride_time_cv: stride-to-stride coefficient of variation of stride time (fraction).
        speed_day_sd_m_s: day-to-day SD of preferred walking speed (m/s).
        knee_noise_sd_deg: SD of the knee-angle measurement noise (deg).
        preferred_speed_m_s: preferred level walking speed (m/s).
    """

    subject_id: str
    sex: Sex
    age_y: float
    height_m: float
    mass_kg: float
    bmi: float
    amputation_side: Side
    foot_length_m: float
    foot_mass_kg: float
    foot_com_from_proximal_m: float
    foot_radius_of_gyration_m: float
    shank_length_m: float
    shank_mass_kg: float
    shank_com_from_proximal_m: float
    shank_radius_of_gyration_m: float
    thigh_length_m: float
    thigh_mass_kg: float
    thigh_com_from_proximal_m: float
    thigh_radius_of_gyration_m: float
    hat_length_m: float
    hat_mass_kg: float
    hat_com_from_proximal_m: float
    hat_radius_of_gyration_m: float
    prosthetic_ankle_stiffness_nm_per_rad: float
    prosthetic_ankle_damping_nms_per_rad: float
    stride_time_cv: float
    speed_day_sd_m_s: float
    knee_noise_sd_deg: float
    preferred_speed_m_s: float

    def __post_init__(self) -> None:
        if not isinstance(self.subject_id, str) or not self.subject_id:
            raise InputError(
                f"must be a non-empty text, got {self.subject_id!r}", field="subject_id"
            )
        if self.sex not in SEXES:
            raise InputError(f"must be 'female' or 'male', got {self.sex!r}", field="sex")
        if self.amputation_side not in SIDES:
            raise InputError(
                f"must be 'left' or 'right', got {self.amputation_side!r}", field="amputation_side"
            )
        require_between(self, "age_y", *PLAUSIBLE_AGE_Y, "a plausible age")
        require_between(self, "height_m", *PLAUSIBLE_HEIGHT_M, "a plausible stature")
        require_between(self, "mass_kg", *PLAUSIBLE_MASS_KG, "a plausible body mass")
        require_between(self, "bmi", *PLAUSIBLE_BMI, "a plausible BMI")
        expected_bmi = self.mass_kg / self.height_m**2
        if not math.isclose(self.bmi, expected_bmi, rel_tol=_BMI_RELATIVE_TOLERANCE):
            raise InputError(
                f"must equal mass_kg / height_m² = {expected_bmi!r}, got {self.bmi!r}", field="bmi"
            )
        for segment in SEGMENTS:
            for quantity in ("length_m", "mass_kg", "radius_of_gyration_m"):
                require_positive(self, f"{segment}_{quantity}")
            name = f"{segment}_com_from_proximal_m"
            com = require_number(self, name)
            length = getattr(self, f"{segment}_length_m")
            if not 0.0 <= com <= length:
                raise InputError(
                    f"must lie within the segment, [0, {length!r}] m, got {com!r}", field=name
                )
        require_positive(self, "prosthetic_ankle_stiffness_nm_per_rad")
        for name in (
            "prosthetic_ankle_damping_nms_per_rad",
            "stride_time_cv",
            "speed_day_sd_m_s",
            "knee_noise_sd_deg",
        ):
            require_non_negative(self, name)
        require_positive(self, "preferred_speed_m_s")

    def segment(self, name: SegmentName) -> SegmentParameters:
        """Return the mass properties of segment ``name`` (``foot``, ``shank``, ``thigh``, ``hat``).

        Raises:
            KeyError: ``name`` is not a segment.
        """
        if name not in SEGMENTS:
            raise KeyError(f"unknown segment {name!r}; expected one of {', '.join(SEGMENTS)}")
        return SegmentParameters(
            length_m=getattr(self, f"{name}_length_m"),
            mass_kg=getattr(self, f"{name}_mass_kg"),
            com_from_proximal_m=getattr(self, f"{name}_com_from_proximal_m"),
            radius_of_gyration_m=getattr(self, f"{name}_radius_of_gyration_m"),
        )

    @property
    def intact_side(self) -> Side:
        """The side of the healthy leg."""
        return "left" if self.amputation_side == "right" else "right"

    def replace(self, **changes: object) -> Subject:
        """Return a copy with ``changes`` applied (validated like any subject)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_anthropometry(
        cls,
        height_m: float,
        mass_kg: float,
        sex: Sex,
        *,
        subject_id: str = "S001",
        age_y: float | None = None,
        amputation_side: Side = "right",
        spec: CohortSpec | None = None,
    ) -> Subject:
        """Return a nominal subject of the given body: Winter's fractions without variation.

        Segment fractions are the spec's nominal ones; the ankle is the spec's mean stiffness
        and damping per kg times ``mass_kg``; gait-noise parameters and preferred speed are the
        spec's means. Use it for a single default subject (a model to look at, a test).

        Args:
            height_m: stature (m), within 1.0-2.5 m.
            mass_kg: body mass (kg), within 20-250 kg; the BMI must be within 12-60 kg/m².
            sex: ``"female"`` or ``"male"``.
            subject_id: identifier.
            age_y: age (years); defaults to the spec's mean age.
            amputation_side: ``"left"`` or ``"right"``.
            spec: population whose nominal values are used; defaults to ``CohortSpec()``.

        Returns:
            The subject.

        Raises:
            InputError: an impossible body or an invalid value, naming the field.
        """
        spec = CohortSpec() if spec is None else spec
        for name, value in (("height_m", height_m), ("mass_kg", mass_kg)):
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise InputError(f"must be a number, got {value!r}", field=name)
        if not PLAUSIBLE_HEIGHT_M[0] <= height_m <= PLAUSIBLE_HEIGHT_M[1]:
            raise InputError(
                f"must be in [{PLAUSIBLE_HEIGHT_M[0]}, {PLAUSIBLE_HEIGHT_M[1]}] "
                f"(a plausible stature), got {height_m!r}",
                field="height_m",
            )
        if not PLAUSIBLE_MASS_KG[0] <= mass_kg <= PLAUSIBLE_MASS_KG[1]:
            raise InputError(
                f"must be in [{PLAUSIBLE_MASS_KG[0]}, {PLAUSIBLE_MASS_KG[1]}] "
                f"(a plausible body mass), got {mass_kg!r}",
                field="mass_kg",
            )
        bmi = mass_kg / height_m**2
        if not PLAUSIBLE_BMI[0] <= bmi <= PLAUSIBLE_BMI[1]:
            raise InputError(
                f"{mass_kg!r} kg at {height_m!r} m gives BMI {bmi:.1f}; expected a body with BMI "
                f"in [{PLAUSIBLE_BMI[0]}, {PLAUSIBLE_BMI[1]}]",
                field="mass_kg",
            )
        segments = spec.segments
        gait = spec.gait
        values: dict[str, object] = {}
        for name in SEGMENTS:
            fractions = getattr(segments, name)
            mass_fraction = segments.hat_mass if name == "hat" else fractions.mass
            values.update(
                segment_values(
                    name,
                    height_m=height_m,
                    mass_kg=mass_kg,
                    length_fraction=fractions.length,
                    mass_fraction=mass_fraction,
                    com_fraction=fractions.com_from_proximal,
                    gyration_fraction=fractions.radius_of_gyration,
                )
            )
        return cls(
            subject_id=subject_id,
            sex=sex,
            age_y=float(spec.age.mean_y if age_y is None else age_y),
            height_m=float(height_m),
            mass_kg=float(mass_kg),
            bmi=bmi,
            amputation_side=amputation_side,
            prosthetic_ankle_stiffness_nm_per_rad=spec.ankle.stiffness_nm_per_rad_per_kg.mean
            * mass_kg,
            prosthetic_ankle_damping_nms_per_rad=spec.ankle.damping_nms_per_rad_per_kg.mean
            * mass_kg,
            stride_time_cv=gait.stride_time_cv.mean,
            speed_day_sd_m_s=gait.speed_day_sd_m_s.mean,
            knee_noise_sd_deg=gait.knee_noise_sd_deg.mean,
            preferred_speed_m_s=gait.preferred_speed_m_s.mean,
            **values,
        )


def segment_values(
    name: str,
    *,
    height_m: float,
    mass_kg: float,
    length_fraction: float,
    mass_fraction: float,
    com_fraction: float,
    gyration_fraction: float,
) -> dict[str, float]:
    """Return the four ``Subject`` fields of segment ``name`` from Winter-style fractions.

    Args:
        name: segment name, the field prefix.
        height_m: stature (m).
        mass_kg: body mass (kg).
        length_fraction: segment length / stature.
        mass_fraction: segment mass / body mass.
        com_fraction: centre of mass from the proximal end / segment length.
        gyration_fraction: radius of gyration about the centre of mass / segment length.

    Returns:
        ``{name_length_m, name_mass_kg, name_com_from_proximal_m, name_radius_of_gyration_m}``.
    """
    length_m = length_fraction * height_m
    return {
        f"{name}_length_m": length_m,
        f"{name}_mass_kg": mass_fraction * mass_kg,
        f"{name}_com_from_proximal_m": com_fraction * length_m,
        f"{name}_radius_of_gyration_m": gyration_fraction * length_m,
    }


#: ``Subject`` field names in CSV column order.
SUBJECT_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(Subject))
