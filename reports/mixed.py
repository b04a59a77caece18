"""Subject mixed models (sensitivity analyses) with the random-slope rule shared by the reports.

Where the effect of interest can differ between subjects and the design replicates it within
them, a random-intercept model reads that spread as residual noise and its Wald test rejects a
true null far too often: 13% at nominal 5% for a crossover's arm effect and 24% for a
step-budget slope, in simulations with a between-subject SD of the effect equal to the
residual SD (``tests/reports/test_crossover.py``, ``tests/reports/test_budget.py``). So the
models here carry a random slope on that term, and fall back to the random intercept (as
pre-specified, with a note) where the model with the slope cannot be fitted or does not
converge.

No mixed model supplies a primary result: statsmodels' ``MixedLM`` gives Wald z intervals and
tests, which ignore the uncertainty of the estimated variances and reject a true null too often
with few subjects (``tests/reports/size_simulation.py``), and with a handful of subjects its
REML fit often lies on the boundary of the parameter space (a random-effect variance at 0) with
a Hessian that is not positive definite. :func:`fit_problems` names those fits, so that a report
can say its sensitivity analysis is not to be read.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
import statsmodels.formula.api as smf

from kneestudy.reports.results import NOT_ESTIMABLE_ERRORS, fit_warnings

__all__ = ["SubjectFit", "fit_problems", "fit_subject_mixedlm", "problem_note"]


@dataclass(frozen=True)
class SubjectFit:
    """A REML fit grouped by ``subject_id`` (or why there is none).

    Attributes:
        fit: the statsmodels ``MixedLMResults``, ``None`` if not estimable.
        slope: the column with a random slope in the fit, ``None`` for intercept only.
        label: what the slope is called in words (``"arm"`` for the column ``treated``).
        notes: the fallback note and the fit's convergence warnings, for the report.
        error: why no model could be fitted (``fit`` is ``None``).
        problems: what makes the fit unreliable (:func:`fit_problems`), empty when none.
    """

    fit: Any
    slope: str | None
    label: str
    notes: tuple[str, ...]
    error: Exception | None = None
    problems: tuple[str, ...] = ()

    @property
    def effects(self) -> str:
        """The random effects in words, for the method text."""
        if self.slope is None:
            return "random intercept per subject"
        return f"random intercept and {self.label} slope per subject"


#: A random-effect variance below this fraction of the residual variance counts as 0.
BOUNDARY_RATIO = 1e-6


def fit_problems(fit: Any, caught: list[warnings.WarningMessage]) -> tuple[str, ...]:
    """What makes a ``MixedLM`` fit unreliable, in words (empty when nothing does).

    Args:
        fit: a statsmodels ``MixedLMResults``.
        caught: the warnings its fit raised.

    Returns:
        Up to three phrases: the fit lies on the boundary of the parameter space (statsmodels
        says so, or the random-effects covariance has an eigenvalue at 0), its Hessian is not
        positive definite (statsmodels says so, or a fixed effect has no finite standard
        error), it did not converge.
    """
    texts = [str(w.message) for w in caught]
    problems = []
    cov_re = np.atleast_2d(np.asarray(fit.cov_re, dtype=float))
    scale = float(fit.scale) if np.isfinite(fit.scale) and fit.scale > 0 else 1.0
    smallest = float(np.linalg.eigvalsh(cov_re).min()) if cov_re.size else np.inf
    if any("boundary" in t for t in texts) or smallest <= BOUNDARY_RATIO * scale:
        problems.append(
            "lies on the boundary of its parameter space (a random-effect variance estimated at 0)"
        )
    bse = np.asarray(fit.bse_fe, dtype=float)
    if any("not positive definite" in t for t in texts) or not np.all(np.isfinite(bse)):
        problems.append("has a Hessian that is not positive definite")
    if not fit.converged:
        problems.append("did not converge")
    return tuple(problems)


def problem_note(problems: tuple[str, ...]) -> str:
    """The report note for an unreliable fit ("" when ``problems`` is empty)."""
    if not problems:
        return ""
    return (
        "sensitivity only: the mixed model's fit "
        + " and ".join(problems)
        + "; its Wald CI and p-value are unreliable and carry no result"
    )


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


def _unidentifiable(formula: str, data: pd.DataFrame) -> str | None:
    """Why the model has no residual variance to estimate, or ``None``.

    Decided from the design's ranks before any fit: where the fixed effects and the subjects
    leave no residual degree of freedom (e.g. two subjects, each its own sequence, one session
    per period), statsmodels raises or returns a non-converged fit depending on rounding, so the
    answer would not be reproducible.
    """
    try:
        x = smf.mixedlm(formula, data, groups=data["subject_id"]).exog
        z = pd.get_dummies(data["subject_id"]).to_numpy(dtype=float)
        rank = int(np.linalg.matrix_rank(np.hstack([x, z])))
    except NOT_ESTIMABLE_ERRORS:
        return None  # the fit says why
    if len(data) > rank:
        return None
    return (
        f"no residual degree of freedom ({len(data)} sessions, the fixed effects and the "
        f"subjects of rank {rank})"
    )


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
    unidentifiable = _unidentifiable(formula, data)
    if unidentifiable is not None:
        return SubjectFit(None, None, words, (), ValueError(unidentifiable))
    if slope is not None:
        fit, caught, error = _fit(formula, data, f"~{slope}")
        if fit is not None and fit.converged:
            found = tuple(dict.fromkeys(fit_warnings(caught)))
            return SubjectFit(fit, slope, words, found, problems=fit_problems(fit, caught))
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
    problems = fit_problems(fit, caught)
    return SubjectFit(fit, None, words, tuple(dict.fromkeys(notes)), problems=problems)
