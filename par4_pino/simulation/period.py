r"""One control period of the closed loop (§V, Fig. 12), written once for both engines.

A sample: measure (θ_m, θ̇_m: the encoder of a plant variation), control (the controller's
law, eqs 31–34 or CTC), saturate (Fig. 12), lag (the actuators of a plant variation), the
uncertainty f of eq (50) at the true state, and the plant's step under τ_plant = τ − f (eq 26)
held over the period. :func:`control_period` is written over :mod:`par4_pino._ops`: the
reference engine runs it on numpy arrays once per sample, the compiled engine traces it on
CasADi symbols into its ``mapaccum`` step. What differs between them is passed in: how the
controller's online model is evaluated (``control``) and how the plant steps (``step``).
The checks on the stepped state (drift, assembly mode) are the loop's
(:meth:`~.spine.ClosedLoop.check_drift`, :meth:`~.spine.ClosedLoop.check_modes`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

from ..control import ControlOutput, Reference, saturate, uncertainty
from .variations import actuate, measure, split_vector

if TYPE_CHECKING:  # pragma: no cover
    from .spine import ClosedLoop

__all__ = ["Control", "Step", "control_period"]

#: The controller of one sample: (θ_m, θ̇_m, reference) → its output (numpy or CasADi).
Control = Callable[[Any, Any, Reference], ControlOutput]
#: The plant's step: (χ, θ, θ̇, τ_plant) → (θ⁺, θ̇⁺, χ⁺, drift [m]) (numpy or CasADi).
Step = Callable[[Any, Any, Any, Any], tuple[Any, Any, Any, Any]]


def control_period(
    loop: ClosedLoop,
    x: Mapping[str, Any],
    ref: Reference,
    *,
    control: Control,
    step: Step,
    variation: Any = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """One sample of ``loop``: the next state and the sample's outputs (numpy or CasADi).

    Args:
        loop: the closed loop (its settings, period and plant variation's structure).
        x: the state's blocks (:attr:`~.spine.LoopLayout.state`): ``theta``, ``dtheta``,
            ``chi`` and, under a plant variation, ``measured`` and ``actuator``.
        ref: the reference of the sample (θ_d, θ̇_d, θ̈_d, τ_d).
        control: the controller at the measured state.
        step: the plant's step over one period under the torque it gets.
        variation: the plant variation's numbers (:meth:`PlantVariation.vector`), under a
            variation only.

    Returns:
        ``(x_next, y)``: the state's blocks after the period, and the outputs' blocks
        (:attr:`~.spine.LoopLayout.outputs`): ``tau`` applied, ``tau_command``,
        ``disturbance`` f, ``kp``, ``kd``, ``drift`` of the step.
    """
    s, dt = loop.settings, loop.dt
    theta, dtheta = x["theta"], x["dtheta"]
    seen, rate = theta, dtheta
    varied = loop.variation is not None
    if varied:
        var = split_vector(variation, loop.robot.params.n_limbs)
        differenced = loop.variation.differenced_velocity
        seen, rate = measure(
            theta, dtheta, x["measured"], var["encoder_resolution"], dt, differenced
        )
    cmd = control(seen, rate, ref)
    tau = saturate(cmd.tau, s.torque_limit)
    if varied:
        tau = actuate(tau, x["actuator"], var["torque_time_constant"], dt)
    f = uncertainty(theta, dtheta, s.uncertainty, s.velocity_uncertainty)
    th, dth, chi, drift = step(x["chi"], theta, dtheta, tau - f)
    x_next = {"theta": th, "dtheta": dth, "chi": chi}
    if varied:
        x_next.update(measured=seen, actuator=tau)
    y = {"tau": tau, "tau_command": cmd.tau, "disturbance": f, "kp": cmd.kp, "kd": cmd.kd}
    y["drift"] = drift
    return x_next, y
