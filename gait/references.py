"""Reference ranges of human gait with their provenance (``gait/data/reference_ranges.csv``).

The ``walker_validation`` study judges a virtual cohort by them; ``gait/data/README.md`` says
what each column means and how the ranges were set. A row is ``published`` (its range is read
from a cited sample: the source names its size ``n`` and population) or an ``assumption`` (its
``basis`` starts with ``assumption:``: a band the project set around a textbook or single-trial
value, or a target with no publication behind it), and is reported as such. How a study judges
each row (its acceptance rule, one of :data:`ACCEPTANCE_RULES`) is set in advance in its
protocol's credibility plan (``protocols/kinds/walker_validation_plan.py``).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import asdict, dataclass
from importlib import resources
from typing import Any

from kneestudy.gait.stride_features import FEATURE_NAMES
from kneestudy.infra.study_folder import REFERENCE_RANGES, names

#: The populations a reference describes.
POPULATIONS: tuple[str, ...] = ("healthy", "prosthetic")
#: The statistic taken over a subject's strides.
PER_SUBJECT: tuple[str, ...] = ("median", "mean")
#: How a row's ``basis`` marks it as the project's assumption rather than a published range.
ASSUMPTION_PREFIX = "assumption:"
#: The kinds of reference row (:attr:`ReferenceRange.kind`).
REFERENCE_KINDS: tuple[str, ...] = ("published", "assumption")
#: The acceptance rules a credibility plan may set for a row, each over the subjects' values
#: of the nominal walk: ``median_inside`` (the cohort median of the per-subject statistics lies
#: in the range), ``fraction_inside`` (at least a threshold fraction of the subjects lie in it)
#: and ``p5_p95_inside`` (the cohort's 5th and 95th percentiles both lie in it).
ACCEPTANCE_RULES: tuple[str, ...] = ("median_inside", "fraction_inside", "p5_p95_inside")


def reference_kind(basis: str) -> str:
    """``assumption`` where ``basis`` starts with ``assumption:``, else ``published``."""
    return "assumption" if basis.strip().lower().startswith(ASSUMPTION_PREFIX) else "published"


@dataclass(frozen=True, slots=True)
class ReferenceRange:
    """One row of ``reference_ranges.csv`` (see ``gait/data/README.md``).

    Attributes:
        feature: a per-stride feature (``gait.stride_features.FEATURE_NAMES``).
        population: ``healthy`` or ``prosthetic``.
        low, high: the criterion range, in the feature's unit (``±inf``: open).
        per_subject: ``median`` or ``mean`` over the subject's strides.
        source_value: what the source reports.
        n: its sample size as text (empty: unknown or not a sample).
        source: the citation, with the sample's population (and device, for prosthesis users).
        basis: how the range was set from the source (``assumption: ...`` for the project's).
    """

    feature: str
    population: str
    low: float
    high: float
    per_subject: str
    source_value: str
    n: str
    source: str
    basis: str

    def __post_init__(self) -> None:
        where = f"reference range {self.feature!r} ({self.population})"
        if self.feature not in FEATURE_NAMES:
            raise ValueError(f"{where}: not a per-stride feature")
        if self.population not in POPULATIONS:
            raise ValueError(f"{where}: population must be one of {', '.join(POPULATIONS)}")
        if self.per_subject not in PER_SUBJECT:
            raise ValueError(f"{where}: per_subject must be one of {', '.join(PER_SUBJECT)}")
        if math.isnan(self.low) or math.isnan(self.high) or not self.low <= self.high:
            raise ValueError(f"{where}: needs low <= high, got [{self.low}, {self.high}]")
        if not self.source.strip():
            raise ValueError(f"{where}: names no source")
        if self.kind == "published" and not self.n.strip():
            raise ValueError(
                f"{where}: a published range gives its sample size n; without one, label the "
                f"basis '{ASSUMPTION_PREFIX} ...'"
            )

    @property
    def kind(self) -> str:
        """``published`` or ``assumption`` (:func:`reference_kind` of the basis)."""
        return reference_kind(self.basis)


def reference_ranges() -> tuple[ReferenceRange, ...]:
    """Every reference range shipped in ``gait/data/reference_ranges.csv``, in file order.

    Raises:
        ValueError: a malformed row (a feature that is not measured, no source, low > high).
    """
    text = (
        resources.files("kneestudy.gait").joinpath("data/reference_ranges.csv").read_text("utf-8")
    )
    reader = csv.DictReader(io.StringIO(text))
    if tuple(reader.fieldnames or ()) != names(REFERENCE_RANGES.columns):
        raise ValueError(
            f"reference_ranges.csv has the columns {reader.fieldnames}; expected "
            f"{list(names(REFERENCE_RANGES.columns))}"
        )
    rows = []
    for row in reader:
        values: dict[str, Any] = dict(row)
        values["low"], values["high"] = float(row["low"]), float(row["high"])
        rows.append(ReferenceRange(**values))
    keys = [(r.feature, r.population) for r in rows]
    if len(set(keys)) != len(keys):
        raise ValueError("reference_ranges.csv lists a feature twice for one population")
    return tuple(rows)


def reference_rows() -> list[dict[str, Any]]:
    """The reference ranges as rows of the study folder's ``reference_ranges.csv``."""
    return [asdict(reference) for reference in reference_ranges()]
