"""The identified model: the closed chain of the identified base parameters β̂ and friction,
the :class:`~par4_pino.control.Model` protocol, with predictions and their uncertainty.

How β̂ becomes a model: docs/theory.md, §Exciting trajectory, data, fit (Module notes:
``par4_pino.identification.fit``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._model import chi_keyword
from ..errors import InvalidInputError
from .base import BaseParameters
from .friction import FrictionModel
from .regressor import ParametricDynamics

__all__ = ["IdentifiedModel", "Prediction"]


@dataclass(frozen=True)
class Prediction:
    """Torques predicted by an identified model, with their uncertainty.

    Attributes:
        tau: the predicted torques [N m], (n,) or (N, n).
        std: their standard deviations from the parameter covariance [N m], same shape
            (√(y Σ yᵀ) per joint, y the joint's row of the regressor, Σ the estimate's
            covariance); None where the model carries no covariance.
    """

    tau: np.ndarray
    std: np.ndarray | None = None


@chi_keyword
class IdentifiedModel:
    """The identified closed chain: the :class:`~par4_pino.control.Model` protocol of β̂,
    with the identified joint friction.

    Every method takes one sample or a batch (time first) of θ (and its rates), like
    ``Robot.model(name)``; χ = FK(θ) is solved on the robot unless given (``chi=``). The
    friction (:mod:`~par4_pino.identification.friction`) is part of the velocity-dependent
    term: ``coriolis_dtheta`` returns Cθ̇ + τ_f(θ̇), so the inverse dynamics
    Mθ̈ + Cθ̇ + G + τ_f is what the actuator must supply (the feedforward compensates the
    friction) and the forward dynamics is M⁻¹(τ − Cθ̇ − τ_f − G).

    Args:
        dynamics: the robot's :class:`ParametricDynamics`.
        base: the base parameters.
        beta: their values (r,).
        name: the model's name (in results and messages).
        friction: the friction law (None: rigid body only).
        friction_values: its coefficients (F_c [N m] ×n, F_v [N m s/rad] ×n).
        covariance: the covariance of (β, F_c, F_v), (r + 2n, r + 2n), for
            :meth:`predict` with ``with_std`` (None: not known).
        ranges: the ranges of the data identified (:func:`state_ranges`), to tell where a
            prediction extrapolates (None: not known).

    Attributes:
        pi: the equivalent parameter vector (p,) evaluated (β̂ on the independent parameters).
    """

    def __init__(
        self,
        dynamics: ParametricDynamics,
        base: BaseParameters,
        beta: np.ndarray,
        *,
        name: str = "identified",
        friction: FrictionModel | None = None,
        friction_values: np.ndarray | None = None,
        covariance: np.ndarray | None = None,
        ranges: dict[str, Any] | None = None,
    ):
        beta = np.asarray(beta, dtype=float)
        if beta.shape != (base.rank,) or not np.isfinite(beta).all():
            raise InvalidInputError(
                f"beta must be {base.rank} finite numbers, got shape {beta.shape}"
            )
        self.dynamics = dynamics
        self.base = base
        self.beta = beta
        self.name = name
        self.pi = base.embed(beta)
        self.friction = friction
        size = friction.size if friction is not None else 0
        fv = np.zeros(size) if friction_values is None else np.asarray(friction_values, float)
        if fv.shape != (size,) or not np.isfinite(fv).all():
            raise InvalidInputError(
                f"friction_values must be {size} finite numbers, got {fv.shape}"
            )
        self.friction_values = fv
        q = base.rank + size
        if covariance is not None:
            covariance = np.asarray(covariance, dtype=float)
            if covariance.shape != (q, q) or not np.isfinite(covariance).all():
                of = f"{base.rank} base" + (f" + {size} friction" if size else ", no friction")
                raise InvalidInputError(
                    f"covariance must be a finite ({q}, {q}) matrix ({of} parameters), got "
                    f"{covariance.shape}"
                )
        self.covariance = covariance
        self.ranges = ranges

    def __repr__(self) -> str:
        fr = f" + {self.friction.size} friction" if self.friction is not None else ""
        return f"IdentifiedModel({self.name!r}, {self.base.rank} base parameters{fr})"

    def _friction(self, dtheta) -> Any:
        if self.friction is None:
            return 0.0
        return self.friction.torque(dtheta, self.friction_values)

    def _pose(self, theta, chi):
        return self.dynamics.robot.forward_kinematics(theta) if chi is None else chi

    def mass_matrix(self, theta, *, chi=None) -> np.ndarray:
        """M [kg m²], (n, n) or (N, n, n)."""
        return self.dynamics.mass_matrix(self._pose(theta, chi), theta, self.pi)

    def coriolis_dtheta(self, theta, dtheta, *, chi=None) -> np.ndarray:
        """C θ̇ + τ_f(θ̇) [N m], (n,) or (N, n): every velocity-dependent torque."""
        x = self._pose(theta, chi)
        return self.dynamics.coriolis_dtheta(x, theta, dtheta, self.pi) + self._friction(dtheta)

    def gravity(self, theta, *, chi=None) -> np.ndarray:
        """G [N m], (n,) or (N, n)."""
        return self.dynamics.gravity(self._pose(theta, chi), theta, self.pi)

    def terms(self, theta, dtheta, *, chi=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M, C θ̇ + τ_f, G) in one call (computed-torque control, eq 49)."""
        M, c, g = self.dynamics.terms(self._pose(theta, chi), theta, dtheta, self.pi)
        return M, c + self._friction(dtheta), g

    def inverse_dynamics(self, theta, dtheta, ddtheta, *, chi=None) -> np.ndarray:
        """τ = Y₁ β̂ + τ_f(θ̇) [N m], (n,) or (N, n)."""
        x = self._pose(theta, chi)
        tau = self.dynamics.inverse_dynamics(x, theta, dtheta, ddtheta, self.pi)
        return tau + self._friction(dtheta)

    def forward_dynamics(self, theta, dtheta, tau, *, chi=None) -> np.ndarray:
        """θ̈ = M⁻¹(τ − C θ̇ − τ_f − G) [rad/s²], (n,) or (N, n)."""
        x = self._pose(theta, chi)
        tau = np.asarray(tau, dtype=float) - self._friction(dtheta)
        return self.dynamics.forward_dynamics(x, theta, dtheta, tau, self.pi)

    def regressor(self, theta, dtheta, ddtheta, *, chi=None) -> np.ndarray:
        """The regressor of (β, F_c, F_v): τ = Y (β, F_c, F_v), (n, q) or (N, n, q)."""
        x = self._pose(theta, chi)
        Y = self.base.select(self.dynamics.regressor(x, theta, dtheta, ddtheta))
        if self.friction is None:
            return Y
        return np.concatenate([Y, self.friction.regressor(dtheta)], axis=-1)

    def predict(self, theta, dtheta, ddtheta, *, chi=None, with_std: bool = False) -> Prediction:
        """The torques along states, with their standard deviations if ``with_std``.

        Raises:
            ValueError: ``with_std`` for a model without a covariance.
        """
        chi = self._pose(theta, chi)
        tau = self.inverse_dynamics(theta, dtheta, ddtheta, chi=chi)
        if not with_std:
            return Prediction(tau)
        if self.covariance is None:
            raise InvalidInputError(
                f"{self.name}: no covariance to give the prediction's uncertainty"
            )
        Y = self.regressor(theta, dtheta, ddtheta, chi=chi)
        var = np.einsum("...jq,qp,...jp->...j", Y, self.covariance, Y)
        return Prediction(tau, np.sqrt(np.clip(var, 0.0, None)))
