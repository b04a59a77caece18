"""Results objects: what every analysis returns (estimates, CIs, p-values, method, n).

An analysis returns an :class:`AnalysisResult` holding one or more :class:`Estimate` s (one
row of ``results.json`` each) and the supporting tables it computed (a Kaplan–Meier curve, the
per-budget means). Nothing here prints; ``summary()`` returns text, ``to_frame()`` a table and
``to_dict()`` JSON-safe plain data (NaN and infinities become ``None``).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
import scipy.stats
from statsmodels.tools.sm_exceptions import ConvergenceWarning

#: The keys of one ``results.json`` analysis, in order (see ``reports/__init__.py``).
ESTIMATE_KEYS: tuple[str, ...] = (
    "name",
    "protocol",
    "estimand",
    "contrast",
    "estimate",
    "ci_low",
    "ci_high",
    "p_value",
    "method",
    "n",
    "reason",
)


def json_safe(value: Any) -> Any:
    """Return ``value`` as JSON-ready plain data: NaN/inf → ``None``, numpy scalars → Python.

    Args:
        value: a scalar, mapping, sequence or numpy value.

    Returns:
        The same structure built from ``dict``, ``list``, ``str``, ``int``, ``float``, ``bool``
        and ``None`` only.
    """
    if isinstance(value, Mapping):
        return {str(key): json_safe(item) for key, item in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [json_safe(item) for item in value]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        number = float(value)
        return number if math.isfinite(number) else None
    if value is None or isinstance(value, str):
        return value
    if value is pd.NA or value is pd.NaT:
        return None
    return str(value)


@dataclass(frozen=True, slots=True)
class Estimate:
    """One estimate: a row of ``results.json``.

    Attributes:
        name: identifier unique within a report, e.g. ``arm_effect_mixedlm``.
        protocol: the protocol kind, e.g. ``blinded_crossover``.
        estimand: what is estimated, in words with its unit.
        contrast: the comparison, e.g. ``"B - A"``; a single group's name for one-group
            estimates.
        estimate: the point estimate (unit in ``estimand``).
        ci_low: lower end of the 95% confidence interval (NaN where none).
        ci_high: upper end of the 95% confidence interval (NaN where none).
        p_value: two-sided p-value (NaN where no test).
        method: the statistical method and the library function that computed it.
        n: the number of subjects the estimate rests on.
        reason: why it could not be estimated on these data ("" when it was; then the
            numbers are NaN and ``results.json`` holds ``null`` with this reason).
    """

    name: str
    protocol: str
    estimand: str
    contrast: str
    estimate: float
    ci_low: float = math.nan
    ci_high: float = math.nan
    p_value: float = math.nan
    method: str = ""
    n: int = 0
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Return the ``results.json`` record: :data:`ESTIMATE_KEYS`, JSON-safe (an empty
        ``reason`` as ``null``)."""
        record = {key: getattr(self, key) for key in ESTIMATE_KEYS}
        record["reason"] = self.reason or None
        return json_safe(record)


