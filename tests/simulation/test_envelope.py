"""The loop's saturation at the actuators' torque-speed envelope (``[actuators]``).

Oracles: the envelope of :class:`~par4_pino.simulation.period.TorqueLimits` (numpy and CasADi)
against :meth:`ActuatorParameters.torque_limit`, the parameter layer's own numpy
implementation, exactly (the same arithmetic, tolerance 0) below the maximum speed; the runs
hold every applied torque within the envelope at the plant's speed, reach it where the knee
cuts below the peak (so the envelope binds, and the test discriminates), and the two engines
agree to 1e-9 rad (the same period definition, numpy and traced).
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from par4_pino import Robot, simulate
from par4_pino.params import ActuatorParameters
from par4_pino.simulation import ClosedLoop, SimulationSettings
from par4_pino.simulation.period import TorqueLimits

KNEE = ActuatorParameters(
    peak_torque=(100.0, 80.0, 100.0, 60.0),
    max_speed=(20.0, 25.0, 18.0, 30.0),
    knee_speed=(2.0, 3.0, 1.5, 4.0),
)


@pytest.fixture(scope="module")
def knee_robot(robot):
    return Robot(dataclasses.replace(robot.params, actuators=KNEE))


def test_envelope_is_the_actuators_torque_limit():
    lim = TorqueLimits((100.0, 80.0, 100.0, 60.0), KNEE.knee_speed, KNEE.max_speed)
    rng = np.random.default_rng(1)
    w = rng.uniform(-17.9, 17.9, size=(200, 4))  # below every max speed
    np.testing.assert_array_equal(lim(w), KNEE.torque_limit(w))
    x = ca.SX.sym("w", 4)
    f = ca.Function("lim", [x], [lim(x)])
    got = np.vstack([np.asarray(f(row)).ravel() for row in w])
    np.testing.assert_allclose(got, KNEE.torque_limit(w), rtol=1e-15, atol=0)
    tau = rng.normal(size=(200, 4)) * 200
    sat = lim.saturate(tau, w)
    assert np.all(np.abs(sat) <= KNEE.torque_limit(w))
    np.testing.assert_array_equal(sat[np.abs(tau) <= lim(w)], tau[np.abs(tau) <= lim(w)])


def test_flat_default_and_override(robot):
    """The default robot's flat ±100 N m is the old --torque-limit 100, bit for bit; a flat
    override replaces the robot's limits on every joint."""
    loop = ClosedLoop("tfpd", robot=robot)
    assert loop.torque_limits == TorqueLimits((100.0,) * 4)
    a = simulate("tfpd", robot=robot)
    b = simulate("tfpd", robot=robot, settings=SimulationSettings(torque_limit=100.0))
    np.testing.assert_array_equal(a.theta, b.theta)
    assert a.settings["torque_limit"] == 100.0 and a.settings["torque_envelope"] is None
    c = simulate("tfpd", robot=robot, settings=SimulationSettings(torque_limit=40.0))
    assert np.max(np.abs(c.tau)) == pytest.approx(40.0, abs=1e-12)


@pytest.mark.slow
def test_runs_saturate_at_the_envelope_on_both_engines(knee_robot):
    loop = ClosedLoop("tfpd", robot=knee_robot)
    ref, fast = loop.run("reference"), loop.run("compiled")
    assert np.max(np.abs(fast.theta - ref.theta)) <= 1e-9
    np.testing.assert_allclose(fast.tau, ref.tau, atol=1e-6)
    lim = KNEE.torque_limit(ref.dtheta)
    assert np.all(np.abs(ref.tau) <= lim * (1 + 1e-12))
    below_peak = lim < np.asarray(KNEE.peak_torque) - 1.0
    at_envelope = np.abs(np.abs(ref.tau) - lim) <= 1e-9 * lim
    assert (below_peak & at_envelope).any()  # the knee binds somewhere
    assert ref.settings["torque_limit"] == list(KNEE.peak_torque)
    assert ref.settings["torque_envelope"]["knee_speed"] == list(KNEE.knee_speed)
    m = ref.metrics()
    assert np.all(m.saturation_time > 0) and np.all(m.saturation_time <= 0.5)
    # a flat override ignores the envelope: another run
    flat = simulate("tfpd", robot=knee_robot, settings=SimulationSettings(torque_limit=100.0))
    assert np.max(np.abs(flat.theta - ref.theta)) > 1e-6
