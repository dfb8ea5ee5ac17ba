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
        open_to: where not empty, a name ``MODULE:ATTRIBUTE`` is looked up by importing it (a class of
            yours beside the shipped ones); ``open_to`` says what it must be, for the messages
            ("CLASS"). Iterating gives the shipped names only.
    """

    def __init__(self, kind: str, entries: Mapping[str, T], *, open_to: str = ""):
        self.kind = kind
        self._entries = dict(entries)
        self.open_to = open_to

    def __getitem__(self, name: str) -> T:
        if self.open_to and isinstance(name, str) and ":" in name:
            from ddmr_mj.core.plugins import load_attribute

            return load_attribute(name, f"{self.kind} {name!r}", self.open_to)
        try:
            return self._entries[name]
        except (KeyError, TypeError):
            yours = f", or MODULE:{self.open_to} of yours" if self.open_to else ""
            raise DdmrError(f"unknown {self.kind} {name!r}; choose one of {', '.join(self._entries)}{yours}") from None

    def __contains__(self, name) -> bool:
        if self.open_to and isinstance(name, str) and ":" in name:
            return True  # importable or not: looking it up says which, in one line
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def check(self, name: str) -> str:
        """``name`` if it is known; otherwise the one-line error."""
        self[name]
        return name
