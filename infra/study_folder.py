"""The study folder: the contract between running a study and reporting it, written down once.

``protocols.storage`` writes a study folder from these names and columns, ``reports.study``
checks one against them, the synthetic folders of the report tests are built from them, and
``protocols/STUDY_FOLDER.md`` is generated from them (:func:`markdown`; ``python -m
protocols.docs`` writes it, a test fails when it drifts). A leaf: it imports nothing of the project,
so ``reports`` reads the contract without importing ``protocols``.

Column types (:data:`DTYPES`): ``"str"`` (text, empty allowed), ``"int"``, ``"float"`` (empty =
NaN), ``"bool"`` (``true``/``false`` in CSV). Every column is listed in file order; readers accept
extra columns.
"""

from __future__ import annotations

import textwrap
from collections.abc import Iterator, KeysView, Mapping
from collections.abc import Set as AbstractSet
from dataclasses import dataclass
from typing import Any, Literal

from kneestudy.infra.registry import Registry

__all__ = [
    "CONDITION_COLUMNS",
    "CONTRACTS",
    "DISCONTINUATIONS",
    "DTYPES",
    "FILES",
    "GAIT_CURVES",
    "GAIT_FEATURES",
    "GAIT_FEATURE_COLUMNS",
    "IDENTIFYING_COLUMNS",
    "JOBS_DIR",
    "KINDS",
    "KIND_CONTRACTS",
    "KNEE_CURVES",
    "LEARNING_CURVES",
    "LOCK_FILE",
    "MANIFEST",
    "OPEN_STRIDE_COLUMNS",
    "OPEN_TABLES",
    "OPTIONAL_SEALED_FILES",
    "POOLED_KNEE_CURVES",
    "PRETRAINING",
    "REFERENCE_RANGES",
    "SEALED_DIR",
    "SEALED_FILES",
    "SEALED_KINDS",
    "SEALED_NOT_WALKED",
    "SEALED_REASON",
    "SESSIONS",
    "SESSION_CONDITIONS",
    "STRIDES",
    "STRIDE_CONDITIONS",
    "STRIDE_KEYS",
    "SUBJECTS",
    "TABLES",
    "TARGET",
    "Column",
    "KindContract",
    "Table",
    "dtypes",
    "markdown",
    "names",
    "register_kind",
    "require_kind",
    "unregister_kind",
]

Dtype = Literal["str", "int", "float", "bool"]
#: The column types a table may declare.
DTYPES: tuple[str, ...] = ("str", "int", "float", "bool")


@dataclass(frozen=True, slots=True)
class Column:
    """One column of a study-folder table.

    Attributes:
        name: the column's name in the file.
        dtype: one of :data:`DTYPES`.
        doc: what it holds, with its unit (markdown).
    """

    name: str
    dtype: Dtype
    doc: str


@dataclass(frozen=True, slots=True)
class Table:
    """One table of the study folder.

    Attributes:
        file: its path relative to the study folder (``/``-separated).
        title: the heading of its section in ``STUDY_FOLDER.md``.
        doc: the section's prose (markdown), before the column list.
        columns: the columns every such file has, in file order.
        optional: columns typed where present (they depend on the protocol).
    """

    file: str
    title: str
    doc: str
    columns: tuple[Column, ...]
    optional: tuple[Column, ...] = ()


def names(columns: tuple[Column, ...]) -> tuple[str, ...]:
    """The columns' names, in order."""
    return tuple(column.name for column in columns)


@dataclass(frozen=True, slots=True)
class KindContract:
    """What a study folder holds for one protocol kind, in one record.

    Attributes:
        kind: the protocol kind's name (``protocol.kind``).
        condition: the ``sessions.csv`` column that names the condition compared.
        identifying: the condition columns that identify a session in the per-stride and
            per-iteration tables.
        session_columns: the columns ``sessions.csv`` adds after the common ones, in file order.
        stride_columns: the per-stride condition columns a kind adds after its identifying
            ones (``strides.parquet`` only, typed where present).
        sealed: its arm-revealing outputs are sealed (a blinded design).
        tables: the tables only this kind writes (beyond every study's).
    """

    kind: str
    condition: str
    identifying: tuple[str, ...]
    session_columns: tuple[Column, ...]
    stride_columns: tuple[Column, ...] = ()
    sealed: bool = False
    tables: tuple[Table, ...] = ()


def dtypes(columns: tuple[Column, ...]) -> dict[str, str]:
    """``{name: dtype}`` of the columns, in order."""
    return {column.name: column.dtype for column in columns}


# --------------------------------------------------------------------------------- the files
MANIFEST = "manifest.json"
JOBS_DIR = "jobs"
#: The run lock of a study folder (``protocols.folder_lock.FolderLock``).
LOCK_FILE = ".kneestudy.lock"
#: The sealed folder of a blinded crossover.
SEALED_DIR = "sealed"
#: The sealed files, by role, as the manifest's ``sealed`` names them.
SEALED_FILES: Mapping[str, str] = {
    "key": f"{SEALED_DIR}/allocation_key.json",
    "learning_curves": f"{SEALED_DIR}/learning_curves.csv",
    "strides_detail": f"{SEALED_DIR}/strides_detail.parquet",
    "discontinuations": f"{SEALED_DIR}/discontinuations.csv",
    "knee_curves": f"{SEALED_DIR}/knee_curves.csv",
}
#: Sealed files a study may lack (folders written before they were sealed); checked if listed.
OPTIONAL_SEALED_FILES: frozenset[str] = frozenset({"knee_curves"})
#: The open files of every study folder, by role.
FILES: Mapping[str, str] = {
    "manifest": MANIFEST,
    "subjects": "subjects.csv",
    "sessions": "sessions.csv",
    "strides": "strides.parquet",
    "knee_curves": "knee_curves.csv",
    "target": "target_knee.csv",
}
#: The open ``discontinuation_reason`` of a sealed study (some reasons come from one arm only).
SEALED_REASON = "discontinued (reason sealed)"
SEALED_NOT_WALKED = "not walked after an earlier discontinuation (reason sealed)"

