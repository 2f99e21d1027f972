"""Plant variations (payload, friction, rotor inertia, encoder, actuator lag) through the
spine: no variation changes no number, both engines agree under one, the payload and I_zz
terms are the complete model with the payload in its parameters, and each block against its
own analytic oracle."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from par4_pino import Robot
from par4_pino.complete import CompleteModel
from par4_pino.errors import ParameterError
from par4_pino.simplified import SimplifiedModel
from par4_pino.simulation import ClosedLoop, PlantVariation, SimulationSettings
from par4_pino.simulation.variations import (
    VariedPlant,
    actuate,
    friction,
    measure,
    varied_mass_matrix,
    varied_terms,
)

Q20 = 2 * np.pi / 2**20  # one count of a 2^20-count joint encoder [rad]
FULL = PlantVariation(
    payload_mass=0.3,
    payload_inertia=1e-4,
    rotor_inertia=[0.01, 0.02, 0.0, 0.005],
    coulomb=1.5,
    viscous=0.2,
    encoder_resolution=Q20,
    differenced_velocity=True,
    torque_time_constant=3e-4,
)


def short_cycle(robot, duration=0.05):
    """The paper's cycle squeezed into ``duration`` at its own accelerations (all
    displacements × (duration/T)², the height kept): cheap runs that do not saturate for long."""
    spec = robot.trajectory().spec
    k = (duration / spec.duration) ** 2

    def scaled(p):
        return (p[0] * k, p[1] * k, p[2])

    return robot.trajectory(
        spec,
        duration=duration,
        lift=spec.lift * k,
        rotation=spec.rotation * k,
        start=scaled(spec.start),
        end=scaled(spec.end),
    )


@pytest.fixture(scope="module")
def short(robot):
    """:func:`short_cycle` of 0.05 s."""
    return short_cycle(robot)


@pytest.mark.parametrize("plant", ["simplified", "complete"])
@pytest.mark.parametrize("controller", ["tfpd", "ctc"])
def test_no_variation_changes_no_number(robot, short, plant, controller):
    """A variation of zeros (encoder exact, no lag) is the nominal loop: the varied blocks add
    exact zeros, only the order of a few sums differs (≤ 1e-12 rad)."""
    nominal = ClosedLoop(controller, plant, robot=robot, trajectory=short).run("compiled")
    zero = ClosedLoop(
        controller, plant, robot=robot, trajectory=short, variation=PlantVariation()
    ).run("compiled")
    assert np.max(np.abs(zero.theta - nominal.theta)) <= 1e-12
    assert np.max(np.abs(zero.tau - nominal.tau)) <= 1e-8


@pytest.mark.parametrize("controller", ["tfpd", "tffpd", "ctc"])
def test_both_engines_agree_under_a_variation(robot, short, controller):
    """Every block at once, the measurement quantised and differenced: the reference loop
    (numpy blocks, the compiled varied step) and the compiled loop agree to 1e-9 rad."""
    loop = ClosedLoop(controller, "complete", robot=robot, trajectory=short, variation=FULL)
    a, b = loop.run("compiled"), loop.run("reference")
    assert np.max(np.abs(a.theta - b.theta)) <= 1e-9
    assert np.max(np.abs(a.tau - b.tau)) <= 1e-6
    full = PlantVariation.from_vector(FULL.vector(4), 4, differenced_velocity=True)
    assert a.settings["variation"] == full.settings()  # per joint, as run
    nominal = ClosedLoop(controller, "complete", robot=robot, trajectory=short).run("compiled")
    assert np.max(np.abs(a.theta - nominal.theta)) > 1e-4  # the variation does something


def test_population_equals_single_runs(robot, short):
    """A population of variations in one call equals the runs one by one."""
    loop = ClosedLoop("tffpd", "complete", robot=robot, trajectory=short, variation=FULL)
    other = replace(FULL, payload_mass=0.0, coulomb=(0.0, 1.0, 2.0, 3.0), encoder_resolution=0.0)
    V = np.vstack([FULL.vector(4), other.vector(4)])
    pop = loop.compiled().population(variations=V, torque=True)
    for k, var in enumerate((FULL, other)):
        run = loop.run("compiled", variation=var)
        np.testing.assert_array_equal(pop.theta[k], run.theta)
        np.testing.assert_array_equal(pop.tau[k], run.tau)
    assert pop.ok.all()


def _random_states(robot, n, seed=0):
    tr = robot.trajectory()
    rng = np.random.default_rng(seed)
    k = rng.integers(0, len(tr), n)
    return (
        tr.chi[k],
        tr.theta[k],
        tr.dtheta[k] + rng.normal(size=(n, 4)),
        tr.ddtheta[k] + 10 * rng.normal(size=(n, 4)),
    )


def _varied_tau(robot, plant, variation):
    k = robot.kinematic_model
    dd = ca.SX.sym("dd", 4)
    M, c, g = varied_terms(robot, plant)(k.chi, k.theta, k.dtheta, ca.DM(variation.vector(4)))
    return ca.Function("tau", [k.chi, k.theta, k.dtheta, dd], [M @ dd + c + g])


def test_payload_is_the_complete_model_with_the_payload_in_its_parameters(robot):
    """Oracle: Pinocchio's closed chain rebuilt with m_p in ``platform.lower_mass`` and I_p
    in ``platform.shaft_inertia`` (the payload on the φ axis moves with the lower centre and
    turns with the shaft); inverse dynamics at random states, to 1e-11 relative."""
    var = PlantVariation(payload_mass=0.4, payload_inertia=2e-4)
    p = robot.params
    pl = p.platform
    loaded = replace(
        p,
        platform=replace(pl, lower_mass=pl.lower_mass + 0.4, shaft_inertia=pl.shaft_inertia + 2e-4),
    )
    oracle = CompleteModel(loaded)
    tau = _varied_tau(robot, "complete", var)
    for chi, th, dth, ddth in zip(*_random_states(robot, 6)):
        want = oracle.inverse_dynamics(th, dth, ddth, chi=chi)
        got = np.array(tau(chi, th, dth, ddth)).ravel()
        assert np.max(np.abs(got - want)) <= 1e-11 * np.max(np.abs(want))


def test_payload_and_rotor_on_the_simplified_plant(robot):
    """Oracle: the simplified model with m_p in ``lower_mass``, plus diag(I_r) θ̈."""
    var = PlantVariation(payload_mass=0.4, rotor_inertia=[0.01, 0.0, 0.03, 0.02])
    p = robot.params
    sm = SimplifiedModel(
        replace(p, platform=replace(p.platform, lower_mass=p.platform.lower_mass + 0.4))
    )
    tau = _varied_tau(robot, "simplified", var)
    k = robot.kinematic_model
    dd = ca.SX.sym("dd", 4)
    want_fn = ca.Function(
        "w", [k.chi, k.theta, k.dtheta, dd], [sm.inverse_dynamics(k.theta, k.dtheta, dd, chi=k.chi)]
    )
    for chi, th, dth, ddth in zip(*_random_states(robot, 4, seed=1)):
        want = (
            np.array(want_fn(chi, th, dth, ddth)).ravel() + np.array([0.01, 0.0, 0.03, 0.02]) * ddth
        )
        got = np.array(tau(chi, th, dth, ddth)).ravel()
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.max(np.abs(want)))


def test_friction_dissipates_exactly_its_power():
    """Oracle: energy balance. Without gravity and torque, from a spin, the plant's kinetic
    energy ½θ̇ᵀM'θ̇ falls by ∫θ̇ᵀτ_f dt (trapezoid over the RK4 samples; ≤ 1e-5 relative)."""
    from par4_pino.params import load_robot

    free = Robot(replace(load_robot(), gravity=0.0))
    var = PlantVariation(
        coulomb=[0.5, 1.0, 0.0, 2.0], viscous=[0.1, 0.0, 0.3, 0.2], friction_velocity=0.5
    )
    v = var.vector(4)
    th0 = free.inverse_kinematics([0.0, 0.0, -0.45, 0.0])
    chi0 = free.forward_kinematics(th0)
    plant = VariedPlant(free, "simplified", v, th0, [3.0, -2.0, 1.0, 2.5], chi0)
    M = free.model("simplified")
    dt, energy, power = 1e-4, [], []
    for _ in range(400):
        Mm = M.mass_matrix(plant.theta, chi=plant.chi)
        energy.append(0.5 * plant.dtheta @ Mm @ plant.dtheta)
        power.append(
            plant.dtheta
            @ friction(plant.dtheta, *(np.asarray(c) for c in (var.coulomb, var.viscous)), 0.5)
        )
        plant.step(np.zeros(4), dt)
    energy, power = np.array(energy), np.array(power)
    lost = energy[0] - energy[-1]
    dissipated = np.sum(0.5 * (power[1:] + power[:-1])) * dt
    assert lost > 0.05 * energy[0]
    assert abs(lost - dissipated) <= 1e-5 * energy[0]


