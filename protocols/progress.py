"""Progress display of a running study: a bar on a terminal, plain lines otherwise.

Used as the ``progress`` callback of :func:`protocols.runner.run_study`::

    display = ProgressDisplay(sys.stderr)
    run_study(protocol, out, progress=display)
    display.close()
"""

from __future__ import annotations

import sys
from typing import TextIO

from protocols.runner import Progress

BAR_WIDTH = 24


def format_duration(seconds: float | None) -> str:
    """``h:mm:ss`` (``--:--`` when unknown)."""
    if seconds is None:
        return "--:--"
    whole = max(0, round(seconds))
    hours, rest = divmod(whole, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}"


class ProgressDisplay:
    """Show :class:`~protocols.runner.Progress` updates.

    On a terminal, one line redrawn in place: a bar over the planned strides, jobs done,
    strides/s and the ETA. Otherwise (a log file, CI), one plain line per finished job.

    Args:
        stream: where to write (default ``sys.stderr``).
        tty: force the terminal (``True``) or plain (``False``) form; default: ask ``stream``.
    """

    def __init__(self, stream: TextIO | None = None, *, tty: bool | None = None) -> None:
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self._drawn = False

    def __call__(self, event: Progress) -> None:
        if self.tty:
            self._draw(event)
        else:
            self._line(event)

    def _draw(self, event: Progress) -> None:
        fraction = event.planned_done / event.planned_total if event.planned_total else 1.0
        filled = round(BAR_WIDTH * fraction)
        bar = "█" * filled + "·" * (BAR_WIDTH - filled)
        text = (
            f"\r{bar} {100 * fraction:3.0f}%  jobs {event.jobs_done}/{event.jobs_total}  "
            f"{event.strides_per_s:6.1f} strides/s  ETA {format_duration(event.eta_s)}"
        )
        self.stream.write(text + "\x1b[K")
        self.stream.flush()
        self._drawn = True

    def _line(self, event: Progress) -> None:
        if not event.job_id:
            done = f", {event.jobs_done} already done" if event.jobs_done else ""
            self.stream.write(f"{event.jobs_total} jobs, {event.planned_total} strides{done}\n")
        else:
            note = f" (discontinued: {event.reason})" if event.discontinued else ""
            self.stream.write(
                f"[{event.jobs_done}/{event.jobs_total}] {event.job_id} done{note}; "
                f"{event.strides_per_s:.1f} strides/s, ETA {format_duration(event.eta_s)}\n"
            )
        self.stream.flush()

    def close(self) -> None:
        """End the redrawn line."""
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False
