r"""Motion data recorded on MuJoCo: identification data from a model that is not ours.

The robot's MJCF (:func:`~par4_pino.complete.mjcf.generate_mjcf`) is simulated by MuJoCo's
own engine: soft equality constraints for the eight loop closures and the screw, its RK4
integrator, its constraint solver; joint friction through MuJoCo's ``frictionloss`` (dry
friction as a constraint, bounded by F_c and regularised by MuJoCo's solver, not a tanh:
made nearly hard here, :data:`FRICTION_TIME_CONSTANT`) and ``damping`` (viscous, F_v) on the
four actuated joints. The reference is tracked by TFPD's
law τ = τ_d + K_p(θ_d − θ) + K_d(θ̇_d − θ̇) (§V's gains) with the feedforward τ_d of a model
of ours (the simplified one by default: the robot is not known yet), one torque per control
period of the reference (its dt, MuJoCo's timestep). What is recorded, as in
:func:`~par4_pino.identification.simulate_measurements`: the angles at the sample instants
and the mean of the torques held before and after each, decimated to the sample time, with
sensor noise. Needs ``mujoco`` (the ``mujoco-core`` distribution).
"""

from __future__ import annotations

from dataclasses import asdict
from typing import TYPE_CHECKING, Any

import numpy as np

from .._deps import require
from ..complete.mjcf import generate_mjcf, mujoco_state, mujoco_theta
from ..complete.model import CompleteModel
from ..complete.urdf import ACTUATED_JOINTS
from ..errors import InvalidInputError
from .data import MotionData
from .simulate import MeasurementNoise, SimulatedMeasurement

if TYPE_CHECKING:  # pragma: no cover
    from ..params import RobotParameters
    from ..robot import Robot
    from ..trajectory import Trajectory

__all__ = ["FRICTION_TIME_CONSTANT", "mujoco_measurements"]

#: Time constant [s] of MuJoCo's dry-friction constraints (``solref``), at its floor of two
#: timesteps. MuJoCo's default, 0.02 s with ``solimp`` 0.9..0.95 (tuned for stable contacts
#: at 2 ms steps), makes ``frictionloss`` a soft constraint whose force is not a function of
#: the joint velocity: below ~0.1 rad/s it opposes the applied acceleration as much as the
#: motion. Measured: with it, the fit's residual stays 6-7x the torque noise whatever the
#: Coulomb law's width (0 to 0.5 rad/s), and F_c comes out 0.33-0.42 N m for 0.5 N m. At the
#: floor the friction saturates within ~1e-3 rad/s, as a drive's dry friction does.
FRICTION_TIME_CONSTANT = 2e-4


def _mujoco():
    return require("mujoco", package="mujoco", extra="test", needed_by="MuJoCo data")


