"""Fuzzing: malformed protocols and cohort specs get exit 2 and one line per error, never a
traceback or a hang (``tests/protocols/fuzz.py`` makes the cases, seeded)."""

from __future__ import annotations

import contextlib
import io
import signal
from collections import Counter
from pathlib import Path

import pytest
import yaml

from kneestudy.cli import main
from kneestudy.cohort import CohortSpec
from kneestudy.infra.errors import MAX_LISTED
from kneestudy.protocols import shipped_protocols
from tests.protocols.fuzz import cases

#: Cases per document kind in the fast suite, and the CPU seconds one case may take (CPU time,
#: not wall-clock time, so that a loaded machine does not turn a slow case into a "hang").
N_CASES = 150
CASE_TIMEOUT_S = 10.0


class CaseTimeoutError(Exception):
    """A case used more than :data:`CASE_TIMEOUT_S` of CPU time."""


def _run(argv: list[str]) -> tuple[int | str, str]:
    """``main(argv)`` with its output captured: ``(exit code or what went wrong, stderr)``."""

    def expire(signum, frame):
        raise CaseTimeoutError

    # ITIMER_PROF counts the process's CPU time and sends SIGPROF when it runs out.
    previous = signal.signal(signal.SIGPROF, expire)
    signal.setitimer(signal.ITIMER_PROF, CASE_TIMEOUT_S)
    err = io.StringIO()
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            code: int | str = main(argv)
    except CaseTimeoutError:
        code = "timeout"
    except Exception as error:  # what the test reports: the case gave a traceback
        code = f"traceback: {type(error).__name__}: {error}"[:300]
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.signal(signal.SIGPROF, previous)
    return code, err.getvalue()


def _check(outcomes: list[tuple[tuple[str, ...], int | str, str]]) -> Counter:
    problems = []
    for mutations, code, err in outcomes:
        if code == 0:
            continue  # the mutation happened to leave a valid document
        # One line per error (a file may have several, at most MAX_LISTED and a count).
        lines = err.splitlines()
        error_lines = (
            err.endswith("\n")
            and 1 <= len(lines) <= MAX_LISTED + 1
            and all(line.startswith("kneestudy ") and ": error: " in line for line in lines)
        )
        if code != 2 or not error_lines or "Traceback" in err:
            problems.append((mutations, code, err[:300]))
    assert not problems, problems[:5]
    return Counter(str(code) for _, code, _ in outcomes)


@pytest.mark.skipif(not hasattr(signal, "setitimer"), reason="needs POSIX timers")
def test_malformed_protocols_get_one_line_and_exit_2(tmp_path):
    library = Path(__file__).resolve().parents[2] / "protocols" / "library"
    seeds = [(library / f"{name}.yaml").read_text(encoding="utf-8") for name in shipped_protocols()]
    outcomes = []
    for k, case in enumerate(cases(seeds, N_CASES, seed=20261218)):
        path = tmp_path / f"case{k}.yaml"
        path.write_text(case.text, encoding="utf-8", errors="surrogatepass")
        code, err = _run(["validate", str(path)])
        outcomes.append((case.mutations, code, err))
    counts = _check(outcomes)
    assert counts["2"] >= N_CASES // 2  # most mutations make an invalid protocol


@pytest.mark.skipif(not hasattr(signal, "setitimer"), reason="needs POSIX timers")
def test_malformed_cohort_specs_get_one_line_and_exit_2(tmp_path):
    seed_text = yaml.safe_dump(CohortSpec().to_dict(), sort_keys=False)
    outcomes = []
    for k, case in enumerate(cases([seed_text], N_CASES, seed=20261219)):
        path = tmp_path / f"spec{k}.yaml"
        path.write_text(case.text, encoding="utf-8", errors="surrogatepass")
        out = tmp_path / f"cohort{k}.csv"
        code, err = _run(
            ["cohort", "--n", "3", "--seed", "1", "--spec", str(path), "--out", str(out)]
        )
        outcomes.append((case.mutations, code, err))
    counts = _check(outcomes)
    assert counts["2"] >= N_CASES // 2
