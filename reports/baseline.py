"""Table 1: baseline characteristics of the test subjects by allocation group.

Descriptive only (CONSORT item 15): counts with percentages and means with SDs, by group and
overall, and no baseline p-values (differences between randomised groups are chance).
"""

from __future__ import annotations

import pandas as pd

# Continuous rows: column → label with unit.
_CONTINUOUS = {
    "age_y": "age (y)",
    "height_m": "height (m)",
    "mass_kg": "mass (kg)",
    "bmi": "BMI (kg/m²)",
    "preferred_speed_m_s": "preferred walking speed (m/s)",
}
# Categorical rows: column → (label, levels).
_CATEGORICAL = {
    "sex": ("sex", ("female", "male")),
    "amputation_side": ("amputation side", ("left", "right")),
}
_DECIMALS = {"height_m": 2, "preferred_speed_m_s": 2}


def table_one(subjects: pd.DataFrame, groups: pd.Series) -> pd.DataFrame:
    """Return Table 1: one row per characteristic, one column per group plus ``All``.

    Args:
        subjects: ``subjects.csv`` rows (``subject_id`` and the baseline columns).
        groups: allocation group by ``subject_id`` (the test subjects only).

    Returns:
        Text cells: ``n (%)`` for categories, ``mean (SD)`` for measurements; index
        ``characteristic``.
    """
    table = subjects.set_index("subject_id").loc[list(groups.index)]
    labels = sorted(set(groups))
    columns = {} if len(labels) == 1 else {g: table[groups.to_numpy() == g] for g in labels}
    columns["All"] = table
    rows: dict[str, dict[str, str]] = {"n": {g: str(len(t)) for g, t in columns.items()}}
    for column, (label, levels) in _CATEGORICAL.items():
        for level in levels:
            rows[f"{label}: {level}, n (%)"] = {
                g: _count(t[column], level) for g, t in columns.items()
            }
    for column, label in _CONTINUOUS.items():
        if column in table.columns:
            decimals = _DECIMALS.get(column, 1)
            rows[f"{label}, mean (SD)"] = {
                g: _mean_sd(t[column], decimals) for g, t in columns.items()
            }
    frame = pd.DataFrame(rows).T
    frame.index.name = "characteristic"
    return frame


def _count(values: pd.Series, level: str) -> str:
    n = int((values == level).sum())
    return f"{n} ({100 * n / len(values):.0f}%)" if len(values) else "0"


def _mean_sd(values: pd.Series, decimals: int) -> str:
    if values.notna().sum() < 2:
        return "—" if values.notna().sum() == 0 else f"{values.mean():.{decimals}f}"
    return f"{values.mean():.{decimals}f} ({values.std(ddof=1):.{decimals}f})"
