r"""The physical sense of each actuated joint, and the initial error of §V in both conventions.

With B_i = A_i + R_i R_z(θ_i)(b, 0, 0)ᵀ and R_i = R_z(α_i) R_y(β_i), the height of elbow i is
B_z,i = −b sin β_i cos θ_i, so

.. math::
    ∂B_{z,i}/∂θ_i = b\, (R_i\, (−\sin θ_i, \cos θ_i, 0)ᵀ)_z = b \sin β_i \sin θ_i .

Its sign s_i is the joint's physical sense: s_i = +1 if a positive step of θ_i raises elbow
i, −1 if it lowers it. On the default robot (β = (−45, +45, +45, −45)°, θ_d along the
paper's cycle in (1.35, 2.09), (0.96, 1.41), (−1.63, −1.13), (−2.19, −1.73) rad) s = (−, +,
−, +) everywhere on the cycle: a uniform step of all four θ_i raises two elbows and lowers
the other two, which turns the end-effector (a screw motion), while the paper's eq (14) uses
the same cos θ_i gravity term on every arm, i.e. gives every θ_i the same physical sense.

The initial error θ(0) = θ_d(0) − e0 of §V is therefore applied in one of two conventions
(:data:`INITIAL_ERROR_CONVENTIONS`):

* ``"physical"`` (the paper's protocol, the default): θ_i(0) = θ_d,i(0) + e0 s_i, every
  elbow moves the same physical way: up for e0 > 0. That is θ(0) = θ_d(0) − e0 in joint
  coordinates that all share the sense of our θ_1 and θ_3 (a positive step lowers the
  elbow); it is the direction that reproduces the sign pattern (−, +, −, +) of Table III in
  our coordinates (a start with every elbow lowered gives (+, −, +, −));
* ``"coordinates"``: θ_i(0) = θ_d,i(0) − e0 on every coordinate, whatever its sense (the
  package's convention before issue 18; on the default cycle it starts the end-effector
  turned by ≈ 21.8 rad).
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidInputError, Par4Error
from ..params import RobotParameters

__all__ = [
    "INITIAL_ERROR_CONVENTIONS",
    "SenseError",
    "check_convention",
    "elbow_heights",
    "elbow_rates",
    "initial_offsets",
    "joint_senses",
]

#: The conventions of the initial error (module docstring): name → what it does.
INITIAL_ERROR_CONVENTIONS = {
    "physical": "every elbow moves the same physical way (up for a positive error)",
    "coordinates": "the same offset on every joint coordinate, whatever its sense",
}
#: |∂B_z/∂θ| below this fraction of b: the elbow is at the top or bottom of its circle, the
#: joint has no vertical sense there.
SENSE_TOLERANCE = 1e-6


class SenseError(Par4Error, ValueError):
    """A joint has no physical sense at θ: its elbow is at the top or bottom of its circle.

    Attributes:
        limb: 1-based limb.
        theta: the joint angles [rad], (n,).
    """

    def __init__(self, limb: int, theta) -> None:
        self.limb = int(limb)
        self.theta = tuple(float(t) for t in theta)
        txt = ", ".join(f"{t:.6g}" for t in self.theta)
        super().__init__(
            f"joint {self.limb} has no physical sense at theta = ({txt}): its elbow is at the "
            "top or bottom of its circle (dB_z/dtheta = 0); use "
            "initial_error_convention='coordinates'"
        )


def check_convention(name: str) -> str:
    """``name`` if it is one of :data:`INITIAL_ERROR_CONVENTIONS`, else a ValueError naming them."""
    if name not in INITIAL_ERROR_CONVENTIONS:
        raise InvalidInputError(
            f"unknown initial-error convention {name!r}; choose one of "
            f"{', '.join(INITIAL_ERROR_CONVENTIONS)}"
        )
    return name


def elbow_heights(params: RobotParameters, theta) -> np.ndarray:
    """B_z,i, the elbows' heights [m], (n,) or (N, n) for θ (n,) or (N, n) [rad]."""
    th = np.asarray(theta, dtype=float)
    R = params.R  # (n, 3, 3)
    b = params.arms.inner_length
    return params.a[:, 2] + b * (R[:, 2, 0] * np.cos(th) + R[:, 2, 1] * np.sin(th))


def elbow_rates(params: RobotParameters, theta) -> np.ndarray:
    """∂B_z,i/∂θ_i [m/rad], the same shape as θ: how fast each elbow rises per radian."""
    th = np.asarray(theta, dtype=float)
    R = params.R
    b = params.arms.inner_length
    return b * (-R[:, 2, 0] * np.sin(th) + R[:, 2, 1] * np.cos(th))


def joint_senses(params: RobotParameters, theta) -> np.ndarray:
    """s_i = sign(∂B_z,i/∂θ_i) at θ (n,) [rad]: +1 if a positive step raises elbow i, −1 if
    it lowers it, (n,).

    Raises:
        SenseError: a joint whose elbow is at the top or bottom of its circle.
    """
    th = np.asarray(theta, dtype=float).reshape(-1)
    rate = elbow_rates(params, th)
    flat = np.flatnonzero(~(np.abs(rate) > SENSE_TOLERANCE * params.arms.inner_length))
    if flat.size:
        raise SenseError(int(flat[0]) + 1, th)
    return np.sign(rate)


def initial_offsets(
    params: RobotParameters, theta_d0, error: float, convention: str = "physical"
) -> np.ndarray:
    """The offsets δ with θ(0) = θ_d(0) − δ, (n,) [rad], of an initial error ``error`` [rad].

    ``"physical"``: δ_i = −error · s_i (:func:`joint_senses` at θ_d(0)), every elbow moves
    the same way (up for error > 0); ``"coordinates"``: δ_i = error on every joint.

    Raises:
        ValueError: an unknown convention.
        SenseError: ``"physical"`` at a θ_d(0) where a joint has no sense (and error ≠ 0).
    """
    th = np.asarray(theta_d0, dtype=float).reshape(-1)
    check_convention(convention)
    if convention == "coordinates" or error == 0.0:
        return np.full(th.shape, float(error))
    return -float(error) * joint_senses(params, th)
