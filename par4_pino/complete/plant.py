r"""Constrained forward dynamics of the complete model: the simulation plant.

The closed-chain dynamics are solved with Baumgarte stabilisation (Pinocchio
``constraintDynamics``),

.. math::
    M a + b = τ + K^T λ,\qquad K a = -γ(q, v) - K_p\,e(q) - K_d\,K v,

and integrated by a second-order velocity Verlet with a predicted velocity (Groot & Warren
1997), one dynamics solve per substep, the torque held over a call of
:meth:`CompletePlant.step` (zero-order hold). A loop drift above ``drift_tol`` raises
:class:`DriftError`. The integrator, its measured accuracy and the torque-change correction:
docs/theory.md, §The complete model (Module notes: ``par4_pino.complete.plant``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..errors import DriftError, InvalidInputError
from .constraints import LoopClosures
from .urdf import closure_pairs

__all__ = ["CompletePlant", "DriftError"]

#: Baumgarte gains (K_p [1/s²], K_d [1/s]): critically damped error dynamics, ë + K_d ė + K_p e
#: = 0 with K_d = 2√K_p, time constant 1/√K_p = 10 ms.
DEFAULT_BAUMGARTE = (1e4, 2e2)
#: Default largest loop drift tolerated [m].
DEFAULT_DRIFT_TOL = 1e-6


class CompletePlant:
    """Simulator of the closed chain under actuator torques.

    Args:
        model: the complete model (:class:`~par4_pino.complete.CompleteModel`).
        theta0: initial actuated angles [rad], (4,).
        dtheta0: initial actuated rates [rad/s], (4,); zeros if None.
        chi0: a pose consistent with ``theta0`` (skips forward kinematics), or None.
        substeps: integrator substeps per :meth:`step` (h = dt / substeps; 1 is enough at
            dt = 1e-4 s, see docs/theory.md, Module notes: ``par4_pino.complete.plant``).
        baumgarte: (K_p [1/s²], K_d [1/s]) of the constraint stabilisation.
        drift_tol: largest loop drift accepted [m].
        t0: initial time [s].

    Raises:
        AssemblyError: if the loops cannot be closed at ``theta0``.
    """

    def __init__(
        self,
        model: Any,
        theta0: ArrayLike,
        dtheta0: ArrayLike | None = None,
        *,
        chi0: ArrayLike | None = None,
        substeps: int = 1,
        baumgarte: tuple[float, float] = DEFAULT_BAUMGARTE,
        drift_tol: float = DEFAULT_DRIFT_TOL,
        t0: float = 0.0,
    ) -> None:
        if int(substeps) != substeps or substeps < 1:
            raise InvalidInputError(f"substeps must be a positive integer, got {substeps!r}")
        if not (math.isfinite(drift_tol) and drift_tol > 0):
            raise InvalidInputError(f"drift_tol must be finite and positive, got {drift_tol!r}")
        self.complete_model = model
        self.substeps = int(substeps)
        self.drift_tol = float(drift_tol)
        asm = model.assemble(theta0, dtheta=dtheta0, chi=chi0)
        self._model = model.model
        self._data = self._model.createData()
        self._closures = LoopClosures(self._model, closure_pairs(), baumgarte=baumgarte)
        self._closures.init(self._data)
        self._q = asm.q.copy()
        self._v = asm.v.copy()
        self._t = float(t0)
        self._tau_full = np.zeros(self._model.nv)  # torques held in the stored a
        self._tau_buf = np.zeros(self._model.nv)  # Δτ scratch (passive entries stay 0)
        self._a = self._closures.dynamics(self._data, self._q, self._v, self._tau_full)
        self._iq = model.idx_theta_q
        self._iv = model.idx_theta_v
        self._last_drift = asm.residual

    # ------------------------------------------------------------------ state
    @property
    def t(self) -> float:
        """Simulation time [s]."""
        return self._t

    @property
    def q(self) -> np.ndarray:
        """Tree configuration (nq,) (a copy)."""
        return self._q.copy()

    @property
    def v(self) -> np.ndarray:
        """Tree velocity (nv,) (a copy)."""
        return self._v.copy()

    @property
    def theta(self) -> np.ndarray:
        """Actuated angles θ [rad], (4,)."""
        return self._q[self._iq].copy()

    @property
    def dtheta(self) -> np.ndarray:
        """Actuated rates θ̇ [rad/s], (4,)."""
        return self._v[self._iv].copy()

    @property
    def chi(self) -> np.ndarray:
        """Pose (x, y, z, φ) read from the state (lower centre [m], shaft angle [rad])."""
        return self.complete_model._chi_of_q(self._q)

    @property
    def drift(self) -> float:
        """Loop drift at the current state: max over closures of ‖p₂ − p₁‖ [m]."""
        r = self._closures.residual(self._data, self._q).reshape(-1, 3)
        return float(np.max(np.linalg.norm(r, axis=1)))

    @property
    def last_drift(self) -> float:
        """Drift found by the last dynamics solve, i.e. at the current state [m]."""
        return self._last_drift

    @property
    def energy(self) -> float:
        """Total mechanical energy T + V [J] of the current state."""
        return self.complete_model.energy(self._q, self._v)

    # ------------------------------------------------------------------ stepping
    def step(self, tau: ArrayLike, dt: float) -> None:
        """Advance by ``dt`` under the torques ``tau`` held constant (zero-order hold).

        Args:
            tau: actuator torques [N m], (4,), finite.
            dt: step [s], > 0; split into ``substeps`` velocity-Verlet substeps.

        Raises:
            ValueError: wrong shape or non-finite ``tau``; non-positive or non-finite ``dt``.
            DriftError: if the loop drift exceeds ``drift_tol`` (the state is the one where
                it was found).
        """
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (4,):
            raise InvalidInputError(f"tau must have shape (4,), got {tau.shape}")
        if not (np.isfinite(tau).all() and math.isfinite(dt) and dt > 0.0):
            if not np.isfinite(tau).all():
                raise InvalidInputError(f"tau must be finite, got {tau}")
            raise InvalidInputError(f"dt must be finite and positive, got {dt!r}")
        cl, data = self._closures, self._data
        change = tau - self._tau_full[self._iv]
        if change.any():  # the held torque changed: update the stored a exactly (affine in τ)
            self._tau_buf[self._iv] = change
            self._a = self._a + cl.acceleration_response(data, self._tau_buf)
            self._tau_full[self._iv] = tau
        h = dt / self.substeps
        hh = 0.5 * h * h
        model, tau_full = self._model, self._tau_full
        q, v, a = self._q, self._v, self._a
        for _ in range(self.substeps):
            q = pin.integrate(model, q, h * v + hh * a)
            a_next = cl.dynamics(data, q, v + h * a, tau_full)  # a fresh array
            v = v + (0.5 * h) * (a + a_next)
            a = a_next
            self._t += h
            drift = cl.max_residual_after_dynamics()
            self._q, self._v, self._a, self._last_drift = q, v, a, drift
            if not drift <= self.drift_tol:
                raise DriftError(
                    drift,
                    self.drift_tol,
                    self._t,
                    f"closure {cl.worst_closure()}",
                    "reduce dt, add substeps or raise the Baumgarte gains",
                )

    def run(self, tau, dt: float) -> np.ndarray:
        """Step through a torque sequence (N, 4), holding each row for ``dt``.

        Returns:
            θ after each step [rad], (N, 4).
        """
        tau = np.asarray(tau, dtype=float)
        if tau.ndim != 2 or tau.shape[1] != 4:
            raise InvalidInputError(f"tau must have shape (N, 4), got {tau.shape}")
        out = np.empty_like(tau)
        for k in range(tau.shape[0]):
            self.step(tau[k], dt)
            out[k] = self._q[self._iq]
        return out
