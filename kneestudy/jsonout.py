"""Strict JSON for the command line's ``--json`` output: NaN and infinities become ``null``."""

from __future__ import annotations

import json
import math
from typing import Any

__all__ = ["dumps", "strict"]


def strict(value: Any) -> Any:
    """``value`` with every non-finite float (an undefined or unbounded number) as ``None``."""
    if isinstance(value, dict):
        return {key: strict(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [strict(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def dumps(value: Any) -> str:
    """``value`` as indented, strict JSON (no ``NaN``/``Infinity`` tokens)."""
    return json.dumps(strict(value), indent=2, allow_nan=False)
