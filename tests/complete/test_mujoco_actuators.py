"""The MJCF's actuators (torque limits, armature) and payload, in MuJoCo (issue 19 item 7).

Oracles: the parameter file (limits and N² J_r written where MuJoCo reads them), the
paper's cycle (the exported model driven by our exact feedforward must follow θ_d(t)), our
complete plant (:class:`CompletePlant`, Pinocchio) with a payload and rotors, and MuJoCo's
own clamping of a command beyond the limit.

Following the cycle, open loop. Both the exact model and MuJoCo are the same physics, so
the feedforward τ_d(t) of ``Robot.feedforward(traj, model="complete")`` drives MuJoCo along
θ_d(t) without feedback; what remains is the torque's sampling. Held over [t_k, t_k+1] at
τ_d(t_k) (a zero-order hold) the torque lags by half a sample, an O(Δt) error: measured
1.7e-4 rad at worst over the paper's 0.5 s cycle. Held at the interval's mean
(τ_d(t_k) + τ_d(t_k+1))/2 the error is O(Δt²): measured 2.1e-7 rad over the whole cycle (no
stabiliser needed; the drift does not grow because MuJoCo and the exact model agree to
~1e-8 rad per 0.1 s, see tests/complete/test_mujoco.py). The bound, 2e-6 rad, is 10x the measured
mean-hold error and 100x below the zero-order hold's, so it tells the two apart. With a
1 kg payload and geared rotors: 2.3e-7 rad over the cycle, and 3.4e-8 rad against our
complete plant over 0.05 s.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from par4_pino.complete.mjcf import generate_mjcf, mujoco_state, mujoco_theta
from par4_pino.complete.model import CompleteModel
from par4_pino.params import ActuatorParameters
from par4_pino.robot import Robot

mujoco = pytest.importorskip("mujoco", reason="mujoco is in the test extra")

CYCLE_TOL = 2e-6  # [rad], see the module docstring
PLANT_TOL = 1e-6  # [rad], as tests/complete/test_mujoco.py (measured ~1e-8)
LIMITS = (100.0, 90.0, 80.0, 70.0)


@pytest.fixture(scope="module")
def loaded(robot):
    """The default robot with a 1 kg payload, geared rotors and per-joint peak torques."""
    acts = ActuatorParameters(
        peak_torque=LIMITS,
        continuous_torque=30.0,
        gear_ratio=(10.0, 12.0, 8.0, 15.0),
        rotor_inertia=(3e-5, 1e-5, 0.0, 2e-5),
    )
    return dataclasses.replace(robot.params.with_payload(1.0, 2e-4), actuators=acts)


def _model(params):
    return mujoco.MjModel.from_xml_string(generate_mjcf(params))


def _start(mj, cm, theta, dtheta):
    asm = cm.assemble(theta, dtheta=dtheta)
    d = mujoco.MjData(mj)
    d.qpos[:], d.qvel[:] = mujoco_state(mj, cm, asm.q, asm.v)
    return d


def _drive(mj, d, tau):
    """θ after each of the held torques ``tau`` (N, 4)."""
    out = np.empty((len(tau), 4))
    for k, u in enumerate(tau):
        d.ctrl[:] = u
        mujoco.mj_step(mj, d)
        out[k] = mujoco_theta(mj, d.qpos)
    return out


def test_limits_armature_and_payload_are_written(robot, loaded):
    mj = _model(loaded)
    np.testing.assert_array_equal(mj.actuator_ctrlrange, np.c_[-np.array(LIMITS), LIMITS])
    np.testing.assert_array_equal(mj.actuator_forcerange, mj.actuator_ctrlrange)
    assert mj.actuator_ctrllimited.all() and mj.actuator_forcelimited.all()
    arm = [mj.dof_armature[mj.joint(f"theta{i}").dofadr[0]] for i in (1, 2, 3, 4)]
    np.testing.assert_array_equal(arm, loaded.actuators.reflected_inertia)
    assert np.count_nonzero(mj.dof_armature) == 3  # the theta joints with a rotor, no other
    nominal = _model(robot.params)
    assert mj.body_mass.sum() == pytest.approx(nominal.body_mass.sum() + 1.0, rel=1e-14)
    assert mj.body("payload").mass[0] == 1.0
    assert mj.body("payload").inertia[2] == 2e-4
    np.testing.assert_array_equal(nominal.actuator_ctrlrange, [[-100.0, 100.0]] * 4)
    assert not np.any(nominal.dof_armature) and nominal.nbody + 1 == mj.nbody


def test_a_command_beyond_the_limit_is_clipped(robot, loaded):
    mj, cm = _model(loaded), CompleteModel(loaded)
    theta = robot.inverse_kinematics(np.array([0.0, 0.0, -0.45, 0.0]))  # payload-free IK
    over = np.array([1e3, -1e3, 85.0, -75.0])  # joints 1, 2 far beyond, 3, 4 just beyond
    clipped = np.clip(over, -np.array(LIMITS), LIMITS)
    d1, d2 = _start(mj, cm, theta, np.zeros(4)), _start(mj, cm, theta, np.zeros(4))
    th1, th2 = _drive(mj, d1, [over] * 20), _drive(mj, d2, [clipped] * 20)
    np.testing.assert_array_equal(d1.actuator_force, clipped)
    np.testing.assert_array_equal(th1, th2)  # the same motion, step for step
    assert np.ptp(th1[:, 0]) > 1e-4  # and a real one [rad]
    # forcerange clamps too, should a user widen the control range
    mj.actuator_ctrlrange[:] = [-1e4, 1e4]
    d3 = _start(mj, cm, theta, np.zeros(4))
    _drive(mj, d3, [over])
    np.testing.assert_array_equal(d3.ctrl, over)
    np.testing.assert_array_equal(d3.actuator_force, clipped)


def _mean_hold(tau):
    return 0.5 * (tau[:-1] + tau[1:])


@pytest.mark.slow
def test_mujoco_follows_the_papers_cycle_under_our_feedforward(robot):
    traj = robot.trajectory()
    tau = robot.feedforward(traj, model="complete")
    mj, cm = _model(robot.params), robot.complete_model()
    d = _start(mj, cm, traj.theta[0], traj.dtheta[0])
    theta = _drive(mj, d, _mean_hold(tau))
    err = np.max(np.abs(theta - traj.theta[1:]))
    assert err <= CYCLE_TOL, f"max |theta_mujoco - theta_d| = {err:.3g} rad"
    assert np.min(np.ptp(traj.theta, axis=0)) > 0.4  # the cycle moves every joint [rad]
    assert np.max(np.abs(d.efc_pos)) < 1e-8  # MuJoCo's loops stay closed [m]
    # the tolerance tells the holds apart: a zero-order hold lags half a sample
    d = _start(mj, cm, traj.theta[0], traj.dtheta[0])
    zoh = _drive(mj, d, tau[:-1])
    assert np.max(np.abs(zoh - traj.theta[1:])) > 10 * CYCLE_TOL


@pytest.mark.slow
def test_mujoco_with_payload_and_rotors_follows_the_cycle_and_our_plant(loaded):
    """The payload body and the armature in MuJoCo against the payload body and the rotor
    links in Pinocchio: the cycle under the loaded robot's exact feedforward (whole cycle,
    mean hold), and our complete plant under the same torques (0.05 s from mid-cycle)."""
    robot = Robot(loaded, compiled=False)
    traj = robot.trajectory()
    tau = robot.feedforward(traj, model="complete")
    bare = dataclasses.replace(loaded, payload=type(loaded.payload)())
    nominal_tau = Robot(bare, compiled=False).feedforward(traj, model="complete")
    assert np.max(np.abs(tau - nominal_tau)) > 1.0  # the payload costs [N m]
    assert np.max(np.abs(tau)) < min(LIMITS)  # within the limits: nothing clipped
    mj, cm = _model(loaded), robot.complete_model()
    d = _start(mj, cm, traj.theta[0], traj.dtheta[0])
    err = np.max(np.abs(_drive(mj, d, _mean_hold(tau)) - traj.theta[1:]))
    assert err <= CYCLE_TOL, f"max |theta_mujoco - theta_d| = {err:.3g} rad"
    k0, n = 2000, 500
    plant = cm.plant(traj.theta[k0], traj.dtheta[k0])
    ours = plant.run(tau[k0 : k0 + n], 1e-4)
    d = _start(mj, cm, traj.theta[k0], traj.dtheta[k0])
    theirs = _drive(mj, d, tau[k0 : k0 + n])
    assert np.max(np.abs(ours - theirs)) <= PLANT_TOL
