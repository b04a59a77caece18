"""Subject mixed models with the pre-specified random-slope rule shared by the reports.

Where the effect of interest can differ between subjects and the design replicates it within
them, a random-intercept model reads that spread as residual noise and its Wald test rejects a
true null far too often: 13% at nominal 5% for a crossover's arm effect and 24% for a
step-budget slope, in simulations with a between-subject SD of the effect equal to the
residual SD (``tests/reports/test_crossover.py``, ``tests/reports/test_budget.py``). So the
models here carry a random slope on that term, and fall back to the random intercept (as
pre-specified, with a note) where the model with the slope cannot be fitted or does not
converge.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import pandas as pd
import statsmodels.formula.api as smf

from reports.results import NOT_ESTIMABLE_ERRORS, fit_warnings

__all__ = ["SubjectFit", "fit_subject_mixedlm"]


@dataclass(frozen=True)
class SubjectFit:
    """A REML fit grouped by ``subject_id`` (or why there is none).

    Attributes:
        fit: the statsmodels ``MixedLMResults``, ``None`` if not estimable.
        slope: the column with a random slope in the fit, ``None`` for intercept only.
        label: what the slope is called in words (``"arm"`` for the column ``treated``).
        notes: the fallback note and the fit's convergence warnings, for the report.
        error: why no model could be fitted (``fit`` is ``None``).
    """

    fit: Any
    slope: str | None
    label: str
    notes: tuple[str, ...]
    error: Exception | None = None

    @property
    def effects(self) -> str:
        """The random effects in words, for the method text."""
        if self.slope is None:
            return "random intercept per subject"
        return f"random intercept and {self.label} slope per subject"


def _fit(
    formula: str, data: pd.DataFrame, re_formula: str | None
) -> tuple[Any, list[warnings.WarningMessage], Exception | None]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            model = smf.mixedlm(formula, data, groups=data["subject_id"], re_formula=re_formula)
            return model.fit(reml=True), list(caught), None
        except NOT_ESTIMABLE_ERRORS as error:
            return None, list(caught), error


def fit_subject_mixedlm(
    formula: str, data: pd.DataFrame, *, slope: str | None, label: str | None = None
) -> SubjectFit:
    """Fit ``formula`` with subject random effects: an intercept, and a slope on ``slope``.

    Args:
        formula: the fixed effects (patsy), e.g. ``"y ~ log2_budget"``.
        data: the rows, with ``subject_id`` and every column the formula and ``slope`` name.
        slope: a numeric column of ``data`` whose effect may vary by subject (``None``: the
            design cannot tell a slope from the residual; intercept only).
        label: the slope in words for notes and methods (default: ``slope``).

    Returns:
        The fit with the slope, or (pre-specified fallback) the random-intercept fit with a
        note saying why; ``fit`` ``None`` and ``error`` set if neither can be fitted.
    """
    words = label or slope or ""
    notes: list[str] = []
    if slope is not None:
        fit, caught, error = _fit(formula, data, f"~{slope}")
        if fit is not None and fit.converged:
            return SubjectFit(fit, slope, words, tuple(dict.fromkeys(fit_warnings(caught))))
        notes.append(
            f"the model with a random {words} slope did not converge; the pre-specified "
            "random-intercept model was fitted instead"
        )
    fit, caught, error = _fit(formula, data, None)
    if fit is None:
        return SubjectFit(None, None, words, tuple(notes), error)
    notes += fit_warnings(caught)
    if not fit.converged:
        notes.append("MixedLM did not report convergence")
    return SubjectFit(fit, None, words, tuple(dict.fromkeys(notes)))
