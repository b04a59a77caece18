"""Fuzzing ``kneestudy run`` on tiny designs: a mutated protocol (``tests/protocols/fuzz.py``)
and an odd ``--out`` either run to the end (exit 0, a report written) or are refused in one line
with exit 2 before anything is walked, never a traceback, a hang or a blow-up, and nothing is
written outside the study folder. The fast set runs by default, the full set is slow-marked."""

from __future__ import annotations

import random
import signal
from pathlib import Path

import pytest

from tests.fuzzing import Outcome, bounded_memory, check, full_set, run_cli
from tests.protocols.conftest import TINY_CROSSOVER
from tests.protocols.fuzz import Case, cases

#: Tiny designs of three kinds (a few strides each), the seeds of the mutations.
TINY_DESIGNS = (
    TINY_CROSSOVER.replace("strides_per_day: 20", "strides_per_day: 10").replace("n: 3", "n: 2"),
    """\
study: {name: tiny-tuners, seed: 3}
cohort: {n: 1}
learning: {batch_size: 10, target_samples: 100}
outcome: {window_strides: 5}
protocol:
  kind: tuner_comparison
  tuners: [{name: naive}, {name: cmaes, params: {strides_per_setting: 5}}]
  reference: naive
  strides: 10
  eval_strides: 5
""",
    """\
study: {name: tiny-budget, seed: 4}
cohort: {n: 1}
learning: {batch_size: 10, target_samples: 100}
outcome: {window_strides: 5}
protocol:
  kind: step_budget
  budgets_strides: [10, 20]
""",
)
#: ``--out`` forms, relative to the case's folder (``{study}``: a finished study's folder).
OUT_FORMS = ("study", "study", "study", "", "{study}/sealed", "{study}", "x" * 300, "a\nb")
N_CASES = 6
N_CASES_FULL = full_set(24)
#: The share of cases that run a valid design (the rest mutate one).
VALID_SHARE = 0.3
#: CPU seconds one run may take (a tiny design walks a few hundred strides).
RUN_TIMEOUT_S = 60.0

needs_timers = pytest.mark.skipif(not hasattr(signal, "setitimer"), reason="needs POSIX timers")


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """A finished tiny study, for the ``--out`` forms that point into one."""
    folder = tmp_path_factory.mktemp("finished")
    protocol = folder / "tiny.yaml"
    protocol.write_text(TINY_DESIGNS[0], encoding="utf-8")
    code, err = run_cli(["run", str(protocol), "--out", str(folder / "study"), "--workers", "1"])
    assert code == 0, err
    return folder / "study"


def _cases(finished: Path, tmp_path: Path, n_cases: int, seed: int) -> list[Outcome]:
    rng = random.Random(seed)
    outcomes, strays = [], []
    with bounded_memory():
        for k, case in enumerate(cases(list(TINY_DESIGNS), n_cases, seed=seed)):
            folder = tmp_path / f"case{k}"
            folder.mkdir()
            protocol = folder / "p.yaml"
            if rng.random() < VALID_SHARE:  # a valid design, reseeded: it must run to the end
                text = rng.choice(TINY_DESIGNS).replace("seed: ", f"seed: {rng.randrange(99)}", 1)
                case = Case(text, ("valid",))
            protocol.write_text(case.text, encoding="utf-8", errors="surrogatepass")
            form = rng.choice(OUT_FORMS)
            out = form.format(study=finished) if "{study}" in form else form and str(folder / form)
            before = {p.name for p in tmp_path.iterdir()}
            argv = ["run", str(protocol), "--out", out, "--workers", "1"]
            code, err = run_cli(argv, timeout_s=RUN_TIMEOUT_S)
            outcomes.append(Outcome((*case.mutations, f"--out {form[:20]!r}"), code, err))
            made = sorted({p.name for p in tmp_path.iterdir()} - before)
            inside = sorted(p.name for p in folder.iterdir())
            if made or not set(inside) <= {"p.yaml", Path(out).name}:
                strays.append((case.mutations, form[:20], made, inside))
    assert not strays, strays[:5]
    return outcomes


@needs_timers
def test_mutated_tiny_designs_run_or_are_refused_in_one_line(finished, tmp_path):
    counts = check(_cases(finished, tmp_path, N_CASES, seed=20261224))
    assert sum(counts.values()) == N_CASES


@needs_timers
@pytest.mark.slow
def test_the_full_set_of_mutated_tiny_designs(finished, tmp_path):
    counts = check(_cases(finished, tmp_path, N_CASES_FULL, seed=20261225))
    assert counts["0"] >= 3 and counts["2"] >= N_CASES_FULL // 3