_SUBJECT_ID = Column("subject_id", "str", "the subject (`S001`, ...), as in `subjects.csv`")
_SESSION = Column("session", "int", "1-based index of the session within the subject")
_ARM_CODE = Column("arm_code", "str", "`A`/`B` in a blinded crossover, empty otherwise")
_CYCLE_PCT = Column("cycle_pct", "float", "0, 1, ..., 100 % of the gait cycle")
_REASON = Column("discontinuation_reason", "str", "why the job stopped early, or empty")

# -------------------------------------------------------------------------------- the tables
SUBJECTS = Table(
    file="subjects.csv",
    title="`subjects.csv`",
    doc=(
        "The cohort as `cohort.Cohort.to_csv` writes it: leading `# key: JSON` comment lines "
        '(seed, screening counts `{"screened", "excluded": {criterion: n}, "enrolled"}`, '
        "spec), then one row per subject with every `cohort.Subject` field. Read with "
        '`pandas.read_csv(path, comment="#")`. Reports analyse the `test` subjects only; rows '
        "of pool subjects in the other tables are ignored."
    ),
    columns=(
        _SUBJECT_ID,
        Column("sex", "str", "`female` | `male`"),
        Column("age_y", "float", "age, years"),
        Column("height_m", "float", "body height, m"),
        Column("mass_kg", "float", "body mass, kg"),
        Column("bmi", "float", "body-mass index, kg/m²"),
        Column("amputation_side", "str", "`left` | `right`"),
    ),
    optional=(
        Column("preferred_speed_m_s", "float", "preferred walking speed, m/s"),
        Column(
            "role",
            "str",
            "`test` | `pretrain_pool` (studies with a pretraining pool; otherwise every subject "
            "is `test`)",
        ),
    ),
)

SESSIONS = Table(
    file="sessions.csv",
    title="`sessions.csv` — one row per subject × session/condition (the analysis unit)",
    doc=(
        "Reports treat a discontinued session's outcome as missing (even where `knee_rmse_deg` "
        "holds a number from fewer strides) and count its `falls`; the subject's first reason "
        "is the one the CONSORT flow shows. A session never walked (after an earlier "
        "discontinuation of the same arm) has `strides` 0 and the reason `not walked: ...`. In "
        "a blinded crossover the open reason says only that it stopped — "
        f"`{SEALED_REASON}`, or `{SEALED_NOT_WALKED}` — because some reasons can come from one "
        "arm only (the agent's weights diverging); the reasons themselves are in "
        "`sealed/discontinuations.csv`. The kind's condition columns follow the common ones."
    ),
    columns=(
        _SUBJECT_ID,
        _SESSION,
        Column("period", "int", "`session` for crossovers, 1 otherwise"),
        Column(
            "sequence",
            "str",
            "the subject's arm-code sequence (e.g. `ABBA`; empty when not randomised)",
        ),
        _ARM_CODE,
        Column(
            "strides", "int", "strides walked (`step_budget`: training plus evaluation strides)"
        ),
        Column("falls", "int", "how many of them fell"),
        Column(
            "knee_rmse_deg",
            "float",
            "the session outcome: mean per-stride prosthetic-knee RMSE vs the target over the "
            "last `outcome.window_strides` strides that neither fell nor stalled (`step_budget`: "
            "over the evaluation strides), deg",
        ),
        Column("speed_m_s", "float", "mean walking speed over the same strides, m/s"),
        Column("discontinued", "bool", "the job stopped early (divergence, repeated falls)"),
        _REASON,
    ),
)

# The columns ``sessions.csv`` adds for each kind, in file order (into KIND_CONTRACTS below).
_SESSION_COLUMNS: Mapping[str, tuple[Column, ...]] = {
    "blinded_crossover": (),
    "pretrained_vs_scratch": (
        Column("init", "str", "`pretrained` | `scratch`"),
        Column("budget_strides", "int", "the run's stride budget"),
        Column(
            "converged_stride",
            "int",
            "first stride at which the run counts as converged, or the budget if censored",
        ),
        Column(
            "converged",
            "bool",
            "false = censored at the budget; reports censor a discontinued run that had not "
            "converged at `min(converged_stride, strides)`, where it stopped",
        ),
    ),
    "step_budget": (
        Column("budget_strides", "int", "training strides before the evaluation"),
        Column("eval_strides", "int", "greedy evaluation strides"),
        Column(
            "rmse_naive_deg",
            "float",
            "the same subject evaluated with the naive controller on the same noise, deg",
        ),
    ),
    "representation_comparison": (
        Column("representation", "str", "`fourier` | `time`"),
        Column(
            "delta_be_pct",
            "float",
            "the learned Q against the fitted no-control baseline `g(s, u) + c` on held-out "
            "transitions, %: about 0 for no control knowledge (`learning/bellman.py`)",
        ),
        Column("be_heldout", "float", "the learned Q's Bellman error on the held-out batch"),
        Column("be_no_control_heldout", "float", "the no-control baseline's, on the same batch"),
        Column(
            "delta_be_paper_pct",
            "float",
            "eq. 18 as the paper prints it: initial weights on the first batch against final "
            "weights on the final data, %",
        ),
        Column("be_initial", "float", "eq. 18's initial Bellman error"),
        Column("be_final", "float", "eq. 18's final Bellman error"),
        Column("iterations", "int", "learning iterations run"),
        Column(
            "iterations_to_convergence",
            "float",
            "first iteration after which the Bellman error stays within 5 % of its final value",
        ),
    ),
    "tuner_comparison": (
        Column("tuner", "str", "the tuner's label (`protocol.tuners[].label`, or its name)"),
        Column(
            "tuner_name",
            "str",
            "the registered tuner (`harmonic_q`, `cmaes`, ...) or the user class's entry point",
        ),
        Column(
            "order",
            "int",
            "1-based position of this tuner in the subject's walking order (also `period`)",
        ),
        Column("train_strides", "int", "learning strides of the tuner"),
        Column(
            "eval_strides",
            "int",
            "evaluation strides of its recommended setting (`knee_rmse_deg` is their mean)",
        ),
        Column("train_falls", "int", "learning strides that fell"),
        Column("eval_falls", "int", "evaluation strides that fell"),
        Column("iterations", "int", "learning batches run"),
        Column(
            "tuner_converged",
            "bool",
            "the tuner's own convergence criterion held at the end of training",
        ),
    ),
    "walker_validation": (
        Column(
            "condition",
            "str",
            "`nominal`, `timestep <dt> s` (verification), `<parameter> x<factor>` "
            "(sensitivity) or `knee <label>` (a fixed knee setting)",
        ),
        Column("group", "str", "`nominal` | `verification` | `sensitivity` | `knee_setting`"),
        Column(
            "parameter",
            "str",
            "the perturbed walker parameter (`gait.perturbation.PARAMETERS`), `knee_<phase>` "
            "for a knee setting, empty otherwise",
        ),
        Column(
            "factor",
            "float",
            "its multiplier (a knee setting: its stiffness factor; 1 for the nominal and "
            "verification walks)",
        ),
        Column("timestep_s", "float", "the physics timestep of the walk, s"),
    ),
}

