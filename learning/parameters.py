"""Setting an estimator's constructor parameters with its own check, all or nothing."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from kneestudy.infra.errors import InputError

__all__ = ["set_checked_params"]


def set_checked_params(
    estimator: Any, params: Mapping[str, Any], check: Callable[[], object]
) -> None:
    """Set ``params`` on ``estimator`` and run ``check``; on a refusal put the old values back.

    Args:
        estimator: an object whose ``get_params()`` names its constructor parameters.
        params: the new values by name.
        check: validates the estimator's current parameters, raising ``InputError``.

    Raises:
        InputError: an unknown parameter (nothing set), or a bad value (the old ones kept).
    """
    unknown = sorted(set(params) - set(estimator.get_params()))
    if unknown:
        raise InputError(f"unknown parameter(s) {unknown}")
    before = {name: getattr(estimator, name) for name in params}
    for name, value in params.items():
        setattr(estimator, name, value)
    try:
        check()
    except InputError:
        for name, value in before.items():
            setattr(estimator, name, value)
        raise
