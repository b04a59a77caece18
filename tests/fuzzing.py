"""The fuzz tests' harness: run one CLI command in-process under a CPU-time limit, and check that
each outcome is a success or one line per error with exit 2, never a traceback, a hang or a
blow-up in memory.

The limits are CPU time (``ITIMER_PROF``), not wall-clock time, so that a loaded machine does
not turn a slow case into a "hang", and the process's peak resident memory (``ru_maxrss``),
which a case that allocated more than :data:`MEMORY_LIMIT_MB` beyond what the process held
when the cases began would raise past both that level and every earlier peak.
"""

from __future__ import annotations

import contextlib
import io
import os
import resource
import signal
import sys
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

from kneestudy.cli import main
from kneestudy.infra.errors import MAX_LISTED

#: The CPU seconds one case may take.
CASE_TIMEOUT_S = 10.0
#: Multiplies the sizes of the full (slow) fuzz sets: ``KNEESTUDY_FUZZ_SCALE=5 pytest -m slow
#: -k full_set`` runs five times as many cases (other cases: the seeds stay, the count grows).
FUZZ_SCALE = float(os.environ.get("KNEESTUDY_FUZZ_SCALE", "1"))
#: The memory a set of cases may add to the process's resident set, MB.
MEMORY_LIMIT_MB = 1024.0


class CaseTimeoutError(Exception):
    """A case used more than its CPU time."""


@dataclass(frozen=True)
class Outcome:
    """One case: what made it, its exit code (or ``"timeout"``, ``"traceback: ..."``), stderr."""

    label: tuple[str, ...]
    code: int | str
    err: str


def full_set(n_cases: int) -> int:
    """The size of a full fuzz set of ``n_cases`` at :data:`FUZZ_SCALE`."""
    return max(1, round(n_cases * FUZZ_SCALE))


def run_cli(argv: list[str], *, timeout_s: float = CASE_TIMEOUT_S) -> tuple[int | str, str]:
    """``main(argv)`` with its output captured: ``(exit code or what went wrong, stderr)``."""

    def expire(signum, frame):
        raise CaseTimeoutError

    # ITIMER_PROF counts the process's CPU time and sends SIGPROF when it runs out.
    previous = signal.signal(signal.SIGPROF, expire)
    signal.setitimer(signal.ITIMER_PROF, timeout_s)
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


def one_line_errors(err: str) -> bool:
    """Whether ``err`` is one ``kneestudy CMD: error: ...`` line per error (at most
    ``MAX_LISTED`` and a count), and nothing else."""
    lines = err.splitlines()
    return (
        err.endswith("\n")
        and 1 <= len(lines) <= MAX_LISTED + 1
        and all(line.startswith("kneestudy ") and ": error: " in line for line in lines)
        and "Traceback" not in err
    )


def problems(outcomes: Sequence[Outcome]) -> list[Outcome]:
    """The outcomes that are neither a success (0) nor a one-line refusal (2)."""
    return [o for o in outcomes if o.code != 0 and (o.code != 2 or not one_line_errors(o.err))]


def check(outcomes: Sequence[Outcome]) -> Counter:
    """Fail on any :func:`problems`; return the count of each exit code."""
    found = problems(outcomes)
    assert not found, [(o.label, o.code, o.err[:300]) for o in found[:5]]
    return Counter(str(o.code) for o in outcomes)


def _rss_mb() -> float:
    with open("/proc/self/statm", encoding="ascii") as handle:
        pages = int(handle.read().split()[1])
    return pages * resource.getpagesize() / 2**20


def _peak_mb() -> float:
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2**20 if sys.platform == "darwin" else peak / 2**10


@contextlib.contextmanager
def bounded_memory(limit_mb: float = MEMORY_LIMIT_MB) -> Iterator[None]:
    """Fail if the cases inside took the process's peak memory ``limit_mb`` past what it held
    when they began (and past every earlier peak)."""
    try:
        start = _rss_mb()
    except OSError:  # no /proc (not Linux): nothing to measure against
        yield
        return
    ceiling = max(_peak_mb(), start + limit_mb)
    yield
    assert _peak_mb() <= ceiling, f"peak memory {_peak_mb():.0f} MB > {ceiling:.0f} MB"
