"""SciPy, the identification's one optional dependency (the ``identify`` extra)."""

from __future__ import annotations

import importlib
from types import ModuleType

from ..optimisation.backends import MissingDependencyError

__all__ = ["scipy_module"]


def scipy_module(name: str, needed_by: str) -> ModuleType:
    """``scipy.<name>`` (``linalg``, ``signal``, ``optimize``, ``stats``).

    Raises:
        MissingDependencyError: SciPy is not installed (``pip install 'par4_pino[identify]'``).
    """
    try:
        return importlib.import_module(f"scipy.{name}")
    except ImportError as exc:
        raise MissingDependencyError("scipy", "identify", needed_by, str(exc)) from None
