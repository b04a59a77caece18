"""``Cohort``: the enrolled subjects with their screening counts, seed and spec."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, overload

import numpy as np

from kneestudy.cohort import files
from kneestudy.cohort.screening import Screening
from kneestudy.cohort.spec import CRITERIA, CohortSpec
from kneestudy.cohort.subject import SEXES, SUBJECT_FIELDS, Subject
from kneestudy.infra.build import build
from kneestudy.infra.criteria import criterion_label, exclusion_reason
from kneestudy.infra.errors import InputError

if TYPE_CHECKING:
    import pandas as pd


class Cohort(Sequence[Subject]):
    """A sequence of enrolled ``Subject`` s, plus how they were screened and drawn.

    ``len(cohort)``, ``cohort[k]`` and ``for subject in cohort`` work as for a tuple. Files
    (:meth:`to_csv`, :meth:`to_yaml`) keep the subjects, the screening counts, the seed and
    the spec, and read back to an equal cohort (see :mod:`cohort.files` for the layout).

    Args:
        subjects: the enrolled subjects, in enrolment order; identifiers must be unique.
        screening: screening counts; ``None`` means enrolled without screening.
        seed: the seed the cohort was drawn with, if any.
        spec: the spec it was drawn from, if any.

    Raises:
        InputError: repeated subject identifiers, or counts that disagree with the subjects.
    """

    __slots__ = ("_screening", "_seed", "_spec", "_subjects")

    def __init__(
        self,
        subjects: Iterable[Subject],
        screening: Screening | None = None,
        *,
        seed: int | None = None,
        spec: CohortSpec | None = None,
    ) -> None:
        self._subjects = tuple(subjects)
        for subject in self._subjects:
            if not isinstance(subject, Subject):
                raise TypeError(f"a Cohort holds Subject objects, got {type(subject).__name__}")
        ids = [subject.subject_id for subject in self._subjects]
        if len(set(ids)) != len(ids):
            repeated = sorted({i for i in ids if ids.count(i) > 1})
            raise InputError(f"must be unique, repeated: {', '.join(repeated)}", field="subject_id")
        self._screening = Screening.none(len(ids)) if screening is None else screening
        if self._screening.enrolled != len(ids):
            raise InputError(
                f"must equal the number of subjects, {len(ids)}, got {self._screening.enrolled}",
                field="screening.enrolled",
            )
        self._seed = seed
        self._spec = spec

    @property
    def subjects(self) -> tuple[Subject, ...]:
        """The enrolled subjects, in enrolment order."""
        return self._subjects

    @property
    def screening(self) -> Screening:
        """Screening counts: screened, excluded by criterion, enrolled."""
        return self._screening

    @property
    def seed(self) -> int | None:
        """The seed the cohort was drawn with (``None`` if not drawn)."""
        return self._seed

    @property
    def spec(self) -> CohortSpec | None:
        """The spec the cohort was drawn from (``None`` if not drawn)."""
        return self._spec

    def __len__(self) -> int:
        return len(self._subjects)

    @overload
    def __getitem__(self, index: int) -> Subject: ...

    @overload
    def __getitem__(self, index: slice) -> tuple[Subject, ...]: ...

    def __getitem__(self, index: int | slice) -> Subject | tuple[Subject, ...]:
        return self._subjects[index]

    def __iter__(self) -> Iterator[Subject]:
        return iter(self._subjects)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Cohort):
            return NotImplemented
        return (
            self._subjects == other._subjects
            and self._screening == other._screening
            and self._seed == other._seed
            and self._spec == other._spec
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return (
            f"Cohort({len(self)} subjects, screened={self._screening.screened}, seed={self._seed})"
        )

    def to_frame(self) -> pd.DataFrame:
        """Return one row per subject, the ``Subject`` fields as columns, ``subject_id`` index."""
        import pandas as pd  # here: a worker that only walks a cohort's subjects never needs it

        frame = pd.DataFrame(
            [[getattr(s, name) for name in SUBJECT_FIELDS] for s in self._subjects],
            columns=list(SUBJECT_FIELDS),
        )
        return frame.set_index("subject_id")

    def summary(self) -> str:
        """Return a text summary: screening counts, then n and mean ± SD by sex.

        Returns:
            Lines for the screening flow and a table of n, height (m), mass (kg),
            BMI (kg/m²) and age (y) as mean ± SD (sample SD) by sex and overall.
        """
        screening = self._screening
        lines = [
            f"Screened {screening.screened}, excluded {screening.n_excluded}, "
            f"enrolled {screening.enrolled}"
            + ("" if self._seed is None else f" (seed {self._seed})")
        ]
        for name, count in screening.excluded.items():
            lines.append(f"  excluded, {self._criterion_text(name)}: {count}")
        header = ("sex", "n", "height (m)", "mass (kg)", "BMI (kg/m²)", "age (y)")
        rows = [header]
        for label, members in [
            *((sex, [s for s in self._subjects if s.sex == sex]) for sex in SEXES),
            ("all", list(self._subjects)),
        ]:
            if not members:
                continue
            rows.append(
                (
                    label,
                    str(len(members)),
                    _mean_sd([s.height_m for s in members], 3),
                    _mean_sd([s.mass_kg for s in members], 1),
                    _mean_sd([s.bmi for s in members], 1),
                    _mean_sd([s.age_y for s in members], 1),
                )
            )
        widths = [max(len(row[i]) for row in rows) for i in range(len(header))]
        lines.append("By sex (mean ± SD):")
        for row in rows:
            cells = [row[0].ljust(widths[0]), row[1].rjust(widths[1])]
            cells += [cell.ljust(width) for cell, width in zip(row[2:], widths[2:], strict=True)]
            lines.append("  " + "  ".join(cells).rstrip())
        return "\n".join(lines)

    def _criterion_text(self, name: str) -> str:
        if self._spec is None or name not in CRITERIA:
            return criterion_label(name)[0]
        criterion = getattr(self._spec.inclusion, name)
        return exclusion_reason(name, criterion.min, criterion.max)

    def _metadata(self) -> dict[str, Any]:
        return {
            "seed": self._seed,
            "screening": self._screening.to_dict(),
            "spec": None if self._spec is None else self._spec.to_dict(),
        }

    @classmethod
    def _from_parts(
        cls,
        subjects: list[Subject],
        metadata: dict[str, Any],
        *,
        source: str,
        lines: dict[str, int],
    ) -> Cohort:
        seed = metadata.get("seed")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
            raise InputError(
                f"must be an integer >= 0 or null, got {seed!r}",
                source=source,
                line=lines.get("seed"),
                field="seed",
            )
        spec_data = metadata.get("spec")
        spec = None
        if spec_data is not None:
            spec = build(CohortSpec, spec_data, path="spec", source=source, lines=lines)
        screening = None
        try:
            if metadata.get("screening") is not None:
                screening = Screening.from_dict(metadata["screening"])
            return cls(subjects, screening, seed=seed, spec=spec)
        except InputError as error:
            field = error.field or ""
            if not field.startswith(("screening", "subject_id")):
                field = f"screening.{field}"
            raise InputError(
                error.message, source=source, line=lines.get(field.split(".")[0]), field=field
            ) from None

    def to_csv(self, path: str | Path) -> None:
        """Write the cohort as a commented CSV (see :mod:`cohort.files`).

        Args:
            path: output file; its folder must exist.

        Raises:
            OSError: the file cannot be written.
        """
        files.write_csv(path, self._subjects, self._metadata())

    @classmethod
    def from_csv(cls, path: str | Path) -> Cohort:
        """Read a cohort CSV written by :meth:`to_csv`.

        Raises:
            InputError: missing file or invalid content, naming file, line and field.
        """
        subjects, metadata, lines = files.read_csv(path)
        return cls._from_parts(subjects, metadata, source=str(path), lines=lines)

    def to_yaml(self, path: str | Path) -> None:
        """Write the cohort as YAML (see :mod:`cohort.files`).

        Raises:
            OSError: the file cannot be written.
        """
        files.write_yaml(path, self._subjects, self._metadata())

    @classmethod
    def from_yaml(cls, path: str | Path) -> Cohort:
        """Read a cohort YAML written by :meth:`to_yaml`.

        Raises:
            InputError: missing file, YAML syntax error or invalid content, naming file, line
                and field.
        """
        subjects, metadata, lines = files.read_yaml(path)
        return cls._from_parts(subjects, metadata, source=str(path), lines=lines)


def _mean_sd(values: list[float], decimals: int) -> str:
    mean = float(np.mean(values))
    if len(values) < 2:
        return f"{mean:.{decimals}f}"
    return f"{mean:.{decimals}f} ± {float(np.std(values, ddof=1)):.{decimals}f}"
