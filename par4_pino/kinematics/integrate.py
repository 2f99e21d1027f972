r"""One RK4 step of a closed chain's reduced dynamics on the constraint manifold of eq (1).

Any model of the dynamics in actuated coordinates, θ̈ = f(χ, θ, θ̇, τ) with χ = FK(θ), is
integrated the same way (the simplified model's plant, and the exact closed-chain model's):
the state is (θ, θ̇), and χ is re-solved at every stage by a few Newton steps on eq (1).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .symbolic import KinematicModel

ForwardDynamics = Callable[[Any, Any, Any, Any], Any]


def rk4_step(
    kin: KinematicModel,
    forward_dynamics: ForwardDynamics,
    chi,
    theta,
    dtheta,
    tau,
    dt,
    newton_steps: int = 1,
    final_steps: int = 2,
) -> tuple:
    r"""One classical RK4 step of θ̈ = f(χ, θ, θ̇, τ) under a torque held over ``dt``.

    χ = FK(θ) is re-solved at every stage by ``newton_steps`` Newton steps on eq (1) from
    the predicted pose χ + c·dt·χ̇ (c = ½, ½, 1, χ̇ = Jθ̇ at the step's start; ``chi`` must
    be FK(θ)): the prediction is within ½|χ̈|(c dt)² ≈ 10⁻⁸ m, so one quadratic step lands
    near round-off. The pose carried to the next step gets ``final_steps`` (2) steps, so the
    state stays on eq (1) even under extreme accelerations.

    Args:
        kin: the robot's kinematics (eqs 1–12).
        forward_dynamics: ``(chi, theta, dtheta, tau) -> ddtheta`` of the model.
        chi, theta, dtheta, tau, dt: the state, its pose, the held torque [N m], the step [s]
            (CasADi expressions or numbers).

    Returns:
        (θ⁺, θ̇⁺, χ⁺, err): err is the rod-length violation at χ⁺ [m] (see ``fk_newton``).
    """
    dchi = kin.jacobian(chi, theta) @ dtheta

    def rate(c, th, dth):
        x, _ = kin.fk_newton(chi + c * dt * dchi, th, newton_steps)
        return dth, forward_dynamics(x, th, dth, tau)

    k1 = dtheta, forward_dynamics(chi, theta, dtheta, tau)
    k2 = rate(0.5, theta + dt / 2 * k1[0], dtheta + dt / 2 * k1[1])
    k3 = rate(0.5, theta + dt / 2 * k2[0], dtheta + dt / 2 * k2[1])
    k4 = rate(1.0, theta + dt * k3[0], dtheta + dt * k3[1])
    th = theta + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
    dth = dtheta + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    x, err = kin.fk_newton(chi + dt * dchi, th, final_steps)
    return th, dth, x, err