def mujoco_measurements(
    robot: Robot,
    trajectory: Trajectory,
    *,
    params: RobotParameters | None = None,
    coulomb: Any = 0.0,
    viscous: Any = 0.0,
    noise: MeasurementNoise | None = None,
    seed: int = 0,
    sample_time: float = 1e-3,
    kp: float = 2e4,
    kd: float = 2e2,
    feedforward: Any = "simplified",
    source: str = "mujoco",
    friction_time_constant: float | None = FRICTION_TIME_CONSTANT,
) -> SimulatedMeasurement:
    """Record motion data on MuJoCo (see the module docstring).

    Args:
        robot: the robot whose feedforward drives the loop (our model of it).
        trajectory: the reference; its step is MuJoCo's timestep and the control period.
        params: the robot MuJoCo simulates (default ``robot.params``): its MJCF.
        coulomb: F_c per actuated joint [N m] (MuJoCo ``frictionloss``), scalar or (n,).
        viscous: F_v per actuated joint [N m s/rad] (MuJoCo ``damping``), scalar or (n,).
        noise: sensor noise (default none).
        seed: the noise's seed.
        sample_time: the data's sample time [s], a multiple of the trajectory's step.
        kp: TFPD's proportional gain [N m/rad].
        kd: TFPD's derivative gain [N m s/rad].
        feedforward: the model of τ_d (a name or a model object).
        source: the data's label.
        friction_time_constant: the ``solref`` time constant [s] of the friction constraints
            (with ``solimp`` 0.99999: nearly hard); None: MuJoCo's defaults (see
            :data:`FRICTION_TIME_CONSTANT`).

    Raises:
        MissingDependencyError: MuJoCo is not installed.
        ValueError: negative friction, or a sample time that is not a multiple of the step.
    """
    mujoco = _mujoco()
    params = params if params is not None else robot.params
    n = len(ACTUATED_JOINTS)
    fc = np.broadcast_to(np.asarray(coulomb, dtype=float), (n,)).copy()
    fv = np.broadcast_to(np.asarray(viscous, dtype=float), (n,)).copy()
    if not (np.all(np.isfinite(fc)) and np.all(fc >= 0) and np.all(np.isfinite(fv))):
        raise InvalidInputError(
            f"coulomb and viscous must be finite and non-negative, got {fc}, {fv}"
        )
    if np.any(fv < 0):
        raise InvalidInputError(f"viscous must be non-negative, got {fv}")
    noise = noise if noise is not None else MeasurementNoise()
    tr = trajectory
    dt = float(tr.t[1] - tr.t[0])
    step = round(sample_time / dt)
    if step < 1 or abs(step * dt - sample_time) > 1e-9 * sample_time:
        raise InvalidInputError(
            f"sample_time {sample_time!r} s must be a multiple of the trajectory's step {dt!r} s"
        )
    mj = mujoco.MjModel.from_xml_string(generate_mjcf(params))
    mj.opt.timestep = dt
    dofs = np.array([int(mj.joint(name).dofadr[0]) for name in ACTUATED_JOINTS])
    mj.dof_frictionloss[dofs] = fc
    mj.dof_damping[dofs] = fv
    if friction_time_constant is not None:
        mj.dof_solref[dofs] = (max(friction_time_constant, 2 * dt), 1.0)
        mj.dof_solimp[dofs] = (0.99999, 0.99999, 0.001, 0.5, 2.0)
    cm = CompleteModel(params)
    asm = cm.assemble(tr.theta[0], dtheta=tr.dtheta[0])
    d = mujoco.MjData(mj)
    d.qpos[:], d.qvel[:] = mujoco_state(mj, cm, asm.q, asm.v)
    mujoco.mj_forward(mj, d)
    ff = robot.feedforward(tr, model=feedforward)
    N = len(tr.t)
    theta = np.empty((N, n))
    dtheta = np.empty((N, n))
    tau = np.empty((N, n))
    for k in range(N):
        th = mujoco_theta(mj, d.qpos)
        dth = d.qvel[dofs]
        theta[k], dtheta[k] = th, dth
        tau[k] = ff[k] + kp * (tr.theta[k] - th) + kd * (tr.dtheta[k] - dth)
        d.ctrl[:] = tau[k]
        mujoco.mj_step(mj, d)
    # the torque acting at t_k: the mean of the held τ_{k−1} and τ_k (see simulate.py)
    tau_at = np.vstack([tau[:1], 0.5 * (tau[1:] + tau[:-1])])
    keep = slice(0, None, step)
    t, theta, dtheta, tau_at = tr.t[keep], theta[keep], dtheta[keep], tau_at[keep]
    rng = np.random.default_rng(seed)
    th_n, tau_n = noise.apply(theta, tau_at, rng)
    info = {
        "plant": "mujoco",
        "mujoco_version": mujoco.__version__,
        "loop": "closed",
        "controller": "tfpd",
        "gains": {"kp": kp, "kd": kd},
        "feedforward": str(getattr(feedforward, "name", feedforward)),
        "friction": {
            "coulomb_frictionloss": fc.tolist(),
            "viscous_damping": fv.tolist(),
            "units": {"coulomb": "N m", "viscous": "N m s/rad"},
        },
        "noise": asdict(noise),
        "seed": int(seed),
        "sample_time_s": float(sample_time),
        "control_period_s": dt,
        "robot": params.name,
        "robot_fingerprint": params.fingerprint(),
    }
    return SimulatedMeasurement(
        data=MotionData(t, th_n, tau_n, source=source),
        clean=MotionData(t, theta, tau_at, source=f"{source} (noise-free)"),
        dtheta=dtheta,
        settings=info,
        tracking_error=float(np.max(np.abs(theta - tr.theta[keep]))),
    )
