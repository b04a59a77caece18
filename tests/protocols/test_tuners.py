"""Tuners in protocols: a user's tuner beside the protocol file runs in a tuner comparison and a
blinded crossover, bad tuner blocks are one-line errors before anything runs, and executors give
the same bytes with every built-in tuner."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest

from kneestudy.cli import main
from kneestudy.infra import study_folder as contract
from kneestudy.protocols import load_protocol, run_study
from kneestudy.reports.study import load_study
from tests.protocols.conftest import write
from tests.protocols.test_runner import same_files

#: A user's tuner, as a module written beside the protocol file.
USER_TUNER = textwrap.dedent(
    '''\
    """Random search around the best setting so far."""
    from kneestudy.learning.tuners import AskTellTuner


    class RandomSearch(AskTellTuner):
        def __init__(self, *, spread=0.3, **common):
            super().__init__(**common)
            self.spread = spread

        def start(self):
            self.best, self.best_score = self.naive_action(), float("inf")

        def ask(self):
            return self.clip(self.best + self.rng.normal(0.0, self.spread, self.best.shape))

        def tell(self, action, result):
            if result.score_deg < self.best_score:
                self.best, self.best_score = action, result.score_deg

        def recommend(self):
            return self.best
    '''
)

COMPARISON = """\
study: {name: tuners, seed: 24}
cohort: {n: 2}
learning: {batch_size: 10, target_samples: 100}
outcome: {window_strides: 10}
protocol:
  kind: tuner_comparison
  tuners:
    - {name: naive}
    - {entry_point: "user_tuner:RandomSearch", params: {spread: 0.2, strides_per_setting: 5}}
    - {name: cmaes, label: cma, params: {strides_per_setting: 5}}
  reference: naive
  strides: 20
  eval_strides: 10
"""


@pytest.fixture
def user_folder(tmp_path: Path) -> Path:
    (tmp_path / "user_tuner.py").write_text(USER_TUNER, encoding="utf-8")
    return tmp_path


def test_a_user_tuner_runs_through_a_tuner_comparison(user_folder, capsys):
    out = user_folder / "study"
    assert main(["run", str(write(user_folder, COMPARISON)), "--out", str(out)]) == 0
    sessions = pd.read_csv(out / "sessions.csv", keep_default_na=False)
    kind = "tuner_comparison"
    assert list(sessions.columns) == list(
        contract.names((*contract.SESSIONS.columns, *contract.SESSION_CONDITIONS[kind]))
    )
    assert len(sessions) == 6
    assert set(sessions.tuner) == {"naive", "RandomSearch", "cma"}
    assert set(sessions.tuner_name) == {"naive", "user_tuner:RandomSearch", "cmaes"}
    assert (sessions.strides == 30).all() and (sessions.eval_strides == 10).all()
    for _, subject in sessions.groupby("subject_id"):
        assert sorted(subject.order) == [1, 2, 3]
        assert (subject.period == subject.order).all()
        letters = subject.sequence.iloc[0]
        assert sorted(letters) == ["A", "B", "C"]
        assert subject.set_index("session").order.to_dict() == {
            "ABC".index(letter) + 1: position + 1 for position, letter in enumerate(letters)
        }
    strides = pq.read_table(out / "strides.parquet").to_pandas()
    assert set(strides.phase) == {"train", "eval"}
    assert not strides[strides.phase == "eval"].exploring.any()
    # Common random numbers: every tuner's first training stride meets the same gait noise,
    # and the naive tuner walks naive throughout.
    naive = strides[strides.tuner == "naive"]
    assert (naive.swe_stiffness_nm_per_rad.groupby(naive.subject_id).nunique() == 1).all()
    study = load_study(out)
    assert study.kind == kind
    results = json.loads((out / "report" / "results.json").read_text())
    names = {analysis["name"] for analysis in results["analyses"]}
    assert {
        "rmse_naive",
        "paired_RandomSearch_vs_naive",
        "tuner_cma_vs_naive_mixedlm",
        "km_median_cma",
    } <= names
    for name in ("tuner_ranking", "tuner_contrasts", "tuner_learning_curves"):
        assert (out / "report" / "tables" / f"{name}.csv").exists()


def test_a_user_tuner_runs_through_a_blinded_crossover(user_folder):
    text = """\
