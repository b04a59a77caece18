"""A registry of named entries: the built-in ones fixed at import, others added at run time.

The protocol kinds have three (their records in the study-folder contract, their
``ProtocolKind`` and their report); each is a :class:`Registry`, so a kind registers and leaves
the same way in all three.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from types import MappingProxyType
from typing import Generic, TypeVar

Entry = TypeVar("Entry")


class Registry(Generic[Entry]):
    """Entries by name, in registration order.

    Args:
        noun: what an entry is, as messages name it (``"protocol kind"``).
        built_in: the ``(name, entry)`` pairs fixed at import; they cannot be removed.

    Attributes:
        entries: a read-only live view of every entry by name (the built-in ones first).
    """

    def __init__(self, noun: str, built_in: Iterable[tuple[str, Entry]]) -> None:
        self._noun = noun
        self._entries: dict[str, Entry] = {}
        for name, entry in built_in:
            self.add(name, entry)
        self._built_in = frozenset(self._entries)
        self.entries: Mapping[str, Entry] = MappingProxyType(self._entries)

    def add(self, name: str, entry: Entry) -> None:
        """Register ``entry`` as ``name``.

        Raises:
            ValueError: ``name`` is registered already.
        """
        if name in self._entries:
            raise ValueError(f"{self._noun} {name!r} is already registered")
        self._entries[name] = entry

    def remove(self, name: str) -> None:
        """Remove an entry added after import.

        Raises:
            ValueError: ``name`` is built in or not registered.
        """
        if name in self._built_in:
            raise ValueError(f"{self._noun} {name!r} is built in and cannot be removed")
        if name not in self._entries:
            raise ValueError(f"{self._noun} {name!r} is not registered")
        del self._entries[name]
