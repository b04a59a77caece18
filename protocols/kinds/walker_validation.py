"""``walker_validation``: the credibility evidence of the virtual cohort (verification,
validation, sensitivity), as a study like any other.

Every subject walks the naive controller for ``strides`` strides under each condition: the
nominal walker; the same walker at each physics timestep of ``timesteps_s`` (verification: is
the model solved right); and the walker with one parameter group scaled by each factor of a
``sensitivity`` entry (``gait.perturbation``), one at a time. Every condition of a subject walks
on the same seed, so the conditions share their random numbers (common random numbers: the
differences between conditions are not noise between draws). Each stride's gait features
(``gait.stride_features``) go to ``gait_features.csv``, each session's mean curves to
``gait_curves.csv``, and the reference ranges the cohort is judged by (``gait.references``) to
``reference_ranges.csv``. Validation (does the cohort match people) reads the nominal
condition against those ranges; the report is ``reports/kinds/walker_validation.py``.

Before anything runs, the protocol states its credibility plan (ASME V&V 40): the block
``credibility`` (context of use, question of interest, model influence, decision consequence and
the model risk they give) and ``acceptance`` (the rule each reference row is judged by, set in
advance). ``kneestudy validate`` refuses a walker_validation protocol without them; the manifest
keeps them (with the protocol), and the report opens with them and judges each row by its rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from kneestudy.gait.cycle import CYCLE_POINTS
from kneestudy.gait.model import TIMESTEP_S
from kneestudy.gait.perturbation import FACTOR_RANGE, PARAMETERS, Perturbation
from kneestudy.gait.references import (
    ReferenceRange,
    reference_ranges,
    reference_rows,
)
from kneestudy.gait.stride_features import FEATURE_NAMES, stride_features
from kneestudy.gait.targets import rolled_to_heel_strike
from kneestudy.gait.walker import Walker, WalkerError, steps_per_tick
from kneestudy.infra import study_folder as contract
from kneestudy.infra.errors import InputError
from kneestudy.learning.representation import state_width
from kneestudy.protocols.job_results import job_result, not_walked_result, session_row, target_rows
from kneestudy.protocols.kinds.base import (
    Draft,
    ExtraTable,
    Fail,
    ProtocolKind,
    require_window,
)
from kneestudy.protocols.kinds.walker_validation_plan import (
    MAX_CONDITIONS,
    AcceptanceEntry,
    CredibilityPlan,
    KneeSettingEntry,
    SensitivityEntry,
    acceptance_of,
    model_risk,
)
from kneestudy.protocols.plan import AGENT, Job, RunSettings, SubjectPlan, child_seed
from kneestudy.protocols.schema import MAX_STRIDES, StudyProtocol, doc, require_int
from kneestudy.protocols.session_log import SessionLog
from kneestudy.protocols.sessions import parameter_phases, target_curve

NAME = "walker_validation"
#: The job results' keys of the kind's own tables.
GAIT_FEATURES = "gait_features"
GAIT_CURVES = "gait_curves"
REFERENCES = "reference_ranges"


@dataclass(frozen=True, slots=True, kw_only=True)
class WalkerValidation:
    """Every subject walks naive under the nominal walker, each timestep and perturbation."""

    kind: Literal["walker_validation"] = field(metadata=doc("the protocol kind"))
    strides: int = field(
        default=60,
        metadata=doc(
            "strides of every condition (after the walker's own warm-up); the session's knee "
            "RMSE is the mean over its last `outcome.window_strides`",
            allowed=f">= outcome.window_strides, 1 to {MAX_STRIDES}",
        ),
    )
    timesteps_s: tuple[float, ...] = field(
        default=(),
        metadata=doc(
            "verification: physics timesteps, s, walked besides the model's own "
            f"({TIMESTEP_S} s); with two, halving each time (0.0005, 0.00025), the report "
            "gives each feature's observed order of convergence where its change is monotone "
            "and a grid-convergence-index error band on the finest (Roache, safety factor 1.25)",
            allowed="distinct divisors of the 5 ms controller period, other than the model's",
        ),
    )
    sensitivity: tuple[SensitivityEntry, ...] = field(
        default=(),
        metadata=doc(
            "one-at-a-time perturbations, each a mapping of `parameter` (the walker parameter "
            "group scaled, `gait.perturbation`) and `factors` (its multipliers, default "
            "[0.8, 1.25]); each factor is one walk of every subject on the same seed as its "
            "nominal walk",
            allowed=f"parameters {', '.join(PARAMETERS)}, each once; factors distinct, in "
            f"[{FACTOR_RANGE[0]}, {FACTOR_RANGE[1]}], not 1",
        ),
    )

    knee_settings: tuple[KneeSettingEntry, ...] = field(
        default=(),
        metadata=doc(
            "fixed knee settings walked besides the naive one, each a mapping of `label`, "
            "`phase`, `stiffness_factor`, `damping_factor` and `equilibrium_deg`; the report "
            "gives each one's paired change against the nominal (naive) walk",
            allowed="distinct labels; values inside `KNEE_PARAMETER_BOUNDS`",
        ),
    )
    credibility: CredibilityPlan = field(
        default_factory=CredibilityPlan,
        metadata=doc(
            "the credibility plan, stated before the run (ASME V&V 40): a mapping of "
            "`context_of_use`, `question_of_interest`, `model_influence`, "
            "`decision_consequence`, `model_risk` and `rationale`; the report opens with it",
            allowed="required",
        ),
    )
    acceptance: tuple[AcceptanceEntry, ...] = field(
        default=(),
        metadata=doc(
            "the credibility plan's acceptance rules, set before the run: each a mapping of "
            "`rows` (`all`, `published`, `assumption`, a feature or `feature/population`), "
            "`rule` (`median_inside`, `fraction_inside` or `p5_p95_inside`) and `threshold` "
            "(`fraction_inside` only); every reference row must be named, and takes its most "
            "specific entry; the report gives each row's verdict under its rule",
            allowed="required: every row of `gait/data/reference_ranges.csv` named; each "
            "`rows` once",
        ),
    )

    def __post_init__(self) -> None:
        require_int(self, "strides", 1, MAX_STRIDES)
        labels = [entry.label for entry in self.knee_settings]
        index = _first_repeat(labels)
        if index is not None:
            raise InputError(
                f"repeats the label {labels[index]!r}; give each setting its own",
                field=f"knee_settings[{index}].label",
            )
        for index, timestep in enumerate(self.timesteps_s):
            where = f"timesteps_s[{index}]"
            try:
                steps_per_tick(timestep)
            except ValueError as error:
                raise InputError(str(error), field=where) from None
            if math.isclose(timestep, TIMESTEP_S):
                raise InputError(
                    f"is the model's own timestep ({TIMESTEP_S} s), which every subject walks "
                    "as the nominal condition; list other timesteps",
                    field=where,
                )
            if any(math.isclose(timestep, other) for other in self.timesteps_s[:index]):
                raise InputError(f"repeats {timestep!r}; list each once", field=where)
        parameters = [entry.parameter for entry in self.sensitivity]
        index = _first_repeat(parameters)
        if index is not None:
            raise InputError(
                f"lists {parameters[index]!r} twice; give all its factors in one entry",
                field=f"sensitivity[{index}].parameter",
            )
        if len(self.conditions) > MAX_CONDITIONS:
            raise InputError(
                f"gives {len(self.conditions)} conditions per subject; at most {MAX_CONDITIONS}",
                field="sensitivity",
            )

    @property
    def conditions(self) -> tuple[Condition, ...]:
        """The conditions every subject walks, in session order (the nominal one first)."""
        out = [Condition("nominal", "nominal", "", 1.0, TIMESTEP_S)]
        out += [
            Condition(f"timestep {dt:g} s", "verification", "", 1.0, dt) for dt in self.timesteps_s
        ]
        out += [
            Condition(
                Perturbation(entry.parameter, factor).label,
                "sensitivity",
                entry.parameter,
                factor,
                TIMESTEP_S,
            )
            for entry in self.sensitivity
            for factor in entry.factors
        ]
        out += [
            Condition(
                f"knee {entry.label}",
                "knee_setting",
                f"knee_{entry.phase}",
                entry.stiffness_factor,
                TIMESTEP_S,
                entry,
            )
            for entry in self.knee_settings
        ]
        return tuple(out)


def _first_repeat(values: list[Any]) -> int | None:
    """The index of the first value that repeats an earlier one (``None``: all distinct)."""
    return next((i for i, value in enumerate(values) if value in values[:i]), None)


@dataclass(frozen=True, slots=True)
class Condition:
    """One walking condition (the columns ``sessions.csv`` adds for this kind)."""

    condition: str
    group: str
    parameter: str
    factor: float
    timestep_s: float
    knee: KneeSettingEntry | None = None

    def columns(self) -> dict[str, Any]:
        """The condition's ``sessions.csv`` columns."""
        return {
            "condition": self.condition,
            "group": self.group,
            "parameter": self.parameter,
            "factor": self.factor,
            "timestep_s": self.timestep_s,
        }


