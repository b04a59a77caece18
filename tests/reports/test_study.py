"""Loading a study folder: typed tables, and one-line errors for each kind of bad input."""

from __future__ import annotations

import hashlib
import json
import shutil

import pandas as pd
import pytest

from kneestudy.cli import main
from kneestudy.infra.errors import InputError
from kneestudy.reports.blinding import unseal
from kneestudy.reports.study import FILES, load_sealed, load_study
from tests.reports.synthetic import pooled_knee_curves, write_study


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    return write_study(
        tmp_path_factory.mktemp("pristine") / "study", "blinded_crossover", seed=2, n_subjects=6
    ).path


@pytest.fixture
def folder(pristine, tmp_path):
    target = tmp_path / "study"
    shutil.copytree(pristine, target)
    return target


def _edit_csv(path, edit):
    """Rewrite a CSV as ``edit(table)`` returns it (cells read as text)."""
    edit(pd.read_csv(path, dtype=str, keep_default_na=False)).to_csv(path, index=False)


def _set(column, value, *, row=None):
    """An edit setting ``column`` to ``value`` in one row (0-based) or in every row."""

    def edit(table):
        values = list(table[column])
        for index in range(len(values)) if row is None else [row]:
            values[index] = value
        return table.assign(**{column: values})

    return edit


def test_loads_typed_tables(folder):
    study = load_study(folder)
    assert study.kind == "blinded_crossover"
    assert study.condition_column == "arm_code"
    assert (
        study.manifest_sha256 == hashlib.sha256((folder / "manifest.json").read_bytes()).hexdigest()
    )
    assert study.cohort_metadata["screening"]["enrolled"] == 6
    sessions = study.sessions
    assert sessions["discontinued"].dtype == bool and sessions["session"].dtype == "int64"
    assert sessions["knee_rmse_deg"].isna().sum() == 1  # the discontinued session
    assert (sessions["discontinuation_reason"] == "").sum() == len(sessions) - 1
    assert set(sessions["discontinuation_reason"]) == {"", "discontinued (reason sealed)"}
    # blinded: only the open files are read; the sealed detail is not there yet
    assert "exploring" not in study.strides.columns and "cost" not in study.strides.columns
    assert study.learning_curves.empty and study.discontinuations is None
    assert not study.unsealed
    # blinded: the open knee curves are per subject, both arm codes pooled
    assert len(study.knee_curves) == 101 * sessions["subject_id"].nunique()
    assert "arm_code" not in study.knee_curves.columns
    sealed = load_sealed(study).knee_curves  # per session, both codes
    assert set(sealed["arm_code"]) == {"A", "B"}
    pooled = pooled_knee_curves(sealed)
    pd.testing.assert_frame_equal(study.knee_curves, pooled, check_dtype=False, rtol=1e-12)
    assert set(study.subjects["role"]) == {"test"} and len(study.test_subject_ids) == 6


def test_pretraining_pool_is_not_in_the_trial(tmp_path):
    study = load_study(
        write_study(tmp_path / "s", "pretrained_vs_scratch", seed=1, n_subjects=4).path
    )
    assert (study.subjects["role"] == "pretrain_pool").sum() == 6
    assert len(study.test_subject_ids) == 4


def test_missing_folder(tmp_path):
    with pytest.raises(InputError, match=r"nowhere: is not a study folder \(no such directory\)$"):
        load_study(tmp_path / "nowhere")


@pytest.mark.parametrize("name", list(FILES.values()))
def test_missing_file(folder, name):
    (folder / name).unlink()
    with pytest.raises(InputError) as caught:
        load_study(folder)
    assert str(caught.value) == (
        f"{folder / name}: is missing; a study folder holds manifest.json, subjects.csv, "
        "sessions.csv, strides.parquet, knee_curves.csv, target_knee.csv "
        "(see protocols/STUDY_FOLDER.md)"
    )


def test_an_open_label_study_needs_its_learning_curves(tmp_path):
    folder = write_study(tmp_path / "s", "step_budget", seed=1, n_subjects=3).path
    (folder / "learning_curves.csv").unlink()
    with pytest.raises(InputError) as caught:
        load_study(folder)
    assert str(caught.value) == (
        f"{folder / 'learning_curves.csv'}: is missing; a study folder holds manifest.json, "
        "subjects.csv, sessions.csv, strides.parquet, knee_curves.csv, target_knee.csv, "
        "learning_curves.csv (see protocols/STUDY_FOLDER.md)"
    )


