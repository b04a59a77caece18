"""Shared fixtures: a tiny crossover protocol and its serial run."""

from __future__ import annotations

from pathlib import Path

import pytest

from kneestudy.cli import build_parser

# Import every subcommand module now, outside any captured stream: a module that binds
# ``sys.stderr`` at import time (a default argument) would otherwise keep a stream that a test's
# capture later closes.
build_parser()

REPO = Path(__file__).resolve().parents[2]

#: A tiny blinded crossover: 3 subjects x 2 days x 20 strides (no arm names in its text).
TINY_CROSSOVER = """\
study:
  name: tiny-crossover
  seed: 7
cohort:
  n: 3
learning:
  batch_size: 10
  target_samples: 100
outcome:
  window_strides: 10
protocol:
  kind: blinded_crossover
  days: 2
  strides_per_day: 20
  design: random_balanced
"""


#: The allocation secret of the tiny crossover's runs that must give identical bytes (a run
#: without one draws a fresh secret, so its key, and which code holds which outcomes, differ).
TINY_SECRET = "0123456789abcdef0123456789abcdef"


@pytest.fixture(scope="session")
def tiny_protocol(tmp_path_factory) -> Path:
    """The tiny crossover as a file."""
    path = tmp_path_factory.mktemp("protocol") / "tiny.yaml"
    path.write_text(TINY_CROSSOVER, encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def serial_study(tmp_path_factory, tiny_protocol) -> Path:
    """The tiny crossover run with the serial executor."""
    from kneestudy.protocols import run_study

    out = tmp_path_factory.mktemp("serial") / "study"
    run_study(tiny_protocol, out, executor="serial", allocation_secret=TINY_SECRET)
    return out


def write(tmp_path: Path, text: str, name: str = "p.yaml") -> Path:
    """Write a protocol file."""
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path
