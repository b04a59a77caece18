"""Protocol validation: each rule's message and line, shipped protocols, malformed files."""

from __future__ import annotations

import contextlib
import copy
import io
import tempfile
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kneestudy.cli import main
from kneestudy.infra.errors import MAX_LISTED, InputError
from kneestudy.protocols import expand, load_protocol, run_study, shipped_protocols
from kneestudy.protocols.kinds.blinded_crossover import BlindedCrossover
from kneestudy.protocols.kinds.step_budget import StepBudget
from kneestudy.protocols.schema import LearningBlock
from kneestudy.protocols.validation import resolve_protocol

from .conftest import write

BASE = """\
study:
  name: demo
  seed: 20261213
cohort:
  n: 2
learning:
  batch_size: 10
outcome:
  window_strides: 10
protocol:
  kind: blinded_crossover
  days: 2
  strides_per_day: 20
"""


def error_of(tmp_path: Path, text: str) -> str:
    path = write(tmp_path, text, "x.yaml")
    with pytest.raises(InputError) as caught:
        load_protocol(path)
    return str(caught.value).replace(str(path), "x.yaml")


def replace_line(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new, 1)


def test_the_base_protocol_is_valid(tmp_path):
    loaded = load_protocol(write(tmp_path, BASE))
    assert isinstance(loaded.settings.protocol, BlindedCrossover)
    assert loaded.settings.learning.gamma == 0.7  # Table I default
    assert loaded.settings.protocol.design == "random_balanced"


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        (
            "  days: 2\n",
            "  days: 3\n",
            "x.yaml:12: protocol.days must be an even integer >= 2, got 3",
        ),
        (
            "  batch_size: 10\n",
            "  batch_size: ten\n",
            "x.yaml:7: learning.batch_size must be an integer, got 'ten' (str)",
        ),
        (
            "  batch_size: 10\n",
            "  batch_size: 10\n  gama: 0.5\n",
            "x.yaml:8: learning.gama is not a known field; did you mean 'gamma'? (expected one "
            "of: representation, n_harmonics, gamma, learning_rate, momentum, batch_size, "
            "target_samples, exploration_sd, phases, safety)",
        ),
        (
            "outcome:\n",
            "outcomes:\n",
            "x.yaml:8: outcomes is not a known field; did you mean 'outcome'? (expected one of: "
            "study, cohort, learning, tuner, outcome, safety, protocol)",
        ),
        (
            "  kind: blinded_crossover\n",
            "  kind: blinded_crosover\n",
            "x.yaml:11: protocol.kind must be 'blinded_crossover' or 'pretrained_vs_scratch' or "
            "'step_budget' or 'representation_comparison' or 'tuner_comparison' or "
            "'walker_validation', got 'blinded_crosover' (str); did you mean 'blinded_crossover'?",
        ),
        (
            "  seed: 20261213\n",
            "",
            "x.yaml:1: study.seed is missing; expected an integer",
        ),
        (
            "  seed: 20261213\n",
            "  seed: -1\n",
            "x.yaml:3: study.seed must be an integer >= 0, got -1",
        ),
        (
            "  n: 2\n",
            "  n: 0\n",
            "x.yaml:5: cohort.n must be an integer in [1, 1000], got 0",
        ),
        (
            "  n: 2\n",
            "  spec: default\n",
            "x.yaml:4: cohort.n is missing; expected an integer (the number of subjects)",
        ),
        (
            "  strides_per_day: 20\n",
            "  strides_per_day: 25\n",
            "x.yaml:13: protocol.strides_per_day must be a multiple of learning.batch_size (10), "
            "got 25",
        ),
        (
            "  window_strides: 10\n",
            "  window_strides: 30\n",
            "x.yaml:13: protocol.strides_per_day must be >= outcome.window_strides (30), got 20",
        ),
        (
            "  batch_size: 10\n",
            "  batch_size: 10\n  gamma: 1\n",
            "x.yaml:8: learning.gamma must be < 1 (a discount factor), got 1.0",
        ),
        (
            "  batch_size: 10\n",
            "  batch_size: 10\n  target_samples: 5\n",
            "x.yaml:8: learning.target_samples must be an integer in [10, 1000000] "
            "(>= batch_size), got 5",
        ),
        (
            "  batch_size: 10\n",
            "  batch_size: 10\n  phases: [swe, knee]\n",
            "x.yaml:8: learning.phases[1] must be one of stf, ste, swf, swe, got 'knee'",
        ),
        (
            "  batch_size: 10\n",
            "  batch_size: 10\n  phases: swe\n",
            "x.yaml:8: learning.phases must be a list of names, got 'swe' (str)",
        ),
        (
            "  n: 2\n",
            "  n: 2\n  overrides: {male_fractoin: 0.5}\n",
            "x.yaml:6: cohort.overrides.male_fractoin is not a known field; did you mean "
            "'male_fraction'? (expected one of: male_fraction, right_side_fraction, body, age, "
            "segments, gait, ankle, inclusion)",
        ),
        (
            "  n: 2\n",
            "  n: 2\n  overrides:\n    population:\n      male_fraction: 2\n",
            "x.yaml:8: cohort.overrides.population.male_fraction must be a fraction in [0, 1] "
            "(a probability), got 2.0",
        ),
        (
            "  n: 2\n",
            "  n: 2\n  overrides: 3\n",
            "x.yaml:6: cohort.overrides must be a mapping of cohort-spec fields, got 3 (int)",
        ),
        (
            "  n: 2\n",
            "  n: 2\n  spec: other.yaml\n  csv: c.csv\n",
            "x.yaml:7: cohort.csv excludes cohort.spec and cohort.overrides; give the cohort "
            "one way",
        ),
        (
            "  days: 2\n",
            "  days: 2\n  days: 4\n",
            "x.yaml:13: protocol.days appears twice; each key may be given once",
        ),
        (
            "  days: 2\n",
            "  days: [2\n",
            "x.yaml:13: invalid YAML: expected ',' or ']', but got ':'",
        ),
        (
            "learning:\n  batch_size: 10\n",
            "learning: 10\n",
            "x.yaml:6: learning must be a mapping of field names to values, got 10 (int)",
        ),
    ],
)
def test_each_rule_names_file_line_field_and_expectation(tmp_path, old, new, expected):
    assert error_of(tmp_path, replace_line(BASE, old, new)) == expected