# The per-stride condition columns a kind adds after its identifying ones (``strides.parquet``
# only, typed where present; into KIND_CONTRACTS below).
_STRIDE_COLUMNS: Mapping[str, tuple[Column, ...]] = {
    "blinded_crossover": (),
    "pretrained_vs_scratch": (),
    "step_budget": (
        Column("phase", "str", "`train` (a learning stride) or `eval` (a greedy evaluation one)"),
    ),
    "representation_comparison": (),
    "tuner_comparison": (
        Column("phase", "str", "`train` (a learning stride) or `eval` (an evaluation one)"),
    ),
    "walker_validation": (),
}

STRIDES = Table(
    file="strides.parquet",
    title="`strides.parquet` — one row per stride",
    doc=(
        "Both arms are recorded as the agent logs its own strides "
        "(`learning.HarmonicQAgent.stride_log_`). Column order: the six columns below, then "
        "`cost, speed_m_s, duration_s`, the impedances of `swe` and of every phase in "
        "`learning.phases` (`{phase}_stiffness_nm_per_rad`, `{phase}_equilibrium_deg`, "
        "`{phase}_damping_nms_per_rad`), `exploring`, the condition columns of `sessions.csv` "
        "that identify the session (`init`, `budget_strides`, `representation`, and `phase` = "
        "`train` or `eval` for `step_budget`) and the state features `state_0 … state_{n-1}` "
        "(the state of the stride's own curve, NaN after a fall, NaN-padded to the widest "
        "representation). Rows are sorted by subject (cohort "
        "order), session, stride. Strides walked by the agent outside learning (its naive "
        "warm-up after a start or a fall) are not rows.\n\n"
        "In a blinded crossover the open `strides.parquet` has only the keys `subject_id, "
        "session, arm_code, stride` (how many strides each session walked, as `sessions.csv` "
        "says): the stride-to-stride spread of any measurement tells an exploring agent from "
        "a fixed controller. Every other column is in `sealed/strides_detail.parquet`, one "
        "row per stride in the same order, keyed by those four columns."
    ),
    columns=(
        _SUBJECT_ID,
        _SESSION,
        _ARM_CODE,
        Column("stride", "int", "0-based index of the stride in the session"),
        Column(
            "knee_rmse_deg",
            "float",
            "the stride's knee RMSE vs the target, deg; NaN for a stride that fell (a fall, "
            "a stride over the time limit, a divergence or a non-finite curve) or stalled",
        ),
        Column("fell", "bool", "the stride fell"),
        Column(
            "stalled",
            "bool",
            "the stride did not fall but moved forward slower than 0.1 m/s "
            "(`gait.metrics.STALL_SPEED_M_S`): kept out of outcomes, not counted as a fall",
        ),
    ),
    optional=(
        Column("exploring", "bool", "exploration noise was added to the action"),
        Column(
            "cost",
            "float",
            "the transition's stage cost `g(s, u)`, priced on the previous stride's state and "
            "the action walked (`u = 0` for the naive controller); the agent's fixed fall cost "
            "for a fall; NaN for a naive stride with no state before it",
        ),
        Column(
            "speed_m_s",
            "float",
            "mean forward speed over the stride, m/s; NaN for a stride that fell",
        ),
        Column("duration_s", "float", "stride time, s; NaN for a stride that fell"),
        Column("swe_stiffness_nm_per_rad", "float", "SWE stiffness walked, N·m/rad"),
        Column("swe_equilibrium_deg", "float", "SWE set-point walked, deg"),
        Column("swe_damping_nms_per_rad", "float", "SWE damping walked, N·m·s/rad"),
    ),
)
#: The columns of a sealed study's open ``strides.parquet``; the rest is sealed detail.
#: The columns that join the sealed per-stride detail to the open strides.
STRIDE_KEYS: tuple[str, ...] = ("subject_id", "session", "arm_code", "stride")
#: The columns of a blinded crossover's open ``strides.parquet``: the keys only. Any per-stride
#: measurement lets an informed analyst tell the arms apart (an exploring agent's strides vary
#: more from stride to stride), so every measurement is sealed.
OPEN_STRIDE_COLUMNS: tuple[str, ...] = STRIDE_KEYS

