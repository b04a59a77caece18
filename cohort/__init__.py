"""Virtual subject cohorts: who walks in a study.

``generate(CohortSpec(), n, seed=...)`` draws candidates from a population spec, screens them
against its inclusion criteria and returns a ``Cohort`` of ``Subject`` s with the screening
counts. See :mod:`cohort.spec` for the default population and its sources.
"""

from cohort.cohort import Cohort
from cohort.sampling import generate
from cohort.screening import Screening
from cohort.spec import CohortSpec
from cohort.subject import SegmentParameters, Subject
from infra.errors import InputError

__all__ = [
    "Cohort",
    "CohortSpec",
    "InputError",
    "Screening",
    "SegmentParameters",
    "Subject",
    "generate",
]
