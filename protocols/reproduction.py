"""The shipped study set of the reproduction page (`kneestudy reproduce`).

Three shipped protocols, each run into its own folder under the reproduction folder: the
paper's Table II setting (swing extension), the same cohort and gait noise with all four knee
phases tuned, and the small tuner comparison (all four phases, with the ``best_fixed`` ceiling)
for the tuner ranking.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal


@dataclass(frozen=True, slots=True)
class ReproductionStudy:
    """One study of the set.

    Attributes:
        folder: its folder's name under the reproduction folder.
        protocol: the shipped protocol it runs.
        label: how the page names it.
        role: ``table2`` (a representation comparison) or ``tuners`` (the tuner ranking).
    """

    folder: str
    protocol: str
    label: str
    role: Literal["table2", "tuners"]


REPRODUCTION_SET: tuple[ReproductionStudy, ...] = (
    ReproductionStudy(
        "table2_swe", "reproduce_table2_swe", "swing extension (the paper's setting)", "table2"
    ),
    ReproductionStudy(
        "table2_four_phases", "reproduce_table2_four_phases", "all four phases", "table2"
    ),
    ReproductionStudy("tuners", "tuner_comparison_small", "tuners, all four phases", "tuners"),
)