KNEE_CURVES = Table(
    file="knee_curves.csv",
    title="`knee_curves.csv` — mean prosthetic knee trajectory per session",
    doc=(
        "Over the outcome window, 101 rows per session, plus the identifying condition "
        "columns. Sessions with no outcome strides have no rows. A blinded crossover writes "
        "this table to `sealed/knee_curves.csv`; its open `knee_curves.csv` is "
        "`knee_curves.csv` (blinded crossovers) below."
    ),
    columns=(
        _SUBJECT_ID,
        _SESSION,
        _ARM_CODE,
        _CYCLE_PCT,
        Column("knee_mean_deg", "float", "mean prosthetic knee flexion, deg"),
        Column("knee_sd_deg", "float", "its SD across strides, deg"),
        Column("n_strides", "int", "strides averaged"),
    ),
)

#: A blinded crossover's open knee curves: one per subject, pooled over both arm codes. A
#: per-session (or per-code) mean curve beside each session's knee RMSE gives away the stride
#: spread (RMSE² = bias² + spread), which names an exploring agent's code.
POOLED_KNEE_CURVES = Table(
    file="knee_curves.csv",
    title="`knee_curves.csv` (blinded crossovers) — mean knee trajectory per subject, both arms",
    doc=(
        "Over the outcome window of every session of the subject, both arm codes together, "
        "101 rows per subject with outcome strides. Mean and SD are those of all these strides "
        "(the SD with ddof 1), so nothing in the file depends on which code is which; the "
        "per-session curves are sealed."
    ),
    columns=(
        _SUBJECT_ID,
        _CYCLE_PCT,
        Column("knee_mean_deg", "float", "mean prosthetic knee flexion over the strides, deg"),
        Column("knee_sd_deg", "float", "its SD across the strides, deg"),
        Column("n_strides", "int", "strides averaged"),
        Column("n_sessions", "int", "sessions pooled"),
    ),
)

TARGET = Table(
    file="target_knee.csv",
    title="`target_knee.csv`",
    doc=(
        "Each subject's target curve (the normative curve repeated for "
        "`outcome.target: normative`)."
    ),
    columns=(_SUBJECT_ID, _CYCLE_PCT, Column("knee_deg", "float", "target knee flexion, deg")),
)

LEARNING_CURVES = Table(
    file="learning_curves.csv",
    title="`learning_curves.csv` — one row per learning iteration",
    doc=(
        "`sealed/learning_curves.csv` in a blinded crossover (only the agent arm has rows), "
        "plus the identifying condition columns. `iteration` counts within the session; "
        "`strides_seen` is the agent's running total (in a crossover the agent carries over "
        'between its days, so the "run" is the subject\'s agent arm, normalised by its first '
        "session's first iteration; a pretrained run's total includes the pretraining)."
    ),
    columns=(
        _SUBJECT_ID,
        _SESSION,
        _ARM_CODE,
        Column("iteration", "int", "1-based"),
        Column("strides_seen", "int", "learning strides the agent has walked"),
        Column("bellman_error", "float", "the updated weights' Bellman error on the dataset"),
        Column(
            "bellman_error_normalised",
            "float",
            "BE divided by the run's first-iteration BE",
        ),
        Column(
            "delta_be_pct",
            "float",
            "the iteration's batch, held out, against no control, %; empty at iteration 1",
        ),
        Column("delta_be_paper_pct", "float", "eq. 18, %"),
        Column(
            "trust_radius",
            "float",
            "the safe-exploration trust box's half-width the batch was walked with, scaled "
            "units; `inf` without safety",
        ),
        Column("mean_rmse_deg", "float", "mean knee RMSE over the iteration's strides, deg"),
    ),
)

DISCONTINUATIONS = Table(
    file=SEALED_FILES["discontinuations"],
    title="`sealed/discontinuations.csv` (blinded crossovers)",
    doc="Every session with a reason (`not walked: ...` included).",
    columns=(_SUBJECT_ID, _SESSION, _ARM_CODE, _REASON),
)

PRETRAINING = Table(
    file="pretraining.csv",
    title="`pretraining.csv` (`pretrained_vs_scratch` only)",
    doc="The pretraining of the pool agent, one row per iteration.",
    columns=(
        Column("iteration", "int", "1-based"),
        Column("subject_id", "str", "the pool subject of that batch"),
        Column("strides_seen", "int", "learning strides the pool agent has walked"),
        Column("bellman_error", "float", "its Bellman error"),
        Column("subject_strides", "int", "that subject's running total of strides"),
        Column("subject_falls", "int", "that subject's running total of falls"),
        Column(
            "mean_rmse_deg", "float", "over the batch's strides that neither fell nor stalled, deg"
        ),
        Column(
            "note",
            "str",
            "empty, or why the subject was left out or stopped contributing, e.g. "
            "`stopped: cannot walk: ...`",
        ),
    ),
)

_CONDITION = Column("condition", "str", "the session's condition, as in `sessions.csv`")


def _side_features(side: str, who: str) -> tuple[Column, ...]:
    return (
        Column(f"{side}_stance_pct", "float", f"{who} foot's stance, % of its own cycle"),
        Column(
            f"{side}_knee_stance_flexion_deg",
            "float",
            f"{who} knee's loading-response flexion above the lowest angle before it, deg "
            "(0: none)",
        ),
        Column(
            f"{side}_knee_stance_peak_deg",
            "float",
            f"{who} knee's loading-response peak (its lowest stance angle without one), deg",
        ),
        Column(
            f"{side}_knee_stance_peak_pct",
            "float",
            "where that peak is, % of the cycle (NaN: no loading flexion)",
        ),
        Column(f"{side}_knee_swing_peak_deg", "float", f"{who} knee's swing flexion peak, deg"),
        Column(f"{side}_knee_swing_peak_pct", "float", "where the swing peak is, % of the cycle"),
        Column(f"{side}_knee_heel_strike_deg", "float", f"{who} knee at heel strike, deg"),
        Column(f"{side}_hip_flexion_peak_deg", "float", f"{who} hip's largest flexion, deg"),
        Column(
            f"{side}_hip_extension_peak_deg",
            "float",
            f"{who} hip's smallest flexion (negative: extension), deg",
        ),
        Column(
            f"{side}_grf_heel_transient_bw",
            "float",
            f"{who} foot's largest vertical GRF in the first 5% of its stance, BW",
        ),
        Column(f"{side}_grf_loading_peak_bw", "float", f"{who} foot's loading GRF peak, BW"),
        Column(f"{side}_grf_valley_bw", "float", f"{who} foot's mid-stance GRF minimum, BW"),
        Column(f"{side}_grf_pushoff_peak_bw", "float", f"{who} foot's push-off GRF peak, BW"),
    )


