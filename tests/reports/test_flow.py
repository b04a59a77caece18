"""Every study: CONSORT flow counts, Table 1 and falls by arm, against the files' own counts."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from kneestudy.reports.adverse_events import falls_by_arm
from kneestudy.reports.baseline import table_one
from kneestudy.reports.consort import consort_flow
from kneestudy.reports.populations import allocation_groups
from kneestudy.reports.study import load_study
from tests.reports.conftest import read_sessions


def _screening(study) -> dict:
    for line in (study.path / "subjects.csv").read_text(encoding="utf-8").splitlines():
        if line.startswith("# screening: "):
            return json.loads(line.removeprefix("# screening: "))
    raise AssertionError("no screening header")


def test_crossover_flow_counts(crossover):
    flow = consort_flow(load_study(crossover.path))
    screening = _screening(crossover)
    assert flow.screened == screening["screened"]
    assert sum(flow.excluded.values()) == screening["screened"] - screening["enrolled"]
    assert all("outside [" in reason for reason in flow.excluded)
    assert flow.enrolled == 24 and flow.randomised and flow.groups == ("AB", "BA")
    assert sum(flow.allocated.values()) == 24
    sessions = read_sessions(crossover)
    stopped = sessions.loc[sessions["discontinued"], "sequence"].iloc[0]
    assert flow.discontinued[stopped] == 1 and flow.reasons[stopped] == {
        "discontinued (reason sealed)": 1  # the reason itself is sealed while blinded
    }
    assert sum(flow.completed.values()) == 23
    assert sum(flow.analysed.values()) == 24 and sum(flow.complete.values()) == 23
    frame = flow.to_frame()
    assert list(frame.columns) == ["stage", "group", "n", "detail"]
    assert frame.loc[frame["stage"] == "randomised", "n"].sum() == 24


def test_pretraining_pool_appears_in_the_flow_but_not_in_allocation(studies):
    flow = consort_flow(load_study(studies["pretrained_vs_scratch"].path))
    assert flow.pretrain_pool == 6 and flow.enrolled == 36
    assert flow.allocated == {"all conditions": 30} and not flow.randomised


def test_table_one_counts_and_means(crossover):
    study = load_study(crossover.path)
    groups = allocation_groups(study.test_sessions, study.test_subject_ids, "arm_code")
    table = table_one(study.subjects, groups)
    assert list(table.columns) == ["AB", "BA", "All"]
    subjects = pd.read_csv(crossover.path / "subjects.csv", comment="#")
    females = int((subjects["sex"] == "female").sum())
    assert table.loc["sex: female, n (%)", "All"] == f"{females} ({100 * females / 24:.0f}%)"
    assert table.loc["age (y), mean (SD)", "All"] == (
        f"{subjects['age_y'].mean():.1f} ({subjects['age_y'].std():.1f})"
    )
    assert table.loc["n", "AB"] == "12"
    assert not any(c.lower() == "p" or "p-value" in c.lower() for c in table.columns)


@pytest.mark.parametrize("kind", ["blinded_crossover", "step_budget"])
def test_falls_by_arm_add_up(studies, kind):
    study = load_study(studies[kind].path)
    column = study.condition_column
    table = falls_by_arm(study.test_sessions, column)
    sessions = read_sessions(studies[kind])
    assert table["falls"].sum() == sessions["falls"].sum()
    assert table["strides"].sum() == sessions["strides"].sum()
    first = table.iloc[0]
    chosen = sessions[sessions[column] == first["arm"]]
    assert first["falls_per_1000_strides"] == pytest.approx(
        1000 * chosen["falls"].sum() / chosen["strides"].sum()
    )
    assert first["subjects_with_fall"] == chosen.loc[chosen["falls"] > 0, "subject_id"].nunique()
