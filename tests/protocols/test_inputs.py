"""Resume binds what the jobs depend on besides the protocol text (protocols/inputs.py): the
cohort the protocol names, a user tuner's module and the package version."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from kneestudy.cli import main
from kneestudy.protocols import inputs
from tests.protocols.conftest import write
from tests.protocols.test_tuners import USER_TUNER

PROTOCOL = """\
study: {name: bound, seed: 5}
cohort: {n: 1, spec: spec.yaml}
learning: {batch_size: 10, target_samples: 100}
outcome: {window_strides: 10}
protocol:
  kind: tuner_comparison
  tuners:
    - {name: naive}
    - {entry_point: "user_tuner:RandomSearch", params: {strides_per_setting: 5}}
  reference: naive
  strides: 10
  eval_strides: 10
"""


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> tuple[Path, Path]:
    """A finished study whose protocol names a cohort spec and a user tuner beside it."""
    folder = tmp_path_factory.mktemp("bound")
    (folder / "spec.yaml").write_text("male_fraction: 0.5\n", encoding="utf-8")
    (folder / "user_tuner.py").write_text(USER_TUNER, encoding="utf-8")
    protocol = write(folder, PROTOCOL)
    assert main(["run", str(protocol), "--out", str(folder / "study"), "--workers", "1"]) == 0
    return protocol, folder / "study"


def _resume(protocol: Path, out: Path, capsys) -> tuple[int, str]:
    code = main(["run", str(protocol), "--out", str(out), "--resume", "--workers", "1"])
    return code, capsys.readouterr().err


def test_the_manifest_records_the_inputs_and_an_unchanged_resume_runs(finished, capsys):
    protocol, out = finished
    recorded = json.loads((out / "manifest.json").read_text())["inputs"]
    assert set(recorded) == {"subjects_sha256", "tuner_modules_sha256", "kneestudy_version"}
    assert list(recorded["tuner_modules_sha256"]) == ["user_tuner:RandomSearch"]
    code, err = _resume(protocol, out, capsys)
    assert code == 0 and err == "2 jobs, 40 strides, 2 already done\n"


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            lambda folder: (folder / "spec.yaml").write_text("male_fraction: 0.0\n"),
            "was run with another cohort (subjects.csv SHA-256 ",
        ),
        (
            lambda folder: (folder / "user_tuner.py").write_text(USER_TUNER + "# edited\n"),
            "was run with another version of the module of tuner 'user_tuner:RandomSearch'",
        ),
    ],
    ids=["cohort spec", "tuner module"],
)
def test_a_resume_after_a_changed_input_is_one_line_naming_it(
    finished, tmp_path, capsys, change, message
):
    protocol, out = finished
    folder = protocol.parent
    before = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    manifest = (out / "manifest.json").read_bytes()
    try:
        change(folder)
        code, err = _resume(protocol, out, capsys)
    finally:
        for name, data in before.items():
            (folder / name).write_bytes(data)
    assert code == 2
    assert err.startswith(f"kneestudy run: error: {out}: {message}")
    assert err.rstrip().endswith("refusing to resume. Restore it or choose another --out")
    assert err.count("\n") == 1
    assert (out / "manifest.json").read_bytes() == manifest  # nothing rewritten


def test_a_resume_under_another_version_is_refused(finished, capsys, monkeypatch):
    protocol, out = finished
    monkeypatch.setattr(inputs, "kneestudy_version", lambda: "99.0")
    code, err = _resume(protocol, out, capsys)
    assert code == 2 and "was run with kneestudy 0.1.0, now 99.0" in err


def test_a_manifest_from_before_the_check_resumes(finished, tmp_path, capsys):
    protocol, out = finished
    manifest = json.loads((out / "manifest.json").read_text())
    old = dict(manifest)
    del old["inputs"]
    try:
        (out / "manifest.json").write_text(json.dumps(old))
        (protocol.parent / "spec.yaml").write_text("male_fraction: 0.5\n")
        code, err = _resume(protocol, out, capsys)
    finally:
        (out / "manifest.json").write_text(json.dumps(manifest))
    assert code == 0 and "2 already done" in err


def test_a_resume_after_two_changes_names_both(finished, capsys, monkeypatch):
    protocol, out = finished
    spec = protocol.parent / "spec.yaml"
    before = spec.read_bytes()
    monkeypatch.setattr(inputs, "kneestudy_version", lambda: "99.0")
    try:
        spec.write_text("male_fraction: 0.0\n")
        code, err = _resume(protocol, out, capsys)
    finally:
        spec.write_bytes(before)
    assert code == 2 and err.count("\n") == 1
    assert "was run with another cohort" in err and "was run with kneestudy 0.1.0, now 99.0" in err
