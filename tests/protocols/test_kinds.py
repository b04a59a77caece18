"""The registry of protocol kinds (protocols/kinds/): one module per kind, nothing kind-specific
elsewhere in protocols/."""

from __future__ import annotations

import importlib
import typing
from pathlib import Path

import pytest

from kneestudy import protocols
from kneestudy.infra import study_folder as contract
from kneestudy.protocols import expand, load_protocol, shipped_protocols
from kneestudy.protocols.kinds import KINDS, job_function
from tests.sources import code_strings

PROTOCOLS = Path(protocols.__file__).parent


def test_the_registry_holds_every_kind_of_the_contract_in_its_order():
    assert tuple(KINDS) == tuple(contract.KINDS)
    assert protocols.KINDS is KINDS


@pytest.mark.parametrize("name", tuple(contract.KINDS))
def test_each_kind_is_its_own_module_and_takes_its_columns_from_the_contract(name):
    kind = KINDS[name]
    module = importlib.import_module(f"kneestudy.protocols.kinds.{name}")
    assert module.KIND is kind and kind.name == name
    hints = typing.get_type_hints(kind.schema)
    assert typing.get_args(hints["kind"]) == (name,)
    assert kind.contract is contract.CONTRACTS[name]
    assert kind.sealed == (name in contract.SEALED_KINDS)
    assert kind.session_conditions == contract.SESSION_CONDITIONS[name]
    assert kind.identifying == contract.IDENTIFYING_COLUMNS[name]
    # The tables a kind's jobs write are the open ones its contract record names.
    own = {table.file for table in kind.contract.tables if not table.file.startswith("sealed/")}
    pooled = {contract.POOLED_KNEE_CURVES.file}  # the runner pools it, not a job's table
    assert {extra.table.file for extra in kind.extra_tables} == own - pooled
    assert set(kind.contract.tables) <= set(contract.TABLES)
    assert kind.contract.condition == contract.CONDITION_COLUMNS[name]
    names = contract.names(kind.stride_conditions)
    assert names[: len(kind.identifying)] == kind.identifying
    for function_name, function in kind.jobs.items():
        assert job_function(function_name) is function


@pytest.mark.parametrize("shipped", shipped_protocols())
def test_every_job_of_a_design_is_a_job_function_of_its_kind(shipped):
    design = expand(load_protocol(shipped))
    kind = KINDS[design.kind]
    assert design.jobs
    assert {job.function for job in design.jobs} <= set(kind.jobs)
    assert all(
        type(job.entry).__module__ == f"kneestudy.protocols.kinds.{kind.name}"
        for job in design.jobs
    )


def test_no_module_outside_the_kinds_names_a_kind_or_its_job_functions():
    names = set(KINDS) | {name for kind in KINDS.values() for name in kind.jobs}
    offences = {}
    for path in sorted(PROTOCOLS.glob("*.py")):  # protocols/kinds/ is a sub-folder
        named = code_strings(path.read_text(encoding="utf-8")) & names
        if named:
            offences[path.name] = sorted(named)
    assert offences == {}
