"""The command line's one progress display, on stderr.

On a terminal one line is redrawn in place: a bar, counts and a rate. It shows two kinds of work:

* a study (``kneestudy run``): the display is :func:`protocols.runner.run_study`'s ``progress``
  callback; it draws the planned strides done, jobs done, strides/s and the ETA, and off a
  terminal (a log file, CI) writes one plain line per finished job instead;
* other counted work (``kneestudy power``'s model fits): :meth:`ProgressDisplay.count`, on a
  terminal only;
* a training (``kneestudy train``): :meth:`ProgressDisplay.strides` after every learning batch
  (the hook of :func:`learning.session.train_and_evaluate`) draws the learning strides done, the
  strides/s since the display started and a note; off a terminal it writes nothing.

::

    display = ProgressDisplay()
    run_study(protocol, out, progress=display)
    display.close()
"""

from __future__ import annotations

import sys
import time
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    from kneestudy.protocols.runner import Progress

#: Characters of the bar.
BAR_WIDTH = 24


def format_duration(seconds: float | None) -> str:
    """``h:mm:ss`` (``--:--`` when unknown)."""
    if seconds is None:
        return "--:--"
    whole = max(0, round(seconds))
    hours, rest = divmod(whole, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}"


def bar(fraction: float) -> str:
    """The bar of ``fraction`` (0-1) done, :data:`BAR_WIDTH` characters."""
    filled = round(BAR_WIDTH * fraction)
    return "█" * filled + "·" * (BAR_WIDTH - filled)


class ProgressDisplay:
    """Show a study's or a training's progress (see the module docstring).

    Args:
        stream: where to write; default ``sys.stderr`` as it is when the display is made (a
            test or a caller may have replaced it since import).
        tty: force the terminal (``True``) or plain (``False``) form; default: ask ``stream``.
    """

    def __init__(self, stream: TextIO | None = None, *, tty: bool | None = None) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.tty = self.stream.isatty() if tty is None else tty
        self._started = time.perf_counter()
        self._drawn = False

    def __call__(self, event: Progress) -> None:
        """Show a study's progress event (the ``progress`` callback of ``run_study``)."""
        if self.tty:
            fraction = event.planned_done / event.planned_total if event.planned_total else 1.0
            self._redraw(
                f"{bar(fraction)} {100 * fraction:3.0f}%  jobs {event.jobs_done}/"
                f"{event.jobs_total}  {event.strides_per_s:6.1f} strides/s  "
                f"ETA {format_duration(event.eta_s)}"
            )
        elif not event.job_id:
            done = f", {event.jobs_done} already done" if event.jobs_done else ""
            self._write(f"{event.jobs_total} jobs, {event.planned_total} strides{done}\n")
        else:
            note = ""
            if event.discontinued:  # a sealed study's reason is not shown (it is sealed)
                note = f" (discontinued: {event.reason})" if event.reason else " (discontinued)"
            # Which job finished when would tell a blinded study's arms apart.
            which = "a job" if event.blinded else event.job_id
            self._write(
                f"[{event.jobs_done}/{event.jobs_total}] {which} done{note}; "
                f"{event.strides_per_s:.1f} strides/s, ETA {format_duration(event.eta_s)}\n"
            )

    def strides(self, done: int, total: int, *, label: str, note: str = "") -> None:
        """Show a training's progress: ``done`` of ``total`` strides (terminal only).

        Args:
            done: strides walked so far.
            total: strides planned.
            label: what is walking (``"train fourier"``).
            note: the latest numbers worth seeing (``"ΔBE 40% RMSE 5.1 deg"``).
        """
        if not self.tty:
            return
        rate = done / max(time.perf_counter() - self._started, 1e-9)
        fraction = done / total if total else 1.0
        self._redraw(f"{label} {bar(fraction)} {done}/{total} strides {rate:.0f}/s {note}")

    def count(self, done: int, total: int, *, label: str, unit: str) -> None:
        """Show ``done`` of ``total`` units of other work (terminal only), e.g. model fits.

        Args:
            done: units finished so far.
            total: units planned.
            label: what is working (``"power"``).
            unit: the plural of what is counted (``"fits"``).
        """
        if not self.tty:
            return
        elapsed = max(time.perf_counter() - self._started, 1e-9)
        rate = done / elapsed
        eta = (total - done) / rate if rate > 0 else None
        fraction = done / total if total else 1.0
        self._redraw(
            f"{label} {bar(fraction)} {done}/{total} {unit} {rate:.1f}/s ETA {format_duration(eta)}"
        )

    def close(self) -> None:
        """End the redrawn line."""
        if self._drawn:
            self._write("\n")
            self._drawn = False

    def _redraw(self, text: str) -> None:
        # Erase to the end of the line: the new text may be shorter than the last.
        self._write(f"\r{text}\x1b[K")
        self._drawn = True

    def _write(self, text: str) -> None:
        self.stream.write(text)
        self.stream.flush()
