"""The joints' physical senses and the two conventions of the initial error (issue 18.1)."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from par4_pino.kinematics import KinematicModel, SenseError, initial_offsets, joint_senses
from par4_pino.kinematics.senses import elbow_heights, elbow_rates
from par4_pino.params import load_robot
from par4_pino.simulation import ClosedLoop, SimulationSettings

#: Senses of the default robot along the paper's cycle: sign(∂B_z,i/∂θ_i).
DEFAULT_SENSES = (-1.0, 1.0, -1.0, 1.0)


def _elbow_z(params):
    """B_z(θ) of the symbolic kinematics (symbolic.py, an independent derivation)."""
    th = ca.SX.sym("theta", 4)
    return ca.Function("bz", [th], [KinematicModel(params).elbows(th)[2, :].T])


def _tilted(**beta_deg):
    """The default robot's parameters with other axis tilts (not validated: kinematics only)."""
    p = load_robot()
    beta = tuple(np.radians(beta_deg["beta"]))
    return dataclasses.replace(p, base=dataclasses.replace(p.base, beta=beta))


@pytest.mark.parametrize("beta", [(-45.0, 45.0, 45.0, -45.0), (30.0, -20.0, 60.0, 10.0)])
def test_elbow_rates_are_the_derivative_of_the_symbolic_elbows(beta):
    """∂B_z/∂θ against central differences of the CasADi elbows (step 1e-6 rad: truncation
    ~b·h² ≈ 3e-13 m/rad, round-off ~1e-16/1e-6 = 1e-10 m/rad), at seeded random θ."""
    p = _tilted(beta=beta)
    bz = _elbow_z(p)
    rng = np.random.default_rng(1)
    h = 1e-6
    for th in rng.uniform(-np.pi, np.pi, (20, 4)):
        np.testing.assert_allclose(elbow_heights(p, th), np.ravel(bz(th)), atol=1e-15)
        fd = [
            (float(bz(th + h * e)[i]) - float(bz(th - h * e)[i])) / (2 * h)
            for i, e in enumerate(np.eye(4))
        ]
        np.testing.assert_allclose(elbow_rates(p, th), fd, atol=1e-9)
        np.testing.assert_array_equal(joint_senses(p, th), np.sign(fd))


def test_default_senses_hold_along_the_whole_cycle(robot):
    tr = robot.trajectory()
    s = np.array([joint_senses(robot.params, th) for th in tr.theta[::50]])
    np.testing.assert_array_equal(s, np.tile(DEFAULT_SENSES, (len(s), 1)))


def test_a_positive_step_moves_each_elbow_its_documented_way(robot):
    """docs/conventions.md: +0.01 rad on θ_1, θ_3 lowers their elbows, on θ_2, θ_4 raises them
    (the Robot's compiled points, another path than elbow_heights)."""
    tr = robot.trajectory()
    th, chi = tr.theta[0], tr.chi[0]
    z0 = robot.joint_positions(chi, th).b[:, 2]
    for i in range(4):
        step = th.copy()
        step[i] += 0.01
        z = robot.joint_positions(robot.forward_kinematics(step, guess=chi), step).b[:, 2]
        assert np.sign(z[i] - z0[i]) == DEFAULT_SENSES[i]


@pytest.mark.parametrize("error", [0.2, -0.05, 0.3])
def test_the_physical_start_moves_every_elbow_the_same_way(robot, error):
    """Physical: every elbow rises by a positive error (falls by a negative one); coordinates:
    the same offset on every coordinate, so two elbows rise and two fall."""
    tr = robot.trajectory()
    th, chi = tr.theta[0], tr.chi[0]
    z_d = robot.joint_positions(chi, th).b[:, 2]
    moved = {}
    for convention in ("physical", "coordinates"):
        s = SimulationSettings(initial_offset=error, initial_error_convention=convention)
        x0 = ClosedLoop("tfpd", robot=robot, settings=s).initial_state
        dz = robot.joint_positions(x0.chi, x0.theta).b[:, 2] - z_d
        moved[convention] = np.sign(dz)
        delta = tr.theta[0] - x0.theta
        np.testing.assert_allclose(np.abs(delta), abs(error), rtol=0, atol=1e-15)
        np.testing.assert_allclose(delta, initial_offsets(robot.params, th, error, convention))
    np.testing.assert_array_equal(moved["physical"], np.full(4, np.sign(error)))
    np.testing.assert_array_equal(moved["coordinates"], -np.sign(error) * np.array(DEFAULT_SENSES))


def test_the_default_is_the_physical_convention():
    assert SimulationSettings().initial_error_convention == "physical"
    with pytest.raises(ValueError, match="unknown initial-error convention 'joint'"):
        SimulationSettings(initial_error_convention="joint")


def test_a_joint_with_no_vertical_sense_is_refused():
    """θ_1 = 0: elbow 1 at the top or bottom of its tilted circle (∂B_z/∂θ_1 = b sin β sin 0)."""
    p = load_robot()
    th = np.array([0.0, 1.2, -1.5, -2.0])
    with pytest.raises(SenseError, match="joint 1 has no physical sense") as info:
        joint_senses(p, th)
    assert isinstance(info.value, ValueError) and info.value.limb == 1
    np.testing.assert_array_equal(initial_offsets(p, th, 0.2, "coordinates"), np.full(4, 0.2))


@pytest.mark.slow
def test_table_iii_signs_follow_the_physical_start(robot):
    """TFPD on the simplified plant: the signed mean error carries the sign of the start,
    (−, +, −, +) with the physical start (Table III's pattern), all negative with the
    coordinates one."""
    signs = {}
    for convention in ("physical", "coordinates"):
        s = SimulationSettings(initial_error_convention=convention)
        m = ClosedLoop("tfpd", robot=robot, settings=s).run("compiled").metrics()
        signs[convention] = np.sign(m.mean_error)
    np.testing.assert_array_equal(signs["physical"], [-1, 1, -1, 1])
    np.testing.assert_array_equal(signs["coordinates"], [-1, -1, -1, -1])
