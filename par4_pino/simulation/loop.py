r"""Closed-loop simulation in the paper's setting (§V), the reference loop.

Setting (defaults of :class:`SimulationSettings`): the controller samples at the trajectory's
sample time (10⁻⁴ s) and holds its torque over the period (zero-order hold); the torque is
saturated at ±100 N m (Fig. 12); the un-modelled uncertainty f of eq (50), evaluated at the
sample, acts on the plant as τ_plant = sat(τ) − f (eq 26); θ(0) = θ_d(0) − 0.2 rad on every
joint, θ̇(0) = 0.

Plants:

* ``simplified``: the simplified model (eqs 22–25), compiled, integrated by one classical RK4
  step per control period with forward kinematics re-solved at every stage
  (``plant_step`` of :class:`~par4_pino.simplified.SimplifiedModel`);
* ``complete``: the closed-chain Pinocchio model (:class:`~par4_pino.complete.CompletePlant`),
  integrated as documented there. It is the honest "real robot": the feedforward and CTC
  use the simplified model, so their model error is real.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..control import CONTROLLERS, Reference, make_controller, saturate, uncertainty
from ..errors import ConvergenceError
from ..trajectory import PickAndPlaceSpec, Trajectory
from .result import SimulationResult

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot

PLANTS = ("simplified", "complete")
#: Largest rod-length violation of the simplified plant's forward kinematics [m].
FK_DRIFT_TOLERANCE = 1e-9


@dataclass(frozen=True)
class SimulationSettings:
    """The closed-loop setting of §V.

    Attributes:
        torque_limit: saturation of every actuator [N m] (Fig. 12: 100).
        initial_offset: θ(0) = θ_d(0) − initial_offset [rad] (§V: 0.2).
        uncertainty: amplitude of eq (50)'s f_i = a sin θ_i − a sin θ̇_i [N m] (§V: 2); 0 off.
    """

    torque_limit: float = 100.0
    initial_offset: float = 0.2
    uncertainty: float = 2.0

    def __post_init__(self):
        for k, v in asdict(self).items():
            if not math.isfinite(v):
                raise ValueError(f"simulation setting {k} must be finite, got {v!r}")
        if self.torque_limit <= 0:
            raise ValueError(f"torque_limit must be positive [N m], got {self.torque_limit!r}")


def check_plant(name: str) -> str:
    """Normalise a plant name, or raise ValueError listing the valid ones."""
    key = str(name).lower()
    if key not in PLANTS:
        raise ValueError(f"unknown plant {name!r}; choose one of {', '.join(PLANTS)}")
    return key


class _SimplifiedPlant:
    """The compiled simplified plant, stepped one control period at a time."""

    def __init__(self, robot, theta0, dtheta0, chi0):
        self._step = robot.library.evaluator("plant_step")
        self.theta, self.dtheta, self.chi = theta0.copy(), dtheta0.copy(), chi0.copy()
        self.t = 0.0

    def step(self, tau, dt):
        th, dth, chi, err = self._step(self.chi, self.theta, self.dtheta, tau, dt)
        if not err <= FK_DRIFT_TOLERANCE:
            raise ConvergenceError(
                "simplified plant forward kinematics",
                float(err),
                2,
                detail=f"at t = {self.t:.6g} s",
            )
        self.theta, self.dtheta, self.chi = th, dth, chi
        self.t += dt


def _ctc_dynamics(robot, chi0):
    """M, Cθ̇, G of the simplified model at the measured θ, FK warm-started from the last χ."""
    terms = robot.library.evaluator("model_terms")
    state = {"chi": chi0.copy()}

    def dynamics(theta, dtheta):
        chi = robot.forward_kinematics(theta, guess=state["chi"])
        state["chi"] = chi
        return terms(chi, theta, dtheta)

    return dynamics


def simulate(
    controller: str = "tffpd",
    plant: str = "simplified",
    *,
    widths: Any = None,
    robot: Robot | None = None,
    trajectory: Trajectory | PickAndPlaceSpec | None = None,
    settings: SimulationSettings | None = None,
    **controller_options: Any,
) -> SimulationResult:
    """Run one closed-loop simulation by names, in the paper's setting (§V).

    Args:
        controller: ``"ctc"``, ``"tfpd"`` or ``"tffpd"``.
        plant: ``"simplified"`` or ``"complete"``.
        widths: the 21 fuzzy widths (eq 47) for ``"tffpd"`` (default: Fig. 9/10's).
        robot: a :class:`~par4_pino.robot.Robot` (default: the default robot).
        trajectory: the reference (default: the paper's pick-and-place cycle).
        settings: saturation, initial offset and uncertainty.
        **controller_options: gains ``kp``, ``kd``, or fuzzy tuner options.

    Returns:
        The :class:`SimulationResult`.
    """
    from ..robot import Robot

    ctrl = make_controller(controller, widths=widths, **controller_options)
    plant = check_plant(plant)
    robot = robot if robot is not None else Robot.default()
    settings = settings if settings is not None else SimulationSettings()
    traj = trajectory if isinstance(trajectory, Trajectory) else robot.trajectory(trajectory)
    tau_d = robot.feedforward(traj) if not ctrl.needs_model else np.zeros_like(traj.theta)

    n, dt = len(traj), float(traj.spec.dt)
    theta = traj.theta[0] - settings.initial_offset
    dtheta = np.zeros(4)
    chi = robot.forward_kinematics(theta, guess=traj.chi[0])
    if plant == "simplified":
        sim = _SimplifiedPlant(robot, theta, dtheta, chi)
    else:
        sim = robot.complete_model().plant(theta, dtheta)
    dynamics = _ctc_dynamics(robot, chi) if ctrl.needs_model else None

    out = {k: np.empty((n, 4)) for k in ("theta", "dtheta", "tau", "tau_command", "f", "kp", "kd")}
    ctrl_time = 0.0
    for k in range(n):
        theta, dtheta = sim.theta, sim.dtheta
        ref = Reference(traj.theta[k], traj.dtheta[k], traj.ddtheta[k], tau_d[k])
        t0 = time.perf_counter()
        cmd = ctrl.control(theta, dtheta, ref, dynamics=dynamics)
        ctrl_time += time.perf_counter() - t0
        tau = saturate(cmd.tau, settings.torque_limit)
        f = uncertainty(theta, dtheta, settings.uncertainty)
        for key, val in (
            ("theta", theta),
            ("dtheta", dtheta),
            ("tau", tau),
            ("tau_command", cmd.tau),
            ("f", f),
            ("kp", cmd.kp),
            ("kd", cmd.kd),
        ):
            out[key][k] = val
        if k + 1 < n:
            sim.step(tau - f, dt)
    return SimulationResult(
        t=traj.t,
        theta=out["theta"],
        dtheta=out["dtheta"],
        theta_d=traj.theta,
        dtheta_d=traj.dtheta,
        tau=out["tau"],
        tau_command=out["tau_command"],
        tau_d=tau_d,
        disturbance=out["f"],
        kp=out["kp"],
        kd=out["kd"],
        controller=ctrl.settings(),
        plant=plant,
        settings={
            **asdict(settings),
            "dt": dt,
            "trajectory": asdict(traj.spec),
            "robot": robot.params.name,
            "robot_fingerprint": robot.params.fingerprint(),
            "robot_parameters": robot.params.to_dict(),
        },
        timing={"controller_s_per_step": ctrl_time / n},
    )


__all__ = ["CONTROLLERS", "PLANTS", "SimulationSettings", "check_plant", "simulate"]
