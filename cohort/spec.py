"""``CohortSpec``: the population a cohort is drawn from, with documented defaults.

``CohortSpec()`` is the default population: adults with a unilateral transfemoral amputation.
A spec is loaded once at the edge (:meth:`CohortSpec.from_yaml` or :meth:`CohortSpec.from_dict`),
validated, and then passed in as plain frozen data. A YAML spec only names what it changes::

    male_fraction: 0.5
    inclusion:
      bmi: {min: 18.5, max: 35.0}

Defaults and their sources (where no source gives the number, it is marked as an assumption):

- Stature and body mass per sex: a bivariate lognormal whose own mean, SD and correlation are
  those of the ANSUR II survey (Gordon et al. 2014, 2012 US Army anthropometric survey):
  male 1.756 ± 0.069 m, 85.5 ± 14.2 kg, r = 0.47; female 1.629 ± 0.064 m, 67.8 ± 11.0 kg,
  r = 0.53. See :mod:`cohort.distributions` for the moment conversion.
- Population of unilateral transfemoral amputees: 82% male, age 51 ± 15 y (Carse et al. 2020),
  drawn as a normal and truncated by the inclusion criteria (screening rejects, it never clips).
- Amputation side: right with probability 0.5 (assumption: no side preference).
- Segment fractions: Winter (2009), *Biomechanics and Motor Control of Human Movement*, 4th ed.,
  Table 4.1 (see :class:`SegmentSpec`), each varied per subject with a CV of 3% (assumption).
- Gait noise (see :class:`GaitNoiseSpec`) and the passive prosthetic ankle (see
  :class:`AnkleSpec`).
- Inclusion criteria (see :class:`InclusionCriteria`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from kneestudy.cohort.distributions import lognormal_log_correlation, lognormal_log_params
from kneestudy.infra.build import build, to_plain
from kneestudy.infra.errors import InputError
from kneestudy.infra.validators import (
    require_between,
    require_fraction,
    require_non_negative,
    require_number,
    require_positive,
)
from kneestudy.infra.yamlfile import load_yaml

#: Bounds of a physically plausible adult body; inclusion criteria must lie inside them.
PLAUSIBLE_HEIGHT_M = (1.0, 2.5)
PLAUSIBLE_MASS_KG = (20.0, 250.0)
PLAUSIBLE_BMI = (12.0, 60.0)
PLAUSIBLE_AGE_Y = (0.0, 120.0)

#: Plausible ranges of the population parameters, each ``(low, high, why)``: a spec outside one
#: describes no population of adults who walk, so it is refused before any subject is drawn.
PLAUSIBLE_BODY: dict[str, tuple[float, float, str]] = {
    "height_mean_m": (*PLAUSIBLE_HEIGHT_M, "an adult's stature"),
    "height_sd_m": (0.0, 0.3, "4x the SD of adult stature, about 0.07 m (ANSUR II)"),
    "mass_mean_kg": (*PLAUSIBLE_MASS_KG, "an adult's body mass"),
    "mass_sd_kg": (0.0, 60.0, "4x the SD of adult body mass, about 14 kg (ANSUR II)"),
}
PLAUSIBLE_AGE: dict[str, tuple[float, float, str]] = {
    "mean_y": (18.0, 100.0, "the mean age of adults"),
    "sd_y": (0.0, 40.0, "about 3x the SD of transfemoral amputees' age, 15 y (Carse 2020)"),
}
#: Means of the gait-noise and ankle lognormals (their SDs must not exceed the same bound).
PLAUSIBLE_GAIT: dict[str, tuple[float, float, str]] = {
    "stride_time_cv": (
        0.0,
        0.2,
        "a stride-time CV: healthy 1-3%, about 10% in severe gait disorders (Hausdorff 2005)",
    ),
    "speed_day_sd_m_s": (0.0, 0.5, "a day-to-day SD of walking speed, m/s"),
    "knee_noise_sd_deg": (
        0.0,
        10.0,
        "a joint-angle measurement error: IMU and encoder errors are 1-5 deg",
    ),
    "preferred_speed_m_s": (0.2, 2.5, "a walking speed, m/s: above about 2.5 m/s people run"),
}
PLAUSIBLE_ANKLE: dict[str, tuple[float, float, str]] = {
    "stiffness_nm_per_rad_per_kg": (0.5, 20.0, "an ankle's quasi-stiffness per kg: 2-8 "
                                    "N·m/rad/kg biologically (Shamaei 2013)"),
    "damping_nms_per_rad_per_kg": (0.0, 1.0, "a passive foot's damping per kg, N·m·s/rad/kg"),
}  # fmt: skip


def require_plausible(obj: Any, ranges: dict[str, tuple[float, float, str]]) -> None:
    """Refuse a field of ``obj`` outside its plausible range (a :class:`Lognormal` by its mean
    and its SD).

    Raises:
        InputError: naming the field (``stride_time_cv.mean``), the range and its reason.
    """
    for name, (low, high, why) in ranges.items():
        value = getattr(obj, name)
        parts = (("mean", value.mean), ("sd", value.sd)) if isinstance(value, Lognormal) else ()
        for part, number in parts or ((None, value),):
            lower = 0.0 if part == "sd" else low  # a spread may be as small as nothing
            if not lower <= number <= high:
                raise InputError(
                    f"must be in [{lower:g}, {high:g}] ({why}), got {number!r}",
                    field=name if part is None else f"{name}.{part}",
                )


#: Individual variation of segment fractions is a normal clipped at this many SDs, so that a
#: fraction never leaves its segment; specs must keep ``fraction * (1 + 4 cv) < 1``.
SEGMENT_Z_CLIP = 4.0

#: Largest allowed CV of the segment fractions.
MAX_SEGMENT_CV = 0.10


@dataclass(frozen=True, slots=True)
class BodyDistribution:
    """Stature and body mass of one sex: a bivariate lognormal given by its own moments.

    Attributes:
        height_mean_m: mean stature (m).
        height_sd_m: SD of stature (m).
        mass_mean_kg: mean body mass (kg).
        mass_sd_kg: SD of body mass (kg).
        height_mass_correlation: Pearson correlation of stature and mass (not of their logs).
    """

    height_mean_m: float
    height_sd_m: float
    mass_mean_kg: float
    mass_sd_kg: float
    height_mass_correlation: float

    def __post_init__(self) -> None:
        require_positive(self, "height_mean_m", "a mean stature")
        require_non_negative(self, "height_sd_m", "a standard deviation")
        require_positive(self, "mass_mean_kg", "a mean mass")
        require_non_negative(self, "mass_sd_kg", "a standard deviation")
        require_between(self, "height_mass_correlation", -1.0, 1.0, "a correlation")
        require_plausible(self, PLAUSIBLE_BODY)
        try:
            self.log_correlation()
        except ValueError as error:
            raise InputError(
                f"{self.height_mass_correlation!r} cannot be reached: {error}",
                field="height_mass_correlation",
            ) from None

    def log_params(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Return ``((mu_h, sigma_h), (mu_m, sigma_m))``: mean and SD of ln(height), ln(mass)."""
        return (
            lognormal_log_params(self.height_mean_m, self.height_sd_m),
            lognormal_log_params(self.mass_mean_kg, self.mass_sd_kg),
        )

    def log_correlation(self) -> float:
        """Return the correlation of ln(height) and ln(mass) that gives the specified one."""
        (_, sigma_h), (_, sigma_m) = self.log_params()
        return lognormal_log_correlation(self.height_mass_correlation, sigma_h, sigma_m)