@pytest.mark.parametrize("symbolic", [False, True])
def test_encoder_quantises_and_differences(symbolic):
    """θ_m is a multiple of q within q/2 of θ; the differenced rate is (θ_m − previous)/Δt;
    q = 0 reads θ and θ̇ exactly; numpy and CasADi give the same numbers."""
    rng = np.random.default_rng(3)
    th, dth, prev = rng.normal(size=(3, 4))
    for q in (Q20, 1e-3, 0.0):
        if symbolic:
            x = ca.SX.sym("x", 4)
            qs = ca.SX.sym("q")
            f = ca.Function("m", [x, qs], list(measure(x, ca.DM(dth), ca.DM(prev), qs, 1e-4, True)))
            m, rate = (np.array(a).ravel() for a in f(th, q))
        else:
            m, rate = measure(th, dth, prev, q, 1e-4, True)
        if q:
            np.testing.assert_allclose(np.round(m / q), m / q, rtol=0, atol=1e-6)
            assert np.all(np.abs(m - th) <= q / 2 + 1e-15)
        else:
            np.testing.assert_array_equal(m, th)
        np.testing.assert_allclose(rate, (m - prev) / 1e-4, rtol=1e-15)
    assert measure(th, dth, prev, 0.0, 1e-4, False)[1] is dth


