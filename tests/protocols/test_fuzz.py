"""Fuzzing: malformed protocols and cohort specs get exit 2 and one line per error, never a
traceback, a hang or a blow-up (``tests/protocols/fuzz.py`` makes the cases, seeded;
``tests/fuzzing.py`` runs and checks them). The fast sets run by default; the full sets are
slow-marked, with other seeds."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest
import yaml

from kneestudy.cohort import CohortSpec
from kneestudy.protocols import shipped_protocols
from tests.fuzzing import Outcome, bounded_memory, check, full_set, run_cli
from tests.protocols.fuzz import cases

#: Cases per document kind: the fast sets, and the full (slow) ones.
N_CASES = 150
N_PROTOCOLS_FULL = full_set(600)
N_SPECS_FULL = full_set(300)

needs_timers = pytest.mark.skipif(not hasattr(signal, "setitimer"), reason="needs POSIX timers")


def _protocols(tmp_path: Path, n_cases: int, seed: int) -> list[Outcome]:
    library = Path(__file__).resolve().parents[2] / "protocols" / "library"
    seeds = [(library / f"{name}.yaml").read_text(encoding="utf-8") for name in shipped_protocols()]
    outcomes = []
    with bounded_memory():
        for k, case in enumerate(cases(seeds, n_cases, seed=seed)):
            path = tmp_path / f"case{k}.yaml"
            path.write_text(case.text, encoding="utf-8", errors="surrogatepass")
            outcomes.append(Outcome(case.mutations, *run_cli(["validate", str(path)])))
            path.unlink()
    return outcomes


def _specs(tmp_path: Path, n_cases: int, seed: int) -> list[Outcome]:
    seed_text = yaml.safe_dump(CohortSpec().to_dict(), sort_keys=False)
    outcomes = []
    with bounded_memory():
        for k, case in enumerate(cases([seed_text], n_cases, seed=seed)):
            path = tmp_path / f"spec{k}.yaml"
            path.write_text(case.text, encoding="utf-8", errors="surrogatepass")
            out = tmp_path / f"cohort{k}.csv"
            argv = ["cohort", "--n", "3", "--seed", "1", "--spec", str(path), "--out", str(out)]
            outcomes.append(Outcome(case.mutations, *run_cli(argv)))
    return outcomes


@needs_timers
def test_malformed_protocols_get_one_line_and_exit_2(tmp_path):
    counts = check(_protocols(tmp_path, N_CASES, seed=20261218))
    assert counts["2"] >= N_CASES // 2  # most mutations make an invalid protocol


@needs_timers
def test_malformed_cohort_specs_get_one_line_and_exit_2(tmp_path):
    counts = check(_specs(tmp_path, N_CASES, seed=20261219))
    assert counts["2"] >= N_CASES // 2


@needs_timers
@pytest.mark.slow
def test_the_full_set_of_malformed_protocols(tmp_path):
    counts = check(_protocols(tmp_path, N_PROTOCOLS_FULL, seed=20261224))
    assert counts["2"] >= N_PROTOCOLS_FULL // 2


@needs_timers
@pytest.mark.slow
def test_the_full_set_of_malformed_cohort_specs(tmp_path):
    counts = check(_specs(tmp_path, N_SPECS_FULL, seed=20261225))
    assert counts["2"] >= N_SPECS_FULL // 2