@dataclass(frozen=True, slots=True)
class BodySpec:
    """Stature and mass per sex (ANSUR II, Gordon et al. 2014)."""

    male: BodyDistribution = field(
        default_factory=lambda: BodyDistribution(1.756, 0.069, 85.5, 14.2, 0.47)
    )
    female: BodyDistribution = field(
        default_factory=lambda: BodyDistribution(1.629, 0.064, 67.8, 11.0, 0.53)
    )


@dataclass(frozen=True, slots=True)
class AgeDistribution:
    """Age at enrolment: a normal (y), truncated by ``InclusionCriteria.age_y``.

    Default 51 ± 15 y: transfemoral amputees (Carse et al. 2020).
    """

    mean_y: float = 51.0
    sd_y: float = 15.0

    def __post_init__(self) -> None:
        require_number(self, "mean_y")
        require_non_negative(self, "sd_y", "a standard deviation")
        require_plausible(self, PLAUSIBLE_AGE)


@dataclass(frozen=True, slots=True)
class LimbSegmentFractions:
    """Winter's fractions for one limb segment (dimensionless).

    Attributes:
        mass: segment mass / body mass.
        length: segment length / stature.
        com_from_proximal: distance of the centre of mass from the proximal end / segment length.
        radius_of_gyration: radius of gyration about the centre of mass / segment length.
    """

    mass: float
    length: float
    com_from_proximal: float
    radius_of_gyration: float

    def __post_init__(self) -> None:
        for name in ("mass", "length", "com_from_proximal", "radius_of_gyration"):
            require_fraction(self, name, "a fraction of a whole")
            require_positive(self, name)


