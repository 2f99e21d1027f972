"""The viewer's exceptions (importable without meshcat or Pinocchio)."""

from __future__ import annotations

from ..errors import Par4Error

__all__ = ["ViewerError"]


class ViewerError(Par4Error, RuntimeError):
    """The meshcat server cannot be started or reached, or a viewer call failed."""
