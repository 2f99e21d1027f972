r"""Simulated measurements: motion data recorded on a plant, with sensor noise.

Closed loop (default): the reference is tracked on the plant (``complete``, RK4) by TFPD with
a model's feedforward, without eq (50)'s uncertainty or an initial offset; the torque recorded
at a sample is the mean of the two held torques around it. Open loop: the plant model's
inverse dynamics along the reference. :class:`MeasurementNoise`: an encoder of 2^bits counts
per turn plus Gaussian noise on θ and τ, seeded. Why the mean torque (measured):
docs/theory.md, §Exciting trajectory, data, fit (Module notes:
``par4_pino.identification.simulate``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InvalidInputError
from ..simulation import ClosedLoop, SimulationSettings
from .data import MotionData

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot
    from ..trajectory import Trajectory

__all__ = ["LOOPS", "MeasurementNoise", "SimulatedMeasurement", "simulate_measurements"]

#: How the data are recorded: tracked by TFPD on the plant, or the plant model's torques.
LOOPS = ("closed", "open")


@dataclass(frozen=True)
class MeasurementNoise:
    """Sensor noise of simulated measurements.

    Attributes:
        tau: standard deviation of Gaussian torque noise [N m].
        theta: standard deviation of Gaussian angle noise [rad].
        encoder_bits: θ is rounded to the step 2π/2^bits of an encoder (0: no rounding;
            18 bits: a step of 2.4·10⁻⁵ rad, a rounding error of σ = 6.9·10⁻⁶ rad).
    """

    tau: float = 0.0
    theta: float = 0.0
    encoder_bits: int = 0

    def __post_init__(self):
        for k in ("tau", "theta"):
            v = float(getattr(self, k))
            if not (math.isfinite(v) and v >= 0):
                raise InvalidInputError(f"noise {k} must be a non-negative number, got {v!r}")
        if int(self.encoder_bits) != self.encoder_bits or not 0 <= self.encoder_bits <= 52:
            raise InvalidInputError(
                f"encoder_bits must be an integer in 0..52, got {self.encoder_bits!r}"
            )

    def apply(self, theta: np.ndarray, tau: np.ndarray, rng: np.random.Generator):
        """Noisy copies of θ and τ."""
        th = theta + self.theta * rng.standard_normal(theta.shape) if self.theta else theta.copy()
        if self.encoder_bits:
            step = 2.0 * math.pi / 2.0**self.encoder_bits
            th = np.round(th / step) * step
        ta = tau + self.tau * rng.standard_normal(tau.shape) if self.tau else tau.copy()
        return th, ta


@dataclass(frozen=True)
class SimulatedMeasurement:
    """Simulated data and what produced it.

    Attributes:
        data: the measurements (noisy), at the sample time.
        clean: the same samples without sensor noise.
        dtheta: the plant's θ̇ at the samples (N, n) [rad/s] (not in the data: for tests).
        settings: plant, loop, controller, feedforward, noise, seed, sample time.
        tracking_error: max |θ − θ_d| of the closed loop [rad] (0 open loop).
    """

    data: MotionData
    clean: MotionData
    dtheta: np.ndarray
    settings: dict[str, Any]
    tracking_error: float


def run_variation(variation: Any) -> dict[str, Any]:
    """A variation's settings (a :class:`PlantVariation` or a dict of its fields)."""
    from ..simulation.variations import check_variation

    return check_variation(variation).settings()


def simulate_measurements(
    robot: Robot,
    trajectory: Trajectory,
    *,
    noise: MeasurementNoise | None = None,
    seed: int = 0,
    sample_time: float = 1e-3,
    plant: str = "complete",
    loop: str = "closed",
    feedforward: Any = "simplified",
    source: str = "simulated",
    variation: Any = None,
) -> SimulatedMeasurement:
    """Record motion data on a plant (see the module docstring).

    Args:
        robot: the robot simulated (its parameters are the "true" ones).
        trajectory: the reference, sampled at the control period (which must divide
            ``sample_time``).
        noise: sensor noise (default none).
        seed: the noise's seed.
        sample_time: the data's sample time [s].
        plant: a plant of :data:`~par4_pino.simulation.PLANTS` (closed loop), or a model
            name or object (open loop: its inverse dynamics).
        loop: ``"closed"`` or ``"open"``.
        feedforward: the closed loop's feedforward model (a name or a model object).
        source: the data's label.
        variation: how the closed loop's plant departs from the robot
            (:class:`~par4_pino.simulation.PlantVariation`: payload, joint friction, rotor
            inertia...; closed loop only).

    Raises:
        ValueError: a bad loop, a variation in open loop, or a sample time that is not a
            multiple of the trajectory's.
    """
    if loop not in LOOPS:
        raise InvalidInputError(f"unknown loop {loop!r}; choose one of {', '.join(LOOPS)}")
    if variation is not None and loop != "closed":
        raise InvalidInputError("a plant variation needs the closed loop (loop='closed')")
    noise = noise if noise is not None else MeasurementNoise()
    dt = float(trajectory.t[1] - trajectory.t[0])
    step = round(sample_time / dt)
    if step < 1 or abs(step * dt - sample_time) > 1e-9 * sample_time:
        raise InvalidInputError(
            f"sample_time {sample_time!r} s must be a multiple of the trajectory's step {dt!r} s"
        )
    tr = trajectory
    if loop == "closed":
        settings = SimulationSettings(initial_offset=0.0, uncertainty=0.0)
        run = ClosedLoop(
            "tfpd",
            plant,
            robot=robot,
            trajectory=tr,
            settings=settings,
            model=feedforward,
            variation=variation,
        ).run("reference")
        theta, dtheta = run.theta, run.dtheta
        # The torque acting at t_k: the zero-order hold switches there, from τ_{k−1} to τ_k;
        # their mean is what the motion around t_k integrates (central differences of θ
        # see it), the command τ_k alone would lead the motion by half a control period.
        tau = np.vstack([run.tau[:1], 0.5 * (run.tau[1:] + run.tau[:-1])])
        tracking = float(np.max(np.abs(run.error)))
    else:
        theta, dtheta = tr.theta, tr.dtheta
        tau = robot.model(plant).inverse_dynamics(tr.theta, tr.dtheta, tr.ddtheta, chi=tr.chi)
        tracking = 0.0
    keep = slice(0, None, step)
    t, theta, dtheta, tau = tr.t[keep], theta[keep], dtheta[keep], tau[keep]
    rng = np.random.default_rng(seed)
    th_n, tau_n = noise.apply(theta, tau, rng)
    info = {
        "plant": str(getattr(plant, "name", plant)),
        "loop": loop,
        "controller": "tfpd" if loop == "closed" else None,
        "feedforward": str(getattr(feedforward, "name", feedforward)) if loop == "closed" else None,
        "noise": asdict(noise),
        "variation": None if variation is None else run_variation(variation),
        "seed": int(seed),
        "sample_time_s": float(sample_time),
        "control_period_s": dt,
        "robot": robot.params.name,
        "robot_fingerprint": robot.params.fingerprint(),
    }
    return SimulatedMeasurement(
        data=MotionData(t, th_n, tau_n, source=source),
        clean=MotionData(t, theta, tau, source=f"{source} (noise-free)"),
        dtheta=dtheta,
        settings=info,
        tracking_error=tracking,
    )
