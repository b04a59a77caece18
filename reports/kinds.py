"""The report of each protocol kind, registered by name: one analysis module per kind.

Each analysis module (:mod:`reports.crossover`, :mod:`reports.survival`, :mod:`reports.budget`,
:mod:`reports.representation`) holds its statistics and a :class:`~reports.writer.ReportKind`
(``REPORT``: its title, its pre-specified plan and its results section); :mod:`reports.report`
finds them here. A new protocol kind's report is its analysis module plus one line below.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from kneestudy.infra import study_folder as contract
from kneestudy.reports import budget, crossover, representation, survival, tuners, validation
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
    crossover.REPORT,
    survival.REPORT,
    budget.REPORT,
    representation.REPORT,
    tuners.REPORT,
    validation.REPORT,
)
