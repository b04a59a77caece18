"""The registry of the reports of each protocol kind (reports/kinds/): one analysis module per
kind, nothing kind-specific in the rest of reports/."""

from __future__ import annotations

import sys
from pathlib import Path

from kneestudy import reports
from kneestudy.infra import study_folder as contract
from kneestudy.reports.kinds import REPORT_KINDS
from tests.sources import code_strings

REPORTS = Path(reports.__file__).parent


def test_every_kind_of_the_contract_has_its_report_in_order():
    assert tuple(REPORT_KINDS) == tuple(contract.KINDS)
    for name, kind in REPORT_KINDS.items():
        module = sys.modules[kind.section.__module__]
        assert module.REPORT is kind and name == module.PROTOCOL
        assert kind.title and kind.plan


def test_only_the_analysis_modules_name_a_kind():
    analysis = {Path(sys.modules[k.section.__module__].__file__) for k in REPORT_KINDS.values()}
    offences = {}
    for path in sorted(REPORTS.glob("*.py")):
        if path in analysis:
            continue
        named = code_strings(path.read_text(encoding="utf-8")) & set(contract.KINDS)
        if named:
            offences[path.name] = sorted(named)
    assert offences == {}
