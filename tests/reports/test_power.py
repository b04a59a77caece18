"""Simulation-based sample size (``reports.power``, ``kneestudy power``)."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pandas as pd
import pytest
from statsmodels.stats.power import TTestPower

from kneestudy.cli import main
from kneestudy.reports.kinds import blinded_crossover as crossover
from kneestudy.reports.kinds.blinded_crossover import paired_t_power, sequence_t_power
from kneestudy.reports.power import simulate_power
from tests.reports.synthetic import write_study


def _normal_pilot(n_subjects: int, *, sd_difference_deg: float, seed: int) -> pd.DataFrame:
    """A two-period AB/BA crossover whose per-subject differences B - A are N(0.3, sd)."""
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(n_subjects):
        sequence = "AB" if k % 2 == 0 else "BA"
        intercept = 10.0 + rng.normal(0.0, 2.0)
        difference = 0.3 + rng.normal(0.0, sd_difference_deg)
        for period, arm in enumerate(sequence, start=1):
            rows.append(
                {
                    "subject_id": f"S{k:03d}",
                    "arm": arm,
                    "period": period,
                    "sequence": sequence,
                    "knee_rmse_deg": intercept + difference * (arm == "B"),
                }
            )
    return pd.DataFrame(rows)


def test_the_noncentral_t_power_is_statsmodels_paired_t_power():
    for effect, n in ((0.3, 10), (0.8, 6), (1.5, 4)):
        expected = TTestPower().power(effect_size=effect, nobs=n, alpha=0.05)
        assert paired_t_power(effect, n) == pytest.approx(expected, rel=1e-9)
        assert sequence_t_power(effect, [n]) == pytest.approx(expected, rel=1e-9)


def test_simulated_power_recovers_the_analytic_power_of_the_primary():
    # The replicates are normal by construction: each point is the noncentral t's power within
    # 3 Monte-Carlo SEs.
    rows = _normal_pilot(12, sd_difference_deg=2.0, seed=3)
    curve = simulate_power(
        rows,
        reference="A",
        treatment="B",
        n_subjects=[8, 16, 32],
        reps=2000,
        seed=0,
        effect_deg=1.0,
    )
    assert curve.injected and curve.effect_deg == 1.0 and curve.analysis == "primary"
    # AB and BA in equal numbers balance both periods: one group, the paired t-test.
    assert curve.sequences == (crossover.BALANCED_GROUP,)
    for point in curve.points:
        se = math.sqrt(point.analytic_power * (1 - point.analytic_power) / point.reps)
        assert abs(point.power - point.analytic_power) <= 3 * se, point
        # the SD's upper confidence limit can only lower the power
        assert point.analytic_power_sd_upper80 < point.analytic_power
    powers = [p.power for p in curve.points]
    assert powers == sorted(powers)
    # the analytic column is the primary's power (here the paired t's) with the pilot's SD
    expected = sequence_t_power(1.0 / curve.sd_within_sequence_deg, [8])
    assert expected == pytest.approx(paired_t_power(1.0 / curve.sd_within_sequence_deg, 8))
    assert curve.points[0].analytic_power == pytest.approx(expected)
    assert curve.analytic(8) == pytest.approx(expected)


def test_a_replicate_is_the_primary_analysis_of_its_new_subjects():
    from kneestudy.reports import power
    from kneestudy.reports.kinds import blinded_crossover as crossover

    z = np.random.default_rng(8).standard_normal((3, 7))
    offsets = np.array([0.4, -0.4])
    d, index = power.replicate_differences(z, offsets, 0.5, 1.5)
    assert list(index) == [0, 1, 0, 1, 0, 1, 0]
    fast = power.replicate_p_values(z, offsets, 0.5, 1.5, "primary")
    for row, p_value in zip(d, fast, strict=True):
        table = pd.DataFrame({"difference": row, "sequence": np.array(["AB", "BA"])[index]})
        direct = crossover.arm_effect(table, contrast="B - A").estimates[0].p_value
        assert p_value == pytest.approx(direct, rel=1e-12)
    paired = power.replicate_p_values(z, offsets, 0.5, 1.5, "paired_t")
    for row, p_value in zip(d, paired, strict=True):
        table = pd.DataFrame({"difference": row})
        direct = crossover.paired_t(table, contrast="B - A").estimates[0].p_value
        assert p_value == pytest.approx(direct, rel=1e-12)


def _size_within_three_mc_se(point) -> None:
    se = math.sqrt(0.05 * 0.95 / point.reps)
    assert abs(point.power - 0.05) <= 3 * se, point


def test_the_size_at_mcid_0_is_nominal_on_a_tiny_pilot(tmp_path):
    """A 4-subject ABBA/BAAB pilot (the quickstart's design): the old resampling of its
    subjects rejected a true null 14-16% of the time; new subjects drawn with its spread reject
    5% of the time at every n."""
    from kneestudy.reports.populations import outcome_sessions
    from kneestudy.reports.study import load_study
    from kneestudy.reports.writer import with_arm

    study = write_study(
        tmp_path / "tiny", "blinded_crossover", seed=31, n_subjects=4, sequences=("ABBA", "BAAB")
    )
    loaded = load_study(study.path)
    rows = with_arm(outcome_sessions(loaded.test_sessions), loaded, key=None)
    curve = simulate_power(
        rows, reference="A", treatment="B", n_subjects=[4, 8, 16, 24], reps=4000, seed=2,
        effect_deg=0.0,
    )  # fmt: skip
    assert curve.pilot_subjects == 4 and curve.sequences == (crossover.BALANCED_GROUP,)
    for point in curve.points:
        _size_within_three_mc_se(point)
        assert point.analytic_power == pytest.approx(0.05)
        assert point.not_estimable == 0


def test_near_identical_pilot_subjects_do_not_shrink_the_size():
    """Four subjects whose differences agree to 0.01 deg: resampling them gave resamples with
    (almost) no spread; draws with their (small) SD still reject a true null 5% of the time."""
    rows = _normal_pilot(4, sd_difference_deg=0.01, seed=12)
    for analysis in ("primary", "paired_t"):
        curve = simulate_power(
            rows, reference="A", treatment="B", n_subjects=[4, 12], reps=4000, seed=5,
            effect_deg=0.0, analysis=analysis,
        )  # fmt: skip
        for point in curve.points:
            _size_within_three_mc_se(point)


def test_as_observed_keeps_the_pilot_effect():
    rows = _normal_pilot(60, sd_difference_deg=1.0, seed=5)
    curve = simulate_power(
        rows, reference="A", treatment="B", n_subjects=[4], reps=5, seed=0, analysis="paired_t"
    )
    wide = rows.pivot_table(index="subject_id", columns="arm", values="knee_rmse_deg")
    d = wide["B"] - wide["A"]
    sequence = rows.groupby("subject_id")["sequence"].first().reindex(d.index)
    assert not curve.injected
    # the mean of the sequences' mean differences (the primary's estimate)
    assert curve.effect_deg == pytest.approx(float(d.groupby(sequence).mean().mean()))
    assert curve.sd_differences_deg == pytest.approx(float(d.std(ddof=1)))


def test_the_curve_repeats_whatever_the_workers_and_the_other_n():
    rows = _normal_pilot(30, sd_difference_deg=1.0, seed=6)

    def run(n_subjects, workers=1):
        return simulate_power(
            rows, reference="A", treatment="B", n_subjects=n_subjects, reps=30, seed=9,
            effect_deg=0.5, analysis="paired_t", workers=workers,
        )  # fmt: skip

    first = run([4, 8])
    assert run([4, 8]) == first
    assert run([8]).points[0] == first.points[1]
    assert run([4, 8], workers=2) == first
    assert run([4, 8]).seed == 9
    assert simulate_power(
        rows, reference="A", treatment="B", n_subjects=[4, 8], reps=30, seed=10,
        effect_deg=0.5, analysis="paired_t",
    ) != first  # fmt: skip


def test_a_pilot_needs_more_complete_subjects_than_sequences():
    rows = _normal_pilot(3, sd_difference_deg=1.0, seed=7)
    rows = rows[~((rows["subject_id"] != "S000") & (rows["arm"] == "B"))]
    with pytest.raises(ValueError, match="1 subject"):
        simulate_power(rows, reference="A", treatment="B", n_subjects=[4], reps=2, seed=0)
    two = _normal_pilot(2, sd_difference_deg=1.0, seed=7)  # AB and BA: period-balanced
    assert simulate_power(two, reference="A", treatment="B", n_subjects=[4], reps=2, seed=0)
    # One subject in each of two sequences that do not balance the periods: no degree of freedom.
    second = two["subject_id"] == sorted(set(two["subject_id"]))[1]
    two.loc[second, "sequence"] = "AA"
    with pytest.raises(ValueError, match="more subjects than sequences"):
        simulate_power(two, reference="A", treatment="B", n_subjects=[4], reps=2, seed=0)


# ---------------------------------------------------------------------------------------------
# The command


@pytest.fixture(scope="module")
def pilot(tmp_path_factory):
    return write_study(tmp_path_factory.mktemp("pilot") / "study", "blinded_crossover", seed=21)


def test_power_command_writes_the_curve_and_its_figure(pilot, tmp_path, capsys):
    out = tmp_path / "power"
    argv = ["power", str(pilot.path), "--n", "4,6", "--reps", "12", "--out", str(out), "--json"]
    assert main(argv) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["kind"] == "blinded_crossover" and payload["analysis"] == "primary"
    assert payload["contrast"] == "B - A" and payload["injected"] is True
    assert payload["effect_deg"] == 2.0  # the protocol's default MCID
    assert payload["method"].startswith("parametric bootstrap of new subjects")
    assert payload["sequences"] == ["AB", "BA"]
    assert payload["sd_upper80_deg"] > payload["sd_within_sequence_deg"] > 0
    assert [p["n_subjects"] for p in payload["points"]] == [4, 6]
    assert all(p["reps"] == 12 for p in payload["points"])
    assert json.loads((out / "power.json").read_text()) == payload
    assert len(pd.read_csv(out / "power.csv")) == 2
    assert (out / "power_curve.png").read_bytes()[:4] == b"\x89PNG"
    # The same seed again: the same curve.
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out) == payload


def test_power_command_unblinded_after_the_report_unblinds(pilot, tmp_path, capsys):
    folder = tmp_path / "study"
    shutil.copytree(pilot.path, folder)
    argv = ["power", str(folder), "--n", "4", "--reps", "5", "--unblind", "--mcid", "-1", "--json"]
    assert main(argv) == 2
    assert "kneestudy report DIR --unblind" in capsys.readouterr().err
    assert main(["report", str(folder), "--unblind"]) == 0
    capsys.readouterr()
    log = (folder / "report" / "unblinding_log.txt").read_text()
    assert main(argv) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["contrast"] == "rl - naive" and payload["effect_deg"] == -1.0
    assert (folder / "report" / "unblinding_log.txt").read_text() == log  # nothing new logged


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--n", "1,4"], "--n"),
        (["--n", "4,x"], "whole numbers"),
        (["--n", "4,4"], "listed twice"),
        (["--reps", "0"], "--reps"),
        (["--seed", "-1"], "--seed"),
        (["--mcid", "nan"], "finite"),
        (["--mcid", "1", "--as-observed"], "not allowed with"),
    ],
)
def test_power_command_refuses_bad_options_in_one_line(pilot, capsys, extra, message):
    assert main(["power", str(pilot.path), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_power_command_refuses_other_kinds_and_unwritable_outputs(tmp_path, capsys, pilot):
    budget = write_study(tmp_path / "budget", "step_budget", seed=1)
    assert main(["power", str(budget.path)]) == 2
    assert "blinded_crossover studies only" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["power", str(pilot.path), "--out", str(blocker)]) == 2
    assert "not a folder" in capsys.readouterr().err
