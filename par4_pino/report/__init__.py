"""The product: ``par4 reproduce`` and its report."""

from .reproduce import OutputDirError, ReproduceSettings, reproduce

__all__ = ["OutputDirError", "ReproduceSettings", "reproduce"]
