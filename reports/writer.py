"""The report's writer and the interface of a protocol kind's section of it.

:class:`ReportWriter` collects the report's blocks while it writes figures and tables into the
report folder. Each protocol kind's analysis module (``reports/kinds/blinded_crossover.py``, ...)
gives the
report one :class:`ReportKind`: the kind's title, its pre-specified analysis plan and the
function that adds its results section; :mod:`reports.kinds` registers them by name.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd
from matplotlib.axes import Axes

from kneestudy.infra.errors import InputError
from kneestudy.infra.messages import describe_exception
from kneestudy.reports import figures
from kneestudy.reports.render import Block, Bullets, Image, Paragraph, Table, cell
from kneestudy.reports.results import AnalysisResult, estimates_frame, format_p

if TYPE_CHECKING:
    from kneestudy.reports.study import Study

#: ``section(study, writer, rows, *, seed, key=None)``: add a kind's results section and
#: return its analyses; ``rows`` are the outcome sessions of the test subjects, ``key`` the
#: opened allocation key of an unblinded (sealed) study.
Section = Callable[..., list[AnalysisResult]]
#: The environment variable that makes :meth:`ReportWriter.part` raise (set by the tests).
STRICT_ENV = "KNEESTUDY_REPORT_STRICT"


@dataclass(frozen=True, slots=True)
class ReportKind:
    """What a protocol kind's analysis module gives the report.

    Attributes:
        name: the protocol kind, as ``manifest.json`` names it.
        title: what the kind compares, after its name in the design section.
        plan: the pre-specified analysis, in words.
        section: adds the results section (see :data:`Section`).
        uses_tuner: the kind runs the protocol's ``tuner`` (the design names it).
        condition_figures: the report draws the knee trajectory, the outcomes and the fall
            rates per condition (a kind with many conditions draws its own figures instead;
            the tables stay).
    """

    name: str
    title: str
    plan: str
    section: Section
    uses_tuner: bool = True
    condition_figures: bool = True


class ReportWriter:
    """Collects report blocks while writing figures and tables into the report folder.

    Args:
        folder: the report folder; its ``figures/`` and ``tables/`` are emptied of earlier
            outputs.
        vector_formats: also save every figure in these formats (``"svg"``, ``"pdf"``) beside
            its PNG, which the report shows.
    """

    def __init__(self, folder: Path, *, vector_formats: Sequence[str] = ()) -> None:
        self.folder = folder
        self.vector_formats = tuple(vector_formats)
        for sub in ("figures", "tables"):
            (folder / sub).mkdir(parents=True, exist_ok=True)
        # Stale outputs of an earlier run (an unblinded one) must not survive a blinded run.
        figure_folder = folder / "figures"
        stale_figures = [
            path for kind in figures.FIGURE_FORMATS for path in figure_folder.glob(f"*.{kind}")
        ]
        for stale in [*stale_figures, *(folder / "tables").glob("*.csv")]:
            stale.unlink()
        self.blocks: list[Block] = []
        #: The parts of the report that could not be computed: ``{"part", "reason"}``.
        self.not_estimable: list[dict[str, str]] = []

    @contextlib.contextmanager
    def part(self, name: str) -> Iterator[None]:
        """Write one part of the report (the flow, an analysis, the figures); if it fails on
        these data, say so in the report and go on with the next part.

        A study folder that passed every check can still hold data no analysis was written for
        (every session of one arm discontinued, a reference range for a feature the table
        lacks). The part's failure becomes a "Not estimable" paragraph and an entry of
        :attr:`not_estimable` (``results.json`` lists them), instead of a traceback that would
        lose the other parts. A refusal (:class:`InputError`) still refuses. With the
        environment variable ``KNEESTUDY_REPORT_STRICT=1`` (the test suite's) it raises, so
        that a failure on valid data is never mistaken for odd data.
        """
        try:
            yield
        except InputError:
            raise
        except Exception as error:
            if os.environ.get(STRICT_ENV) == "1":
                raise
            reason = describe_exception(error)
            self.not_estimable.append({"part": name, "reason": reason})
            self.add(
                Paragraph(
                    f"Not estimable: {name} could not be computed on these data ({reason}); the "
                    "report goes on without it."
                )
            )

    def add(self, *blocks: Block) -> None:
        """Append blocks to the report."""
        self.blocks.extend(blocks)

    def take(self) -> list[Block]:
        """The blocks added since the last ``take``."""
        blocks, self.blocks = self.blocks, []
        return blocks

    def figure(self, ax: Axes, name: str, caption: str) -> None:
        """Save ``figures/<name>.png`` (and each vector format) and show the PNG."""
        path = figures.save(ax, self.folder / "figures" / f"{name}.png")
        for kind in self.vector_formats:
            figures.save(ax, self.folder / "figures" / f"{name}.{kind}")
        self.add(Image(path, f"figures/{name}.png", caption))

    def table(
        self, frame: pd.DataFrame, name: str, caption: str = "", *, show: bool = True
    ) -> None:
        """Write ``tables/<name>.csv`` and (``show``) show it."""
        frame.to_csv(self.folder / "tables" / f"{name}.csv", index=frame.index.name is not None)
        if show:
            self.add(Table(frame, caption))

    def results(self, results: list[AnalysisResult], caption: str, *, suffix: str = "") -> None:
        """Write ``analyses{suffix}.csv`` and every supporting table; show the estimates."""
        frame = estimates_frame(results)
        frame.to_csv(self.folder / "tables" / f"analyses{suffix}.csv", index=False)
        self.add(Table(_display(frame), caption))
        notes = [note for r in results for note in r.notes]
        if notes:
            self.add(Bullets(tuple(notes)))
        for result in results:
            for table_name, table in result.tables.items():
                table.to_csv(self.folder / "tables" / f"{table_name}{suffix}.csv", index=False)


def _display(frame: pd.DataFrame) -> pd.DataFrame:
    """The estimates table as the report shows it."""

    def ci(row: pd.Series) -> str:
        if row.get("reason"):
            return f"not estimable ({row['reason']})"
        if pd.isna(row["ci_low"]) or pd.isna(row["ci_high"]):
            return ""
        return f"{cell(float(row['ci_low']))} to {cell(float(row['ci_high']))}"

    def estimate(row: pd.Series) -> object:
        # A number of subjects is a whole count: "7", not "7.00".
        value = row["estimate"]
        if "subjects needed" in str(row["estimand"]) and pd.notna(value) and float(value) >= 0:
            return str(int(value))
        return value

    return pd.DataFrame(
        {
            "analysis": frame["name"],
            "contrast": frame["contrast"],
            "estimate": frame.apply(estimate, axis=1) if len(frame) else [],
            "95% CI": frame.apply(ci, axis=1) if len(frame) else [],
            "p": frame["p_value"].map(format_p),
            "n": frame["n"],
            "estimand": frame["estimand"],
            "method": frame["method"],
        }
    )


def with_arm(
    sessions: pd.DataFrame, study: Study, *, key: Mapping[str, str] | None
) -> pd.DataFrame:
    """Add the ``arm`` column: the condition of an open-label study; in a blinded one the code
    while blinded, the arm name once unblinded (``key``)."""
    if not study.blinded_design:
        return sessions.assign(arm=sessions[study.condition_column])
    arm = sessions["arm_code"] if key is None else sessions["arm_code"].map(key)
    return sessions.assign(arm=arm)


#: The plans' common last sentence: how a discontinued session's outcome counts.
MISSING_OUTCOMES = (
    " The outcome of a discontinued session counts as missing; mixed models use every observed "
    "session, paired analyses the subjects observed under every condition."
)
