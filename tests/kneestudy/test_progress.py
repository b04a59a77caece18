"""Tests of kneestudy/progress.py: the one progress display of ``kneestudy run`` and ``train``
(tqdm on a terminal, plain lines off one)."""

from __future__ import annotations

import io
import sys

from kneestudy.progress import ProgressDisplay, format_duration
from kneestudy.protocols.runner import Progress


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def event(**changes) -> Progress:
    fields = dict(
        jobs_done=1,
        jobs_total=4,
        planned_done=50,
        planned_total=200,
        planned_this_run=50,
        walked=50,
        elapsed_s=10.0,
        job_id="S001-A",
    )
    return Progress(**{**fields, **changes})


def test_a_training_bar_writes_to_the_current_stderr(monkeypatch):
    """The display looks ``sys.stderr`` up when it is made, not at import time."""
    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    display = ProgressDisplay()
    display.strides(5, 10, label="train fourier", note="BE 1")
    display.strides(10, 10, label="train fourier", note="BE 0.5")
    display.close()
    text = terminal.getvalue()
    # tqdm pads a redrawn line with spaces where the line before it was longer (a rate of
    # 9646.51 stride/s after one of 12345.67): padding, not content.
    last = text.rstrip("\n").split("\r")[-1].rstrip(" ")
    assert text.startswith("\rtrain fourier:  50%") and text.endswith("\n")
    assert "5/10" in text and last.startswith("train fourier: 100%")
    assert "10/10" in last and "stride/s" in last and last.endswith(", BE 0.5]")


def test_a_training_is_silent_off_a_terminal():
    stream = io.StringIO()
    display = ProgressDisplay(stream)
    display.strides(5, 10, label="train fourier")
    display.close()
    assert stream.getvalue() == ""


def test_a_study_is_one_redrawn_line_on_a_terminal():
    terminal = Terminal()
    display = ProgressDisplay(terminal)
    display(event())
    display(event(jobs_done=2, planned_done=100, walked=100))
    display.close()
    text = terminal.getvalue()
    assert "\n" not in text[:-1] and text.endswith("\n")  # one line, redrawn with \r
    first, last = text.split("\r")[1], text.rstrip("\n").split("\r")[-1].rstrip(" ")
    assert first.startswith("study:  25%") and "50/200" in first
    assert last.startswith("study:  50%") and "100/200" in last and last.endswith("jobs 2/4]")


def test_a_study_is_one_line_per_job_off_a_terminal():
    stream = io.StringIO()
    display = ProgressDisplay(stream)
    display(event(jobs_done=2, job_id="", planned_done=0, walked=0, elapsed_s=0.0))
    display(event(discontinued=True, reason="3 consecutive falls"))
    display.close()
    assert stream.getvalue() == (
        "4 jobs, 200 strides, 2 already done\n"
        "[1/4] S001-A done (discontinued: 3 consecutive falls); 5.0 strides/s, ETA 0:00:30\n"
    )


def test_durations():
    assert format_duration(None) == "--:--"
    assert format_duration(3725.4) == "1:02:05" and format_duration(-3) == "0:00:00"


def test_a_count_bar_shows_done_total_and_a_rate_on_a_terminal_only():
    terminal = Terminal()
    display = ProgressDisplay(terminal)
    display.count(25, 100, label="power", unit="fits")
    display.close()
    text = terminal.getvalue()
    assert text.startswith("\rpower:  25%") and "25/100" in text and "fit/s" in text
    plain = io.StringIO()
    ProgressDisplay(plain).count(1, 2, label="power", unit="fits")
    assert plain.getvalue() == ""


def test_a_new_kind_of_work_ends_the_last_bar():
    terminal = Terminal()
    display = ProgressDisplay(terminal)
    display.count(1, 2, label="walk", unit="strides")
    display.strides(5, 10, label="train fourier")
    display.close()
    lines = terminal.getvalue().split("\n")
    assert lines[0].split("\r")[-1].startswith("walk:  50%")
    assert lines[1].split("\r")[-1].startswith("train fourier:  50%") and lines[2] == ""
