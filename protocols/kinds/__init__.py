"""The protocol kinds, registered by name: one module per kind, one :class:`ProtocolKind` each.

The runner, the design, storage, validation and the docs find everything a kind does here
(``KINDS[name]``); nothing outside the kind modules branches on a kind. Adding a kind is one
module beside these (its block, its design expansion, its job functions), one line below, its
columns in the contract :mod:`infra.study_folder` and its analysis module in ``reports/``.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from kneestudy.infra import study_folder as contract
from kneestudy.protocols.kinds import (
    blinded_crossover,
    pretrained_vs_scratch,
    representation_comparison,
    step_budget,
    tuner_comparison,
    walker_validation,
)
from kneestudy.protocols.kinds.base import (
    Allocation,
    CohortSize,
    Draft,
    ExtraTable,
    Fail,
    ProtocolKind,
    require_harmonic_q,
    require_saving_tuner,
    require_whole_batches,
    require_window,
)
from kneestudy.protocols.sessions import JobFunction

__all__ = [
    "KINDS",
    "Allocation",
    "CohortSize",
    "Draft",
    "ExtraTable",
    "Fail",
    "ProtocolKind",
    "job_function",
    "require_harmonic_q",
    "require_saving_tuner",
    "require_whole_batches",
    "require_window",
]


def _register(*kinds: ProtocolKind) -> Mapping[str, ProtocolKind]:
    """The kinds by name, in the contract's order, each name and job function once."""
    names = [kind.name for kind in kinds]
    if tuple(names) != contract.KINDS:
        raise RuntimeError(f"protocol kinds {names} differ from the contract's {contract.KINDS}")
    jobs = [name for kind in kinds for name in kind.jobs]
    if len(set(jobs)) != len(jobs):
        raise RuntimeError(f"job function names repeat across protocol kinds: {jobs}")
    return MappingProxyType({kind.name: kind for kind in kinds})


#: Every protocol kind by its ``protocol.kind`` name, in the contract's order.
KINDS: Mapping[str, ProtocolKind] = _register(
    blinded_crossover.KIND,
    pretrained_vs_scratch.KIND,
    step_budget.KIND,
    representation_comparison.KIND,
    tuner_comparison.KIND,
    walker_validation.KIND,
)

_JOB_FUNCTIONS: Mapping[str, JobFunction] = {
    name: function for kind in KINDS.values() for name, function in kind.jobs.items()
}


def job_function(name: str) -> JobFunction:
    """The job function a :class:`~protocols.plan.Job` names (``Job.function``).

    Raises:
        KeyError: no kind has a job function of that name.
    """
    return _JOB_FUNCTIONS[name]
