"""Tests of cohort files: exact round trips, byte determinism, golden file, read errors."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from kneestudy.cohort import Cohort, CohortSpec, InputError, Subject, generate
from kneestudy.cohort.subject import SUBJECT_FIELDS

RESULTS = Path(__file__).parent / "results"


def test_csv_round_trip_is_exact(tmp_path, small_cohort):
    path = tmp_path / "cohort.csv"
    small_cohort.to_csv(path)
    again = Cohort.from_csv(path)
    assert again == small_cohort
    assert again.screening == small_cohort.screening and again.spec == small_cohort.spec
    assert again.seed == 3
    again.to_csv(tmp_path / "again.csv")
    assert (tmp_path / "again.csv").read_bytes() == path.read_bytes()


def test_yaml_round_trip_is_exact(tmp_path, small_cohort):
    path = tmp_path / "cohort.yaml"
    small_cohort.to_yaml(path)
    again = Cohort.from_yaml(path)
    assert again == small_cohort
    assert [s.mass_kg for s in again] == [s.mass_kg for s in small_cohort]  # bit for bit


def test_custom_spec_survives_the_round_trip(tmp_path):
    spec = CohortSpec.from_dict({"male_fraction": 0.5, "inclusion": {"bmi": {"max": 30.0}}})
    cohort = generate(spec, 5, seed=2)
    cohort.to_csv(tmp_path / "c.csv")
    cohort.to_yaml(tmp_path / "c.yaml")
    assert Cohort.from_csv(tmp_path / "c.csv").spec == spec
    assert Cohort.from_yaml(tmp_path / "c.yaml").spec == spec


def test_cohort_without_screening_round_trips(tmp_path):
    cohort = Cohort([Subject.from_anthropometry(1.7, 70.0, "female")])
    assert cohort.screening.screened == 1 and cohort.seed is None and cohort.spec is None
    cohort.to_csv(tmp_path / "one.csv")
    assert Cohort.from_csv(tmp_path / "one.csv") == cohort


def test_same_seed_gives_byte_identical_csv_other_seed_differs(tmp_path):
    paths = []
    for name, seed in [("a", 4), ("b", 4), ("c", 5)]:
        paths.append(tmp_path / f"{name}.csv")
        generate(CohortSpec(), 40, seed=seed).to_csv(paths[-1])
    a, b, c = (p.read_bytes() for p in paths)
    assert a == b
    assert a != c


def test_pandas_reads_the_table(tmp_path, small_cohort):
    small_cohort.to_csv(tmp_path / "c.csv")
    frame = pd.read_csv(tmp_path / "c.csv", comment="#")
    assert list(frame.columns) == list(SUBJECT_FIELDS)
    assert frame["height_m"].tolist() == [s.height_m for s in small_cohort]
    assert small_cohort.to_frame().loc["S002", "mass_kg"] == small_cohort[1].mass_kg


def test_golden_cohort_is_unchanged(tmp_path):
    # Regenerate (after a reviewed, intended change of the draws) with:
    #   kneestudy cohort --n 3 --seed 1 --out tests/cohort/results/cohort_n3_seed1.csv
    generate(CohortSpec(), 3, seed=1).to_csv(tmp_path / "c.csv")
    golden = (RESULTS / "cohort_n3_seed1.csv").read_text(encoding="utf-8")
    assert (tmp_path / "c.csv").read_text(encoding="utf-8") == golden


def _corrupt(tmp_path, small_cohort, old: str, new: str, count: int = 1) -> Path:
    path = tmp_path / "c.csv"
    small_cohort.to_csv(path)
    text = path.read_text(encoding="utf-8")
    assert old in text
    path.write_text(text.replace(old, new, count), encoding="utf-8")
    return path


def test_csv_errors_name_the_line_and_field(tmp_path, small_cohort):
    first = small_cohort[0]
    path = _corrupt(tmp_path, small_cohort, repr(first.mass_kg), "heavy")
    with pytest.raises(InputError) as caught:
        Cohort.from_csv(path)
    assert str(caught.value) == f"{path}:6: mass_kg must be a number, got 'heavy'"

    path = _corrupt(tmp_path, small_cohort, f"S001,{first.sex}", "S001,other")
    with pytest.raises(InputError) as caught:
        Cohort.from_csv(path)
    assert str(caught.value) == f"{path}:6: sex must be 'female' or 'male', got 'other' (str)"

    path = _corrupt(tmp_path, small_cohort, ",thigh_mass_kg,", ",thigh_mas_kg,")
    with pytest.raises(InputError) as caught:
        Cohort.from_csv(path)
    assert str(caught.value) == (
        f"{path}:5: thigh_mas_kg is not a Subject field; did you mean 'thigh_mass_kg'?"
    )

    path = _corrupt(tmp_path, small_cohort, '"enrolled": 25', '"enrolled": 24')
    with pytest.raises(InputError) as caught:
        Cohort.from_csv(path)
    assert str(caught.value) == (
        f"{path}:3: screening.screened must equal enrolled + excluded = 24 + "
        f"{small_cohort.screening.n_excluded}, got {small_cohort.screening.screened}"
    )


@pytest.mark.parametrize(
    ("old", "new", "line", "message"),
    [
        ("# seed: ", "# seed: " + "9" * 5000 + "0", 2, "digits (at most 20)"),
        ("# spec: {", "# spec: " + "[" * 100_000 + "]" * 100_000 + "{", 4, "nests deeper"),
        ("# seed: ", "# seed: NaN, ", 2, "NaN (not a JSON number)"),
    ],
)
def test_a_csv_header_json_that_would_crash_is_one_line(
    tmp_path, small_cohort, old, new, line, message
):
    """json.loads raised ValueError past the digit limit and RecursionError on deep nesting."""
    path = _corrupt(tmp_path, small_cohort, old, new)
    with pytest.raises(InputError) as caught:
        Cohort.from_csv(path)
    text = str(caught.value)
    assert text.startswith(f"{path}:{line}: ") and message in text and "\n" not in text


def test_yaml_cohort_errors_name_the_line_and_field(tmp_path, small_cohort):
    path = tmp_path / "c.yaml"
    small_cohort.to_yaml(path)
    text = path.read_text(encoding="utf-8").replace(
        f"knee_noise_sd_deg: {small_cohort[1].knee_noise_sd_deg!r}", "knee_noise_sd_deg: -1.0"
    )
    path.write_text(text, encoding="utf-8")
    line = next(
        i for i, row in enumerate(text.splitlines(), start=1) if "knee_noise_sd_deg: -1.0" in row
    )
    with pytest.raises(InputError) as caught:
        Cohort.from_yaml(path)
    assert str(caught.value) == (
        f"{path}:{line}: subjects[1].knee_noise_sd_deg must be >= 0, got -1.0"
    )


def test_missing_cohort_file(tmp_path):
    with pytest.raises(InputError, match=r"nope\.csv: file not found$"):
        Cohort.from_csv(tmp_path / "nope.csv")