#: The per-stride gait features of ``gait_features.csv`` (``gait.stride_features`` computes
#: them), in file order.
GAIT_FEATURE_COLUMNS: tuple[Column, ...] = (
    Column("stride_time_s", "float", "prosthetic heel strike to the next, s"),
    Column("speed_m_s", "float", "mean forward speed over the stride, m/s"),
    Column("cadence_steps_min", "float", "steps per minute (two per stride)"),
    Column("double_support_pct", "float", "share of the cycle with both feet loaded, %"),
    Column(
        "prosthetic_toe_off_pct", "float", "prosthetic toe-off (the controller's), % of the cycle"
    ),
    *_side_features("prosthetic", "the prosthetic"),
    *_side_features("healthy", "the intact"),
    Column(
        "stance_asymmetry_pct",
        "float",
        "intact stance minus prosthetic stance, % of the cycle (> 0: the intact side stands "
        "longer)",
    ),
    Column(
        "grf_peak_asymmetry_bw",
        "float",
        "intact minus prosthetic larger GRF peak, BW (> 0: the intact side is loaded more)",
    ),
    Column(
        "min_toe_clearance_mm",
        "float",
        "lowest point of the prosthetic foot above the floor from toe-off + 5% to heel strike "
        "- 5% of the cycle, mm",
    ),
    Column(
        "swing_grf_max_bw",
        "float",
        "largest vertical GRF on the prosthetic foot in that window, BW",
    ),
    Column(
        "scuff",
        "float",
        "1 if the prosthetic foot carries more than 0.02 BW in that window (or has no toe-off), "
        "else 0",
    ),
)

GAIT_FEATURES = Table(
    file="gait_features.csv",
    title="`gait_features.csv` (`walker_validation` only) — one row per stride",
    doc=(
        "What a gait lab would measure on each stride (`gait.stride_features`), for every "
        "condition a subject walked. The prosthetic side is read on the stride's own cycle "
        "(prosthetic heel strike at 0%), the intact side on its own (its curves rolled to the "
        "intact heel strike). A stride that fell has every feature empty; one that stalled "
        "keeps its features and is flagged."
    ),
    columns=(
        _SUBJECT_ID,
        _SESSION,
        _CONDITION,
        Column("stride", "int", "0-based index of the stride in the session"),
        Column("fell", "bool", "the stride fell"),
        Column("stalled", "bool", "the stride moved forward slower than 0.1 m/s"),
        *GAIT_FEATURE_COLUMNS,
    ),
)

GAIT_CURVES = Table(
    file="gait_curves.csv",
    title="`gait_curves.csv` (`walker_validation` only) — mean gait curves per session",
    doc=(
        "Over the strides that neither fell nor stalled, 101 rows per session (0-100% of each "
        "side's own cycle)."
    ),
    columns=(
        _SUBJECT_ID,
        _SESSION,
        _CONDITION,
        _CYCLE_PCT,
        Column("prosthetic_knee_deg", "float", "mean prosthetic knee flexion, deg"),
        Column("healthy_knee_deg", "float", "mean intact knee flexion, deg"),
        Column(
            "prosthetic_grf_bw", "float", "mean 20 ms moving-average vertical GRF, prosthetic foot"
        ),
        Column("healthy_grf_bw", "float", "the same for the intact foot, BW"),
        Column("n_strides", "int", "strides averaged"),
    ),
)

REFERENCE_RANGES = Table(
    file="reference_ranges.csv",
    title="`reference_ranges.csv` (`walker_validation` only) — what the cohort is validated "
    "against",
    doc=(
        "A copy of `gait/data/reference_ranges.csv` as the study ran, so that the folder says "
        "which references its report judged it by. One row per feature and population; the "
        "report's criterion is that the cohort's median of the subjects' per-subject statistic "
        "lies in `[low, high]`."
    ),
    columns=(
        Column("feature", "str", "a column of `gait_features.csv`"),
        Column(
            "population",
            "str",
            "`healthy` (able-bodied adults) or `prosthetic` (unilateral transfemoral "
            "prosthesis users)",
        ),
        Column("low", "float", "the range's lower end (`-inf`: none)"),
        Column("high", "float", "its upper end (`inf`: none)"),
        Column("per_subject", "str", "`median` or `mean` over the subject's strides"),
        Column("source_value", "str", "what the source reports"),
        Column("n", "str", "the source study's sample size (empty: not a sample, or unknown)"),
        Column("source", "str", "the citation"),
        Column("basis", "str", "how the range was set from the source"),
    ),
)

#: Every table, in the order of ``STUDY_FOLDER.md``.
TABLES: tuple[Table, ...] = (
    SUBJECTS,
    SESSIONS,
    STRIDES,
    KNEE_CURVES,
    POOLED_KNEE_CURVES,
    TARGET,
    LEARNING_CURVES,
    PRETRAINING,
    GAIT_FEATURES,
    GAIT_CURVES,
    REFERENCE_RANGES,
    DISCONTINUATIONS,
)

#: The open tables whose SHA-256 the finished manifest records (``open_sha256``): every table
#: a study folder may hold outside ``sealed/`` (those of its kind that it has).
OPEN_TABLES: tuple[str, ...] = tuple(
    dict.fromkeys(table.file for table in TABLES if table is not DISCONTINUATIONS)
)

