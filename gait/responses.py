"""Expected directions of the knee's response to its impedance, phase by phase.

The table is ``gait/data/knee_response_directions.csv``.

Each row says which way one per-stride feature (``gait.stride_features.FEATURE_NAMES``) should
move when one phase's stiffness, equilibrium or damping increases, and on what ``basis``:
``published`` (the direction, and where given its size, was read in a retrieved text that the
``source`` cites) or ``mechanics`` (physical reasoning about the impedance
``tau = -K (theta - theta_e) - B theta_dot``; the ``source`` starts ``mechanics:`` and gives the
reasoning, never a citation presented as a finding). The ``walker_validation`` report compares
each row with the change the walker shows between a phase's soft and stiff knee corner
(``reports.kinds.walker_validation``); ``gait/data/README.md`` says how the table was set.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from importlib import resources

from kneestudy.gait.prosthesis import PHASES
from kneestudy.gait.stride_features import FEATURE_NAMES
from kneestudy.infra.knee_responses import RESPONSE_COLUMNS, RESPONSE_DIRECTIONS_FILE

#: The impedance components a row may name.
PARAMETERS: tuple[str, ...] = ("stiffness", "equilibrium", "damping")
#: The changes a row may name (a decrease is the increase's opposite sign).
CHANGES: tuple[str, ...] = ("increase",)
#: What a direction rests on.
BASES: tuple[str, ...] = ("published", "mechanics")
#: How a ``mechanics`` row's source begins.
MECHANICS_PREFIX = "mechanics"


@dataclass(frozen=True, slots=True)
class ResponseDirection:
    """One row of ``knee_response_directions.csv``.

    Attributes:
        phase: the knee phase (``stf``, ``ste``, ``swf``, ``swe``).
        parameter: ``stiffness``, ``equilibrium`` or ``damping`` of that phase.
        change: ``increase``.
        feature: the per-stride feature that responds.
        expected_direction: +1 (the feature rises) or -1 (it falls) as the parameter increases.
        size_note: the published size of the response, empty where none was read.
        basis: ``published`` or ``mechanics``.
        source: the citation (published) or the reasoning, starting ``mechanics`` (mechanics).
    """

    phase: str
    parameter: str
    change: str
    feature: str
    expected_direction: int
    size_note: str
    basis: str
    source: str

    def __post_init__(self) -> None:
        where = f"knee response {self.phase} {self.parameter} -> {self.feature!r}"
        if self.phase not in PHASES:
            raise ValueError(f"{where}: phase must be one of {', '.join(PHASES)}")
        if self.parameter not in PARAMETERS:
            raise ValueError(f"{where}: parameter must be one of {', '.join(PARAMETERS)}")
        if self.change not in CHANGES:
            raise ValueError(f"{where}: change must be one of {', '.join(CHANGES)}")
        if self.feature not in FEATURE_NAMES:
            raise ValueError(f"{where}: not a per-stride feature")
        if self.expected_direction not in (-1, 1):
            raise ValueError(f"{where}: expected_direction must be +1 or -1")
        if self.basis not in BASES:
            raise ValueError(f"{where}: basis must be one of {', '.join(BASES)}")
        source = self.source.strip()
        if not source:
            raise ValueError(f"{where}: names no source")
        is_reasoning = source.lower().startswith(MECHANICS_PREFIX)
        if self.basis == "mechanics" and not is_reasoning:
            raise ValueError(
                f"{where}: a mechanics row's source gives its reasoning (mechanics: ...)"
            )
        if self.basis == "mechanics" and self.size_note.strip():
            raise ValueError(f"{where}: a mechanics row states no published size")
        if self.basis == "published" and is_reasoning:
            raise ValueError(f"{where}: a published row cites the text its direction was read in")


def knee_response_directions() -> tuple[ResponseDirection, ...]:
    """Every row of ``gait/data/knee_response_directions.csv``, in file order.

    Raises:
        ValueError: other columns, a malformed row, or a (phase, parameter, feature) twice.
    """
    text = (
        resources.files("kneestudy.gait")
        .joinpath(f"data/{RESPONSE_DIRECTIONS_FILE}")
        .read_text("utf-8")
    )
    reader = csv.DictReader(io.StringIO(text))
    if tuple(reader.fieldnames or ()) != RESPONSE_COLUMNS:
        raise ValueError(
            f"{RESPONSE_DIRECTIONS_FILE} has the columns {reader.fieldnames}; expected "
            f"{list(RESPONSE_COLUMNS)}"
        )
    rows = []
    for row in reader:
        values = dict(row)
        values["expected_direction"] = int(row["expected_direction"])
        rows.append(ResponseDirection(**values))
    keys = [(r.phase, r.parameter, r.feature) for r in rows]
    if len(set(keys)) != len(keys):
        raise ValueError(f"{RESPONSE_DIRECTIONS_FILE} lists a phase, parameter and feature twice")
    return tuple(rows)
