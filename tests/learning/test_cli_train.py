"""Tests of ``kneestudy train`` (kneestudy/commands/train.py): JSON keys, files, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kneestudy.cli import main
from kneestudy.commands.train import PHASE_NAMES
from kneestudy.gait import PHASES
from kneestudy.learning.agent import HarmonicQAgent

JSON_KEYS = {
    "delta_be_pct", "be_heldout", "be_no_control_heldout", "delta_be_paper_pct", "be_initial",
    "be_final", "iterations", "iterations_to_convergence", "rmse_naive_deg", "rmse_learned_deg",
    "falls", "strides_per_s", "safety", "policy_action_sd", "policy_action_mean",
    "trust_radius_final", "rmse_best_fixed_deg", "gain_fraction_of_ceiling", "gain_fraction_ci",
    "best_fixed", "day",
}  # fmt: skip


def test_all_four_phases_train_end_to_end(capsys):
    args = ["train", "--strides", "100", "--eval-strides", "3", "--ceiling-strides", "0"]
    assert main([*args, "--phases", "stf,ste,swf,swe", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["phases"] == ["stf", "ste", "swf", "swe"]
    assert set(result["knee_learned"]) == {"stf", "ste", "swf", "swe"}
    assert len(result["policy_action_mean"]) == 12


def _no_nan(token: str) -> None:
    raise AssertionError(f"--json wrote the non-JSON token {token}")


def test_json_has_every_documented_key_and_the_agent_is_saved(tmp_path, capsys):
    agent_file, png = tmp_path / "agent.npz", tmp_path / "train.png"
    args = ["train", "--representation", "time", "--strides", "100", "--eval-strides", "3"]
    args += ["--ceiling-strides", "0"]
    assert main([*args, "--json", "--save-agent", str(agent_file), "--plot", str(png)]) == 0
    result = json.loads(capsys.readouterr().out, parse_constant=_no_nan)  # strict JSON
    assert set(result) >= JSON_KEYS
    assert result["rmse_best_fixed_deg"] is None and result["safety"] is True
    assert result["delta_be_pct"] is None  # one iteration: nothing held out yet
    assert result["iterations"] == 1 and result["representation"] == "time"
    assert result["be_initial"] > 0 and np.isfinite(result["be_final"])
    assert 3.0 < result["rmse_naive_deg"] < 40.0 and 3.0 < result["rmse_learned_deg"] < 40.0
    assert result["strides_per_s"] > 0 and isinstance(result["falls"], int)
    assert set(result["knee_learned"]) == {"swe"}
    assert png.stat().st_size > 10_000
    agent = HarmonicQAgent.load(agent_file)
    assert agent.n_strides_seen_ == 100 and agent.representation == "time"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--strides", "0"], "--strides must be in [100, 100000], got 0"),
        (["--strides", "30"], "--strides must be in [100, 100000], got 30"),  # < one batch
        (["--eval-strides", "0"], "--eval-strides must be in [1, 100000], got 0"),
        (["--strides", "200000"], "--strides must be in [100, 100000], got 200000"),
        (["--seed", "-1"], "--seed must be >= 0, got -1"),
        (["--plot", "out.jpg"], "--plot must name a .png, .svg or .pdf file, got 'out.jpg'"),
        (["--save-agent", "no/such/dir/a.npz"], "--save-agent folder 'no/such/dir' does not exist"),
        (["--representation", "wavelet"], "argument --representation: invalid choice"),
        (["--subject", "S001"], "--cohort and --subject go together"),
        (["--phases", "swf,swx"], "--phases has unknown phase(s) ['swx']"),
        (["--phases", "swe,swe"], "--phases repeats a phase: ['swe', 'swe']"),
        (["--ceiling-strides", "500"], "--ceiling-strides must be 0 (no ceiling) or at least 806"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args, message, capsys):
    assert main(["train", *args]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1


def test_phases_choose_the_tuned_phases(capsys):
    assert PHASE_NAMES == PHASES
    # No ceiling here: its default search (thousands of strides) is tested on its own.
    short = ["train", "--strides", "100", "--eval-strides", "3", "--ceiling-strides", "0"]
    assert main([*short, "--phases", "swf, swe", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["phases"] == ["swf", "swe"]
    assert set(result["knee_learned"]) == {"swf", "swe"}
    assert main([*short, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["phases"] == ["swe"]


@pytest.mark.slow
def test_the_ceiling_is_walked_on_the_evaluation_strides(capsys):
    args = ["train", "--strides", "100", "--eval-strides", "20", "--ceiling-strides", "806"]
    assert main([*args, "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    best = result["best_fixed"]
    assert best["strides_spent"] <= 806 and len(best["action"]) == 3
    assert 3.0 < result["rmse_best_fixed_deg"] < 40.0
    room = result["rmse_naive_deg"] - result["rmse_best_fixed_deg"]
    gain = result["rmse_naive_deg"] - result["rmse_learned_deg"]
    if room > 0:
        assert result["gain_fraction_of_ceiling"] == pytest.approx(gain / room)
        low, high = result["gain_fraction_ci"]
        assert low <= result["gain_fraction_of_ceiling"] <= high
    # One naive and one best-fixed figure: the search's own re-evaluation is labelled as such.
    assert "rmse_naive_deg" not in best and "rmse_deg" not in best
    assert best["search_reevaluation"]["rmse_naive_deg"] > 0
    assert best["final_warmup_strides"] >= 6 and best["day"] == result["day"] == 0
    assert result["policy_action_sd"] >= 0.0
