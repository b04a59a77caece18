"""The protocol file as frozen dataclasses: one per block; the ``protocol`` block is a kind's.

A protocol YAML has the blocks ``study``, ``cohort``, ``learning``, ``outcome``, ``safety`` and
``protocol``; ``protocol.kind`` picks the kind's dataclass, which lives in the kind's module of
:mod:`protocols.kinds` and uses the field helpers of this module (:func:`doc`,
:func:`require_int`). Every field carries its meaning in ``metadata["doc"]`` (and, where the
type does not say it, ``metadata["allowed"]``), from which
``protocols/README.md`` is generated (:mod:`protocols.docs`), so the reference cannot drift from
the code. The defaults of ``learning`` are the paper's Table I (harmonic-rl, Section IV-B).

Each dataclass checks its own values in ``__post_init__`` and raises
:class:`~infra.errors.InputError` naming the field; :mod:`protocols.validation` completes the
message with the file, the line and the dotted field path. Checks that span blocks (a session
must be a whole number of learning batches, ...) are each kind's (``ProtocolKind.check``), run
by :mod:`protocols.validation`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

from kneestudy.gait.prosthesis import PHASES
from kneestudy.infra.errors import InputError
from kneestudy.infra.validators import require_between, require_non_negative, require_positive

Representation = Literal["fourier", "time"]
REPRESENTATIONS: tuple[str, ...] = ("fourier", "time")

#: Default minimal clinically important difference of knee RMSE, deg (``outcome.mcid_deg``).
DEFAULT_MCID_DEG = 2.0

#: Upper limits that keep a typo from starting a study of a billion strides.
MAX_SUBJECTS = 1000
MAX_STRIDES = 100_000
MAX_DAYS = 366


def doc(meaning: str, *, allowed: str = "") -> dict[str, str]:
    """Field metadata for the generated reference: what the field means and what it allows.

    Args:
        meaning: what the field means, with its unit.
        allowed: the values allowed, where the type alone does not say it.
    """
    return {"doc": meaning, "allowed": allowed}


def require_int(obj: Any, name: str, low: int, high: int | None = None, what: str = "") -> int:
    """Return field ``name`` if it is an integer in ``[low, high]`` (``high=None``: no limit).

    Raises:
        InputError: not an integer, or out of range; the message names the range.
    """
    value = getattr(obj, name)
    aside = f" ({what})" if what else ""
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(f"must be an integer, got {value!r}", field=name)
    if value < low or (high is not None and value > high):
        bound = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise InputError(f"must be an integer {bound}{aside}, got {value!r}", field=name)
    return value


def require_items(obj: Any, name: str, allowed: tuple[str, ...]) -> tuple[str, ...]:
    """Return list field ``name`` if it holds distinct items of ``allowed``, at least one.

    Raises:
        InputError: an empty list, an item not allowed, or a repeat; the message names the item.
    """
    values = getattr(obj, name)
    if not values:
        raise InputError(f"must list at least one of {', '.join(allowed)}, got []", field=name)
    for index, value in enumerate(values):
        if value not in allowed:
            raise InputError(
                f"must be one of {', '.join(allowed)}, got {value!r}", field=f"{name}[{index}]"
            )
        if value in values[:index]:
            raise InputError(f"repeats {value!r}; list each once", field=f"{name}[{index}]")
    return values


# ------------------------------------------------------------------------------------- blocks
@dataclass(frozen=True, slots=True, kw_only=True)
class StudyBlock:
    """Who the study is and where its randomness comes from."""

    name: str = field(
        metadata=doc("name of the study, recorded in the manifest", allowed="non-empty")
    )
    seed: int = field(
        metadata=doc(
            "seed of the whole study: the cohort is drawn with it (the same as `kneestudy cohort "
            "--seed`), and every other seed (randomisation, gait noise, agents) is a child of "
            "`numpy.random.SeedSequence(seed)` keyed by its position in the design",
            allowed=">= 0",
        )
    )
    description: str = field(default="", metadata=doc("free text, recorded in the manifest"))

    def __post_init__(self) -> None:
        if not self.name.strip():
            raise InputError("must be a non-empty name, got ''", field="name")
        require_int(self, "seed", 0)


@dataclass(frozen=True, slots=True, kw_only=True)
class CohortBlock:
    """The subjects: drawn from a cohort spec, or read from a cohort CSV."""

    n: int | None = field(
        default=None,
        metadata=doc(
            "number of subjects to enrol; `pretrained_vs_scratch` may omit it (then "
            "`test_subjects + pretrain.pool_size`); with `csv`, the first `n` subjects of the file "
            "(default: all)",
            allowed=f"1 to {MAX_SUBJECTS}",
        ),
    )
    spec: str = field(
        default="default",
        metadata=doc(
            "`default` (the built-in population of `cohort.CohortSpec`) or the path of a cohort "
            "spec YAML, relative to the protocol file"
        ),
    )
    overrides: Mapping[str, Any] | None = field(
        default=None,
        metadata=doc(
            "cohort-spec fields merged into `spec` (nested mappings change only what they name, "
            "e.g. `{inclusion: {bmi: {max: 35}}}`); `population: {...}` groups the spec's "
            "top-level fields (`male_fraction`, `right_side_fraction`)",
            allowed="a mapping of cohort-spec fields",
        ),
    )
    csv: str | None = field(
        default=None,
        metadata=doc(
            "a cohort CSV written by `kneestudy cohort`, relative to the protocol file; "
            "excludes `spec` and `overrides`"
        ),
    )

    def __post_init__(self) -> None:
        if self.n is not None:
            require_int(self, "n", 1, MAX_SUBJECTS)
        if not self.spec.strip():
            raise InputError("must be 'default' or a file path, got ''", field="spec")


@dataclass(frozen=True, slots=True, kw_only=True)
class ExplorationSafetyBlock:
    """Safe exploration of the agent (``learning.safety.SafetyRule``): where it may act."""

    enabled: bool = field(
        default=True,
        metadata=doc(
            "keep every walked action in a trust box around the naive setting and limit how far "
            "the greedy action moves per batch; `false`: the whole box, as in the paper"
        ),
    )
    trust_radius: float = field(
        default=0.25,
        metadata=doc(
            "half-width of the trust box with no evidence, scaled action units (1 = a doubling "
            "of K or C, or 10° of set-point)",
            allowed="> 0",
        ),
    )
    growth_per_100_strides: float = field(
        default=0.05,
        metadata=doc(
            "growth of the half-width per 100 fall-free strides of evidence, scaled units",
            allowed=">= 0",
        ),
    )
    max_radius: float | None = field(
        default=None,
        metadata=doc(
            "largest half-width, scaled units (null: up to the physical box)",
            allowed=">= trust_radius",
        ),
    )
    fall_setback_strides: float = field(
        default=500.0,
        metadata=doc("strides of evidence that one fall takes away", allowed=">= 0"),
    )
    max_step: float = field(
        default=0.1,
        metadata=doc(
            "largest move of the greedy action per batch and component, scaled units",
            allowed="> 0",
        ),
    )

    def __post_init__(self) -> None:
        require_positive(self, "trust_radius")
        require_non_negative(self, "growth_per_100_strides")
        require_non_negative(self, "fall_setback_strides")
        require_positive(self, "max_step")
        if self.max_radius is not None:
            require_positive(self, "max_radius")
            if self.max_radius < self.trust_radius:
                raise InputError(
                    f"must be >= trust_radius = {self.trust_radius}, got {self.max_radius!r}",
                    field="max_radius",
                )


@dataclass(frozen=True, slots=True, kw_only=True)
class LearningBlock:
    """The Harmonic-RL agent's hyper-parameters; defaults are the paper's Table I."""

    representation: Representation = field(
        default="fourier",
        metadata=doc(
            "state representation: `fourier` (harmonic coefficients of the knee curve, "
            "Section II-B) or `time` (knee extrema, Section II-A)"
        ),
    )
    n_harmonics: int = field(
        default=6, metadata=doc("harmonics N of the Fourier state (Table I)", allowed="1 to 49")
    )
    gamma: float = field(default=0.7, metadata=doc("discount factor γ (Table I)", allowed="[0, 1)"))
    learning_rate: float = field(
        default=0.7, metadata=doc("learning rate η (Table I)", allowed="> 0")
    )
    momentum: float = field(
        default=0.9, metadata=doc("momentum rate μ (Table I)", allowed="[0, 1)")
    )
    batch_size: int = field(
        default=100,
        metadata=doc("strides per learning iteration K_b (Table I)", allowed=f"1 to {MAX_STRIDES}"),
    )
    target_samples: int = field(
        default=8000,
        metadata=doc(
            "transitions kept for the Bellman targets N_s (Table I)",
            allowed=f">= batch_size, <= {10 * MAX_STRIDES}",
        ),
    )
    exploration_sd: float = field(
        default=0.2,
        metadata=doc("SD of the exploration noise on the agent's (scaled) actions", allowed=">= 0"),
    )
    phases: tuple[str, ...] = field(
        default=("swe",),
        metadata=doc(
            "knee phases whose impedance the agent tunes (the paper tunes swing extension)",
            allowed=f"a list of distinct {', '.join(PHASES)}",
        ),
    )
    safety: ExplorationSafetyBlock = field(
        default_factory=ExplorationSafetyBlock,
        metadata=doc("safe exploration: the trust box and the step limit (`learning/safety.py`)"),
    )

    def __post_init__(self) -> None:
        require_int(self, "n_harmonics", 1, 49, "below the Nyquist limit of 100 samples")
        require_between(self, "gamma", 0.0, 1.0, "a discount factor")
        if self.gamma >= 1.0:
            raise InputError(f"must be < 1 (a discount factor), got {self.gamma!r}", field="gamma")
        require_positive(self, "learning_rate")
        require_between(self, "momentum", 0.0, 1.0, "a momentum rate")
        if self.momentum >= 1.0:
            raise InputError(f"must be < 1, got {self.momentum!r}", field="momentum")
        require_int(self, "batch_size", 1, MAX_STRIDES)
        require_int(self, "target_samples", self.batch_size, 10 * MAX_STRIDES, ">= batch_size")
        require_non_negative(self, "exploration_sd", "a standard deviation")
        require_items(self, "phases", PHASES)


@dataclass(frozen=True, slots=True, kw_only=True)
class TunerBlock:
    """The knee-tuning algorithm: a registered tuner or a user's class (``learning/tuners/``)."""

    name: str | None = field(
        default=None,
        metadata=doc(
            "a registered tuner: `harmonic_q` (the paper's Harmonic RL, configured by `learning`), "
            "`naive`, `fixed`, `best_fixed` (the offline ceiling), `cmaes`, `bayesopt`, "
            "`expert_rules`, `sb3`; default `harmonic_q` unless `entry_point` is given",
        ),
    )
    entry_point: str | None = field(
        default=None,
        metadata=doc(
            "a user's tuner class `package.module:ClassName` (a module beside the protocol file "
            "or any importable one), usually a subclass of `learning.tuners.AskTellTuner`; "
            "excludes `name`",
        ),
    )
    params: Mapping[str, Any] | None = field(
        default=None,
        metadata=doc(
            "the tuner's own keyword parameters (e.g. `{sigma0: 0.3}` for `cmaes`, "
            "`{representation: time}` for `harmonic_q`); `learning.phases`, `batch_size`, "
            "`n_harmonics`, the target and the seed come from the protocol",
            allowed="a mapping of the tuner's parameter names",
        ),
    )
    label: str = field(
        default="",
        metadata=doc(
            "the tuner's name in tables and reports (default: `name`, or the class name)",
        ),
    )

    def __post_init__(self) -> None:
        if self.name is not None and self.entry_point is not None:
            raise InputError(
                "give a tuner 'name' or an 'entry_point', not both", field="entry_point"
            )
        for name in ("name", "entry_point"):
            value = getattr(self, name)
            if value is not None and not value.strip():
                raise InputError("must be non-empty text (or left out)", field=name)

    @property
    def display(self) -> str:
        """The label, or the tuner's name, or the class name of the entry point."""
        if self.label:
            return self.label
        if self.entry_point is not None:
            return self.entry_point.rpartition(":")[2].rpartition(".")[2]
        return self.name or "harmonic_q"

    @property
    def is_harmonic_q(self) -> bool:
        """Whether it is the paper's agent (``name: harmonic_q`` or nothing given)."""
        return self.entry_point is None and self.name in (None, "harmonic_q")