def test_a_blinded_study_is_read_without_its_sealed_folder(folder):
    shutil.rmtree(folder / "sealed")
    study = load_study(folder)  # nothing under sealed/ is needed, or read, while blinded
    assert len(study.sessions) == 12 and study.learning_curves.empty


def test_unsealing_joins_the_sealed_tables(folder):
    study = load_study(folder)
    key, opened = unseal(study)
    assert key == {"A": "rl", "B": "naive"} and opened.unsealed
    assert (
        study.strides.columns.tolist()
        == opened.strides.columns.tolist()[: len(study.strides.columns)]
    )
    assert opened.strides["exploring"].dtype == bool and len(opened.strides) == len(study.strides)
    assert set(opened.learning_curves["arm_code"]) == {"A"}  # only the agent arm learns
    assert opened.discontinuations["discontinuation_reason"].tolist() == ["repeated falls"]


def test_a_blinded_manifest_must_list_the_sealed_files(folder):
    manifest = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
    del manifest["sealed"]
    (folder / "manifest.json").write_text(json.dumps(manifest), encoding="utf-8")
    with pytest.raises(InputError, match=r"manifest.json: sealed must map each sealed file"):
        load_study(folder)


def test_missing_column(folder):
    _edit_csv(folder / "sessions.csv", lambda t: t.drop(columns=["knee_rmse_deg", "falls"]))
    with pytest.raises(InputError) as caught:
        load_study(folder)
    assert str(caught.value).startswith(
        f"{folder / 'sessions.csv'}: misses column(s) falls, knee_rmse_deg; expected at least "
        "subject_id, session, period, sequence, arm_code, strides, falls, knee_rmse_deg,"
    )


def test_non_numeric_value_names_its_line(folder):
    _edit_csv(folder / "sessions.csv", _set("knee_rmse_deg", "abc", row=2))
    with pytest.raises(InputError) as caught:
        load_study(folder)
    message = f"{folder / 'sessions.csv'}:4: knee_rmse_deg must be a number, got 'abc'"
    assert str(caught.value) == message


def test_bad_boolean_and_bad_integer(folder):
    _edit_csv(folder / "sessions.csv", _set("discontinued", "maybe"))
    with pytest.raises(
        InputError, match=r"csv:2: discontinued must be true or false, got 'maybe'$"
    ):
        load_study(folder)
    _edit_csv(folder / "sessions.csv", _set("discontinued", "false"))
    _edit_csv(folder / "sessions.csv", _set("falls", "1.5"))
    with pytest.raises(InputError, match=r"sessions.csv:2: falls must be an integer, got '1.5'$"):
        load_study(folder)


def test_bad_value_in_subjects_counts_the_comment_header(folder):
    path = folder / "subjects.csv"
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    header = sum(line.startswith("#") for line in lines)
    row = header + 1  # the first subject (0-based index of its line)
    cells = lines[row].split(",")
    cells[2] = "old"  # age_y
    lines[row] = ",".join(cells)
    path.write_text("".join(lines), encoding="utf-8")
    with pytest.raises(InputError) as caught:
        load_study(folder)
    assert str(caught.value) == f"{path}:{header + 2}: age_y must be a number, got 'old'"


def test_unknown_kind_and_invalid_json(folder):
    manifest = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
    manifest["protocol"]["kind"] = "open_label"
    (folder / "manifest.json").write_text(json.dumps(manifest), encoding="utf-8")
    with pytest.raises(InputError) as caught:
        load_study(folder)
    assert str(caught.value) == (
        f"{folder / 'manifest.json'}: protocol.kind must be one of blinded_crossover, "
        "pretrained_vs_scratch, step_budget, representation_comparison, tuner_comparison, "
        "walker_validation, got 'open_label'"
    )
    (folder / "manifest.json").write_text('{"study": ', encoding="utf-8")
    with pytest.raises(
        InputError, match=r"manifest.json:1: is not valid JSON: Expecting value \(column 11\)$"
    ):
        load_study(folder)


def test_sessions_of_unknown_subjects(folder):
    _edit_csv(folder / "sessions.csv", _set("subject_id", "S999"))
    with pytest.raises(
        InputError,
        match=r"sessions.csv: subject_id names subjects that subjects.csv does not list: S999$",
    ):
        load_study(folder)


def test_cli_prints_one_line_and_exits_2(folder, capsys):
    (folder / "target_knee.csv").unlink()
    assert main(["report", str(folder)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith(f"kneestudy report: error: {folder / 'target_knee.csv'}: is missing;")