@pytest.mark.parametrize(
    ("protocol", "expected"),
    [
        (
            "  kind: step_budget\n  budgets: [10, x]\n",
            "x.yaml:12: protocol.budgets[1] must be an integer, got 'x' (str)",
        ),
        (
            "  kind: step_budget\n  budgets: [10, 25]\n",
            "x.yaml:12: protocol.budgets[1] must be a multiple of learning.batch_size (10), got 25",
        ),
        (
            "  kind: step_budget\n  budgets: [10, 10]\n",
            "x.yaml:12: protocol.budgets[1] repeats 10; list each once",
        ),
        (
            "  kind: representation_comparison\n  representations: [fourier, fourier]\n"
            "  strides: 20\n",
            "x.yaml:12: protocol.representations[1] repeats 'fourier'; list each once",
        ),
        (
            "  kind: pretrained_vs_scratch\n  test_subjects: 2\n  budget_strides: 20\n"
            "  pretrain: {pool_size: 3, strides_per_subject: 10}\n  convergence: {window: 10}\n",
            "x.yaml:5: cohort.n must equal protocol.test_subjects + protocol.pretrain.pool_size "
            "= 5 (or be left out), got 2",
        ),
        (
            "  kind: pretrained_vs_scratch\n  test_subjects: 1\n  budget_strides: 20\n"
            "  pretrain: {pool_size: 1, strides_per_subject: 10}\n"
            "  convergence: {window: 30}\n",
            "x.yaml:15: protocol.convergence.window must be <= protocol.budget_strides (20), "
            "got 30",
        ),
        (
            "  kind: pretrained_vs_scratch\n  test_subjects: 1\n  budget_strides: 20\n"
            "  pretrain: {pool_size: 1, strides_per_subject: 10}\n"
            "  convergence: {tolerance: 0}\n",
            "x.yaml:15: protocol.convergence.tolerance must be > 0 (a relative tolerance), got 0.0",
        ),
        (
            "  budgets: [10]\n",
            "x.yaml:10: protocol.kind is missing; expected 'blinded_crossover' or "
            "'pretrained_vs_scratch' or 'step_budget' or 'representation_comparison' or "
            "'tuner_comparison' or 'walker_validation'",
        ),
        (
            "  kind: step_budget\n  days: 2\n",
            "x.yaml:12: protocol.days is not a known field (expected one of: kind, budgets, "
            "eval_strides)",
        ),
    ],
)
def test_kind_specific_rules(tmp_path, protocol, expected):
    head = BASE[: BASE.index("protocol:\n")]
    assert error_of(tmp_path, head + "protocol:\n" + protocol) == expected


