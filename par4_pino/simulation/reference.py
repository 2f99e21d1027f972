"""The reference engine: the closed loop of a :class:`~.spine.ClosedLoop` as a Python loop.

Numpy controllers, a :class:`~.plants.Plant` object stepped once per control period, and for
a controller that evaluates its model online (CTC) the robot's compiled model at the
measured θ, its pose solved by forward kinematics warm-started from the previous sample.
It measures the controller's online cost per step (the paper's computing-cost argument).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from ..control import Reference, saturate, uncertainty
from .spine import ClosedLoop, register_engine
from .variations import VariedPlant, actuate, measure, split_vector

if TYPE_CHECKING:  # pragma: no cover
    from ..control import Dynamics
    from .result import SimulationResult


def online_dynamics(loop: ClosedLoop) -> Dynamics:
    """(θ, θ̇) → (M, C θ̇, G) of the controller's model, compiled, at FK(θ)."""
    robot, model = loop.robot, loop.robot.model(loop.controller.model)
    state = {"chi": loop.initial_state.chi.copy()}

    def dynamics(theta, dtheta):
        chi = robot.forward_kinematics(theta, guess=state["chi"])
        state["chi"] = chi
        return model.terms(theta, dtheta, chi=chi)

    return dynamics


@register_engine("reference")
class ReferenceEngine:
    """The reference engine of one :class:`~.spine.ClosedLoop` (see the module docstring)."""

    def __init__(self, loop: ClosedLoop) -> None:
        self.loop = loop

    def run(self, parameters: Any = None, variation: Any = None) -> SimulationResult:
        """One run, as a :class:`~par4_pino.simulation.SimulationResult` (``variation``: the
        plant variation's numbers, default the loop's own)."""
        return run_reference(self.loop, parameters, variation)


def run_reference(
    loop: ClosedLoop, parameters: Any = None, variation: Any = None
) -> SimulationResult:
    """One run of ``loop`` on the reference engine (see the module docstring).

    Args:
        loop: the closed loop.
        parameters: the controller's parameters (default: its own).
        variation: the plant variation's numbers (default: the loop's own, if any).
    """
    p = loop.parameters(parameters)
    ctrl = loop.controller if parameters is None else loop.controller.with_parameters(p)
    x0, tr, s = loop.initial_state, loop.trajectory, loop.settings
    v = loop.variation_vector(variation)
    if loop.variation is None:
        plant = loop.plant_kind.start(loop.robot, x0.theta, x0.dtheta, x0.chi)
    else:
        plant = VariedPlant(loop.robot, loop.plant, v, x0.theta, x0.dtheta, x0.chi)
        var = split_vector(v, len(x0.theta))
        memory = loop.layout.state.split(loop.initial_vector(v))
        measured, applied = memory["measured"], memory["actuator"]
    dynamics = online_dynamics(loop) if ctrl.needs_model else None
    n, dt, tau_d = loop.n_samples, loop.dt, loop.tau_d
    names = ("theta", "dtheta", *(k for k in loop.layout.outputs if k != "drift"))
    out = {k: np.empty_like(tr.theta) for k in names}
    ctrl_time = 0.0
    for k in range(n):
        theta, dtheta = plant.theta, plant.dtheta
        seen, rate = theta, dtheta
        if loop.variation is not None:
            seen, rate = measure(
                theta,
                dtheta,
                measured,
                var["encoder_resolution"],
                dt,
                loop.variation.differenced_velocity,
            )
        ref = Reference(tr.theta[k], tr.dtheta[k], tr.ddtheta[k], tau_d[k])
        t0 = time.perf_counter()
        cmd = ctrl.control(seen, rate, ref, dynamics=dynamics)
        ctrl_time += time.perf_counter() - t0
        tau = saturate(cmd.tau, s.torque_limit)
        if loop.variation is not None:
            tau = applied = actuate(tau, applied, var["torque_time_constant"], dt)
            measured = seen
        f = uncertainty(theta, dtheta, s.uncertainty, s.velocity_uncertainty)
        for key, val in zip(names, (theta, dtheta, tau, cmd.tau, f, cmd.kp, cmd.kd)):
            out[key][k] = val
        if k + 1 < n:
            plant.step(tau - f, dt)
            loop.check_modes(plant.chi, plant.theta, k + 1)
    return loop.result(
        out,
        parameters=p,
        engine="reference",
        timing={"controller_s_per_step": ctrl_time / n},
        variation=v if loop.variation is not None else None,
    )