study: {name: crossover-user, seed: 25}
cohort: {n: 2}
learning: {batch_size: 10, target_samples: 100}
outcome: {window_strides: 10}
tuner: {entry_point: "user_tuner:RandomSearch", params: {spread: 0.2}}
protocol: {kind: blinded_crossover, days: 2, strides_per_day: 20}
"""
    out = user_folder / "study"
    run_study(load_protocol(write(user_folder, text)), out, executor="serial")
    key = json.loads((out / "sealed" / "allocation_key.json").read_text())
    tuned = next(code for code in "AB" if key[code] == "rl")
    detail = pq.read_table(out / "sealed" / "strides_detail.parquet").to_pandas()
    tuned_rows = detail[detail.arm_code == tuned]
    naive_rows = detail[detail.arm_code != tuned]
    assert tuned_rows.swe_stiffness_nm_per_rad.nunique() > 1
    assert naive_rows.swe_stiffness_nm_per_rad.nunique() == len(naive_rows.subject_id.unique())
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["protocol"]["settings"]["tuner"]["entry_point"] == "user_tuner:RandomSearch"


@pytest.mark.parametrize(
    ("tuner", "expected"),
    [
        ("{name: cmaess}", "tuner.name must be one of harmonic_q, naive"),
        ("{entry_point: 'nowhere_xyz:T'}", "no module named 'nowhere_xyz'"),
        ("{entry_point: 'user_tuner:Nope'}", "module user_tuner has no attribute 'Nope'"),
        ("{entry_point: 'json:JSONDecoder'}", "is not a tuner: it lacks fit, evaluate"),
        ("{entry_point: 'user_tuner:RandomSearch', params: {spraed: 1}}", "tuner.params.spraed"),
        ("{name: cmaes, params: {sigma0: 3}}", "tuner.params.sigma0 must be in (0, 1]"),
        ("{name: cmaes, params: {phases: [swf]}}", "is set by the protocol"),
        ("{name: cmaes, entry_point: 'user_tuner:RandomSearch'}", "not both"),
        ("{name: cmaes, params: 3}", "tuner.params must be a mapping"),
    ],
)
def test_bad_tuner_blocks_are_one_line_errors_before_anything_runs(
    user_folder, capsys, tuner, expected
):
    text = f"""\
study: {{name: bad, seed: 1}}
cohort: {{n: 2}}
learning: {{batch_size: 10}}
tuner: {tuner}
protocol: {{kind: blinded_crossover, days: 2, strides_per_day: 50}}
"""
    out = user_folder / "never"
    assert main(["run", str(write(user_folder, text)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") == 1, err
    assert ":5:" in err or ":4:" in err  # located at the tuner block's line
    assert not out.exists()


def test_kinds_that_need_the_agent_refuse_other_tuners(tmp_path, capsys):
    text = """\
study: {name: reps, seed: 1}
cohort: {n: 2}
learning: {batch_size: 10}
tuner: {name: cmaes}
protocol: {kind: representation_comparison, strides: 20}
"""
    assert main(["validate", str(write(tmp_path, text))]) == 2
    assert "tuner must be harmonic_q for a representation_comparison" in capsys.readouterr().err


def test_comparison_blocks_are_checked(tmp_path, capsys):
    text = COMPARISON.replace("reference: naive", "reference: nobody")
    assert main(["validate", str(write(tmp_path, text))]) == 2
    assert "protocol.reference must be one of the tuners' labels" in capsys.readouterr().err
    twice = COMPARISON.replace("{name: cmaes, label: cma,", "{name: naive,")
    assert main(["validate", str(write(tmp_path, twice))]) == 2
    assert "repeats the label 'naive'" in capsys.readouterr().err


EVERY_BUILTIN = """\
study: {name: builtins, seed: 26}
cohort: {n: 2}
learning: {batch_size: 10, target_samples: 100}
outcome: {window_strides: 10}
protocol:
  kind: tuner_comparison
  tuners:
    - {name: naive}
    - {name: fixed, params: {action: [0.2, 0.1, 0.0]}}
    - {name: harmonic_q}
    - {name: harmonic_q, label: harmonic_time, params: {representation: time}}
    - {name: cmaes, params: {strides_per_setting: 5}}
    - {name: bayesopt, params: {n_initial: 2, strides_per_setting: 5}}
    - {name: expert_rules, params: {strides_per_setting: 5}}
    - {name: best_fixed, params: {search_strides: 806}}
  strides: 20
  eval_strides: 10