def test_missing_blocks_and_empty_files(tmp_path):
    assert error_of(tmp_path, "") == (
        "x.yaml: is empty; expected a protocol with the blocks study, cohort, learning, "
        "tuner, outcome, safety, protocol"
    )
    assert error_of(tmp_path, "- 1\n") == (
        "x.yaml:1: must be a mapping of blocks (study, cohort, learning, tuner, outcome, "
        "safety, protocol), got [1] (list)"
    )
    no_cohort = BASE.replace("cohort:\n  n: 2\n", "")
    assert error_of(tmp_path, no_cohort) == (
        "x.yaml:1: cohort is missing; expected a mapping of fields"
    )


def test_cohort_spec_and_csv_paths_are_relative_to_the_protocol(tmp_path):
    (tmp_path / "spec.yaml").write_text("male_fraction: 0.0\n", encoding="utf-8")
    loaded = load_protocol(write(tmp_path, BASE.replace("  n: 2\n", "  n: 2\n  spec: spec.yaml\n")))
    assert {plan.subject.sex for plan in expand(loaded).subjects} == {"female"}
    message = error_of(tmp_path, BASE.replace("  n: 2\n", "  n: 2\n  spec: nope.yaml\n"))
    assert message == f"x.yaml:6: cohort.spec points to {tmp_path / 'nope.yaml'}: file not found"
    (tmp_path / "bad.yaml").write_text("male_fraction: x\n", encoding="utf-8")
    message = error_of(tmp_path, BASE.replace("  n: 2\n", "  n: 2\n  spec: bad.yaml\n"))
    assert message == (
        f"x.yaml:6: cohort.spec points to {tmp_path / 'bad.yaml'}:1: male_fraction must be a "
        "number, got 'x' (str)"
    )


def test_a_cohort_csv_gives_its_subjects(tmp_path):
    assert main(["cohort", "--n", "3", "--seed", "5", "--out", str(tmp_path / "c.csv")]) == 0
    text = BASE.replace("  n: 2\n", "  csv: c.csv\n")
    design = expand(load_protocol(write(tmp_path, text)))
    assert [p.subject_id for p in design.subjects] == ["S001", "S002", "S003"]
    too_many = BASE.replace("  n: 2\n", "  csv: c.csv\n  n: 5\n")
    with pytest.raises(
        InputError, match=r"p.yaml:6: cohort.n must be <= 3, the subjects in .*c.csv, got 5"
    ):
        expand(load_protocol(write(tmp_path, too_many)))
    missing = BASE.replace("  n: 2\n", "  csv: gone.csv\n")
    with pytest.raises(InputError) as caught:
        expand(load_protocol(write(tmp_path, missing)))
    assert str(caught.value).endswith(
        f"p.yaml:5: cohort.csv points to {tmp_path}/gone.csv: file not found"
    )


