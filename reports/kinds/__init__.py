"""The report of each protocol kind, registered by name: one analysis module per kind, named
after it (``reports/kinds/blinded_crossover.py`` is the report of a ``blinded_crossover``).

Each analysis module holds its statistics and a :class:`~reports.writer.ReportKind` (``REPORT``:
its title, its pre-specified plan and its results section); :mod:`reports.report` finds them
here. A new protocol kind's report is its analysis module plus one line below.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from kneestudy.infra import study_folder as contract
from kneestudy.reports.kinds import (
    blinded_crossover,
    pretrained_vs_scratch,
    representation_comparison,
    step_budget,
    tuner_comparison,
    walker_validation,
)
from kneestudy.reports.writer import ReportKind

__all__ = ["REPORT_KINDS", "ReportKind"]


def _register(*kinds: ReportKind) -> Mapping[str, ReportKind]:
    """The reports by kind name, one for every kind of the contract, in its order."""
    names = tuple(kind.name for kind in kinds)
    if names != contract.KINDS:
        raise RuntimeError(f"report kinds {names} differ from the contract's {contract.KINDS}")
    return MappingProxyType({kind.name: kind for kind in kinds})


#: The report of every protocol kind, by its name.
REPORT_KINDS: Mapping[str, ReportKind] = _register(
    blinded_crossover.REPORT,
    pretrained_vs_scratch.REPORT,
    step_budget.REPORT,
    representation_comparison.REPORT,
    tuner_comparison.REPORT,
    walker_validation.REPORT,
)
