"""The gait search's pieces: its coordinates, its parameter literals and its objective terms."""

from __future__ import annotations

import copy
import math

import pytest

from kneestudy.gait import Walker
from kneestudy.gait.controller import GaitParameters
from kneestudy.gait.metrics import summarise
from kneestudy.gait.tuning import (
    emphasis_cost,
    format_parameters,
    from_vector,
    main,
    parse_parameters,
    to_vector,
)


@pytest.fixture(scope="module")
def summary(default_subject) -> dict:
    return summarise(Walker(default_subject, seed=0, warmup_strides=1).walk(6))


def _inside_every_emphasised_band(summary: dict) -> dict:
    """A summary whose emphasised quantities all sit inside their bands (the oracle)."""
    inside = copy.deepcopy(summary)
    inside["prosthetic_knee"].update(
        stance_peak_deg=10.0, stance_peak_pct=14.0, swing_peak_deg=62.0
    )
    inside["healthy_knee"].update(swing_peak_deg=60.0, stance_peak_deg=15.0)
    inside["swing_foot_scuff_fraction"] = 0.0
    inside["healthy_foot"].update(
        grf_loading_peak_bw=1.2, grf_pushoff_peak_bw=1.15, stance_pct=62.0
    )
    inside["prosthetic_foot"].update(
        grf_loading_peak_bw=1.1, grf_pushoff_peak_bw=1.05, stance_pct=60.0
    )
    return inside


def test_search_coordinates_round_trip():
    base = GaitParameters()
    params = base.with_values(hip_swing_kp=base.hip_swing_kp * 1.3, torso_lean_rad=0.2)
    x = to_vector(params, base)
    assert to_vector(base, base) == pytest.approx(0.0)
    back = from_vector(x, base)
    for name in GaitParameters.names():
        assert getattr(back, name) == pytest.approx(getattr(params, name), rel=1e-12)


def test_a_printed_literal_parses_back_to_four_digits():
    params = GaitParameters().with_values(torso_lean_rad=0.12345678)
    parsed = parse_parameters(format_parameters(params))
    for name in GaitParameters.names():
        assert getattr(parsed, name) == pytest.approx(getattr(params, name), rel=5e-4)
    uncapped = GaitParameters().with_values(healthy_preswing_hip_nm_per_kg=math.inf)
    assert math.isinf(parse_parameters(format_parameters(uncapped)).healthy_preswing_hip_nm_per_kg)


def test_a_partial_literal_keeps_the_other_defaults():
    parsed = parse_parameters("GaitParameters(ankle_stance_rad=-0.05, hip_swing_kp=300)")
    assert parsed == GaitParameters().with_values(ankle_stance_rad=-0.05, hip_swing_kp=300.0)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("GaitParameters(torso_lean_rad=", "not a GaitParameters(...) literal"),
        ("dict(torso_lean_rad=0.2)", "not a GaitParameters(...) literal"),
        ("GaitParameters(0.2)", "keyword arguments"),
        ("GaitParameters(lean=0.2)", "unknown gait parameter 'lean'"),
        ("GaitParameters(torso_lean_rad=0.2, torso_lean_rad=0.3)", "given twice"),
        ("GaitParameters(torso_lean_rad=__import__('os'))", "'torso_lean_rad' is not a number"),
        ("GaitParameters(torso_lean_rad=True)", "'torso_lean_rad' is not a number"),
        ("GaitParameters(torso_lean_rad=-'a')", "'torso_lean_rad' is not a number"),
    ],
)
def test_a_bad_literal_is_refused_by_name(text, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse_parameters(text)


def test_emphasis_is_zero_inside_every_band_and_counts_each_miss(summary):
    inside = _inside_every_emphasised_band(summary)
    assert emphasis_cost(inside) == 0.0
    misses = {
        ("prosthetic_knee", "stance_peak_pct"): 29.0,
        ("prosthetic_knee", "swing_peak_deg"): 74.0,
        ("healthy_knee", "stance_peak_deg"): 5.0,
        ("healthy_foot", "grf_pushoff_peak_bw"): 0.85,
    }
    for (group, key), value in misses.items():
        outside = copy.deepcopy(inside)
        outside[group][key] = value
        assert emphasis_cost(outside) > 1.0, (group, key)
    # The intact side loaded less than the prosthetic one.
    outside = copy.deepcopy(inside)
    outside["prosthetic_foot"]["grf_loading_peak_bw"] = 1.3
    assert emphasis_cost(outside) == pytest.approx(((1.3 - 1.2) / 0.03) ** 2)


def test_the_command_line_refuses_a_bad_start_file_in_one_line(tmp_path, capsys):
    start = tmp_path / "start.txt"
    start.write_text("GaitParameters(lean=0.2)")
    with pytest.raises(SystemExit) as raised:
        main(["--start", str(start), "--iterations", "1"])
    assert raised.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown gait parameter 'lean'" in err