@pytest.mark.parametrize("name", shipped_protocols())
def test_each_shipped_protocol_validates(name, capsys):
    assert main(["validate", name]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith(f"protocols/library/{name}.yaml: valid ")
    assert "Jobs: " in printed


def test_the_library_ships_the_eleven_protocols():
    assert set(shipped_protocols()) == {
        "quickstart",
        "reproduce_table2_swe",
        "reproduce_table2_four_phases",
        "blinded_crossover",
        "pretrained_vs_scratch",
        "step_budget",
        "representation_comparison",
        "tuner_comparison",
        "tuner_comparison_small",
        "population_vs_personal",
        "walker_validation",
    }


def test_an_unknown_name_lists_the_shipped_protocols(capsys):
    assert main(["validate", "quickstrat"]) == 2
    assert capsys.readouterr().err == (
        "kneestudy validate: error: quickstrat: no such file, and not a shipped protocol "
        f"(shipped: {', '.join(shipped_protocols())})\n"
    )


def test_step_budget_defaults_validate_together(tmp_path):
    """The default budgets are whole batches of the default batch size."""
    text = BASE[: BASE.index("learning:\n")]
    loaded = load_protocol(write(tmp_path, text + "protocol:\n  kind: step_budget\n"))
    assert isinstance(loaded.settings.protocol, StepBudget)
    assert loaded.settings.learning.batch_size == LearningBlock().batch_size
    assert loaded.settings.protocol.budgets == (200, 500, 1000, 2000, 4000)
    assert loaded.settings.protocol.eval_strides == 100


# ----------------------------------------------------------------------- malformed protocols
VALID = yaml.safe_load(BASE)
#: Fields whose absence is an error.
REQUIRED = [
    ("study",),
    ("cohort",),
    ("protocol",),
    ("study", "name"),
    ("study", "seed"),
    ("protocol", "kind"),
    ("cohort", "n"),
]


def _leaves(data: Any, path: tuple = ()) -> list[tuple]:
    if isinstance(data, dict):
        found = [path] if path else []
        for key, value in data.items():
            found += _leaves(value, (*path, key))
        return found
    return [path]


def _get(data: Any, path: tuple) -> Any:
    for key in path:
        data = data[key]
    return data


def _set(data: Any, path: tuple, value: Any) -> None:
    for key in path[:-1]:
        data = data[key]
    data[path[-1]] = value


LEAVES = _leaves(VALID)
NUMERIC_LEAVES = [p for p in LEAVES if type(_get(VALID, p)) in (int, float)]
WRONG_TYPE_VALUES = st.sampled_from(["abc", [1, 2], {"zz": 1}, True])
WRONG_FOR_TEXT = st.sampled_from([12, [1], {"zz": 1}, 1.5])


@st.composite
def malformed(draw: Any) -> str:
    data = copy.deepcopy(VALID)
    mutation = draw(st.sampled_from(["type", "missing", "range", "unknown", "garbage", "bytes"]))
    if mutation == "type":
        path = draw(st.sampled_from(LEAVES))
        current = _get(data, path)
        if isinstance(current, str):
            value = draw(WRONG_FOR_TEXT)
        elif isinstance(current, dict):
            value = draw(st.sampled_from(["abc", 3, [1]]))
        else:
            value = draw(WRONG_TYPE_VALUES)
        _set(data, path, value)
    elif mutation == "missing":
        path = draw(st.sampled_from(REQUIRED))
        parent = _get(data, path[:-1])
        del parent[path[-1]]
    elif mutation == "range":
        path = draw(st.sampled_from(NUMERIC_LEAVES))
        _set(data, path, draw(st.sampled_from([-1, -0.5, -(10**6)])))
    elif mutation == "unknown":
        blocks = [()] + [p for p in LEAVES if isinstance(_get(data, p), dict)]
        path = draw(st.sampled_from(blocks))
        key = "zz_" + draw(st.text("abcdefghij_", min_size=1, max_size=8))
        target = _get(data, path) if path else data
        target[key] = draw(st.sampled_from([1, "x", None]))
    elif mutation == "garbage":
        return draw(st.text(max_size=200))
    else:
        return "\x00" + draw(st.text(max_size=50))
    return yaml.safe_dump(data, sort_keys=False)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=malformed())
def test_malformed_protocols_give_one_line_per_error_and_exit_code_2(text):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "bad.yaml"
        path.write_text(text, encoding="utf-8", errors="surrogateescape")
        stderr, stdout = io.StringIO(), io.StringIO()
        with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(stdout):
            code = main(["validate", str(path)])
    message = stderr.getvalue()
    assert code == 2, (text, message, stdout.getvalue())
    # One line per error (several blocks may be wrong at once), each naming the file.
    lines = message.splitlines()
    assert message.endswith("\n") and 1 <= len(lines) <= MAX_LISTED + 1, message
    assert all(line.startswith(f"kneestudy validate: error: {path}") for line in lines), message


