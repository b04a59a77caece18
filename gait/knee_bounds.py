"""The prosthetic knee's parameter bounds, and the published clinical settings behind them.

Three tables in ``gait/data/`` (described in ``gait/data/README.md``):

* ``knee_impedance_sources.csv``: each source's citation, table, population and caveats;
* ``knee_impedance_settings.csv``: the per-phase impedance settings those sources publish for
  powered knees in level walking (converted to N·m/rad and N·m·s/rad, what was printed kept);
* ``knee_parameter_bounds.csv``: per phase and parameter the range a tuner may choose in, for a
  user of :data:`BOUNDS_REFERENCE_MASS_KG` (stiffness and damping scale with body mass), with
  the basis of each side: ``published`` (the side of the published settings' envelope),
  ``safety`` (measured: beyond it the walker falls), ``physical`` or ``project`` (a project
  choice, its reason in the row's note).

A tuned setting on a ``published``, ``safety`` or ``physical`` bound says where clinical
practice or the body stops it; one on a ``project`` bound says that the project's choice caps
what a study reports (:func:`bound_basis`, which the ceiling's report uses).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from functools import cache
from importlib import resources

__all__ = [
    "BASES",
    "BOUNDS_REFERENCE_MASS_KG",
    "PARAMETERS",
    "ParameterBound",
    "PublishedSetting",
    "bound_basis",
    "parameter_bounds",
    "published_envelope",
    "published_settings",
    "sources",
]

#: Body mass for which ``knee_parameter_bounds.csv`` states stiffness and damping, kg. The
#: published settings come without their users' masses and are compared as if for this mass.
BOUNDS_REFERENCE_MASS_KG = 75.0
#: Body mass this project assumes for the OSL example's impedance, kg (the library gives none).
OSL_REFERENCE_MASS_KG = 60.0
#: The three impedance parameters of a phase, as ``gait.KneeImpedance`` names them.
PARAMETERS: tuple[str, ...] = ("stiffness_nm_per_rad", "equilibrium_deg", "damping_nms_per_rad")
#: What a bound's side may rest on.
BASES: tuple[str, ...] = ("published", "safety", "physical", "project")
_PHASES = ("stf", "ste", "swf", "swe")


@dataclass(frozen=True, slots=True)
class PublishedSetting:
    """One published per-phase knee setting (a row of ``knee_impedance_settings.csv``).

    Attributes:
        source_id: the source (a row of ``knee_impedance_sources.csv``).
        phase: the project's phase it maps to.
        source_phase: the source's own name for the phase.
        speed_km_h: walking speed it was tuned for, km/h (NaN when not given).
        stiffness_nm_per_rad, equilibrium_deg, damping_nms_per_rad: the setting.
        printed: the values as the source printed them.
    """

    source_id: str
    phase: str
    source_phase: str
    speed_km_h: float
    stiffness_nm_per_rad: float
    equilibrium_deg: float
    damping_nms_per_rad: float
    printed: str


@dataclass(frozen=True, slots=True)
class ParameterBound:
    """The range of one parameter of one phase (a row of ``knee_parameter_bounds.csv``).

    Attributes:
        phase: the knee phase.
        parameter: one of :data:`PARAMETERS`.
        low, high: the range, N·m/rad, deg or N·m·s/rad (stiffness and damping for a
            :data:`BOUNDS_REFERENCE_MASS_KG` user).
        low_basis, high_basis: what each side rests on (one of :data:`BASES`).
        note: the reason and the source of each side.
    """

    phase: str
    parameter: str
    low: float
    high: float
    low_basis: str
    high_basis: str
    note: str


def _rows(name: str) -> list[dict[str, str]]:
    text = resources.files("kneestudy.gait").joinpath(f"data/{name}").read_text("utf-8")
    return list(csv.DictReader(io.StringIO(text)))


def _float(text: str) -> float:
    return float(text) if text.strip() else math.nan


@cache
def sources() -> dict[str, dict[str, str]]:
    """``knee_impedance_sources.csv`` by ``source_id``."""
    return {row["source_id"]: row for row in _rows("knee_impedance_sources.csv")}


@cache
def published_settings() -> tuple[PublishedSetting, ...]:
    """Every row of ``knee_impedance_settings.csv``, in file order.

    Raises:
        ValueError: a row names an unknown source or phase.
    """
    known = sources()
    settings = []
    for row in _rows("knee_impedance_settings.csv"):
        if row["source_id"] not in known or row["phase"] not in _PHASES:
            raise ValueError(
                f"knee_impedance_settings.csv: unknown source or phase in {row['source_id']!r}, "
                f"{row['phase']!r}"
            )
        settings.append(
            PublishedSetting(
                source_id=row["source_id"],
                phase=row["phase"],
                source_phase=row["source_phase"],
                speed_km_h=_float(row["speed_km_h"]),
                stiffness_nm_per_rad=float(row["stiffness_nm_per_rad"]),
                equilibrium_deg=float(row["equilibrium_deg"]),
                damping_nms_per_rad=float(row["damping_nms_per_rad"]),
                printed=row["printed"],
            )
        )
    return tuple(settings)


@cache
def parameter_bounds() -> dict[tuple[str, str], ParameterBound]:
    """``knee_parameter_bounds.csv`` by ``(phase, parameter)``: every phase and parameter once.

    Raises:
        ValueError: a missing or repeated row, an unknown basis, or ``low >= high``.
    """
    bounds: dict[tuple[str, str], ParameterBound] = {}
    for row in _rows("knee_parameter_bounds.csv"):
        bound = ParameterBound(
            phase=row["phase"],
            parameter=row["parameter"],
            low=float(row["low"]),
            high=float(row["high"]),
            low_basis=row["low_basis"],
            high_basis=row["high_basis"],
            note=row["note"],
        )
        key = (bound.phase, bound.parameter)
        if key in bounds or bound.phase not in _PHASES or bound.parameter not in PARAMETERS:
            raise ValueError(f"knee_parameter_bounds.csv: unknown or repeated row {key}")
        if not {bound.low_basis, bound.high_basis} <= set(BASES) or not bound.note:
            raise ValueError(
                f"knee_parameter_bounds.csv: {key} needs a basis of {BASES} and a note"
            )
        if not bound.low < bound.high:
            raise ValueError(f"knee_parameter_bounds.csv: {key} has low >= high")
        bounds[key] = bound
    missing = {(p, q) for p in _PHASES for q in PARAMETERS} - set(bounds)
    if missing:
        raise ValueError(f"knee_parameter_bounds.csv misses {sorted(missing)}")
    return bounds


def published_envelope(phase: str, parameter: str) -> tuple[float, float]:
    """The lowest and highest published value of ``parameter`` in ``phase`` (as published:
    stiffness and damping for the sources' users, compared as if for a
    :data:`BOUNDS_REFERENCE_MASS_KG` one; the device example scaled from its assumed 60 kg)."""
    values = []
    for setting in published_settings():
        if setting.phase != phase:
            continue
        value = getattr(setting, parameter)
        if setting.source_id == "osl_example" and parameter != "equilibrium_deg":
            value *= BOUNDS_REFERENCE_MASS_KG / OSL_REFERENCE_MASS_KG
        values.append(value)
    return min(values), max(values)


def bound_basis(phase: str, parameter: str, side: str) -> str:
    """What the ``side`` (``"low"`` or ``"high"``) bound of ``parameter`` in ``phase`` rests on."""
    bound = parameter_bounds()[(phase, parameter)]
    return bound.low_basis if side == "low" else bound.high_basis