@dataclass(frozen=True)
class AnalysisResult:
    """The result of one analysis: its estimates plus the tables it computed.

    Attributes:
        title: a heading for the report, e.g. ``"Primary analysis: linear mixed model"``.
        estimates: the estimates, in report order.
        tables: supporting tables by name (written to ``tables/NAME.csv``).
        notes: remarks on the fit (convergence warnings, undefined medians, exclusions).
    """

    title: str
    estimates: tuple[Estimate, ...]
    tables: Mapping[str, pd.DataFrame] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    def __getitem__(self, name: str) -> Estimate:
        """Return the estimate called ``name`` (``KeyError`` if there is none)."""
        for estimate in self.estimates:
            if estimate.name == name:
                return estimate
        raise KeyError(name)

    def to_frame(self) -> pd.DataFrame:
        """Return one row per estimate with the columns :data:`ESTIMATE_KEYS`."""
        return pd.DataFrame(
            [[getattr(e, key) for key in ESTIMATE_KEYS] for e in self.estimates],
            columns=list(ESTIMATE_KEYS),
        )

    def to_dict(self) -> dict[str, Any]:
        """Return ``{"title", "estimates": [...], "notes": [...]}`` as JSON-safe data."""
        return {
            "title": self.title,
            "estimates": [e.to_dict() for e in self.estimates],
            "notes": list(self.notes),
        }

    def summary(self) -> str:
        """Return a text block: the title, one line per estimate, then the notes."""
        lines = [self.title]
        for e in self.estimates:
            ci = "" if math.isnan(e.ci_low) else f" (95% CI {e.ci_low:.4g} to {e.ci_high:.4g})"
            p = "" if math.isnan(e.p_value) else f", {p_text(e.p_value)}"
            lines.append(f"  {e.name}: {e.contrast} = {e.estimate:.4g}{ci}{p}; n = {e.n}")
            lines.append(f"    {e.estimand}; {e.method}")
        lines.extend(f"  note: {note}" for note in self.notes)
        return "\n".join(lines)


def fit_warnings(caught: list[warnings.WarningMessage]) -> tuple[str, ...]:
    """Return the distinct convergence and numerical warnings of a fit as report notes."""
    kinds = (ConvergenceWarning, RuntimeWarning)
    texts = [f"{w.category.__name__}: {w.message}" for w in caught if issubclass(w.category, kinds)]
    return tuple(dict.fromkeys(texts))


def format_p(p_value: float) -> str:
    """Return a p-value as tables print it: ``<0.001`` below 0.001, else 3 decimals."""
    if math.isnan(p_value):
        return ""
    return "<0.001" if p_value < 0.001 else f"{p_value:.3f}"


def p_text(p_value: float) -> str:
    """Return a p-value as sentences print it: ``p < 0.001`` or ``p = 0.042``."""
    text = format_p(p_value)
    return "" if not text else ("p < 0.001" if text == "<0.001" else f"p = {text}")


def estimates_frame(results: list[AnalysisResult]) -> pd.DataFrame:
    """Return every estimate of ``results`` as one table (columns :data:`ESTIMATE_KEYS`)."""
    frames = [result.to_frame() for result in results]
    if not frames:
        return pd.DataFrame(columns=list(ESTIMATE_KEYS))
    return pd.concat(frames, ignore_index=True)


#: Errors of a model fit that mean "these data cannot identify the model" (too few subjects or
#: observations for its terms), not a bug: the analysis is reported as not estimable.
NOT_ESTIMABLE_ERRORS: tuple[type[Exception], ...] = (np.linalg.LinAlgError, ValueError)


def one_sample_t(template: Estimate, values: np.ndarray, *, alpha: float = 0.05) -> Estimate:
    """``template`` with the mean of ``values``, its t ``1 - alpha`` CI and the two-sided p of
    a mean of 0 (``scipy.stats.ttest_1samp``); the caller checks there are enough values."""
    test = scipy.stats.ttest_1samp(values, 0.0)
    ci = test.confidence_interval(confidence_level=1 - alpha)
    return dataclasses.replace(
        template,
        estimate=float(np.mean(values)),
        ci_low=float(ci.low),
        ci_high=float(ci.high),
        p_value=float(test.pvalue),
    )


def not_estimable(estimate: Estimate, reason: str) -> Estimate:
    """``estimate`` with its numbers NaN and ``reason`` saying why (``not estimable (...)``)."""
    nan = math.nan
    return Estimate(
        name=estimate.name,
        protocol=estimate.protocol,
        estimand=estimate.estimand,
        contrast=estimate.contrast,
        estimate=nan,
        ci_low=nan,
        ci_high=nan,
        p_value=nan,
        method=estimate.method,
        n=estimate.n,
        reason=reason,
    )