# ------------------------------------------------------------------------------ the kinds
#: The built-in protocol kinds' records, in the order the contract lists them.
KIND_CONTRACTS: tuple[KindContract, ...] = (
    KindContract(
        "blinded_crossover",
        condition="arm_code",
        identifying=(),
        session_columns=_SESSION_COLUMNS["blinded_crossover"],
        sealed=True,
        tables=(POOLED_KNEE_CURVES, DISCONTINUATIONS),
    ),
    KindContract(
        "pretrained_vs_scratch",
        condition="init",
        identifying=("init",),
        session_columns=_SESSION_COLUMNS["pretrained_vs_scratch"],
        tables=(PRETRAINING,),
    ),
    KindContract(
        "step_budget",
        condition="budget_strides",
        identifying=("budget_strides",),
        session_columns=_SESSION_COLUMNS["step_budget"],
        stride_columns=_STRIDE_COLUMNS["step_budget"],
    ),
    KindContract(
        "representation_comparison",
        condition="representation",
        identifying=("representation",),
        session_columns=_SESSION_COLUMNS["representation_comparison"],
    ),
    KindContract(
        "tuner_comparison",
        condition="tuner",
        identifying=("tuner",),
        session_columns=_SESSION_COLUMNS["tuner_comparison"],
        stride_columns=_STRIDE_COLUMNS["tuner_comparison"],
    ),
    KindContract(
        "walker_validation",
        condition="condition",
        identifying=("condition",),
        session_columns=_SESSION_COLUMNS["walker_validation"],
        tables=(GAIT_FEATURES, GAIT_CURVES, REFERENCE_RANGES),
    ),
)
_REGISTRY: Registry[KindContract] = Registry(
    "protocol kind", ((contract.kind, contract) for contract in KIND_CONTRACTS)
)
#: The records by kind: the built-in ones (:data:`KIND_CONTRACTS`), then any added by
#: :func:`register_kind`. A read-only live view, as are the tables derived from it below.
CONTRACTS: Mapping[str, KindContract] = _REGISTRY.entries
#: The protocol kinds a study folder may hold, in the contract's order.
KINDS: KeysView[str] = CONTRACTS.keys()


class _SealedKinds(AbstractSet[str]):
    """The kinds whose arm-revealing outputs are sealed (live)."""

    def __contains__(self, kind: object) -> bool:
        contract = CONTRACTS.get(kind) if isinstance(kind, str) else None
        return contract is not None and contract.sealed

    def __iter__(self) -> Iterator[str]:
        return (name for name, contract in CONTRACTS.items() if contract.sealed)

    def __len__(self) -> int:
        return sum(contract.sealed for contract in CONTRACTS.values())

    def __repr__(self) -> str:
        return f"SEALED_KINDS({sorted(self)})"


#: Kinds whose arm-revealing outputs are sealed.
SEALED_KINDS: AbstractSet[str] = _SealedKinds()


class _ByKind(Mapping[str, Any]):
    """One field of every kind's record, by kind (read-only, live)."""

    def __init__(self, field: str) -> None:
        self._field = field

    def __getitem__(self, kind: str) -> Any:
        return getattr(CONTRACTS[kind], self._field)

    def __iter__(self) -> Iterator[str]:
        return iter(CONTRACTS)

    def __len__(self) -> int:
        return len(CONTRACTS)

    def __repr__(self) -> str:
        return f"{self._field} by kind: {dict(self)!r}"


#: The ``sessions.csv`` column that names the condition compared, by kind.
CONDITION_COLUMNS: Mapping[str, str] = _ByKind("condition")
#: The condition columns that identify a session in the per-stride and per-iteration tables.
IDENTIFYING_COLUMNS: Mapping[str, tuple[str, ...]] = _ByKind("identifying")
#: The columns ``sessions.csv`` adds for each kind, in file order.
SESSION_CONDITIONS: Mapping[str, tuple[Column, ...]] = _ByKind("session_columns")
#: The per-stride condition columns a kind adds after its identifying ones (``strides.parquet``
#: only, typed where present).
STRIDE_CONDITIONS: Mapping[str, tuple[Column, ...]] = _ByKind("stride_columns")


def register_kind(contract: KindContract) -> None:
    """Add a protocol kind's record to the contract (after the built-in ones).

    A new kind registers here, in :func:`protocols.kinds.register` and in
    :func:`reports.kinds.register`; every table above and every reader of them sees it at once.

    Raises:
        ValueError: a kind of that name is already in the contract, or the record is not a
            :class:`KindContract`.
    """
    if not isinstance(contract, KindContract):
        raise ValueError(f"must be a KindContract, got {type(contract).__name__}")
    _REGISTRY.add(contract.kind, contract)


def require_kind(kind: str) -> None:
    """Check that ``kind`` has a record in the contract (before its job or report registers).

    Raises:
        ValueError: it has none (the message says to register its :class:`KindContract` first).
    """
    if kind not in CONTRACTS:
        raise ValueError(
            f"protocol kind {kind!r} has no record in the study-folder contract; "
            "register its KindContract first (infra.study_folder.register_kind)"
        )


def unregister_kind(kind: str) -> None:
    """Remove a kind added by :func:`register_kind` (the built-in ones stay).

    Raises:
        ValueError: ``kind`` is built in or was not registered.
    """
    _REGISTRY.remove(kind)


