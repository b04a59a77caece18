"""Draw candidates from a ``CohortSpec`` and screen them until a cohort is enrolled.

Candidate ``k`` (0-based) draws everything from its own generator, seeded by the ``k``-th child
of ``numpy.random.SeedSequence(seed)``. Candidates are screened in order and the eligible ones
enrolled as ``S001``, ``S002``, ..., so subject ``k`` of a cohort does not depend on ``n``: a
larger cohort from the same seed extends a smaller one.

Each candidate's generator is used in a fixed order: two uniforms (sex, amputation side), two
standard normals (stature and mass), one standard normal (age); then, only when the candidate
is eligible, 15 standard normals for the segment fractions (foot, shank, thigh: mass, length,
COM, radius of gyration; HAT: length, COM, radius of gyration) and 6 for the gait noise and
ankle (stride-time CV, day-to-day speed SD, knee noise SD, preferred speed, ankle stiffness,
ankle damping).
"""

from __future__ import annotations

import numpy as np

from kneestudy.cohort.cohort import Cohort
from kneestudy.cohort.distributions import bivariate_lognormal, lognormal
from kneestudy.cohort.screening import Screening
from kneestudy.cohort.spec import CRITERIA, SEGMENT_Z_CLIP, CohortSpec, Lognormal
from kneestudy.cohort.subject import SEGMENTS, Subject, segment_values
from kneestudy.infra.errors import InputError

#: Draw at most ``DRAWS_PER_SUBJECT * n + EXTRA_DRAWS`` candidates before giving up.
DRAWS_PER_SUBJECT = 1000
EXTRA_DRAWS = 10_000

_N_SEGMENT_DEVIATES = 15
_N_GAIT_DEVIATES = 6


def generate(spec: CohortSpec | None, n: int, *, seed: int) -> Cohort:
    """Draw and screen candidates until ``n`` subjects are enrolled.

    Args:
        spec: the population; ``None`` means ``CohortSpec()``.
        n: number of subjects to enrol (>= 1).
        seed: non-negative integer seed of the whole cohort.

    Returns:
        The cohort, with its screening counts, seed and spec.

    Raises:
        InputError: ``n`` or ``seed`` is not a valid count/seed, or fewer than ``n`` candidates
            met the inclusion criteria within ``1000 n + 10000`` draws (or none among the first
            10000), which means the criteria cannot reasonably be met.
    """
    spec = CohortSpec() if spec is None else spec
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise InputError(f"must be an integer >= 1, got {n!r}", field="n")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"must be an integer >= 0, got {seed!r}", field="seed")
    n, seed = int(n), int(seed)

    max_draws = DRAWS_PER_SUBJECT * n + EXTRA_DRAWS
    subjects: list[Subject] = []
    excluded = dict.fromkeys(CRITERIA, 0)
    screened = 0
    while len(subjects) < n:
        if screened >= max_draws or (screened >= EXTRA_DRAWS and not subjects):
            reasons = ", ".join(f"{name} {count}" for name, count in excluded.items())
            raise InputError(
                f"cannot be met: {len(subjects)} of {screened} candidates were eligible "
                f"(excluded by {reasons}), {n} wanted; widen the criteria",
                field="inclusion",
            )
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(screened,)))
        screened += 1
        subject_id = f"S{len(subjects) + 1:03d}"
        subject, failed = draw_candidate(spec, rng, subject_id=subject_id)
        if subject is None:
            excluded[failed] += 1
        else:
            subjects.append(subject)
    screening = Screening(screened=screened, excluded=excluded, enrolled=len(subjects))
    return Cohort(subjects, screening, seed=seed, spec=spec)


def draw_candidate(
    spec: CohortSpec, rng: np.random.Generator, *, subject_id: str
) -> tuple[Subject | None, str]:
    """Draw one candidate and screen it.

    Args:
        spec: the population.
        rng: the candidate's own generator (used in the order the module docstring gives).
        subject_id: identifier the candidate gets if enrolled.

    Returns:
        ``(subject, "")`` if eligible, else ``(None, name of the first failed criterion)``.
    """
    u_sex, u_side = rng.random(2)
    z_body = rng.standard_normal(2)
    z_age = rng.standard_normal()

    sex = "male" if u_sex < spec.male_fraction else "female"
    body = spec.body.male if sex == "male" else spec.body.female
    height_m, mass_kg = bivariate_lognormal(
        z_body,
        (body.height_mean_m, body.mass_mean_kg),
        (body.height_sd_m, body.mass_sd_kg),
        body.height_mass_correlation,
    )
    age_y = spec.age.mean_y + spec.age.sd_y * float(z_age)
    bmi = mass_kg / height_m**2
    failed = spec.inclusion.first_failed(age_y=age_y, height_m=height_m, mass_kg=mass_kg, bmi=bmi)
    if failed:
        return None, failed

    segments = spec.segments
    z_segments = np.clip(rng.standard_normal(_N_SEGMENT_DEVIATES), -SEGMENT_Z_CLIP, SEGMENT_Z_CLIP)
    factors = [1.0 + segments.individual_cv * float(z) for z in z_segments]
    z_gait = [float(z) for z in rng.standard_normal(_N_GAIT_DEVIATES)]

    values: dict[str, float] = {}
    leg_mass_fraction = 0.0
    for index, name in enumerate(SEGMENTS[:3]):  # foot, shank, thigh: mass, length, COM, r_g
        fractions = getattr(segments, name)
        mass_factor, length_factor, com_factor, gyration_factor = factors[4 * index : 4 * index + 4]
        mass_fraction = fractions.mass * mass_factor
        leg_mass_fraction += mass_fraction
        values.update(
            segment_values(
                name,
                height_m=height_m,
                mass_kg=mass_kg,
                length_fraction=fractions.length * length_factor,
                mass_fraction=mass_fraction,
                com_fraction=fractions.com_from_proximal * com_factor,
                gyration_fraction=fractions.radius_of_gyration * gyration_factor,
            )
        )
    length_factor, com_factor, gyration_factor = factors[12:15]  # HAT: the mass legs leave
    values.update(
        segment_values(
            "hat",
            height_m=height_m,
            mass_kg=mass_kg,
            length_fraction=segments.hat.length * length_factor,
            mass_fraction=1.0 - 2.0 * leg_mass_fraction,
            com_fraction=segments.hat.com_from_proximal * com_factor,
            gyration_fraction=segments.hat.radius_of_gyration * gyration_factor,
        )
    )
    gait = spec.gait
    ankle = spec.ankle
    subject = Subject(
        subject_id=subject_id,
        sex=sex,
        age_y=age_y,
        height_m=height_m,
        mass_kg=mass_kg,
        bmi=bmi,
        amputation_side="right" if u_side < spec.right_side_fraction else "left",
        stride_time_cv=_draw(z_gait[0], gait.stride_time_cv),
        speed_day_sd_m_s=_draw(z_gait[1], gait.speed_day_sd_m_s),
        knee_noise_sd_deg=_draw(z_gait[2], gait.knee_noise_sd_deg),
        preferred_speed_m_s=_draw(z_gait[3], gait.preferred_speed_m_s),
        prosthetic_ankle_stiffness_nm_per_rad=_draw(z_gait[4], ankle.stiffness_nm_per_rad_per_kg)
        * mass_kg,
        prosthetic_ankle_damping_nms_per_rad=_draw(z_gait[5], ankle.damping_nms_per_rad_per_kg)
        * mass_kg,
        **values,
    )
    return subject, ""


def _draw(z: float, distribution: Lognormal) -> float:
    return lognormal(z, distribution.mean, distribution.sd)
