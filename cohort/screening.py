"""``Screening``: how many candidates were screened, excluded (by criterion) and enrolled.

These are the counts a CONSORT flow diagram starts from.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from kneestudy.cohort.spec import CRITERIA
from kneestudy.infra.errors import InputError


@dataclass(frozen=True, slots=True)
class Screening:
    """Screening counts of one cohort.

    Attributes:
        screened: candidates drawn and screened.
        excluded: candidates excluded, by the first inclusion criterion they failed (keys in
            the order of :data:`cohort.spec.CRITERIA`: ``age_y``, ``height_m``, ``mass_kg``,
            ``bmi``).
        enrolled: candidates enrolled; ``screened == enrolled + sum(excluded.values())``.
    """

    screened: int
    excluded: dict[str, int] = field(default_factory=lambda: dict.fromkeys(CRITERIA, 0))
    enrolled: int = 0

    def __post_init__(self) -> None:
        for name, value in (("screened", self.screened), ("enrolled", self.enrolled)):
            _require_count(name, value)
        for name, value in self.excluded.items():
            _require_count(f"excluded.{name}", value)
        if self.screened != self.enrolled + self.n_excluded:
            raise InputError(
                f"must equal enrolled + excluded = {self.enrolled} + {self.n_excluded}, "
                f"got {self.screened}",
                field="screened",
            )

    @property
    def n_excluded(self) -> int:
        """Total number of candidates excluded."""
        return sum(self.excluded.values())

    @classmethod
    def none(cls, n: int) -> Screening:
        """Return the counts of ``n`` subjects enrolled without screening."""
        return cls(screened=n, excluded=dict.fromkeys(CRITERIA, 0), enrolled=n)

    def to_dict(self) -> dict[str, Any]:
        """Return ``{"screened", "excluded": {...}, "enrolled"}`` as plain data."""
        return {
            "screened": self.screened,
            "excluded": dict(self.excluded),
            "enrolled": self.enrolled,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Screening:
        """Inverse of :meth:`to_dict`.

        Raises:
            InputError: missing or unexpected keys, or counts that do not add up.
        """
        if not isinstance(data, Mapping) or set(data) != {"screened", "excluded", "enrolled"}:
            raise InputError(
                f"must be a mapping with screened, excluded and enrolled, got {data!r}",
                field="screening",
            )
        excluded = data["excluded"]
        if not isinstance(excluded, Mapping) or not all(isinstance(k, str) for k in excluded):
            raise InputError(
                f"must map criterion names to counts, got {excluded!r}", field="excluded"
            )
        return cls(screened=data["screened"], excluded=dict(excluded), enrolled=data["enrolled"])


def _require_count(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise InputError(f"must be a count (an integer >= 0), got {value!r}", field=name)
