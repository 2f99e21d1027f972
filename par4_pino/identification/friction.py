r"""Joint friction in the identification: Coulomb and viscous, per actuated joint.

.. math::
    τ_j = (Y_1 β)_j + F_{c,j}\,\tanh(\dotθ_j / v_s) + F_{v,j}\,\dotθ_j ,

linear in F_c [N m] and F_v [N m s/rad], so they are 2n more regressor columns; v_s =
:data:`DEFAULT_FRICTION_VELOCITY` (0.01 rad/s; 0 gives sign(θ̇)). The identified model's
inverse dynamics include the friction, as part of the Cθ̇ term of the ``Model`` protocol.

The smoothing and its limits (a modelling choice): docs/theory.md, §Exciting trajectory,
data, fit (Module notes: ``par4_pino.identification.friction``) and docs/paper-notes.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..simulation.variations import DEFAULT_FRICTION_VELOCITY

__all__ = ["DEFAULT_FRICTION_VELOCITY", "FrictionModel"]


@dataclass(frozen=True)
class FrictionModel:
    """Coulomb and viscous friction per actuated joint, linear in its coefficients.

    Attributes:
        n_joints: n.
        velocity: v_s of the smooth Coulomb law tanh(θ̇/v_s) [rad/s]; 0: the plain sign.

    Raises:
        ParameterError: a negative or non-finite velocity, or fewer than one joint.
    """

    n_joints: int = 4
    velocity: float = DEFAULT_FRICTION_VELOCITY

    def __post_init__(self):
        v = float(self.velocity)
        if not (math.isfinite(v) and v >= 0):
            raise ParameterError(
                "friction_velocity", f"must be a non-negative number [rad/s], got {self.velocity!r}"
            )
        if int(self.n_joints) != self.n_joints or self.n_joints < 1:
            raise ParameterError("n_joints", f"must be a positive integer, got {self.n_joints!r}")
        object.__setattr__(self, "velocity", v)
        object.__setattr__(self, "n_joints", int(self.n_joints))

    @property
    def size(self) -> int:
        """2n, the number of coefficients."""
        return 2 * self.n_joints

    @property
    def names(self) -> tuple[str, ...]:
        """``joint1.coulomb`` … ``joint4.coulomb``, then ``joint1.viscous`` …"""
        n = self.n_joints
        return tuple(f"joint{j + 1}.coulomb" for j in range(n)) + tuple(
            f"joint{j + 1}.viscous" for j in range(n)
        )

    @property
    def units(self) -> tuple[str, ...]:
        """N m for the Coulomb coefficients, N m s/rad for the viscous ones."""
        return ("N m",) * self.n_joints + ("N m s/rad",) * self.n_joints

    @property
    def law(self) -> str:
        """The Coulomb law, in words."""
        if self.velocity == 0:
            return "Fc sign(dtheta) + Fv dtheta"
        return f"Fc tanh(dtheta / {self.velocity:g} rad/s) + Fv dtheta"

    def coulomb_shape(self, dtheta: Any) -> np.ndarray:
        """tanh(θ̇/v_s) (sign(θ̇) for v_s = 0), elementwise."""
        dtheta = np.asarray(dtheta, dtype=float)
        if self.velocity == 0:
            return np.sign(dtheta)
        return np.tanh(dtheta / self.velocity)

    def regressor(self, dtheta: Any) -> np.ndarray:
        """The friction columns, (n, 2n) or (N, n, 2n): τ_f = Y_f (F_c, F_v)."""
        dtheta = np.asarray(dtheta, dtype=float)
        n = self.n_joints
        eye = np.eye(n)
        c = self.coulomb_shape(dtheta)[..., :, None] * eye
        v = dtheta[..., :, None] * eye
        return np.concatenate([c, v], axis=-1)

    def torque(self, dtheta: Any, coefficients: Any) -> np.ndarray:
        """τ_f = F_c tanh(θ̇/v_s) + F_v θ̇ [N m], (n,) or (N, n)."""
        k = np.asarray(coefficients, dtype=float)
        n = self.n_joints
        return self.coulomb_shape(dtheta) * k[:n] + np.asarray(dtheta, dtype=float) * k[n:]

    def to_dict(self) -> dict[str, Any]:
        """Plain data (:meth:`from_dict` reads it back)."""
        return {"law": self.law, "velocity_rad_s": self.velocity, "n_joints": self.n_joints}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FrictionModel:
        """The model of :meth:`to_dict`."""
        return cls(n_joints=int(data["n_joints"]), velocity=float(data["velocity_rad_s"]))