# ------------------------------------------------------------------------------ the document
_INTRO = """\
# The study folder: the contract between running and reporting

`kneestudy run PROTOCOL --out DIR` writes these files; `kneestudy report DIR` reads only them
(`reports/` never imports `protocols/`, `learning/` or `gait/`). Generated from
`infra/study_folder.py` (`python -m kneestudy.protocols.docs`), which the writer
(`protocols/storage.py`, `protocols/tables.py`) and the reader (`reports/study.py`) both use.
Every table is plain CSV/Parquet with the columns below, in that order; extra columns are
allowed and ignored by readers that do not know them.
Angles are degrees, times seconds, speeds m/s. Types: `str` (text, empty allowed), `int`,
`float` (empty = NaN), `bool` (`true`/`false` in CSV).

A `blinded_crossover` keeps everything that could tell its arms apart in the sealed folder
[`sealed/`](#sealed-blinded-crossovers-only): the key, the learning curves, the per-stride
detail (every per-stride measurement), the per-session knee curves, the discontinuation
reasons and the job files. Its open files hold only what the blinded primary analysis needs:
each session's outcomes (`sessions.csv`), with the same columns, the same kinds of rows and as
many of them for both arm codes, and each subject's mean knee curve pooled over both codes
(`knee_curves.csv` (blinded crossovers)). `manifest.json` records the SHA-256
of every sealed file and, once the run ends, of every open table (`open_sha256`). Every report
checks each open table `open_sha256` lists before it reads any and refuses one that differs or
is missing, unless `kneestudy report --accept-modified` (the report's first line then names
them); a manifest without `open_sha256` has nothing to check. A blinded report reads the open
files only; `--unblind` checks each sealed file and each open table against the manifest before
it reads any, and refuses a modified one even with `--accept-modified`. `sealed/` is readable
by its owner only (mode 0700), and the run pads the sealed job files to one size (an agent's
record is larger). The console shows no discontinuation reason of a blinded study. The other
kinds are open-label by design and seal nothing.

What an informed analyst can still infer from the open files is the outcomes themselves: a
learning arm's session outcomes may trend across days and differ from the other arm's, which is
the effect the study measures. The stride-to-stride SD of the per-stride knee RMSE, speed and
knee curves would name the RL code (it did in 8 of 8 studies while they were open), so they are
sealed; so is a session's mean knee curve, since with its RMSE it gives the stride spread back
(a session's mean squared error is the squared error of its mean curve plus the spread).
The key is not drawn from the study seed, which the open manifest holds (one call to
`protocols.expand` on the manifest's protocol text would then name the agent's code), but from
an allocation secret sealed beside it (the nonce of `sealed/allocation_key.json`), so whoever
runs a study must keep `sealed/` (or the secret) from the analyst, as a trial's unblinded
statistician keeps the randomisation list. The hashes detect a table altered after the
run, not a forger who rewrites the manifest too (no secret signs it). The console reports only
how many jobs are done, and the jobs run in an order drawn from the secret, so a live watcher of
a run sees how long the jobs take but not whose they are; the operator who passes
`--allocation-secret` knows the key.

| file | `blinded_crossover` | other kinds |
|---|---|---|
| `manifest.json`, `subjects.csv`, `target_knee.csv` | open | open |
| `knee_curves.csv` | per subject, both codes pooled (per session in `sealed/`) | per session |
| `sessions.csv` | open, reasons sealed | open |
| `strides.parquet` | the keys only | every column |
| `learning_curves.csv` | `sealed/learning_curves.csv` | open |
| per-stride detail | `sealed/strides_detail.parquet` | in `strides.parquet` |
| discontinuation reasons | `sealed/discontinuations.csv` | in `sessions.csv` |
| key | `sealed/allocation_key.json` | none |
| job files | `sealed/jobs/` | `jobs/` |

## `manifest.json`
```json
{
  "kneestudy_version": "0.1.0",
  "study": {"name": "blinded-crossover-demo", "seed": 20261213},
  "protocol": {
    "kind": "blinded_crossover | pretrained_vs_scratch | step_budget | representation_comparison",
    "path": "protocols/library/quickstart.yaml",
    "text": "<the protocol file, verbatim>",
    "sha256": "<hex of the protocol text>",
    "settings": {"<the validated protocol as plain data, every default filled in>": "..."}
  },
  "outcome": {"primary": "knee_rmse_deg", "window_strides": 50, "target": "normative"},
  "inputs": {"subjects_sha256": "<hex of subjects.csv as the design writes it>",
             "tuner_modules_sha256": {"<entry point of a user tuner>": "<hex of its module>"},
             "kneestudy_version": "0.1.0"},
  "allocation_key_sha256": "<hex of sealed/allocation_key.json, blinded_crossover only, else null>",
  "sealed": {"sealed/allocation_key.json": "<hex>", "sealed/discontinuations.csv": "<hex>",
             "sealed/learning_curves.csv": "<hex>", "sealed/strides_detail.parquet": "<hex>"},
  "seeds": {"study": 20261213, "cohort": 20261213, "subjects": {"S001": {"walker": 1, "...": 2}},
            "jobs": {"S001-A": 3, "...": 4}},
  "versions": {"python": "...", "numpy": "...", "mujoco": "...", "...": "..."},
  "git_commit": "<hex or null>",
  "executor": "serial | process | dask", "workers": 2,
  "started_at": "<ISO 8601 UTC>", "finished_at": "<ISO 8601 UTC or null while running>",
  "jobs": {"total": 48, "completed": 48, "discontinued": 1},
  "stopping": {"rule": "stop_fall_rate_ratio", "stop_fall_rate_ratio": 3.0, "stop_min_falls": 3,
               "days_checked": [1, 2], "fired": true, "stopped_after_day": 2},
  "open_sha256": {"sessions.csv": "<hex>", "strides.parquet": "<hex>", "...": "..."}
}
```

`seeds` (optional) is every seed of the design; reports restate it (`tables/seeds.csv`). A
blinded crossover's subject seeds (walker, target, evaluation) are drawn from its allocation
secret, so that no session can be re-simulated from open files; its `seeds.subjects` reads
`"sealed"` (the secret in `sealed/allocation_key.json` gives them back). Job ids
must not reveal the arm (`S001-A`, not `S001-rl`). `sealed` (blinded crossovers; `null`
otherwise) maps each sealed file, by its path relative to the study folder, to the SHA-256 of
its exact bytes; while the run is unfinished it lists the key only. The job files are not
listed (each carries its own result hash). The runner also writes `study.description`,
`protocol.cohort_spec` (the cohort spec with `cohort.overrides` applied, or null for a cohort CSV),
`git_dirty` (the checkout had uncommitted changes; null without git) and `resumed_at` (the start
time of every `--resume`; `started_at` stays the first start). `inputs` is what the jobs depend
on besides the protocol text (`protocols/inputs.py`): `--resume` refuses a folder whose cohort,
user tuner module or kneestudy version changed since, naming which. `stopping` (null without a rule)
is the study-level stopping rule for harm, `safety.stop_fall_rate_ratio` of a blinded crossover
(`infra/stopping.py`): the rule, the day ends checked, whether it fired and the day after
which the study stopped (`fired` null while running); it holds no arm's data. The sessions of
days after that are in `sessions.csv` as discontinued and not walked (no strides, falls or
outcome). A study stopped for harm is unblinded in effect: the code with the higher fall rate in
`sessions.csv` is the RL arm.
"""

