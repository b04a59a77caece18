"""Lognormal parameters from the moments that anthropometric surveys report.

Surveys such as ANSUR II report the mean, SD and Pearson correlation of the measurements
themselves. A lognormal is specified by the mean and SD of the *logarithms*, so those are
derived here such that the lognormal's own mean, SD and correlation equal the reported ones:

- ``sigma² = ln(1 + (sd / mean)²)`` and ``mu = ln(mean) - sigma² / 2``;
- for two lognormals with log-SDs ``s1, s2`` and log-correlation ``rho``, the correlation of
  the variables is ``(exp(rho s1 s2) - 1) / sqrt((exp(s1²) - 1)(exp(s2²) - 1))``, which is
  inverted for ``rho``.
"""

from __future__ import annotations

import math

import numpy as np


def lognormal_log_params(mean: float, sd: float) -> tuple[float, float]:
    """Return ``(mu, sigma)`` of the logarithm of a lognormal with the given mean and SD.

    Args:
        mean: mean of the variable itself (> 0), in its unit.
        sd: standard deviation of the variable itself (>= 0), in its unit.

    Returns:
        ``(mu, sigma)``: mean and SD of ``ln(variable)``.
    """
    sigma_sq = math.log1p((sd / mean) ** 2)
    return math.log(mean) - sigma_sq / 2.0, math.sqrt(sigma_sq)


def lognormal_log_correlation(correlation: float, sigma_x: float, sigma_y: float) -> float:
    """Return the correlation of the logarithms that gives ``correlation`` between two lognormals.

    Args:
        correlation: wanted Pearson correlation of the two variables themselves.
        sigma_x: SD of ``ln(x)``.
        sigma_y: SD of ``ln(y)``.

    Returns:
        The correlation of ``ln(x)`` and ``ln(y)``; 0 when either variable is constant.

    Raises:
        ValueError: no bivariate lognormal with these log-SDs has that correlation.
    """
    if sigma_x == 0.0 or sigma_y == 0.0:
        return 0.0
    scale = math.sqrt(math.expm1(sigma_x**2) * math.expm1(sigma_y**2))
    argument = 1.0 + correlation * scale
    if argument <= 0.0:
        raise ValueError("correlation is below what a lognormal with these CVs can reach")
    rho = math.log(argument) / (sigma_x * sigma_y)
    if not -1.0 <= rho <= 1.0:
        limit = lognormal_correlation(1.0 if rho > 0 else -1.0, sigma_x, sigma_y)
        raise ValueError(f"a lognormal with these CVs reaches correlations only up to {limit:.3g}")
    return rho


def lognormal_correlation(rho: float, sigma_x: float, sigma_y: float) -> float:
    """Return the correlation of two lognormals whose logarithms have correlation ``rho``."""
    if sigma_x == 0.0 or sigma_y == 0.0:
        return 0.0
    scale = math.sqrt(math.expm1(sigma_x**2) * math.expm1(sigma_y**2))
    return math.expm1(rho * sigma_x * sigma_y) / scale


def bivariate_lognormal(
    z: np.ndarray,
    means: tuple[float, float],
    sds: tuple[float, float],
    correlation: float,
) -> tuple[float, float]:
    """Map two independent standard normals to one draw of a bivariate lognormal.

    Args:
        z: ``(2,)`` independent standard-normal deviates.
        means: means of the two variables themselves.
        sds: SDs of the two variables themselves.
        correlation: Pearson correlation of the two variables themselves.

    Returns:
        The pair ``(x, y)`` in the variables' units.

    Raises:
        ValueError: the correlation cannot be reached (see :func:`lognormal_log_correlation`).
    """
    mu_x, sigma_x = lognormal_log_params(means[0], sds[0])
    mu_y, sigma_y = lognormal_log_params(means[1], sds[1])
    rho = lognormal_log_correlation(correlation, sigma_x, sigma_y)
    log_x = mu_x + sigma_x * z[0]
    log_y = mu_y + sigma_y * (rho * z[0] + math.sqrt(1.0 - rho * rho) * z[1])
    return math.exp(log_x), math.exp(log_y)


def lognormal(z: float, mean: float, sd: float) -> float:
    """Map one standard-normal deviate to a lognormal with the given mean and SD."""
    mu, sigma = lognormal_log_params(mean, sd)
    return math.exp(mu + sigma * z)
