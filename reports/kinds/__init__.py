"""The report of each protocol kind, registered by name: one analysis module per kind, named
after it (``reports/kinds/blinded_crossover.py`` is the report of a ``blinded_crossover``).

Each analysis module holds its statistics and a :class:`~reports.writer.ReportKind` (``REPORT``:
its title, its pre-specified plan and its results section); :mod:`reports.report` finds them
here. A built-in kind's report is its analysis module plus one line below; a kind from
elsewhere registers its ``ReportKind`` at run time (:func:`register`), after its record in the
contract (:func:`infra.study_folder.register_kind`).
"""

from __future__ import annotations

from collections.abc import Mapping

from kneestudy.infra import study_folder as contract
from kneestudy.infra.registry import Registry
from kneestudy.reports.kinds import (
    blinded_crossover,
    pretrained_vs_scratch,
    representation_comparison,
    step_budget,
    tuner_comparison,
    walker_validation,
)
from kneestudy.reports.writer import ReportKind

__all__ = ["REPORT_KINDS", "ReportKind", "register", "unregister"]


_BUILT_IN = (
    blinded_crossover.REPORT,
    pretrained_vs_scratch.REPORT,
    step_budget.REPORT,
    representation_comparison.REPORT,
    tuner_comparison.REPORT,
    walker_validation.REPORT,
)
if tuple(report.name for report in _BUILT_IN) != tuple(contract.KINDS):
    raise RuntimeError(f"report kinds differ from the contract's {list(contract.KINDS)}")
_REGISTRY: Registry[ReportKind] = Registry(
    "report of protocol kind", ((report.name, report) for report in _BUILT_IN)
)
#: The report of every protocol kind, by its name (a read-only live view: reports added by
#: :func:`register` are in it).
REPORT_KINDS: Mapping[str, ReportKind] = _REGISTRY.entries


def register(report: ReportKind) -> None:
    """Add the report of a protocol kind whose record is in the contract.

    Raises:
        ValueError: not a ``ReportKind``, its kind has a report already, or the contract lacks
            the kind.
    """
    if not isinstance(report, ReportKind):
        raise ValueError(f"must be a ReportKind, got {type(report).__name__}")
    contract.require_kind(report.name)
    _REGISTRY.add(report.name, report)


def unregister(name: str) -> None:
    """Remove a report added by :func:`register` (the built-in ones stay).

    Raises:
        ValueError: ``name`` is built in or was not registered.
    """
    _REGISTRY.remove(name)
