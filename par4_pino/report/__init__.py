"""The product: ``par4 reproduce`` and its report."""

from .reproduce import ReproduceSettings, reproduce

__all__ = ["ReproduceSettings", "reproduce"]
