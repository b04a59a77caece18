"""The protocol kinds, registered by name: one module per kind, one :class:`ProtocolKind` each.

The runner, the design, storage, validation and the docs find everything a kind does here
(``KINDS[name]``); nothing outside the kind modules branches on a kind. A built-in kind is one
module beside these (its block, its design expansion, its job functions), one line below, its
record in the contract :mod:`infra.study_folder` and its report in :mod:`reports.kinds`. A kind
from elsewhere registers the same three at run time: :func:`infra.study_folder.register_kind`,
:func:`register` here and :func:`reports.kinds.register`.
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
    "register",
    "require_harmonic_q",
    "require_saving_tuner",
    "require_whole_batches",
    "require_window",
    "unregister",
]


def _check(kind: ProtocolKind, taken: Mapping[str, ProtocolKind]) -> None:
    """``kind`` may join ``taken``: a ProtocolKind with a contract record, a new name and new
    job function names."""
    if not isinstance(kind, ProtocolKind):
        raise ValueError(f"must be a ProtocolKind, got {type(kind).__name__}")
    if kind.name in taken:
        raise ValueError(f"protocol kind {kind.name!r} is already registered")
    if kind.name not in contract.CONTRACTS:
        raise ValueError(
            f"protocol kind {kind.name!r} has no record in the study-folder contract; "
            "register its KindContract first (infra.study_folder.register_kind)"
        )
    taken_jobs = {name for other in taken.values() for name in other.jobs}
    repeated = sorted(taken_jobs & set(kind.jobs))
    if repeated:
        raise ValueError(f"job function names repeat across protocol kinds: {repeated}")


def _built_in(*kinds: ProtocolKind) -> dict[str, ProtocolKind]:
    """The built-in kinds by name, in the contract's order, each name and job function once."""
    names = [kind.name for kind in kinds]
    if tuple(names) != tuple(contract.KINDS):
        raise RuntimeError(f"protocol kinds {names} differ from the contract's {contract.KINDS}")
    registered: dict[str, ProtocolKind] = {}
    for kind in kinds:
        _check(kind, registered)
        registered[kind.name] = kind
    return registered


_BUILT_IN = (
    blinded_crossover.KIND,
    pretrained_vs_scratch.KIND,
    step_budget.KIND,
    representation_comparison.KIND,
    tuner_comparison.KIND,
    walker_validation.KIND,
)
_KINDS: dict[str, ProtocolKind] = _built_in(*_BUILT_IN)
#: Every protocol kind by its ``protocol.kind`` name, in the contract's order (a read-only live
#: view: kinds added by :func:`register` are in it).
KINDS: Mapping[str, ProtocolKind] = MappingProxyType(_KINDS)


def register(kind: ProtocolKind) -> None:
    """Add a protocol kind: its YAML, design and jobs then run as a built-in kind's do.

    Its record must be in the contract first (:func:`infra.study_folder.register_kind`); its
    report registers with :func:`reports.kinds.register`. Job functions are found by name in
    the process that runs the job: a kind registered at run time runs with the serial executor
    (``--executor serial``), since spawned workers know only the kinds their imports register.

    Raises:
        ValueError: the name or a job function name is taken, or the contract lacks the kind.
    """
    _check(kind, _KINDS)
    _KINDS[kind.name] = kind


def unregister(name: str) -> None:
    """Remove a kind added by :func:`register` (the built-in ones stay).

    Raises:
        ValueError: ``name`` is built in or was not registered.
    """
    if any(kind.name == name for kind in _BUILT_IN):
        raise ValueError(f"protocol kind {name!r} is built in and cannot be removed")
    if name not in _KINDS:
        raise ValueError(f"protocol kind {name!r} is not registered")
    del _KINDS[name]


def job_function(name: str) -> JobFunction:
    """The job function a :class:`~protocols.plan.Job` names (``Job.function``).

    Raises:
        KeyError: no kind has a job function of that name.
    """
    for kind in _KINDS.values():
        if name in kind.jobs:
            return kind.jobs[name]
    raise KeyError(name)