def test_actuator_lag_is_the_exact_first_order_step_response():
    """From τ_a = 0 under a constant command u, τ_a,k = u(1 − e^{−(k+1)Δt/T}); T = 0: u."""
    u, T, dt = np.array([10.0, -5.0, 0.0, 100.0]), 5e-4, 1e-4
    a = np.zeros(4)
    for k in range(20):
        a = actuate(u, a, T, dt)
        np.testing.assert_allclose(a, u * (1 - np.exp(-(k + 1) * dt / T)), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(actuate(u, np.ones(4), 0.0, dt), u)


def test_variation_refuses_bad_values_and_plants(robot, short):
    with pytest.raises(ParameterError, match="coulomb"):
        PlantVariation(coulomb=-1.0)
    with pytest.raises(ParameterError, match="friction_velocity"):
        PlantVariation(friction_velocity=0.0)
    with pytest.raises(ParameterError, match="payload_mass"):
        PlantVariation(payload_mass=float("nan"))
    with pytest.raises(ParameterError, match="rotor_inertia"):
        PlantVariation(rotor_inertia=[0.1, 0.2]).vector(4)
    with pytest.raises(ValueError, match="no variation"):
        ClosedLoop("tfpd", "pinocchio", robot=robot, trajectory=short, variation=FULL)
    loop = ClosedLoop("tfpd", "simplified", robot=robot, trajectory=short)
    with pytest.raises(ValueError, match="no plant variation"):
        loop.compiled().population(variations=FULL.vector(4)[None])
    with pytest.raises(ValueError, match="True or False"):
        SimulationSettings(velocity_uncertainty=1.0)


def test_velocity_term_of_eq50_can_be_dropped(robot, short):
    """Without eq (50)'s −a sin θ̇ term the disturbance is a sin θ (the friction's place)."""
    r = ClosedLoop(
        "tfpd",
        "simplified",
        robot=robot,
        trajectory=short,
        settings=SimulationSettings(velocity_uncertainty=False),
    ).run("compiled")
    np.testing.assert_allclose(r.disturbance, 2.0 * np.sin(r.theta), rtol=0, atol=1e-14)


@pytest.mark.parametrize("plant", ["simplified", "complete"])
def test_the_numeric_varied_mass_matrix_is_the_plants(robot, plant):
    """The conditioning check's M' (compiled model and Jacobian, numpy) against the plant's
    own CasADi M' of varied_terms, at random states: to 1e-12 relative (both evaluate the
    same terms in another order)."""
    terms = varied_terms(robot, plant)
    for chi, th, dth, _ in zip(*_random_states(robot, 4)):
        want = np.array(terms(ca.DM(chi), ca.DM(th), ca.DM(dth), ca.DM(FULL.vector(4)))[0])
        got = varied_mass_matrix(FULL, robot, plant, chi, th)
        assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))
