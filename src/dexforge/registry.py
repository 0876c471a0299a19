"""One generic registry type; each kind (robots, objects, prompts, tasks, responders) owns one instance.

The CLI and the parameterized registry tests iterate the live registry, so a new entry is tested
automatically.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

from dexforge.errors import AssetError

T = TypeVar("T")


class Registry(Generic[T]):
    """A name -> entry mapping with helpful errors for unknown names."""

    def __init__(self, kind: str, error: type[Exception] = AssetError):
        self.kind = kind
        self._entries: dict[str, T] = {}
        self._error = error

    def register(self, name: str, entry: T, *, overwrite: bool = False) -> T:
        if name in self._entries and not overwrite:
            raise ValueError(f"{self.kind} '{name}' is already registered")
        self._entries[name] = entry
        return entry

    def decorator(self, name: str) -> Callable[[T], T]:
        def wrap(entry: T) -> T:
            return self.register(name, entry)

        return wrap

    def get(self, name: str) -> T:
        try:
            return self._entries[name]
        except KeyError:
            close = difflib.get_close_matches(name, list(self._entries), n=3, cutoff=0.5)
            hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
            raise self._error(
                f"unknown {self.kind} '{name}'{hint} (known: {', '.join(sorted(self._entries)) or 'none'})"
            ) from None

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(sorted(self._entries))

    def __len__(self) -> int:
        return len(self._entries)

    def names(self) -> list[str]:
        return sorted(self._entries)

    def items(self) -> list[tuple[str, T]]:
        return [(k, self._entries[k]) for k in sorted(self._entries)]
