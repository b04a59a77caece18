"""The command line's one progress display, on stderr.

On a terminal a bar is redrawn in place by ``tqdm`` (its width follows the terminal's, its rate
is smoothed, and it falls back to ASCII where the terminal lacks the block characters). It shows
three kinds of work:

* a study (``kneestudy run``): the display is :func:`protocols.runner.run_study`'s ``progress``
  callback; it draws the planned strides done, with the jobs done, and off a terminal (a log
  file, CI) writes one plain line per finished job instead (tqdm's redraws would fill a log);
* a training (``kneestudy train``): :meth:`ProgressDisplay.strides` after every learning batch
  (the hook of :func:`learning.session.train_and_evaluate`) draws the learning strides done and
  a note; off a terminal it writes nothing;
* other counted work (``kneestudy walk``'s strides, ``kneestudy power``'s model fits):
  :meth:`ProgressDisplay.count`, on a terminal only.

A blinded study's lines name no job (which job finished when would tell its arms apart).

::

    display = ProgressDisplay()
    run_study(protocol, out, progress=display)
    display.close()
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, TextIO

from tqdm import tqdm

if TYPE_CHECKING:
    from kneestudy.protocols.runner import Progress


def format_duration(seconds: float | None) -> str:
    """``h:mm:ss`` (``--:--`` when unknown)."""
    if seconds is None:
        return "--:--"
    whole = max(0, round(seconds))
    hours, rest = divmod(whole, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}"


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
        self._bar: tqdm | None = None
        self._label = ""

    def __call__(self, event: Progress) -> None:
        """Show a study's progress event (the ``progress`` callback of ``run_study``)."""
        if self.tty:
            self._draw(
                "study",
                event.planned_done,
                event.planned_total,
                unit="stride",
                note=f"jobs {event.jobs_done}/{event.jobs_total}",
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
        if self.tty:
            self._draw(label, done, total, unit="stride", note=note)

    def count(self, done: int, total: int, *, label: str, unit: str) -> None:
        """Show ``done`` of ``total`` units of other work (terminal only), e.g. model fits.

        Args:
            done: units finished so far.
            total: units planned.
            label: what is working (``"power"``).
            unit: the plural of what is counted (``"fits"``).
        """
        if self.tty:
            self._draw(label, done, total, unit=unit.removesuffix("s"))

    def close(self) -> None:
        """End the bar (its line stays, with the final count)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def _draw(self, label: str, done: int, total: int, *, unit: str, note: str = "") -> None:
        if self._bar is None or self._label != label:
            self.close()
            # The first count may come after work already done (a resumed study).
            self._bar = tqdm(
                total=total,
                initial=done,
                desc=label,
                unit=unit,
                file=self.stream,
                dynamic_ncols=True,
                mininterval=0.0,
            )
            self._label = label
        bar = self._bar
        bar.total = total
        if note:
            bar.set_postfix_str(note, refresh=False)
        bar.update(done - bar.n)
        bar.refresh()

    def _write(self, text: str) -> None:
        self.stream.write(text)
        self.stream.flush()