@dataclass(frozen=True, slots=True, kw_only=True)
class OutcomeBlock:
    """The primary outcome and how a session's value is computed."""

    primary: Literal["knee_rmse_deg"] = field(
        default="knee_rmse_deg",
        metadata=doc(
            "per-stride RMSE of the prosthetic knee curve vs the target over the gait cycle, deg"
        ),
    )
    window_strides: int = field(
        default=50,
        metadata=doc(
            "a session's outcome is the mean over its last `window_strides` strides that neither "
            "fell nor stalled (`step_budget`: over its evaluation strides)",
            allowed=f"1 to {MAX_STRIDES}",
        ),
    )
    target: Literal["normative", "contralateral"] = field(
        default="normative",
        metadata=doc(
            "target knee curve: `normative` (Winter's healthy knee, the same for everyone) or "
            "`contralateral` (the subject's own healthy knee under the naive controller)"
        ),
    )

    mcid_deg: float = field(
        default=DEFAULT_MCID_DEG,
        metadata=doc(
            "the minimal clinically important difference in knee RMSE the study is sized for, "
            "deg: the report gives the power at this difference for the study's subjects and "
            "the subjects needed for 80% power, from the observed SD of the within-subject "
            "differences. Default 2°: marker-based gait analysis measures sagittal knee angles "
            "to about 2° between sessions (McGinley et al. 2009, Gait Posture 29:360, where "
            "errors of 2° or less are 'widely considered acceptable'), so a smaller change in "
            "tracking error could not be told from measurement error in a gait lab",
            allowed="> 0",
        ),
    )

    def __post_init__(self) -> None:
        require_int(self, "window_strides", 1, MAX_STRIDES)
        require_positive(self, "mcid_deg")