@dataclass(frozen=True, slots=True)
class ValidationEntry:
    """One subject walking one condition."""

    subject: SubjectPlan
    session: int
    condition: Condition
    strides: int
    settings: RunSettings


# ------------------------------------------------------------------------------- the design
def check(settings: StudyProtocol, fail: Fail) -> None:
    """A condition's walk holds an outcome window; the credibility plan is stated in full and
    sets an acceptance rule for every reference row."""
    protocol: WalkerValidation = settings.protocol  # type: ignore[assignment]
    require_window(settings, fail, "strides", protocol.strides)
    check_credibility(protocol, fail)


def check_credibility(
    protocol: WalkerValidation,
    fail: Fail,
    references: tuple[ReferenceRange, ...] | None = None,
) -> None:
    """The protocol states its credibility plan before the run.

    Args:
        protocol: the ``protocol:`` block.
        fail: ``fail(message, field_path)`` -> the located ``InputError``.
        references: the rows the study will be judged by (default: the shipped
            ``gait/data/reference_ranges.csv``, which every validation walk copies).

    Raises:
        InputError: no plan or an incomplete one, a model risk that the influence and
            consequence do not give, an acceptance entry that names no row or repeats one,
            or a reference row without a rule.
    """
    plan = protocol.credibility
    missing = plan.missing()
    if plan == CredibilityPlan():
        raise fail(
            "is missing: a walker_validation protocol states its credibility plan before the "
            "run (ASME V&V 40): context_of_use, question_of_interest, model_influence, "
            "decision_consequence and model_risk, with acceptance rules for the reference rows",
            "protocol.credibility",
        )
    if missing is not None:
        raise fail(
            "is missing from the credibility plan; state it before the run",
            f"protocol.credibility.{missing}",
        )
    assert plan.model_influence is not None and plan.decision_consequence is not None
    risk = model_risk(plan.model_influence, plan.decision_consequence)
    if plan.model_risk != risk:
        raise fail(
            f"must be {risk!r} (model_influence {plan.model_influence} with "
            f"decision_consequence {plan.decision_consequence}), got {plan.model_risk!r}",
            "protocol.credibility.model_risk",
        )
    entries = protocol.acceptance
    if not entries:
        raise fail(
            "is missing: the credibility plan sets each reference row's acceptance rule "
            "before the run (e.g. `- {rows: all, rule: median_inside}`)",
            "protocol.acceptance",
        )
    index = _first_repeat([entry.rows for entry in entries])
    if index is not None:
        raise fail(
            f"repeats {entries[index].rows!r}; name each set of rows once",
            f"protocol.acceptance[{index}].rows",
        )
    rows = reference_ranges() if references is None else references
    for index, entry in enumerate(entries):
        if entry.specificity() >= 2 and not any(entry.matches(r) for r in rows):
            raise fail(
                f"names {entry.rows!r}, which is no row of gait/data/reference_ranges.csv",
                f"protocol.acceptance[{index}].rows",
            )
    unjudged = [f"{r.feature}/{r.population}" for r in rows if acceptance_of(entries, r) is None]
    if unjudged:
        raise fail(
            f"sets no rule for {len(unjudged)} reference row(s): {', '.join(unjudged)}; "
            "name them (or `all`)",
            "protocol.acceptance",
        )


