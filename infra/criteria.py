"""How the cohort's inclusion criteria read: a label and a unit for each, and an exclusion's words.

``cohort`` screens candidates on the criteria named in ``cohort.spec.CRITERIA`` and counts the
excluded by criterion name; the cohort's summary (``kneestudy cohort``) and the report's CONSORT
flow (``reports.consort``, which reads the counts from a study folder's ``subjects.csv``) say
those exclusions in words. ``reports`` may not import ``cohort``, so the words live here, in the
leaf both import.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

__all__ = ["CRITERION_LABELS", "criterion_label", "exclusion_reason"]

#: ``(label, unit)`` of each inclusion criterion, by its name in ``cohort.spec.CRITERIA``.
CRITERION_LABELS: Mapping[str, tuple[str, str]] = MappingProxyType(
    {
        "age_y": ("age", "y"),
        "height_m": ("height", "m"),
        "mass_kg": ("mass", "kg"),
        "bmi": ("BMI", "kg/m²"),
    }
)


def criterion_label(name: str) -> tuple[str, str]:
    """``(label, unit)`` of criterion ``name``; an unknown name reads as itself, with no unit."""
    return CRITERION_LABELS.get(name, (name, ""))


def exclusion_reason(name: str, low: float, high: float) -> str:
    """Why a candidate was excluded on criterion ``name`` with inclusion range ``[low, high]``.

    >>> exclusion_reason("age_y", 18, 80)
    'age outside [18, 80] y'
    """
    label, unit = criterion_label(name)
    return f"{label} outside [{low:g}, {high:g}] {unit}".rstrip()
