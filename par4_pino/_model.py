r"""The dynamics vocabulary: the :class:`Model` protocol every dynamic model implements.

One argument order everywhere: the actuated state first, in the order of eq (22)
(θ, then θ̇, then θ̈ or τ), and the pose χ = FK(θ) (eq 1) as the keyword ``chi``. A model that
can solve the forward kinematics (``Robot.model(name)``, the numeric complete model) takes
``chi=None`` and solves it; a symbolic model (CasADi expressions) needs it given. See
``docs/conventions.md``; :class:`ModelBase` derives ``terms`` and both dynamics from the three
terms for a new model.
"""

from __future__ import annotations

import functools
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .errors import InvalidTypeError

__all__ = [
    "MODEL_METHODS",
    "FunctionModel",
    "Model",
    "ModelBase",
    "chi_keyword",
    "require_chi",
]

#: The protocol's methods, with how many state arrays each takes before ``chi``.
MODEL_METHODS = {
    "mass_matrix": 1,
    "coriolis_dtheta": 2,
    "gravity": 1,
    "terms": 2,
    "inverse_dynamics": 3,
    "forward_dynamics": 3,
}


@runtime_checkable
class Model(Protocol):
    """A dynamic model in actuated coordinates: τ = M(θ)θ̈ + C(θ, θ̇)θ̇ + G(θ) (eq 22).

    Arrays are one sample (θ, θ̇, θ̈, τ (n,), χ (4,)) or a batch, time first (N, n), for a
    numeric model, or CasADi expressions of one sample for a symbolic one. Units: rad, rad/s,
    rad/s², N m, kg m².
    """

    def mass_matrix(self, theta: Any, *, chi: Any = None) -> Any:
        """M(θ) [kg m²], (n, n)."""

    def coriolis_dtheta(self, theta: Any, dtheta: Any, *, chi: Any = None) -> Any:
        """C(θ, θ̇)θ̇ [N m], (n,)."""

    def gravity(self, theta: Any, *, chi: Any = None) -> Any:
        """G(θ) [N m], (n,)."""

    def terms(self, theta: Any, dtheta: Any, *, chi: Any = None) -> tuple[Any, Any, Any]:
        """(M, C θ̇, G) in one call (computed-torque control, eq 49)."""

    def inverse_dynamics(self, theta: Any, dtheta: Any, ddtheta: Any, *, chi: Any = None) -> Any:
        """τ = M θ̈ + C θ̇ + G [N m] (eq 22)."""

    def forward_dynamics(self, theta: Any, dtheta: Any, tau: Any, *, chi: Any = None) -> Any:
        """θ̈ = M⁻¹(τ − C θ̇ − G) [rad/s²]."""


#: The methods :func:`chi_keyword` guards (their number of state arguments): the
#: protocol's and the models' other quantities.
_LEGACY = {**MODEL_METHODS, "coriolis": 2, "potential": 1, "kinetic_energy": 2, "regressor": 3}


def require_chi(model: Any, chi: Any) -> Any:
    """``chi``, or TypeError: ``model`` cannot solve the forward kinematics itself."""
    if chi is None:
        raise InvalidTypeError(
            f"{type(model).__name__} needs the pose: pass chi= (it cannot solve eq 1 itself)"
        )
    return chi


def chi_keyword(cls: type) -> type:
    """Class decorator: the protocol's methods of ``cls`` refuse χ passed by position, with
    an error that shows the call. ``method(theta, chi)`` would otherwise read as the former
    χ-first form ``method(chi, theta)``, removed because the two cannot be told apart."""
    for name, n in _LEGACY.items():
        method = cls.__dict__.get(name)
        if method is not None:
            setattr(cls, name, _keyword_chi(method, n))
    return cls


