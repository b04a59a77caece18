"""The stopping rule for harm (``infra.stopping``): day-end checks and the stopped tables."""

from __future__ import annotations

import math

import pytest

from kneestudy.infra.stopping import apply_stop, check_days, stop_reason

KEY = {"A": "rl", "B": "naive"}


def _sessions(falls_a: list[int], falls_b: list[int], strides: int = 100) -> list[dict]:
    """One subject pair's sessions per day: code A (RL) and B (naive) falls by day."""
    rows = []
    for day, (a, b) in enumerate(zip(falls_a, falls_b, strict=True), start=1):
        rows.append({"session": day, "arm_code": "A", "strides": strides, "falls": a})
        rows.append({"session": day, "arm_code": "B", "strides": strides, "falls": b})
    return rows


def test_the_rule_fires_on_the_first_day_that_crosses_it():
    # Day 1: 2 RL falls against 0 (ratio inf, but fewer than 3 RL falls);
    # day 2: 5 against 1 (ratio 5 >= 3): it fires there; day 3 is never checked.
    outcome = check_days(_sessions([2, 3, 9], [0, 1, 0]), KEY, days=3, threshold=3.0, min_falls=3)
    assert outcome.stopped_after_day == 2
    first, second = outcome.checks
    assert (first.falls_rl, first.falls_naive, first.ratio, first.fired) == (2, 0, math.inf, False)
    assert (second.falls_rl, second.strides_rl, second.falls_naive) == (5, 200, 1)
    assert second.ratio == pytest.approx(5.0) and second.fired
    entry = outcome.manifest_entry()
    assert entry["fired"] is True and entry["stopped_after_day"] == 2
    assert entry["days_checked"] == [1, 2]
    assert "falls_rl" not in str(entry)  # the open manifest holds no arm's data


def test_the_rule_does_not_fire_below_its_threshold():
    outcome = check_days(_sessions([2, 3, 2], [1, 2, 2]), KEY, days=3, threshold=3.0, min_falls=3)
    assert outcome.stopped_after_day is None
    assert [check.fired for check in outcome.checks] == [False] * 3
    assert outcome.checks[-1].ratio == pytest.approx(7 / 5)
    assert outcome.manifest_entry()["fired"] is False


def test_no_falls_at_all_is_no_ratio_and_no_stop():
    outcome = check_days(_sessions([0, 0], [0, 0]), KEY, days=2, threshold=1.0, min_falls=1)
    assert outcome.stopped_after_day is None
    assert all(math.isnan(check.ratio) for check in outcome.checks)


def test_the_key_decides_which_code_is_rl():
    swapped = {"A": "naive", "B": "rl"}
    outcome = check_days(_sessions([5, 5], [0, 0]), swapped, days=2, threshold=2.0, min_falls=1)
    assert outcome.stopped_after_day is None  # the falls are the naive arm's


def test_a_stopped_result_keeps_the_days_before_and_marks_the_rest_not_walked():
    result = {
        "sessions": [
            {"session": 1, "strides": 20, "falls": 1, "knee_rmse_deg": 8.0, "speed_m_s": 1.2,
             "discontinued": False, "discontinuation_reason": ""},
            {"session": 3, "strides": 20, "falls": 4, "knee_rmse_deg": 9.0, "speed_m_s": 1.1,
             "discontinued": False, "discontinuation_reason": ""},
        ],
        "strides": {"session": [1, 1, 3, 3], "stride": [0, 1, 0, 1]},
        "learning_curves": [{"session": 1, "iteration": 1}, {"session": 3, "iteration": 1}],
        "knee_curves": [{"session": 1, "cycle_pct": 0}, {"session": 3, "cycle_pct": 0}],
        "targets": [],
    }  # fmt: skip
    stopped = apply_stop(result, 2)
    kept, dropped = stopped["sessions"]
    assert kept == result["sessions"][0]
    assert dropped["strides"] == 0 and dropped["falls"] == 0 and dropped["discontinued"]
    assert math.isnan(dropped["knee_rmse_deg"])
    assert dropped["discontinuation_reason"] == stop_reason(2)
    assert stopped["strides"] == {"session": [1, 1], "stride": [0, 1]}
    assert stopped["learning_curves"] == [{"session": 1, "iteration": 1}]
    assert stopped["knee_curves"] == [{"session": 1, "cycle_pct": 0}]
    assert result["sessions"][1]["falls"] == 4  # the input is left as it was
