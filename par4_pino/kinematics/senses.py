r"""The physical sense of each actuated joint, and the initial error of §V in both conventions.

The height of elbow i changes with θ_i as ∂B_z,i/∂θ_i = b sin β_i sin θ_i; its sign s_i is
the joint's physical sense (+1 if a positive step raises the elbow). On the default robot
s = (−, +, −, +) along the cycle, while eq (14) gives every θ_i the same sense. The initial
error θ(0) = θ_d(0) − e0 of §V is therefore applied in one of
:data:`INITIAL_ERROR_CONVENTIONS`: ``"physical"`` (default, every elbow moves the same way,
θ_i(0) = θ_d,i(0) + e0 s_i) or ``"coordinates"`` (θ_i(0) = θ_d,i(0) − e0 on every joint).

The derivation and the default robot's figures: docs/theory.md, §Eq (50) and the closed
loop (Module notes: ``par4_pino.kinematics.senses``).
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidInputError, SenseError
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