"""


@pytest.mark.slow
def test_serial_and_process_give_identical_bytes_with_every_builtin(tmp_path):
    pytest.importorskip("bayes_opt")
    protocol = write(tmp_path, EVERY_BUILTIN)
    run_study(load_protocol(protocol), tmp_path / "serial", executor="serial")
    run_study(load_protocol(protocol), tmp_path / "process", executor="process", workers=2)
    open_label = (
        "subjects.csv",
        "sessions.csv",
        "strides.parquet",
        "knee_curves.csv",
        "target_knee.csv",
        "learning_curves.csv",
    )
    assert same_files(tmp_path / "serial", tmp_path / "process", open_label) == []
    sessions = pd.read_csv(tmp_path / "serial" / "sessions.csv", keep_default_na=False)
    assert len(sessions) == 16 and not sessions.discontinued.any(), sessions


FOUR_PHASES = """\
study: {name: four-phases, seed: 27}
cohort: {n: 1}
learning: {batch_size: 10, target_samples: 100, phases: [stf, ste, swf, swe]}
outcome: {window_strides: 10}
protocol:
  kind: tuner_comparison
  tuners:
    - {name: naive}
    - {name: harmonic_q}
    - {name: cmaes, params: {strides_per_setting: 5}}
    - {name: expert_rules, params: {strides_per_setting: 5}}
  strides: 20
  eval_strides: 10
"""


def test_a_tuner_comparison_tunes_all_four_phases(tmp_path):
    run_study(load_protocol(write(tmp_path, FOUR_PHASES)), tmp_path / "study", executor="serial")
    sessions = pd.read_csv(tmp_path / "study" / "sessions.csv", keep_default_na=False)
    assert len(sessions) == 4 and not sessions.discontinued.any(), sessions
    strides = pd.read_parquet(tmp_path / "study" / "strides.parquet")
    assert len(strides) > 0


# ---------------------------------------------------------------------------- the README
def _readme_tuner_example() -> str:
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    section = readme[readme.index("### Write your own tuner") :]
    start = section.index("```python\n") + len("```python\n")
    return section[start : section.index("```", start)]


def test_the_readme_tuner_example_runs_and_plugs_into_a_protocol(tmp_path, capsys):
    code = _readme_tuner_example()
    assert 20 <= len(code.strip().splitlines()) <= 45
    (tmp_path / "random_search.py").write_text(code, encoding="utf-8")
    done = subprocess.run(
        [sys.executable, "random_search.py"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "TunerDiagnostics(tuner='RandomSearch', iterations=2, strides=200" in done.stdout
    protocol = COMPARISON.replace('"user_tuner:RandomSearch"', '"random_search:RandomSearch"')
    assert main(["validate", str(write(tmp_path, protocol))]) == 0
    assert "RandomSearch" in capsys.readouterr().out


PRETRAINED = """\
study: {name: pvs-cmaes, seed: 11}
cohort: {n: 4}
learning: {batch_size: 10, target_samples: 100}
outcome: {window_strides: 10}
tuner: {name: cmaes, params: {strides_per_setting: 2}}
protocol:
  kind: pretrained_vs_scratch
  test_subjects: 2
  budget_strides: 20
  pretrain: {pool_size: 2, strides_per_subject: 10}
  convergence: {window: 5}
"""


def test_pretrained_vs_scratch_continues_a_saved_ask_tell_tuner(tmp_path):
    out = tmp_path / "study"
    run_study(load_protocol(write(tmp_path, PRETRAINED)), out, executor="serial")
    sessions = pd.read_csv(out / "sessions.csv", keep_default_na=False)
    assert set(sessions.init) == {"pretrained", "scratch"}
    walked = sessions[~sessions.discontinued]
    assert len(walked) >= 2, sessions
    strides = pq.read_table(out / "strides.parquet").to_pandas()
    # the scratch run starts CMA-ES at naive; the pretrained one from the pool's search
    first = strides[strides.stride == 0].set_index(["subject_id", "init"])
    for subject in walked.subject_id.unique():
        if {(subject, "pretrained"), (subject, "scratch")} <= set(first.index):
            pretrained = first.loc[(subject, "pretrained"), "swe_stiffness_nm_per_rad"]
            scratch = first.loc[(subject, "scratch"), "swe_stiffness_nm_per_rad"]
            assert pretrained != scratch


def test_pretrained_vs_scratch_refuses_a_tuner_that_cannot_be_saved(tmp_path, capsys):
    text = PRETRAINED.replace("{name: cmaes, params: {strides_per_setting: 2}}", "{name: sb3}")
    text = text.replace("{name: sb3}", "{name: best_fixed}")
    assert main(["validate", str(write(tmp_path, text))]) == 2
    err = capsys.readouterr().err
    assert "tuner 'best_fixed' cannot be saved and reloaded" in err and err.count("\n") == 1
