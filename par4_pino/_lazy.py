"""Lazy package exports: a package's names imported from their modules on first use."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from typing import Any


def lazy_exports(package: str, modules: Sequence[str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` exporting the ``__all__`` of each of ``package``'s ``modules``.

    A name is looked up in the modules in the order given, importing each only when the
    names before it did not match (list light modules first), so ``import package`` stays
    cheap when some modules load heavy libraries (Pinocchio, meshcat). ``package.__all__``
    is the union of the modules' ``__all__`` (it imports them all).
    """
    modules = tuple(modules)

    def module(name: str) -> Any:
        return importlib.import_module(f".{name}", package)

    def __getattr__(name: str) -> Any:  # noqa: N807 - it becomes the module's
        if name == "__all__":
            return sorted({n for m in modules for n in module(m).__all__})
        for m in modules:
            mod = module(m)
            if name in mod.__all__:
                return getattr(mod, name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__