@dataclass(frozen=True, slots=True, kw_only=True)
class SafetyBlock:
    """When a job stops early and is recorded as a discontinuation, and when a study stops."""

    max_consecutive_falls: int = field(
        default=10,
        metadata=doc(
            "discontinue a job once this many strides in a row end in a fall (checked after "
            "every `learning.batch_size` strides, in every arm alike)",
            allowed=f"1 to {MAX_STRIDES}",
        ),
    )
    max_divergences: int = field(
        default=1,
        metadata=doc(
            "discontinue a job once the simulation has diverged this many times",
            allowed=f"1 to {MAX_STRIDES}",
        ),
    )

    stop_fall_rate_ratio: float | None = field(
        default=None,
        metadata=doc(
            "blinded crossovers: a pre-specified stopping rule for harm. At the end of every day "
            "the falls per stride of each arm are pooled over the subjects' sessions so far; "
            "the study stops after the first day whose ratio RL / naive is at least this value "
            "(with at least `stop_min_falls` RL falls), and the sessions of later days are not "
            "walked (`infra/stopping.py`). The manifest and the report record whether and "
            "when it fired (null: no stopping rule)",
            allowed=">= 1, or null",
        ),
    )
    stop_min_falls: int = field(
        default=3,
        metadata=doc(
            "RL falls needed by a day's end before `stop_fall_rate_ratio` may fire (one or two "
            "falls against none would otherwise stop a study)",
            allowed=f"1 to {MAX_STRIDES}",
        ),
    )

    def __post_init__(self) -> None:
        require_int(self, "max_consecutive_falls", 1, MAX_STRIDES)
        require_int(self, "max_divergences", 1, MAX_STRIDES)
        require_int(self, "stop_min_falls", 1, MAX_STRIDES)
        if self.stop_fall_rate_ratio is not None:
            require_positive(self, "stop_fall_rate_ratio")
            if self.stop_fall_rate_ratio < 1.0:
                raise InputError(
                    "must be >= 1 (a ratio of RL to naive fall rates that counts as harm), got "
                    f"{self.stop_fall_rate_ratio!r}",
                    field="stop_fall_rate_ratio",
                )