_OUTRO = """\
## `sealed/` (blinded crossovers only)
Opened only to unblind, after each file's SHA-256 matches `manifest.json` (`sealed`; the key also
`allocation_key_sha256`). No open file names the arm of a code or differs between the codes in
anything but the values of the outcomes.
- `allocation_key.json`: `{"A": "rl" | "naive", "B": "naive" | "rl", "nonce": "<32 hex>"}` —
  the key. The nonce is the study's allocation secret: 128 bits from the operating system's
  entropy, from which the key was drawn (never from the study seed, which is open in the
  manifest: a key drawn from it could be recomputed by anyone who reads the folder). It also
  makes the key's SHA-256 in the open manifest impossible to match against the two possible
  keys. A resumed run draws the key from it again; `kneestudy run --allocation-secret NONCE`
  reproduces the study byte for byte.
- `learning_curves.csv`: as `learning_curves.csv` above.
- `strides_detail.parquet`: `subject_id, session, arm_code, stride` and every other
  `strides.parquet` column (`knee_rmse_deg`, `fell`, `cost`, speed, duration, the impedances,
  `exploring`, `state_*`).
- `knee_curves.csv`: as `knee_curves.csv` above (per session).
- `discontinuations.csv`: as above.
- `jobs/`: the runner's job files (each holds all of its arm's rows; compacted and padded to one
  size once the study finished); not read by reports.

What blinding cannot hide: the session outcomes (knee RMSE, falls, speed) are open, as in any
blinded trial, and differ between the arms as much as the arms differ. So does how many
strides a discontinued session walked: the naive controller is checked for safety after each
batch, while an agent that fails inside a batch (its weights diverge) stops at that
stride. The key is not in the open files: re-expanding the protocol in `manifest.json` with
the toolkit (`protocols.expand(...)`) draws a fresh allocation secret and so a key that tells
nothing of the study's. Only the secret (the nonce in `sealed/allocation_key.json`) gives the
study's key again (`protocols.expand(..., allocation_secret=NONCE).allocation_key`, or
`kneestudy run --allocation-secret NONCE`), as a trial's randomisation list does; a blinded
analyst must not hold it.

## `jobs/`
The runner's finished-job files (one per job, written atomically; `sealed/jobs/` in a blinded
crossover); not read by reports. Each names the protocol text's SHA-256 and the study seed; a
run uses a job file only when both are its own (a file of another study is rerun). Each is strict
JSON: a NaN or infinite number (an undefined or unbounded measure) is written as `null`, and its
place and kind (`nan`, `inf`, `-inf`) are listed under `nonfinite`, from which the runner restores
it; a file with a `NaN` or `Infinity` token, or of an older format, is rerun. While the study
runs each is `<job>.json`; once its tables are written, each is compacted to `<job>.json.gz`
(gzip, no name or time in its header; in `sealed/jobs/` padded with NUL bytes to one size), which
a `--resume` reads as well.

## `.kneestudy.lock`
Held (`flock`, exclusive) by the run writing the folder, for the life of the run; it holds that
run's process id. A second `kneestudy run` on the folder is refused while it is held; the
kernel frees it when the run ends or is killed.

## `report/`
Written by `kneestudy report DIR [--unblind]` (see `reports/`): `report.html` (self-contained),
`report.md` (its last line is its own SHA-256), `results.json`, `figures/*.png`, `tables/*.csv`,
and `unblinding_log.txt` (one timestamped line per unblinding).

## `power/`
Written by `kneestudy power DIR` (blinded crossovers; see `reports/power.py`): `power.json` (the
curve and how it was made: analysis, contrast, effect, injected or observed, pilot subjects, SD
of the per-subject differences, alpha, seed, and per number of subjects the replicates,
rejections, not-estimable replicates, power, its exact 95% Monte-Carlo CI and the analytic
paired t-test power), `power.csv` (the points) and `power_curve.png`.
"""


def _column_rows(columns: tuple[Column, ...]) -> list[str]:
    return [f"| `{c.name}` | {c.dtype} | {c.doc.replace('|', chr(92) + '|')} |" for c in columns]


def _paragraphs(text: str) -> list[str]:
    wrapped = [
        textwrap.fill(part, width=100, break_long_words=False, break_on_hyphens=False)
        for part in text.split("\n\n")
    ]
    return "\n\n".join(wrapped).split("\n")


def _section(table: Table) -> list[str]:
    lines = [f"## {table.title}", *_paragraphs(table.doc), ""]
    lines += ["| column | type | meaning |", "|---|---|---|"]
    lines += _column_rows(table.columns)
    if table.optional:
        lines += ["", "Typed where present:", "", "| column | type | meaning |", "|---|---|---|"]
        lines += _column_rows(table.optional)
    if table is SESSIONS:
        for kind, columns in SESSION_CONDITIONS.items():
            if not columns:
                continue
            lines += ["", f"Condition columns of `{kind}`:", ""]
            lines += ["| column | type | meaning |", "|---|---|---|", *_column_rows(columns)]
    return [*lines, ""]


def markdown() -> str:
    """The text of ``protocols/STUDY_FOLDER.md``."""
    lines = [_INTRO]
    for table in TABLES:
        lines += _section(table)
    return "\n".join(lines) + _OUTRO
