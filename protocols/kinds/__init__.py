"""The protocol kinds, registered by name: one module per kind, one :class:`ProtocolKind` each.

The runner, the design, storage, validation and the docs find everything a kind does here
(``KINDS[name]``); nothing outside the kind modules branches on a kind. A built-in kind is one
module beside these (its block, its design expansion, its job functions), one line below, its
record in the contract :mod:`infra.study_folder` and its report in :mod:`reports.kinds`. A kind
from elsewhere registers the same three at run time: :func:`infra.study_folder.register_kind`,
:func:`register` here and :func:`reports.kinds.register`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from kneestudy.infra import study_folder as contract
from kneestudy.infra.registry import Registry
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


def _check(kind: ProtocolKind, taken: Iterable[ProtocolKind]) -> None:
    """``kind`` may join the ``taken`` kinds: a ProtocolKind with a contract record and job
    function names none of them has."""
    if not isinstance(kind, ProtocolKind):
        raise ValueError(f"must be a ProtocolKind, got {type(kind).__name__}")
    contract.require_kind(kind.name)
    repeated = sorted({name for other in taken for name in other.jobs} & set(kind.jobs))
    if repeated:
        raise ValueError(f"job function names repeat across protocol kinds: {repeated}")


_BUILT_IN = (
    blinded_crossover.KIND,
    pretrained_vs_scratch.KIND,
    step_budget.KIND,
    representation_comparison.KIND,
    tuner_comparison.KIND,
    walker_validation.KIND,
)
if tuple(kind.name for kind in _BUILT_IN) != tuple(contract.KINDS):
    raise RuntimeError(f"protocol kinds differ from the contract's {list(contract.KINDS)}")
for _index, _kind in enumerate(_BUILT_IN):
    _check(_kind, _BUILT_IN[:_index])
_REGISTRY: Registry[ProtocolKind] = Registry("protocol kind", ((k.name, k) for k in _BUILT_IN))

#: Every protocol kind by its ``protocol.kind`` name, in the contract's order (a read-only live
#: view: kinds added by :func:`register` are in it).
KINDS: Mapping[str, ProtocolKind] = _REGISTRY.entries


def register(kind: ProtocolKind) -> None:
    """Add a protocol kind: its YAML, design and jobs then run as a built-in kind's do.

    Its record must be in the contract first (:func:`infra.study_folder.register_kind`); its
    report registers with :func:`reports.kinds.register`. Job functions are found by name in
    the process that runs the job: a kind registered at run time runs with the serial executor
    (``--executor serial``), since spawned workers know only the kinds their imports register.

    Raises:
        ValueError: the name or a job function name is taken, or the contract lacks the kind.
    """
    others = [other for other in _REGISTRY.entries.values() if other.name != kind.name]
    _check(kind, others)
    _REGISTRY.add(kind.name, kind)


def unregister(name: str) -> None:
    """Remove a kind added by :func:`register` (the built-in ones stay).

    Raises:
        ValueError: ``name`` is built in or was not registered.
    """
    _REGISTRY.remove(name)


def job_function(name: str) -> JobFunction:
    """The job function a :class:`~protocols.plan.Job` names (``Job.function``).

    Raises:
        KeyError: no kind has a job function of that name.
    """
    for kind in _REGISTRY.entries.values():
        if name in kind.jobs:
            return kind.jobs[name]
    raise KeyError(name)
