"""The registry of named entries: built-in ones stay, others come and go, the view is live."""

from __future__ import annotations

import pytest

from kneestudy.infra.registry import Registry


def test_entries_are_a_live_read_only_view_in_registration_order():
    registry = Registry("thing", [("a", 1), ("b", 2)])
    view = registry.entries
    registry.add("c", 3)
    assert list(view.items()) == [("a", 1), ("b", 2), ("c", 3)]
    registry.remove("c")
    assert list(view) == ["a", "b"]
    with pytest.raises(TypeError):
        view["d"] = 4  # type: ignore[index]


def test_names_are_taken_once_and_built_in_entries_stay():
    registry = Registry("thing", [("a", 1)])
    with pytest.raises(ValueError, match="thing 'a' is already registered"):
        registry.add("a", 2)
    with pytest.raises(ValueError, match="thing 'a' is built in and cannot be removed"):
        registry.remove("a")
    with pytest.raises(ValueError, match="thing 'z' is not registered"):
        registry.remove("z")
    with pytest.raises(ValueError, match="thing 'a' is already registered"):
        Registry("thing", [("a", 1), ("a", 2)])