@dataclass(frozen=True, slots=True)
class HatFractions:
    """Winter's fractions for head-arms-trunk; its mass is the body mass the legs leave.

    Attributes:
        length: hip-to-shoulder length / stature.
        com_from_proximal: centre of mass above the hip / HAT length.
        radius_of_gyration: radius of gyration about the centre of mass / HAT length.
    """

    length: float = 0.288
    com_from_proximal: float = 0.626
    radius_of_gyration: float = 0.496

    def __post_init__(self) -> None:
        for name in ("length", "com_from_proximal", "radius_of_gyration"):
            require_fraction(self, name, "a fraction of a whole")
            require_positive(self, name)


@dataclass(frozen=True, slots=True)
class SegmentSpec:
    """Segment parameters as fractions of stature and body mass, Winter (2009) Table 4.1.

    Proximal ends: the heel for the foot (the fractions apply along the heel–toe foot length
    of 0.152 H, Winter Fig. 4.1), the knee for the shank, the hip for the thigh, and the hip
    for HAT, which extends upward to the shoulder. Both legs get the same segments; the
    prosthesis's own mass properties are the gait layer's business.

    Attributes:
        foot: mass 0.0145, length 0.152 H, COM 0.50, radius of gyration 0.475.
        shank: mass 0.0465, length 0.246 H, COM 0.433, radius of gyration 0.302.
        thigh: mass 0.100, length 0.245 H, COM 0.433, radius of gyration 0.323.
        hat: length 0.288 H, COM 0.626, radius of gyration 0.496; its mass is what remains
            (0.678 of body mass nominally).
        individual_cv: coefficient of variation of every fraction across subjects
            (assumption: 3%); each fraction is ``nominal * (1 + cv z)`` with a standard normal
            ``z`` clipped at ±4.
    """

    foot: LimbSegmentFractions = field(
        default_factory=lambda: LimbSegmentFractions(0.0145, 0.152, 0.50, 0.475)
    )
    shank: LimbSegmentFractions = field(
        default_factory=lambda: LimbSegmentFractions(0.0465, 0.246, 0.433, 0.302)
    )
    thigh: LimbSegmentFractions = field(
        default_factory=lambda: LimbSegmentFractions(0.100, 0.245, 0.433, 0.323)
    )
    hat: HatFractions = field(default_factory=HatFractions)
    individual_cv: float = 0.03

    def __post_init__(self) -> None:
        cv = require_between(self, "individual_cv", 0.0, MAX_SEGMENT_CV, "a CV")
        widest = 1.0 + SEGMENT_Z_CLIP * cv
        leg_mass = 2.0 * (self.foot.mass + self.shank.mass + self.thigh.mass)
        if leg_mass * widest >= 1.0:
            raise InputError(
                f"leaves no mass for HAT: two legs take {leg_mass:.4g} of body mass, up to "
                f"{leg_mass * widest:.4g} with individual_cv {cv!r}; expected well under 1",
                field="thigh.mass",
            )
        for segment in ("foot", "shank", "thigh", "hat"):
            for name in ("com_from_proximal", "radius_of_gyration"):
                value = getattr(getattr(self, segment), name)
                if value * widest >= 1.0:
                    raise InputError(
                        f"{value!r} can reach {value * widest:.4g} of the segment with "
                        f"individual_cv {cv!r}; expected {value!r} × (1 + 4 cv) < 1",
                        field=f"{segment}.{name}",
                    )

    @property
    def hat_mass(self) -> float:
        """Nominal HAT mass / body mass: what the two legs leave."""
        return 1.0 - 2.0 * (self.foot.mass + self.shank.mass + self.thigh.mass)


