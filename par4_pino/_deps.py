"""Optional dependencies: import one, or raise the error that names the extra to install."""

from __future__ import annotations

import importlib
from types import ModuleType

from .errors import MissingDependencyError

__all__ = ["require"]


def require(module: str, *, package: str, extra: str, needed_by: str) -> ModuleType:
    """Import an optional module, or raise :class:`MissingDependencyError`.

    Args:
        module: the module to import (``"distributed"``, ``"scipy.optimize"``).
        package: the distribution to name in the message.
        extra: the par4_pino extra that installs it.
        needed_by: what needs it (``"the 'dask' backend"``).
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingDependencyError(package, extra, needed_by, str(exc)) from exc