# ------------------------------------------------------------------------ the protocol block
class KindBlock(Protocol):
    """The ``protocol:`` block: the frozen dataclass of one kind's module in
    :mod:`protocols.kinds` (``ProtocolKind.schema``), selected by its ``kind`` field."""

    @property
    def kind(self) -> str:
        """The protocol kind, e.g. ``"blinded_crossover"``."""
        ...


@dataclass(frozen=True, slots=True, kw_only=True)
class StudyProtocol:
    """A whole validated protocol file, every default filled in."""

    study: StudyBlock = field(metadata=doc("the study's name and seed"))
    cohort: CohortBlock = field(metadata=doc("the subjects"))
    learning: LearningBlock = field(
        default_factory=LearningBlock, metadata=doc("the agent's hyper-parameters")
    )
    tuner: TunerBlock = field(
        default_factory=TunerBlock,
        metadata=doc("the tuning algorithm (default: the paper's Harmonic RL, `harmonic_q`)"),
    )
    outcome: OutcomeBlock = field(default_factory=OutcomeBlock, metadata=doc("the primary outcome"))
    safety: SafetyBlock = field(default_factory=SafetyBlock, metadata=doc("discontinuation rules"))
    protocol: KindBlock = field(metadata=doc("the design; `kind` selects the fields it takes"))

    @property
    def kind(self) -> str:
        """The protocol kind, e.g. ``"blinded_crossover"``."""
        return self.protocol.kind


#: The blocks of a protocol file, in file order.
BLOCKS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(StudyProtocol))
