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

from ..control import Reference
from .period import control_period
from .spine import ClosedLoop, register_engine
from .variations import VariedPlant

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
    x0 = loop.initial_state
    v = loop.variation_vector(variation)
    if loop.variation is None:
        plant = loop.plant_kind.start(loop.robot, x0.theta, x0.dtheta, x0.chi)
    else:
        plant = VariedPlant(loop.robot, loop.plant, v, x0.theta, x0.dtheta, x0.chi)
    x = loop.layout.state.split(loop.initial_vector(v))
    dynamics = online_dynamics(loop) if ctrl.needs_model else None
    n, dt, lay = loop.n_samples, loop.dt, loop.layout
    names = ("theta", "dtheta", *(k for k in lay.outputs if k != "drift"))
    out = {k: np.empty((n, len(x0.theta))) for k in names}
    out["chi"] = np.empty((n, len(x0.chi)))
    names = (*names, "chi")
    ctrl_time = 0.0

    def control(seen, rate, ref):
        nonlocal ctrl_time
        t0 = time.perf_counter()
        cmd = ctrl.control(seen, rate, ref, dynamics=dynamics)
        ctrl_time += time.perf_counter() - t0
        return cmd

    advance = getattr(plant, "advance", None)

    def step(chi, theta, dtheta, tau):  # a plant without ``advance`` checks its drift itself
        if advance is not None:
            drift = advance(tau, dt)
        else:
            plant.step(tau, dt)
            drift = 0.0
        return plant.theta, plant.dtheta, plant.chi, drift

    def hold(chi, theta, dtheta, tau):  # after the last sample: no step
        return theta, dtheta, chi, 0.0

    refs = loop.reference
    for k in range(n):
        last = k + 1 == n
        ref = Reference(*lay.reference.split(refs[k]).values())
        x_next, y = control_period(
            loop, x, ref, control=control, step=hold if last else step, variation=v
        )
        for key in names:
            out[key][k] = x[key] if key in x else y[key]
        if not last:
            loop.check_sample(k + 1, x_next["theta"], x_next["chi"], y["drift"])
        x = x_next
    return loop.result(
        out,
        parameters=p,
        engine="reference",
        timing={"controller_s_per_step": ctrl_time / n},
        variation=v if loop.variation is not None else None,
    )