@dataclass(frozen=True, slots=True)
class Lognormal:
    """A positive quantity drawn from the lognormal with this mean and SD (in its unit)."""

    mean: float
    sd: float

    def __post_init__(self) -> None:
        require_positive(self, "mean", "a positive quantity's mean")
        require_non_negative(self, "sd", "a standard deviation")


@dataclass(frozen=True, slots=True)
class GaitNoiseSpec:
    """Per-subject gait-noise parameters, each a lognormal across subjects.

    Attributes:
        stride_time_cv: stride-to-stride coefficient of variation of stride time. Healthy
            adults show about 1-3% (Hausdorff 2005, J NeuroEng Rehabil 2:19); variability grows
            with the level of amputation. Default 0.03 ± 0.01 (assumption within that range).
        speed_day_sd_m_s: SD of a subject's preferred walking speed from day to day (m/s).
            Default 0.05 ± 0.02 m/s (assumption: of the order of test-retest differences of
            comfortable gait speed).
        knee_noise_sd_deg: SD of the knee-angle measurement noise (deg). Default 1.0 ± 0.3 deg
            (assumption: a typical encoder/IMU joint-angle error; the paper's simulations add
            σ = 0.01 Gaussian noise, harmonic-rl Table I).
        preferred_speed_m_s: self-selected level walking speed (m/s). Default 1.1 ± 0.2 m/s
            (assumption: transfemoral prosthesis users walk at about 1.0-1.2 m/s; Waters et al.
            1976, J Bone Joint Surg Am 58:42, report slower speeds with older components).
    """

    stride_time_cv: Lognormal = field(default_factory=lambda: Lognormal(0.03, 0.01))
    speed_day_sd_m_s: Lognormal = field(default_factory=lambda: Lognormal(0.05, 0.02))
    knee_noise_sd_deg: Lognormal = field(default_factory=lambda: Lognormal(1.0, 0.3))
    preferred_speed_m_s: Lognormal = field(default_factory=lambda: Lognormal(1.1, 0.2))

    def __post_init__(self) -> None:
        require_plausible(self, PLAUSIBLE_GAIT)


@dataclass(frozen=True, slots=True)
class AnkleSpec:
    """Passive prosthetic ankle, scaled with body mass: value = lognormal draw × mass (kg).

    Attributes:
        stiffness_nm_per_rad_per_kg: rotational stiffness per kg body mass. Default
            5.0 ± 1.0 N·m/rad/kg: the order of the biological ankle's stance quasi-stiffness
            (Shamaei, Sawicki & Dollar 2013, PLoS ONE 8:e59935), which prosthetic feet are
            chosen to approximate by body-mass category.
        damping_nms_per_rad_per_kg: viscous damping per kg body mass. Default
            0.05 ± 0.01 N·m·s/rad/kg (assumption: a small loss term for a passive foot).
    """

    stiffness_nm_per_rad_per_kg: Lognormal = field(default_factory=lambda: Lognormal(5.0, 1.0))
    damping_nms_per_rad_per_kg: Lognormal = field(default_factory=lambda: Lognormal(0.05, 0.01))

    def __post_init__(self) -> None:
        require_plausible(self, PLAUSIBLE_ANKLE)


@dataclass(frozen=True, slots=True)
class Range:
    """A closed interval ``[min, max]`` in the unit of the field that holds it."""

    min: float
    max: float

    def __post_init__(self) -> None:
        require_number(self, "min")
        require_number(self, "max")
        if not self.min < self.max:
            raise InputError(f"must be > min ({self.min!r}), got {self.max!r}", field="max")

    def __contains__(self, value: float) -> bool:
        return self.min <= value <= self.max


