"""Simulation-based sample size (``reports.power``, ``kneestudy power``)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest
from statsmodels.stats.power import TTestPower

from kneestudy.cli import main
from reports.crossover import paired_t_power
from reports.power import simulate_power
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


def test_simulated_power_recovers_the_analytic_power_of_a_normal_paired_design():
    # A pilot large enough to stand for its population: its resamples are the normal design.
    rows = _normal_pilot(400, sd_difference_deg=2.0, seed=3)
    curve = simulate_power(
        rows,
        reference="A",
        treatment="B",
        n_subjects=[8, 16, 32],
        reps=1000,
        seed=0,
        effect_deg=1.0,
        analysis="paired_t",
    )
    assert curve.injected and curve.effect_deg == 1.0
    for point in curve.points:
        assert point.ci_low <= point.analytic_power <= point.ci_high, point
    powers = [p.power for p in curve.points]
    assert powers == sorted(powers) and powers[0] < 0.5 < powers[-1]


def test_a_paired_t_replicate_is_the_paired_t_test_of_the_drawn_subjects_sessions():
    from reports import crossover, power

    rows = _normal_pilot(6, sd_difference_deg=1.0, seed=8)
    subjects = sorted(rows["subject_id"].unique())
    by_subject = [rows.loc[rows["subject_id"] == s, ["arm", "period", "sequence", "knee_rmse_deg"]]
                  for s in subjects]  # fmt: skip
    wide = rows.pivot_table(index="subject_id", columns="arm", values="knee_rmse_deg")
    d = (wide["B"] - wide["A"]).loc[subjects].to_numpy()
    drawn = np.array([0, 0, 3, 5, 2])
    sample = pd.concat(
        [by_subject[i].assign(subject_id=f"r{j}") for j, i in enumerate(drawn)], ignore_index=True
    )
    direct = (
        crossover.paired_t(
            crossover.paired_differences(sample, reference="A", treatment="B"), contrast="B - A"
        )
        .estimates[0]
        .p_value
    )
    fast = power._replicate(by_subject, d, drawn, "A", "B", "paired_t")
    assert fast == pytest.approx(direct, rel=1e-12)


def test_with_no_effect_the_power_is_the_size_of_the_test():
    rows = _normal_pilot(400, sd_difference_deg=2.0, seed=4)
    curve = simulate_power(
        rows, reference="A", treatment="B", n_subjects=[12], reps=400, seed=1,
        effect_deg=0.0, analysis="paired_t",
    )  # fmt: skip
    (point,) = curve.points
    assert point.analytic_power == pytest.approx(0.05)
    assert point.ci_low <= 0.05 <= point.ci_high


def test_as_observed_keeps_the_pilot_effect():
    rows = _normal_pilot(60, sd_difference_deg=1.0, seed=5)
    curve = simulate_power(
        rows, reference="A", treatment="B", n_subjects=[4], reps=5, seed=0, analysis="paired_t"
    )
    wide = rows.pivot_table(index="subject_id", columns="arm", values="knee_rmse_deg")
    assert not curve.injected
    assert curve.effect_deg == pytest.approx(float((wide["B"] - wide["A"]).mean()))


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


def test_a_pilot_needs_two_complete_subjects():
    rows = _normal_pilot(3, sd_difference_deg=1.0, seed=7)
    rows = rows[~((rows["subject_id"] != "S000") & (rows["arm"] == "B"))]
    with pytest.raises(ValueError, match="1 subject"):
        simulate_power(rows, reference="A", treatment="B", n_subjects=[4], reps=2, seed=0)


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
