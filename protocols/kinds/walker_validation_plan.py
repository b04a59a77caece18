"""The credibility plan and the condition blocks of a ``walker_validation`` protocol.

The YAML blocks a walker_validation protocol states before anything runs: the ``sensitivity``
entries (one parameter group scaled by each factor), the ``knee_settings`` entries (fixed knee
settings walked as conditions), the ``credibility`` block (ASME V&V 40: context of use, question
of interest, model influence and decision consequence, and the model risk they give) and the
``acceptance`` rules each reference row is judged by. The kind itself (design and job) is
``protocols/kinds/walker_validation.py``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Literal

from kneestudy.gait.knee_bounds import BOUNDS_REFERENCE_MASS_KG
from kneestudy.gait.perturbation import FACTOR_RANGE, PARAMETERS
from kneestudy.gait.prosthesis import KNEE_PARAMETER_BOUNDS, KneeImpedance, naive_knee_for_mass
from kneestudy.gait.references import (
    ACCEPTANCE_RULES,
    POPULATIONS,
    REFERENCE_KINDS,
    ReferenceRange,
)
from kneestudy.gait.stride_features import FEATURE_NAMES
from kneestudy.infra.errors import InputError
from kneestudy.protocols.schema import doc

#: Most conditions (nominal, timesteps, perturbations, knee settings) one subject walks.
MAX_CONDITIONS = 100
#: A knee setting's label is a file-safe word.
LABEL_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,39}$")
#: ASME V&V 40's levels of model influence and of decision consequence.
LEVELS: tuple[str, ...] = ("low", "medium", "high")
#: The model risk of an influence and a consequence: the risk matrix read as the sum of their
#: levels (low + low is low, medium + low is low-medium, ..., high + high is high).
MODEL_RISKS: tuple[str, ...] = ("low", "low-medium", "medium", "medium-high", "high")
#: The selectors of reference rows an acceptance entry may name besides one row.
ROW_GROUPS: tuple[str, ...] = ("all", *REFERENCE_KINDS)
Level = Literal["low", "medium", "high"]


def model_risk(influence: str, consequence: str) -> str:
    """The model risk of a model influence and a decision consequence (:data:`MODEL_RISKS`)."""
    return MODEL_RISKS[LEVELS.index(influence) + LEVELS.index(consequence)]


def knee_factor_range(phase: str, which: str) -> tuple[float, float]:
    """The multipliers of the naive stiffness or damping that stay inside the phase's
    ``KNEE_PARAMETER_BOUNDS`` (both scale with body mass, so the multipliers are the same for
    every subject)."""
    low, high = KNEE_PARAMETER_BOUNDS[phase]
    naive = naive_knee_for_mass(BOUNDS_REFERENCE_MASS_KG)[phase]
    attribute = "stiffness_nm_per_rad" if which == "stiffness" else "damping_nms_per_rad"
    reference = getattr(naive, attribute)
    return getattr(low, attribute) / reference, getattr(high, attribute) / reference


def _ranges(which: str) -> str:
    """The allowed multipliers of every phase, for the schema's text."""
    return ", ".join(
        "{} {:.3g}-{:.3g}".format(phase, *knee_factor_range(phase, which))
        for phase in KNEE_PARAMETER_BOUNDS
    )


