r"""One control period of the closed loop (§V, Fig. 12), written once for both engines.

A sample: measure (θ_m, θ̇_m: the encoder of a plant variation), control (the controller's
law, eqs 31–34 or CTC), saturate (Fig. 12), lag (the actuators of a plant variation), the
uncertainty f of eq (50) at the true state, and the plant's step under τ_plant = τ − f (eq 26)
held over the period. :class:`TorqueLimits` is the saturation at the actuators'
torque-speed envelope. :func:`control_period` is written over :mod:`par4_pino._ops`: the
reference engine runs it on numpy arrays once per sample, the compiled engine traces it on
CasADi symbols into its ``mapaccum`` step. What differs between them is passed in: how the
controller's online model is evaluated (``control``) and how the plant steps (``step``).
The checks on the stepped state (drift, assembly mode) are the loop's
(:meth:`~.spine.ClosedLoop.check_drift`, :meth:`~.spine.ClosedLoop.check_modes`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .._ops import backend
from ..control import ControlOutput, Reference, uncertainty
from .variations import actuate, measure, split_vector

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot

#: A :class:`~.spine.ClosedLoop` (not imported: it imports this module).
ClosedLoop = Any

__all__ = ["Control", "Step", "TorqueLimits", "control_period"]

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
    tau = loop.torque_limits.saturate(cmd.tau, dtheta)  # at the drive's true speed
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


@dataclass(frozen=True)
class TorqueLimits:
    """The saturation block of the loop (Fig. 12) at the actuators' torque-speed envelope.

    Attributes:
        peak: the largest |τ| of each joint [N m], (n,).
        knee_speed: joint speed up to which ``peak`` is available [rad/s], (n,), or None: a
            flat ±peak at every speed (the paper's saturation).
        max_speed: speed at which the envelope reaches 0 [rad/s], (n,) (with a knee only).

    The envelope is evaluated at the plant's true joint speed of the sample (the drive's):
    peak up to the knee, then falling linearly to 0 at ``max_speed``, 0 beyond
    (:meth:`par4_pino.params.ActuatorParameters.torque_limit`). Without a knee the loop does
    not cut the torque beyond ``max_speed``: that speed is a limit for the planner, and a
    loop that exceeds it is reported, not silently stopped.
    """

    peak: tuple[float, ...]
    knee_speed: tuple[float, ...] | None = None
    max_speed: tuple[float, ...] | None = None

    @classmethod
    def of(cls, robot: Robot, override: float | None = None) -> TorqueLimits:
        """The limits of ``robot``'s ``[actuators]``, or a flat ±``override`` on every joint
        (``SimulationSettings.torque_limit``, ``--torque-limit``)."""
        n = robot.params.n_limbs
        if override is not None:
            return cls((float(override),) * n)
        a = robot.params.actuators
        if a.knee_speed is None:
            return cls(tuple(a.peak_torque))
        return cls(tuple(a.peak_torque), tuple(a.knee_speed), tuple(a.max_speed))

    def __call__(self, dtheta: Any) -> Any:
        """The limit of each joint at joint speeds θ̇ [rad/s] (numpy (..., n) or CasADi (n,))."""
        b = backend(dtheta)
        peak = b.const(np.asarray(self.peak))
        if self.knee_speed is None:
            return peak
        knee, top = b.const(np.asarray(self.knee_speed)), b.const(np.asarray(self.max_speed))
        w = b.fmax(dtheta, -dtheta)  # |θ̇|, exactly
        falling = b.fmax(peak * (top - w) / (top - knee), 0.0)
        return b.where(w <= knee, peak, falling)

    def saturate(self, tau: Any, dtheta: Any) -> Any:
        """τ clipped to ± the limit at θ̇ (numpy or CasADi) [N m]."""
        lim = self(dtheta)
        return backend(tau, dtheta).clip(tau, -lim, lim)

    def describe(self) -> Any:
        """The limit as recorded with results: one number when flat and equal on every joint
        (the paper's 100 N m), else the peaks per joint [N m]."""
        if len(set(self.peak)) == 1:
            return self.peak[0]
        return list(self.peak)

    def envelope(self) -> dict[str, list[float]] | None:
        """The envelope's speeds, as recorded with results, or None (flat)."""
        if self.knee_speed is None:
            return None
        return {"knee_speed": list(self.knee_speed), "max_speed": list(self.max_speed)}

    @classmethod
    def from_settings(cls, settings: Mapping[str, Any], n: int) -> TorqueLimits:
        """The limits a result's settings record (:meth:`describe`, :meth:`envelope`);
        a result without a limit: +inf."""
        peak = np.broadcast_to(np.asarray(settings.get("torque_limit", np.inf), float), (n,))
        env = settings.get("torque_envelope")
        if not env:
            return cls(tuple(float(x) for x in peak))
        return cls(
            tuple(float(x) for x in peak),
            tuple(float(x) for x in env["knee_speed"]),
            tuple(float(x) for x in env["max_speed"]),
        )