@given(text=st.binary(max_size=100))
@settings(max_examples=30, deadline=None)
def test_non_utf8_or_random_bytes_never_crash(text):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "bad.yaml"
        path.write_bytes(text)
        stderr = io.StringIO()
        with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
            code = main(["validate", str(path)])
    assert code == 2
    lines = stderr.getvalue().splitlines()  # one line per error
    assert 1 <= len(lines) <= MAX_LISTED + 1
    assert all(line.startswith("kneestudy validate: error: ") for line in lines)


def test_a_self_referencing_alias_is_an_input_error(tmp_path):
    message = error_of(tmp_path, "study: &a [*a]\n")
    assert message.startswith("x.yaml")


def test_a_character_yaml_forbids_is_named_with_its_line(tmp_path):
    text = "study:\n  name: x\x00\n"
    assert error_of(tmp_path, text) == (
        "x.yaml:2: invalid YAML: unacceptable character #x0000: special characters are not allowed"
    )


@pytest.mark.parametrize(
    ("n_subjects", "days", "warned"), [(1, 2, True), (2, 2, False), (3, 2, False), (4, 4, False)]
)
def test_validate_warns_when_the_primary_has_no_degrees_of_freedom(
    tmp_path, capsys, n_subjects, days, warned
):
    text = (Path("protocols/library") / "quickstart.yaml").read_text(encoding="utf-8")
    text = text.replace("  n: 4\n", f"  n: {n_subjects}\n").replace("days: 4", f"days: {days}")
    path = tmp_path / "small.yaml"
    path.write_text(text, encoding="utf-8")
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert ("Warning:" in out) is warned
    # AB and BA (2 subjects over 2 days) balance both periods: the paired t-test has 1 df.
    if warned:
        assert "not estimable" in out and "1 test subject(s) over 2 days" in out


HUGE = """\
study: {name: huge, seed: 1}
cohort: {n: 1000}
learning: {batch_size: 100, target_samples: 1000}
protocol: {kind: blinded_crossover, days: 366, strides_per_day: 100000, design: random_balanced}
"""


def test_a_huge_design_validates_with_its_size_and_is_refused_by_run(tmp_path, capsys):
    path = tmp_path / "huge.yaml"
    path.write_text(HUGE, encoding="utf-8")
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert "36600000000 strides planned (about 16.6 years on one core" in out
    assert "Warning: above the cap of 5,000,000 planned strides" in out
    study = tmp_path / "study"
    assert main(["run", str(path), "--out", str(study)]) == 2
    err = capsys.readouterr().err
    assert "plans 36,600,000,000 strides" in err and "--allow-large" in err
    assert len(err.strip().splitlines()) == 1
    assert not study.exists()  # refused before anything is written
    design = expand(load_protocol(path))
    design.check_size(allow_large=True)  # the flag lets it through
    with pytest.raises(InputError, match="above the cap"):
        design.check_size()