def _equilibria() -> str:
    return ", ".join(
        f"{phase} {low.equilibrium_deg:g}-{high.equilibrium_deg:g}"
        for phase, (low, high) in KNEE_PARAMETER_BOUNDS.items()
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class SensitivityEntry:
    """One walker parameter group and the factors it is scaled by, one walk per factor."""

    parameter: str = field(
        metadata=doc(
            "the parameter group (`gait.perturbation.PARAMETERS`)",
            allowed=", ".join(PARAMETERS),
        )
    )
    factors: tuple[float, ...] = field(
        default=(0.8, 1.25),
        metadata=doc(
            "multipliers of the group, one walk each",
            allowed=f"distinct numbers in [{FACTOR_RANGE[0]}, {FACTOR_RANGE[1]}], not 1",
        ),
    )

    def __post_init__(self) -> None:
        if self.parameter not in PARAMETERS:
            raise InputError(
                f"must be one of {', '.join(PARAMETERS)}, got {self.parameter!r}",
                field="parameter",
            )
        if not self.factors:
            raise InputError("must list at least one factor, got []", field="factors")
        low, high = FACTOR_RANGE
        for index, factor in enumerate(self.factors):
            if not low <= factor <= high or factor == 1.0:
                raise InputError(
                    f"must lie in [{low}, {high}] and differ from 1 (the nominal walk), got "
                    f"{factor!r}",
                    field=f"factors[{index}]",
                )
            if factor in self.factors[:index]:
                raise InputError(f"repeats {factor!r}; list each once", field=f"factors[{index}]")


@dataclass(frozen=True, slots=True, kw_only=True)
class KneeSettingEntry:
    """A fixed setting of one knee phase, walked by every subject instead of the naive one."""

    label: str = field(metadata=doc("the setting's name (the condition is `knee <label>`)"))
    phase: Literal["stf", "ste", "swf", "swe"] = field(metadata=doc("the phase it sets"))
    stiffness_factor: float = field(
        default=1.0,
        metadata=doc(
            "the phase's stiffness as a multiple of the subject's naive one",
            allowed=f"inside the phase's `KNEE_PARAMETER_BOUNDS`: {_ranges('stiffness')}",
        ),
    )
    damping_factor: float = field(
        default=1.0,
        metadata=doc(
            "the phase's damping as a multiple of the subject's naive one",
            allowed=f"inside the phase's bounds: {_ranges('damping')}",
        ),
    )
    equilibrium_deg: float | None = field(
        default=None,
        metadata=doc(
            "the phase's equilibrium angle, deg (null: the naive one)",
            allowed=f"inside the phase's bounds ({_equilibria()})",
        ),
    )

    def __post_init__(self) -> None:
        if not LABEL_PATTERN.match(self.label):
            raise InputError(
                f"must be 1-40 letters, digits, '_', '-' or '.', got {self.label!r}",
                field="label",
            )
        for which in ("stiffness", "damping"):
            value = getattr(self, f"{which}_factor")
            low, high = knee_factor_range(self.phase, which)
            if not low <= value <= high:
                raise InputError(
                    f"must lie in [{low:g}, {high:g}] for {self.phase} (its bounds), got {value!r}",
                    field=f"{which}_factor",
                )
        if self.equilibrium_deg is not None:
            low_imp, high_imp = KNEE_PARAMETER_BOUNDS[self.phase]
            low, high = low_imp.equilibrium_deg, high_imp.equilibrium_deg
            if not low <= self.equilibrium_deg <= high:
                raise InputError(
                    f"must lie in [{low:g}, {high:g}] deg for {self.phase} (its bounds), got "
                    f"{self.equilibrium_deg!r}",
                    field="equilibrium_deg",
                )

    def impedance(self, naive: KneeImpedance) -> KneeImpedance:
        """The phase's impedance for a subject whose naive one is ``naive``."""
        return KneeImpedance(
            naive.stiffness_nm_per_rad * self.stiffness_factor,
            naive.equilibrium_deg if self.equilibrium_deg is None else self.equilibrium_deg,
            naive.damping_nms_per_rad * self.damping_factor,
        )


@dataclass(frozen=True, slots=True, kw_only=True)
class CredibilityPlan:
    """What the virtual cohort is to be credible for (ASME V&V 40), stated before the run."""

    context_of_use: str = field(
        default="",
        metadata=doc(
            "the context of use: what the model is used for, in which role, before what",
            allowed="required, non-empty",
        ),
    )
    question_of_interest: str = field(
        default="",
        metadata=doc("the question the model helps answer", allowed="required, non-empty"),
    )
    model_influence: Level | None = field(
        default=None,
        metadata=doc(
            "how much the model's result weighs in answering the question (low: one piece of "
            "supporting evidence among others; high: the sole evidence)",
            allowed="required: `low`, `medium`, `high`",
        ),
    )
    decision_consequence: Level | None = field(
        default=None,
        metadata=doc(
            "how bad a wrong decision taken on the answer would be",
            allowed="required: `low`, `medium`, `high`",
        ),
    )
    model_risk: str = field(
        default="",
        metadata=doc(
            "the model risk that influence and consequence give (the sum of their levels: "
            "low + low = low, medium + low = low-medium, medium + medium = medium, ...)",
            allowed="required: "
            + ", ".join(f"`{risk}`" for risk in MODEL_RISKS)
            + ", the one the two levels give",
        ),
    )
    rationale: str = field(
        default="", metadata=doc("why these levels (free text; the report quotes it)")
    )

    def __post_init__(self) -> None:
        for name in ("context_of_use", "question_of_interest", "rationale"):
            if not isinstance(getattr(self, name), str):
                raise InputError(f"must be text, got {getattr(self, name)!r}", field=name)
        if self.model_risk and self.model_risk not in MODEL_RISKS:
            raise InputError(
                f"must be one of {', '.join(MODEL_RISKS)}, got {self.model_risk!r}",
                field="model_risk",
            )

    def missing(self) -> str | None:
        """The first field a complete plan needs and this one lacks (``None``: complete)."""
        for name in (
            "context_of_use",
            "question_of_interest",
            "model_influence",
            "decision_consequence",
            "model_risk",
        ):
            value = getattr(self, name)
            if value is None or (isinstance(value, str) and not value.strip()):
                return name
        return None


@dataclass(frozen=True, slots=True, kw_only=True)
class AcceptanceEntry:
    """The acceptance rule of some reference rows, set before the run."""

    rows: str = field(
        metadata=doc(
            "the reference rows it judges: `all`, `published`, `assumption` (the rows whose "
            "basis says `assumption:`), a feature (`scuff`: every row of it) or one row "
            "(`speed_m_s/prosthetic`); a row takes the most specific entry that names it",
            allowed="each once; a feature or row of `gait/data/reference_ranges.csv`",
        )
    )
    rule: Literal["median_inside", "fraction_inside", "p5_p95_inside"] = field(
        metadata=doc(
            "`median_inside`: the cohort median of the subjects' values lies in the range; "
            "`fraction_inside`: at least `threshold` of the subjects lie in it; "
            "`p5_p95_inside`: the cohort's 5th and 95th percentiles both lie in it"
        )
    )
    threshold: float | None = field(
        default=None,
        metadata=doc(
            "`fraction_inside` only: the fraction of subjects that must lie in the range",
            allowed="in (0, 1] with `fraction_inside`; null otherwise",
        ),
    )

    def __post_init__(self) -> None:
        if self.rows not in ROW_GROUPS:
            feature, _, population = self.rows.partition("/")
            if feature not in FEATURE_NAMES or (population and population not in POPULATIONS):
                raise InputError(
                    f"must be {', '.join(ROW_GROUPS)}, a feature or feature/population "
                    f"(population {' or '.join(POPULATIONS)}), got {self.rows!r}",
                    field="rows",
                )
        if self.rule not in ACCEPTANCE_RULES:  # the Literal and gait.references agree
            raise InputError(f"must be one of {', '.join(ACCEPTANCE_RULES)}", field="rule")
        if self.rule == "fraction_inside":
            if self.threshold is None or not 0.0 < self.threshold <= 1.0:
                raise InputError(
                    "must be a fraction in (0, 1] for fraction_inside (at least that share of "
                    f"the subjects inside the range), got {self.threshold!r}",
                    field="threshold",
                )
        elif self.threshold is not None:
            raise InputError(
                f"applies to fraction_inside only; {self.rule} takes none, got {self.threshold!r}",
                field="threshold",
            )

    def specificity(self) -> int:
        """0 for ``all``, 1 for a kind of row, 2 for a feature, 3 for one row."""
        if self.rows == "all":
            return 0
        if self.rows in REFERENCE_KINDS:
            return 1
        return 3 if "/" in self.rows else 2

    def matches(self, reference: ReferenceRange) -> bool:
        """Whether the entry names ``reference``."""
        if self.rows == "all":
            return True
        if self.rows in REFERENCE_KINDS:
            return reference.kind == self.rows
        feature, _, population = self.rows.partition("/")
        return reference.feature == feature and population in ("", reference.population)


def acceptance_of(
    entries: tuple[AcceptanceEntry, ...], reference: ReferenceRange
) -> AcceptanceEntry | None:
    """The entry that judges ``reference``: the most specific one naming it (``None``: none)."""
    named = [entry for entry in entries if entry.matches(reference)]
    return max(named, key=AcceptanceEntry.specificity) if named else None