def expand(draft: Draft) -> list[Job]:
    """One job per subject and condition (``S001-c00`` is the nominal walk)."""
    protocol: WalkerValidation = draft.protocol
    jobs = []
    for plan in draft.tests:
        for number, condition in enumerate(protocol.conditions):
            entry = ValidationEntry(plan, number + 1, condition, protocol.strides, draft.run)
            jobs.append(
                Job(
                    f"{plan.subject_id}-c{number:02d}",
                    "validation_walk",
                    entry,
                    child_seed(draft.study_seed, AGENT, plan.index, 0),
                    planned_strides=protocol.strides,
                )
            )
    return jobs


def describe(protocol: WalkerValidation, plans: Any) -> tuple[str, ...]:
    """The conditions, in words."""
    conditions = protocol.conditions
    return (
        f"Conditions per subject: {len(conditions)} ("
        + ", ".join(c.condition for c in conditions)
        + "), each on the subject's one walker seed (common random numbers)",
    )


def no_tuners(settings: StudyProtocol) -> tuple[tuple[str, Any], ...]:
    """A validation study walks the naive controller only: no tuner to check."""
    return ()


# ---------------------------------------------------------------------------------- the job
def validation_walk(entry: ValidationEntry, seed: int) -> dict[str, Any]:
    """Walk one condition naive; record its strides, features and mean curves."""
    plan, settings, condition = entry.subject, entry.settings, entry.condition
    outcome, safety = settings.outcome, settings.safety
    columns = condition.columns()
    references = reference_rows() if entry.session == 1 else []
    try:
        target = target_curve(plan, outcome.target)
        walker = Walker(
            plan.subject,
            seed=plan.walker_seed,
            timestep_s=condition.timestep_s,
            perturbation=(
                Perturbation(condition.parameter, condition.factor)
                if condition.group == "sensitivity"
                else None
            ),
        )
    except WalkerError as error:
        result = not_walked_result(
            plan,
            sessions=(entry.session,),
            arm_code="",
            reason=f"cannot walk: {error}",
            extra={**columns, "knee_rmse_deg": math.nan, "speed_m_s": math.nan},
        )
        return {**result, GAIT_FEATURES: [], GAIT_CURVES: [], REFERENCES: references}
    learning = settings.learning
    # ``strides.parquet`` has the learning representation's state columns; a naive walk
    # has no state, so they are NaN.
    width = state_width((learning.representation,), learning.n_harmonics)
    log = SessionLog(target, parameter_phases(learning.phases), width)
    records = []
    reason = ""
    batch = learning.batch_size
    knee = None
    if condition.knee is not None:
        phase = condition.knee.phase
        knee = {phase: condition.knee.impedance(walker.naive[phase])}
    for walked in range(1, entry.strides + 1):
        record = walker.step_stride(knee)
        log.add_record(record, state=None, cost=math.nan)
        records.append(record)
        if walked % batch == 0 or walked == entry.strides:
            reason = log.stop_reason(safety.max_consecutive_falls, safety.max_divergences)
            if reason:
                break
    identity = {
        "subject_id": plan.subject_id,
        "session": entry.session,
        "arm_code": "",
        "condition": condition.condition,
    }
    row = session_row(
        plan,
        session=entry.session,
        period=1,
        arm_code="",
        log=log,
        outcome=log.outcome(outcome.window_strides),
        reason=reason,
        extra=columns,
    )
    keys = {k: v for k, v in identity.items() if k != "arm_code"}
    features = [
        {
            **keys,
            "stride": index,
            "fell": log.fell[index],
            "stalled": log.excluded[index] and not log.fell[index],
            **(
                stride_features(record)
                if not log.fell[index]
                else dict.fromkeys(FEATURE_NAMES, math.nan)
            ),
        }
        for index, record in enumerate(records)
    ]
    kept = [record for record, excluded in zip(records, log.excluded, strict=True) if not excluded]
    result = job_result(
        sessions=[row],
        strides=[log.columns(identity)],
        learning_curves=[],
        knee_curves=[{**identity, **r} for r in log.knee_curve(outcome.window_strides)],
        targets=target_rows(plan.subject_id, target),
        reason=reason,
    )
    return {
        **result,
        GAIT_FEATURES: features,
        GAIT_CURVES: [{**keys, **r} for r in mean_curves(kept)],
        REFERENCES: references,
    }


