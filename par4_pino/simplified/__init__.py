"""The paper's simplified dynamic model (§III-B, eqs 13–25) as CasADi expressions."""

from .model import SimplifiedModel

__all__ = ["SimplifiedModel"]
