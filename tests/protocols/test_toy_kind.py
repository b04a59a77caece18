"""A protocol kind registered from outside the package runs end to end: YAML, design, jobs,
study folder, report; and the registries refuse what would make a kind half-registered."""

from __future__ import annotations

import csv
import json
from dataclasses import replace

import pytest

from kneestudy.cli import main
from kneestudy.infra import study_folder as contract
from kneestudy.protocols import kinds as protocol_kinds
from kneestudy.reports import kinds as report_kinds

from . import toy_kind
from .conftest import write

TOY = """\
study:
  name: toy
  seed: 3
cohort:
  n: 2
learning:
  batch_size: 10
outcome:
  window_strides: 10
protocol:
  kind: naive_walk
  strides: 20
"""


def test_a_kind_registered_at_run_time_runs_and_reports_end_to_end(tmp_path, capsys):
    protocol = write(tmp_path, TOY, "toy.yaml")
    out = tmp_path / "study"
    with toy_kind.registered():
        assert toy_kind.NAME in contract.KINDS
        assert contract.CONDITION_COLUMNS[toy_kind.NAME] == "controller"
        assert main(["validate", str(protocol)]) == 0
        assert main(["run", str(protocol), "--out", str(out), "--executor", "serial"]) == 0
        assert main(["report", str(out)]) == 0
    capsys.readouterr()
    with (out / "sessions.csv").open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(line for line in handle if not line.startswith("#")))
    assert [row["controller"] for row in rows] == ["naive", "naive"]
    assert all(float(row["knee_rmse_deg"]) > 0.0 for row in rows)
    results = json.loads((out / "report" / "results.json").read_text(encoding="utf-8"))
    toy = next(e for e in results["analyses"] if e["name"] == "naive_knee_rmse")
    assert (out / "report" / "tables" / "naive_rmse.csv").is_file()
    assert "Naive walking" in (out / "report" / "report.md").read_text(encoding="utf-8")
    mean = sum(float(row["knee_rmse_deg"]) for row in rows) / 2
    assert toy["estimate"] == pytest.approx(mean)
    assert toy["ci_low"] < toy["estimate"] < toy["ci_high"]
    # Taken out again: the built-in registries are as they were.
    assert toy_kind.NAME not in contract.KINDS
    assert toy_kind.NAME not in protocol_kinds.KINDS
    assert toy_kind.NAME not in report_kinds.REPORT_KINDS


def test_a_kind_without_its_contract_record_is_refused():
    with pytest.raises(ValueError, match="no record in the study-folder contract"):
        protocol_kinds.register(toy_kind.KIND)
    with pytest.raises(ValueError, match="no record in the study-folder contract"):
        report_kinds.register(toy_kind.REPORT)


def test_names_and_job_functions_are_registered_once():
    with toy_kind.registered():
        with pytest.raises(ValueError, match="already registered"):
            contract.register_kind(toy_kind.CONTRACT)
        with pytest.raises(ValueError, match="already registered"):
            protocol_kinds.register(toy_kind.KIND)
        with pytest.raises(ValueError, match="already registered"):
            report_kinds.register(toy_kind.REPORT)
    other = replace(toy_kind.CONTRACT, kind="other_walk")
    contract.register_kind(other)
    try:
        clash = replace(toy_kind.KIND, name="other_walk", jobs={"step_budget_subject": print})
        with pytest.raises(ValueError, match="job function names repeat"):
            protocol_kinds.register(clash)
    finally:
        contract.unregister_kind("other_walk")


@pytest.mark.parametrize(
    ("unregister", "name", "message"),
    [
        (contract.unregister_kind, "step_budget", "built in"),
        (protocol_kinds.unregister, "step_budget", "built in"),
        (report_kinds.unregister, "step_budget", "built in"),
        (contract.unregister_kind, "no_such_kind", "not registered"),
        (protocol_kinds.unregister, "no_such_kind", "not registered"),
        (report_kinds.unregister, "no_such_kind", "not registered"),
    ],
)
def test_built_in_kinds_stay_and_unknown_ones_cannot_be_removed(unregister, name, message):
    with pytest.raises(ValueError, match=message):
        unregister(name)