def mean_curves(records: list[Any]) -> list[dict[str, Any]]:
    """Rows of ``gait_curves.csv`` for one session: the mean of its strides' curves.

    Each side is on its own cycle: the intact knee and GRF are rolled to each stride's intact
    heel strike.
    """
    n = len(records)
    if n == 0:
        return []
    prosthetic_knee = np.mean([r.prosthetic_knee_deg for r in records], axis=0)
    prosthetic_grf = np.mean([r.grf_prosthetic_smooth_bw for r in records], axis=0)
    rolled = [r for r in records if math.isfinite(r.healthy_heel_strike_pct)]
    if rolled:
        healthy_knee = np.mean(
            [rolled_to_heel_strike(r.healthy_knee_deg, r.healthy_heel_strike_pct) for r in rolled],
            axis=0,
        )
        healthy_grf = np.mean(
            [
                rolled_to_heel_strike(r.grf_healthy_smooth_bw, r.healthy_heel_strike_pct)
                for r in rolled
            ],
            axis=0,
        )
    else:
        healthy_knee = healthy_grf = np.full(CYCLE_POINTS, np.nan)
    return [
        {
            "cycle_pct": pct,
            "prosthetic_knee_deg": float(prosthetic_knee[pct]),
            "healthy_knee_deg": float(healthy_knee[pct]),
            "prosthetic_grf_bw": float(prosthetic_grf[pct]),
            "healthy_grf_bw": float(healthy_grf[pct]),
            "n_strides": n,
        }
        for pct in range(CYCLE_POINTS)
    ]


KIND = ProtocolKind(
    name=NAME,
    schema=WalkerValidation,
    check=check,
    expand=expand,
    jobs={"validation_walk": validation_walk},
    describe=describe,
    extra_tables=(
        ExtraTable(GAIT_FEATURES, contract.GAIT_FEATURES),
        ExtraTable(GAIT_CURVES, contract.GAIT_CURVES),
        ExtraTable(REFERENCES, contract.REFERENCE_RANGES, once=True),
    ),
    tuner_blocks=no_tuners,
)