def test_a_shipped_protocol_is_under_the_size_cap():
    from kneestudy.protocols.design import MAX_PLANNED_STRIDES

    for name in shipped_protocols():
        assert expand(load_protocol(name)).planned_strides <= MAX_PLANNED_STRIDES, name


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("name: quickstart", 'name: "a\\ud800"', "study.name holds a lone surrogate"),
        ("spec: default", 'spec: "a\\0b.yaml"', "cohort.spec holds a NUL character"),
        ("window_strides: 50", "window_strides: 50\n  mcid_deg: " + "9" * 400, "integer of 400"),
        ("days: 4", "days: " + "9" * 30, "protocol.days is an integer of 30 digits"),
    ],
)
def test_text_and_numbers_no_field_takes_are_one_line_errors(tmp_path, capsys, old, new, message):
    text = resolve_protocol("quickstart").read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / "p.yaml"
    path.write_text(text.replace(old, new), encoding="utf-8")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_validate_lists_every_error_of_a_file_one_line_each(tmp_path, capsys):
    from kneestudy.cli import main

    path = tmp_path / "bad.yaml"
    path.write_text(
        "study:\n  name: x\n  seed: -3\n  colour: red\ncohort:\n  spec: default\n"
        "learning:\n  batch_size: ten\n  gama: 0.5\nprotocol:\n  kind: blinded_crossover\n"
        "  subjects: 4\n  days: 3\nextra: 1\n",
        encoding="utf-8",
    )
    assert main(["validate", str(path)]) == 2
    lines = capsys.readouterr().err.splitlines()
    prefix = f"kneestudy validate: error: {path}:"
    assert all(line.startswith(prefix) for line in lines)
    found = [line[len(prefix) :] for line in lines]
    assert [int(text.split(":")[0]) for text in found] == [3, 4, 8, 9, 12, 13, 14]
    assert "study.seed must be an integer >= 0, got -3" in found[0]  # range checks still run
    assert "learning.gama is not a known field; did you mean 'gamma'?" in found[3]
    assert "protocol.days must be an even integer >= 2, got 3" in found[5]
    assert "extra is not a known field" in found[6]


def test_every_error_of_a_referenced_spec_is_listed_at_the_line_that_names_it(tmp_path, capsys):
    from kneestudy.cli import main

    spec = tmp_path / "spec.yaml"
    spec.write_text("male_fractio: 0.5\nage_years: {mean: 3}\n", encoding="utf-8")
    path = tmp_path / "p.yaml"
    path.write_text(
        f"study: {{name: x, seed: 1}}\ncohort: {{spec: {spec}, n: 2}}\n"
        "protocol: {kind: blinded_crossover}\n",
        encoding="utf-8",
    )
    assert main(["validate", str(path)]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert lines == [
        f"kneestudy validate: error: {path}:2: cohort.spec points to {spec}:1: male_fractio is "
        "not a known field; did you mean 'male_fraction'? (expected one of: male_fraction, "
        "right_side_fraction, body, age, segments, gait, ankle, inclusion)",
        f"kneestudy validate: error: {path}:2: cohort.spec points to {spec}:2: age_years is not "
        "a known field (expected one of: male_fraction, right_side_fraction, body, age, "
        "segments, gait, ankle, inclusion)",
    ]


COMPARISON_OF = """\
study: {{name: tc, seed: 1}}
cohort: {{n: 2}}
protocol:
  kind: tuner_comparison
  tuners: [{{name: naive}}, {{name: {tuner}}}]
  reference: naive
  strides: 60
  eval_strides: 10
"""


def test_the_batch_rule_binds_only_a_comparison_with_a_batch_learner(tmp_path):
    """harmonic_q updates its weights once per learning.batch_size strides; for the ask/tell
    tuners the batch only sets how often they log, so 60 strides with batches of 100 is fine."""
    assert load_protocol(write(tmp_path, COMPARISON_OF.format(tuner="cmaes"), "a.yaml"))
    with pytest.raises(InputError, match=r"protocol.strides must be a multiple of learning"):
        load_protocol(write(tmp_path, COMPARISON_OF.format(tuner="harmonic_q"), "b.yaml"))


def test_an_ask_tell_comparison_trains_every_stride_of_a_budget_of_part_batches(tmp_path):
    """25 learning strides with batches of 100: every tuner walks all 25 (a short last batch),
    none is cut to whole batches (0 strides)."""
    text = COMPARISON_OF.format(tuner="cmaes").replace("n: 2", "n: 1")
    text = text.replace("strides: 60", "strides: 25").replace("eval_strides: 10", "eval_strides: 5")
    text += "outcome: {window_strides: 5}\n"
    out = tmp_path / "study"
    run_study(write(tmp_path, text, "c.yaml"), out, executor="serial")
    strides = pd.read_parquet(out / "strides.parquet")
    assert strides.groupby(["tuner", "phase"]).size().to_dict() == {
        ("cmaes", "eval"): 5,
        ("cmaes", "train"): 25,
        ("naive", "eval"): 5,
        ("naive", "train"): 25,
    }