@dataclass(frozen=True, slots=True)
class InclusionCriteria:
    """Who is enrolled. A candidate outside any range is excluded.

    Exclusions are counted by the first failed criterion, in the order age, height, mass, BMI,
    so that the counts add up to the number excluded.

    Attributes:
        age_y: 18-85 y (assumption: adults; an upper limit for safe treadmill walking).
        height_m: 1.40-2.10 m (assumption: what a prosthesis can be built for).
        mass_kg: 40-136 kg; 136 kg (300 lb) is the user-mass limit of common microprocessor
            knees (e.g. Ottobock C-Leg 4).
        bmi: 18.5-40 kg/m²: excludes WHO underweight (< 18.5) and class III obesity (>= 40).
    """

    age_y: Range = field(default_factory=lambda: Range(18.0, 85.0))
    height_m: Range = field(default_factory=lambda: Range(1.40, 2.10))
    mass_kg: Range = field(default_factory=lambda: Range(40.0, 136.0))
    bmi: Range = field(default_factory=lambda: Range(18.5, 40.0))

    def __post_init__(self) -> None:
        for name, (low, high) in (
            ("age_y", PLAUSIBLE_AGE_Y),
            ("height_m", PLAUSIBLE_HEIGHT_M),
            ("mass_kg", PLAUSIBLE_MASS_KG),
            ("bmi", PLAUSIBLE_BMI),
        ):
            criterion = getattr(self, name)
            for end in ("min", "max"):
                value = getattr(criterion, end)
                if not low <= value <= high:
                    raise InputError(
                        f"must lie within the plausible range [{low}, {high}], got {value!r}",
                        field=f"{name}.{end}",
                    )

    def first_failed(self, *, age_y: float, height_m: float, mass_kg: float, bmi: float) -> str:
        """Return the name of the first criterion a candidate fails, or ``""`` if eligible."""
        if age_y not in self.age_y:
            return "age_y"
        if height_m not in self.height_m:
            return "height_m"
        if mass_kg not in self.mass_kg:
            return "mass_kg"
        if bmi not in self.bmi:
            return "bmi"
        return ""


#: Criterion names in screening order, as used in ``Screening.excluded``.
CRITERIA: tuple[str, ...] = ("age_y", "height_m", "mass_kg", "bmi")


@dataclass(frozen=True, slots=True)
class CohortSpec:
    """The population a cohort is drawn from; ``CohortSpec()`` is the default.

    Attributes:
        male_fraction: probability that a candidate is male (0.82, Carse et al. 2020).
        right_side_fraction: probability that the amputation is on the right (0.5, assumption).
        body: stature and mass per sex.
        age: age distribution before screening.
        segments: Winter segment fractions and their individual variation.
        gait: gait-noise parameters.
        ankle: passive prosthetic ankle.
        inclusion: inclusion criteria.
    """

    male_fraction: float = 0.82
    right_side_fraction: float = 0.5
    body: BodySpec = field(default_factory=BodySpec)
    age: AgeDistribution = field(default_factory=AgeDistribution)
    segments: SegmentSpec = field(default_factory=SegmentSpec)
    gait: GaitNoiseSpec = field(default_factory=GaitNoiseSpec)
    ankle: AnkleSpec = field(default_factory=AnkleSpec)
    inclusion: InclusionCriteria = field(default_factory=InclusionCriteria)

    def __post_init__(self) -> None:
        require_fraction(self, "male_fraction", "a probability")
        require_fraction(self, "right_side_fraction", "a probability")

    @classmethod
    def from_dict(
        cls,
        data: dict[str, Any] | None,
        *,
        source: str | None = None,
        lines: dict[str, int] | None = None,
    ) -> CohortSpec:
        """Build and validate a spec from nested plain data; absent fields keep defaults.

        Args:
            data: nested mapping as in the YAML form (``None`` or ``{}`` is the default spec).
            source: where the data came from, for messages.
            lines: 1-based line of each dotted field path, for messages.

        Returns:
            The validated spec.

        Raises:
            InputError: unknown field, wrong type or invalid value, naming the field.
        """
        return build(cls, data, source=source, lines=lines)

    @classmethod
    def from_yaml(cls, path: str | Path) -> CohortSpec:
        """Read and validate a YAML spec file (an empty file is the default spec).

        Raises:
            InputError: missing file, YAML syntax error, unknown field, wrong type or invalid
                value; the message names the file, the line, the field and what was expected.
        """
        document = load_yaml(path)
        return cls.from_dict(document.data, source=document.source, lines=document.lines)

    def to_dict(self) -> dict[str, Any]:
        """Return the spec as nested plain data; ``from_dict(spec.to_dict()) == spec``."""
        return to_plain(self)
