"""Named alternatives behind one validated dispatcher (colour-science style).

A :class:`Registry` maps exact names to objects. Looking up an unknown name raises
:class:`~pbrdf_fit.errors.ModelError` listing the valid names and the closest match; there is no
prefix matching and no silent fallback to a default.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterator, Mapping
from typing import Generic, TypeVar

from .errors import ModelError

__all__ = ["Registry"]

T = TypeVar("T")


class Registry(Mapping[str, T], Generic[T]):
    """An ordered, read-only-after-registration mapping of names to alternatives.

    Parameters
    ----------
    kind : str
        What the entries are ("facet distribution", "preset", ...), used in error messages.
    error : type
        Exception raised for an unknown name (:class:`ModelError`; loaders use ``DataError``).
    """

    def __init__(self, kind: str, error: type[Exception] = ModelError):
        self.kind = kind
        self.error = error
        self._items: dict[str, T] = {}

    def register(self, name: str, item: T) -> T:
        if name in self._items:
            raise ModelError(f"{self.kind} {name!r} is already registered")
        self._items[name] = item
        return item

    def __call__(self, name: str):
        """Decorator form: ``@REGISTRY("name")``."""

        def deco(item: T) -> T:
            return self.register(name, item)

        return deco

    def get_checked(self, name: object, what: str | None = None) -> T:
        """Return the entry called ``name`` or raise a :class:`ModelError` listing valid names."""
        if isinstance(name, str) and name in self._items:
            return self._items[name]
        valid = ", ".join(repr(k) for k in self._items)
        hint = ""
        if isinstance(name, str):
            close = difflib.get_close_matches(name, list(self._items), n=1)
            if close:
                hint = f" Did you mean {close[0]!r}?"
        label = what or self.kind
        raise self.error(f"unknown {label} {name!r}; valid names are: {valid}.{hint}")

    def __getitem__(self, name: str) -> T:
        return self.get_checked(name)

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}, {list(self._items)})"