def _keyword_chi(method, n: int):
    @functools.wraps(method)
    def call(self, *args, **kwargs):
        if len(args) > n:
            name = f"{type(self).__name__}.{method.__name__}"
            raise InvalidTypeError(
                f"{name}() takes {n} state argument{'s' if n > 1 else ''} and chi as a "
                f"keyword, got {len(args)} positional: call {method.__name__}(theta, ..., "
                "chi=chi) (the former chi-first form was removed: it cannot be told apart)"
            )
        return method(self, *args, **kwargs)

    return call


class ModelBase:
    """A numeric model from its three terms: subclasses define ``mass_matrix``,
    ``coriolis_dtheta`` and ``gravity`` (numpy, one sample or a batch); ``terms``,
    ``inverse_dynamics`` (eq 22) and ``forward_dynamics`` follow."""

    def terms(self, theta, dtheta, *, chi=None):
        """(M, C θ̇, G) [kg m², N m, N m]."""
        return (
            self.mass_matrix(theta, chi=chi),
            self.coriolis_dtheta(theta, dtheta, chi=chi),
            self.gravity(theta, chi=chi),
        )

    def inverse_dynamics(self, theta, dtheta, ddtheta, *, chi=None) -> np.ndarray:
        """τ = M θ̈ + C θ̇ + G [N m], (n,) or (N, n)."""
        M, c, g = self.terms(theta, dtheta, chi=chi)
        return np.einsum("...ij,...j->...i", M, np.asarray(ddtheta, dtype=float)) + c + g

    def forward_dynamics(self, theta, dtheta, tau, *, chi=None) -> np.ndarray:
        """θ̈ = M⁻¹(τ − C θ̇ − G) [rad/s²], (n,) or (N, n)."""
        M, c, g = self.terms(theta, dtheta, chi=chi)
        rhs = np.asarray(tau, dtype=float) - c - g
        return np.linalg.solve(M, rhs[..., None])[..., 0]

    def mass_matrix(self, theta, *, chi=None):  # pragma: no cover - abstract
        raise NotImplementedError

    def coriolis_dtheta(self, theta, dtheta, *, chi=None):  # pragma: no cover - abstract
        raise NotImplementedError

    def gravity(self, theta, *, chi=None):  # pragma: no cover - abstract
        raise NotImplementedError


@chi_keyword
class FunctionModel:
    """The protocol over named functions of ports (chi, theta, ...), named like
    ``SimplifiedModel.functions()`` (``model_terms`` for :meth:`terms`): a subclass defines
    ``_function(name, chi, theta, *rest)``, and ``_pose(theta, chi)`` if it can solve χ
    (default: ``chi`` is required)."""

    def _pose(self, theta, chi):
        return require_chi(self, chi)

    def _function(self, name: str, chi, theta, *rest):  # pragma: no cover - abstract
        raise NotImplementedError

    def _call(self, name: str, theta, chi, *rest):
        return self._function(name, self._pose(theta, chi), theta, *rest)

    def mass_matrix(self, theta, *, chi=None):
        """M(θ) [kg m²], (n, n)."""
        return self._call("mass_matrix", theta, chi)

    def coriolis_dtheta(self, theta, dtheta, *, chi=None):
        """C(θ, θ̇)θ̇ [N m], (n,)."""
        return self._call("coriolis_dtheta", theta, chi, dtheta)

    def gravity(self, theta, *, chi=None):
        """G(θ) [N m], (n,)."""
        return self._call("gravity", theta, chi)

    def terms(self, theta, dtheta, *, chi=None):
        """(M, C θ̇, G) in one call (computed-torque control, eq 49)."""
        return self._call("model_terms", theta, chi, dtheta)

    def inverse_dynamics(self, theta, dtheta, ddtheta, *, chi=None):
        """τ = M θ̈ + C θ̇ + G [N m], (n,) (eq 22)."""
        return self._call("inverse_dynamics", theta, chi, dtheta, ddtheta)

    def forward_dynamics(self, theta, dtheta, tau, *, chi=None):
        """θ̈ = M⁻¹(τ − C θ̇ − G) [rad/s²], (n,)."""
        return self._call("forward_dynamics", theta, chi, dtheta, tau)
