"""The one switch between numpy arrays and CasADi expressions, for the whole package.

Maths written once (the controllers, the fuzzy tuner, the saturation and uncertainty blocks
of the closed loop) runs on numpy arrays in the reference loop and on CasADi ``SX``/``MX``
symbols in the compiled loop. It asks :func:`backend` for the namespace of its arguments and
uses only what :class:`Backend` offers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["CASADI", "NUMPY", "Backend", "backend", "is_symbolic"]


def is_symbolic(x: Any) -> bool:
    """True for a CasADi symbolic expression (``SX`` or ``MX``)."""
    return isinstance(x, ca.SX | ca.MX)


@dataclass(frozen=True)
class Backend:
    """Elementwise primitives of one array library.

    Attributes:
        name: ``"numpy"`` or ``"casadi"``.
        symbolic: True for CasADi.
        sin, cos, sqrt: elementwise functions.
        fmin, fmax: elementwise minimum and maximum.
        const: a numeric array as a constant of this backend (numpy array or ``DM``).
        tanh, exp, floor: elementwise functions.
        where: ``where(condition, a, b)``, elementwise (CasADi: ``if_else``, which returns
            ``a`` exactly where the condition holds, whatever ``b`` is there).
    """

    name: str
    symbolic: bool
    sin: Callable[[Any], Any]
    cos: Callable[[Any], Any]
    sqrt: Callable[[Any], Any]
    fmin: Callable[[Any, Any], Any]
    fmax: Callable[[Any, Any], Any]
    const: Callable[[Any], Any]
    tanh: Callable[[Any], Any] = np.tanh
    exp: Callable[[Any], Any] = np.exp
    floor: Callable[[Any], Any] = np.floor
    where: Callable[[Any, Any, Any], Any] = np.where

    def clip(self, x: Any, lo: Any, hi: Any) -> Any:
        """min(max(x, lo), hi), elementwise."""
        return self.fmin(self.fmax(x, lo), hi)


NUMPY = Backend("numpy", False, np.sin, np.cos, np.sqrt, np.minimum, np.maximum, np.asarray)
"""numpy arrays of any shape."""
CASADI = Backend(
    "casadi",
    True,
    ca.sin,
    ca.cos,
    ca.sqrt,
    ca.fmin,
    ca.fmax,
    ca.DM,
    ca.tanh,
    ca.exp,
    ca.floor,
    ca.if_else,
)
"""CasADi ``SX``/``MX`` expressions (constants as ``DM``)."""


def backend(*xs: Any) -> Backend:
    """:data:`CASADI` if any argument is a CasADi symbol, else :data:`NUMPY`."""
    return CASADI if any(is_symbolic(x) for x in xs) else NUMPY
