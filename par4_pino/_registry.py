"""One registry type for every pluggable kind: models, plants, controllers, engines,
optimisation backends and studies.

A :class:`Registry` maps a lower-case name to a class or factory, in registration order.
Register with the decorator ``@REG.register("name")`` (or ``@REG.register`` on a class with a
``name`` attribute); look up with ``REG[name]`` / :meth:`Registry.get`, which is
case-insensitive and raises :class:`~par4_pino.errors.UnknownNameError` listing the choices.
Iteration gives the names, so a registry goes where a tuple of names went (``--help``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any, Generic, TypeVar, overload

from .errors import InvalidInputError, UnknownNameError

__all__ = ["Registry"]

T = TypeVar("T")
_MISSING = object()


class Registry(Generic[T]):
    """Names → entries of one kind.

    Args:
        what: the kind, as messages name it (``"plant"``).
    """

    def __init__(self, what: str) -> None:
        self.what = what
        self._entries: dict[str, T] = {}

    def __repr__(self) -> str:
        return f"Registry({self.what!r}: {', '.join(self._entries)})"

    @overload
    def register(self, name: str, entry: None = None) -> Callable[[T], T]: ...
    @overload
    def register(self, name: str, entry: T) -> T: ...
    @overload
    def register(self, name: T, entry: None = None) -> T: ...

    def register(self, name: Any, entry: Any = None) -> Any:
        """Add an entry: ``register("x", obj)``, ``@register("x")``, or ``@register`` on a
        class whose ``name`` attribute is its key. Re-registering the same object is a
        no-op; another object under a taken name raises ValueError."""
        if not isinstance(name, str) and name is not None and entry is None:  # bare decorator
            return self.register(getattr(name, "name", None), name)
        if not isinstance(name, str) or not name.isidentifier() or name != name.lower():
            raise InvalidInputError(
                f"a {self.what} needs a lower-case identifier as name, got {name!r}"
            )

        def add(obj: T) -> T:
            old = self._entries.get(name)
            if old is not None and old is not obj:
                raise InvalidInputError(f"{self.what} {name!r} is registered already ({old!r})")
            self._entries[name] = obj
            return obj

        return add if entry is None else add(entry)

    def unregister(self, name: str) -> None:
        """Remove ``name`` if present (tests and plug-ins that clean up)."""
        self._entries.pop(name, None)

    def key(self, name: Any) -> str:
        """``name`` as a registered key (case-insensitive), or UnknownNameError."""
        key = str(name).lower()
        if key not in self._entries:
            raise UnknownNameError(self.what, name, self._entries)
        return key

    def get(self, name: Any, default: Any = _MISSING) -> T:
        """The entry of ``name`` (case-insensitive): UnknownNameError listing the names if
        there is none, unless a ``default`` is given."""
        if default is not _MISSING and str(name).lower() not in self._entries:
            return default
        return self._entries[self.key(name)]

    def __getitem__(self, name: Any) -> T:
        return self.get(name)

    def __setitem__(self, name: str, entry: T) -> None:
        """Replace (or add) an entry (a test patching a registry)."""
        self._entries[name] = entry

    def __delitem__(self, name: str) -> None:
        del self._entries[name]

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name.lower() in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(tuple(self._entries))

    def __len__(self) -> int:
        return len(self._entries)

    def names(self) -> tuple[str, ...]:
        """The registered names, in registration order."""
        return tuple(self._entries)

    def items(self) -> list[tuple[str, T]]:
        """(name, entry) pairs, in registration order."""
        return list(self._entries.items())

    def values(self) -> list[T]:
        """The entries, in registration order."""
        return list(self._entries.values())
