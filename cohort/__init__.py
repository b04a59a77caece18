"""Virtual subject cohorts: who walks in a study.

``generate(CohortSpec(), n, seed=...)`` draws candidates from a population spec, screens them
against its inclusion criteria and returns a ``Cohort`` of ``Subject`` s with the screening
counts. See :mod:`cohort.spec` for the default population and its sources.
"""

if __name__ != "kneestudy.cohort":  # one module, one name (pyproject.toml's package-dir)
    raise ImportError(
        f"import kneestudy.cohort, not {__name__}: cohort/ installs as kneestudy.cohort"
    )

from kneestudy.cohort.cohort import Cohort
from kneestudy.cohort.sampling import generate
from kneestudy.cohort.screening import Screening
from kneestudy.cohort.spec import CohortSpec
from kneestudy.cohort.subject import SegmentParameters, Subject
from kneestudy.infra.errors import InputError

__all__ = [
    "Cohort",
    "CohortSpec",
    "InputError",
    "Screening",
    "SegmentParameters",
    "Subject",
    "generate",
]
