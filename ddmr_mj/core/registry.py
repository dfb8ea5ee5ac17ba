"""Names chosen from a list: a lookup that refuses unknown names and says which ones exist."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Generic, TypeVar

from ddmr_mj.core.errors import DdmrError

T = TypeVar("T")


class Registry(Mapping, Generic[T]):
    """An immutable ``name -> entry`` table whose lookups fail with a one-line :class:`DdmrError`.

    Args:
        kind: what the names name, for the message ("outer law", "reference", ...).
        entries: the known names and what each stands for.
    """

    def __init__(self, kind: str, entries: Mapping[str, T]):
        self.kind = kind
        self._entries = dict(entries)

    def __getitem__(self, name: str) -> T:
        try:
            return self._entries[name]
        except (KeyError, TypeError):
            raise DdmrError(f"unknown {self.kind} {name!r}; choose one of {', '.join(self._entries)}") from None

    def __contains__(self, name) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def check(self, name: str) -> str:
        """``name`` if it is known; otherwise the one-line error."""
        self[name]
        return name
