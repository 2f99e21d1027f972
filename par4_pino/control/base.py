r"""What a controller is: the :class:`Controller` protocol, the :class:`Model` it may consume,
the registry :data:`CONTROLLERS`, and the blocks of §V around it (saturation, eq 50).

A controller is a small immutable object. Its control law is written once and evaluates on
numpy arrays (the reference loop) or on CasADi expressions (the compiled loop): it picks
its primitives with :func:`par4_pino._ops.backend`. Register a new one with
:func:`register_controller` and both simulation engines run it (see ``docs/contributing.md``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from .._model import Model
from .._ops import backend
from .._registry import Registry
from ..errors import InvalidInputError, ParameterError

__all__ = [
    "CONTROLLERS",
    "ControlOutput",
    "Controller",
    "Dynamics",
    "Model",
    "Reference",
    "gain_vector",
    "make_controller",
    "register_controller",
    "saturate",
    "uncertainty",
]


class Reference(NamedTuple):
    """One sample of the reference: θ_d, θ̇_d, θ̈_d [rad, /s, /s²] and τ_d [N m] (eq 31)."""

    theta: Any
    dtheta: Any
    ddtheta: Any
    tau: Any


class ControlOutput(NamedTuple):
    """A controller's output: torque command [N m] (before saturation) and the gains used."""

    tau: Any
    kp: Any
    kd: Any


#: Online model terms at the measured state: (θ, θ̇) → (M, C θ̇, G).
Dynamics = Callable[[Any, Any], tuple[Any, Any, Any]]


@runtime_checkable
class Controller(Protocol):
    """A control law of the closed loop (§IV): what the simulation spine needs of it.

    Attributes:
        name: its key in :data:`CONTROLLERS`.
        needs_model: True if the law evaluates the model online (``dynamics`` is then given
            to :meth:`control`); False if it uses the offline feedforward ``ref.tau``.
        model: name of the robot's model behind the feedforward or the online terms
            (``"simplified"``, the paper's).
        n_parameters: length of the vector of tunable parameters (the fuzzy widths), which
            the compiled loop takes as a symbolic input; 0 if none.
    """

    name: str
    needs_model: bool
    model: str

    @property
    def n_parameters(self) -> int: ...

    def parameters(self) -> np.ndarray:
        """The controller's own parameter values, (n_parameters,)."""

    def check_parameters(self, values: Any) -> np.ndarray:
        """``values`` as a (n_parameters,) float array, or ParameterError naming the entry."""

    def with_parameters(self, values: Any) -> Controller:
        """The same controller with other parameter values (checked)."""

    def control(
        self,
        theta: Any,
        dtheta: Any,
        ref: Reference,
        *,
        dynamics: Dynamics | None = None,
        parameters: Any = None,
    ) -> ControlOutput:
        """The torque command at the measured state (numpy or CasADi).

        ``parameters`` (CasADi symbols in the compiled loop) replace the own values.
        """

    def settings(self) -> dict[str, Any]:
        """Plain-data description, saved with results (``"name"`` included)."""


#: The controllers by name, read by :func:`make_controller`, the CLI and the docs.
CONTROLLERS: Registry[type] = Registry("controller")


def register_controller(cls: type) -> type:
    """Class decorator adding ``cls`` to :data:`CONTROLLERS` under ``cls.name``."""
    return CONTROLLERS.register(getattr(cls, "name", None), cls)


def make_controller(name: str, *, widths: Any = None, **options: Any) -> Controller:
    """A registered controller by name (:data:`CONTROLLERS`), built from keyword options.

    Args:
        name: the controller (case-insensitive).
        widths: the fuzzy widths, for controllers that take them (``"tffpd"``).
        **options: the controller's own options (gains ``kp``, ``kd``, ``model``, tuner
            options); a class may accept them through a ``from_options`` classmethod.

    Raises:
        UnknownNameError: an unknown name (a ValueError, listing the names).
        ValueError: widths for a controller without them, or an unknown option.
    """
    key = CONTROLLERS.key(name)
    cls = CONTROLLERS[key]
    factory = getattr(cls, "from_options", cls)
    if widths is not None:
        if not getattr(cls, "has_widths", False):
            fuzzy = ", ".join(k for k, c in CONTROLLERS.items() if getattr(c, "has_widths", False))
            raise InvalidInputError(
                f"controller {key!r} has no fuzzy widths; widths apply to {fuzzy}"
            )
        options["widths"] = widths
    try:
        return factory(**options)
    except TypeError as exc:
        raise InvalidInputError(f"controller {key!r}: {exc}") from None


def gain_vector(name: str, value: Any, n: int) -> np.ndarray:
    """A gain as a (n,) float array (a scalar is broadcast), finite and non-negative."""
    try:
        v = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    except (TypeError, ValueError):
        raise ParameterError(name, f"expected a number or {n} numbers, got {value!r}") from None
    if not np.all(np.isfinite(v)) or np.any(v < 0):
        raise ParameterError(name, f"gains must be finite and non-negative, got {value!r}")
    return v


def saturate(tau: Any, limit: float) -> Any:
    """The saturation block of Fig. 12: clip every torque to ±limit [N m]."""
    if not (np.isfinite(limit) and limit > 0):
        raise InvalidInputError(f"torque limit must be finite and positive [N m], got {limit!r}")
    return backend(tau).clip(tau, -limit, limit)


def uncertainty(theta: Any, dtheta: Any, amplitude: float = 2.0, velocity_term: bool = True) -> Any:
    """The un-modelled uncertainty of eq (50): f_i = a sin θ_i − a sin θ̇_i [N m] (§V: a = 2);
    without its ``velocity_term`` (where a friction law replaces it), f_i = a sin θ_i."""
    b = backend(theta, dtheta)
    if not velocity_term:
        return amplitude * b.sin(theta)
    return amplitude * (b.sin(theta) - b.sin(dtheta))
