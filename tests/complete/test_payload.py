"""Payload and reflected rotor inertia in every model: simplified, complete (numeric
Pinocchio, full and lumped), exact (CasADi), the URDF.

Oracles, each independent of the code under test:

* moving the payload into the platform parameters by hand (``platform.lower_mass`` gains
  m_p, ``platform.shaft_inertia`` gains I_zz; the lower sub-platform only translates, so a
  mass anywhere on the φ axis acts the same): a second derivation;
* the robustness study's plant variation (:func:`par4_pino.simulation.variations.varied_terms`),
  which adds m_p Jₜᵀ Jₜ + I_p j_φᵀ j_φ + diag(I_r) to the nominal model's terms by the
  Lagrangian of the payload and the rotors: a third derivation;
* diag(N² J_r) for the rotors, exactly where it must appear;
* numeric Pinocchio (``CompleteModel``) for the exact CasADi model of the same robot;
* energy identities: ½θ̇ᵀMθ̇ against Pinocchio's kinetic energy of the assembled tree, and
  V_with − V_without = m_p g z_tip.

Tolerances: the same physics reached by different arithmetic agrees to round-off. Measured
(relative to the largest torque): simplified by hand 0 (bit-equal), simplified against the
variation 3e-16, complete by hand 3e-15, lumped against simplified 3e-14; the tests hold
1e-12 (the existing lumped ≡ simplified bound). Exact against numeric Pinocchio: measured
1.3e-14, held at 1e-10.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from par4_pino.complete.model import CompleteModel
from par4_pino.complete.urdf import generate_urdf
from par4_pino.params import ActuatorParameters
from par4_pino.robot import Robot
from par4_pino.simplified import SimplifiedModel
from par4_pino.simulation.variations import PlantVariation, varied_terms
from tests.conftest import workspace_sample

MP, IP = 0.8, 2.5e-4  # [kg], [kg m²]: a gripper and its part
GEAR = (10.0, 12.0, 8.0, 15.0)
ROTOR = (3e-5, 1e-5, 0.0, 2e-5)  # [kg m²] motor side; one joint without a rotor
REL = 1e-12


def _vec(x) -> np.ndarray:
    return np.asarray(x, dtype=float).ravel()


@pytest.fixture(scope="module")
def nominal(robot):
    return robot.params


@pytest.fixture(scope="module")
def loaded(nominal):
    """The default robot with a payload and geared rotors."""
    acts = ActuatorParameters(gear_ratio=GEAR, rotor_inertia=ROTOR)
    return dataclasses.replace(nominal.with_payload(MP, IP), actuators=acts)


@pytest.fixture(scope="module")
def by_hand(nominal):
    """The payload moved into the platform parameters by hand (no payload section)."""
    plat = dataclasses.replace(
        nominal.platform,
        lower_mass=nominal.platform.lower_mass + MP,
        shaft_inertia=nominal.platform.shaft_inertia + IP,
    )
    return dataclasses.replace(nominal, platform=plat)


@pytest.fixture(scope="module")
def states(robot):
    chi, theta = workspace_sample(robot, 12, seed=41)
    rng = np.random.default_rng(41)
    return [(chi[k], theta[k], rng.uniform(-4, 4, 4), rng.uniform(-60, 60, 4)) for k in range(12)]


def _simplified(params):
    """The simplified model's ``model_terms`` and ``inverse_dynamics`` only (the full
    :meth:`SimplifiedModel.functions` builds the RK4 plant step too: seconds per robot)."""
    import casadi as ca

    sm = SimplifiedModel(params)
    x, t, dt, ddt = sm.chi, sm.theta, sm.dtheta, sm.ddtheta
    return {
        "model_terms": ca.Function("terms", [x, t, dt], list(sm.terms(t, dt, chi=x))),
        "inverse_dynamics": ca.Function(
            "id", [x, t, dt, ddt], [sm.inverse_dynamics(t, dt, ddt, chi=x)]
        ),
        "mass_matrix": ca.Function("M", [x, t], [sm.mass_matrix(t, chi=x)]),
    }


def _terms(fns, chi, th, dth, ddth):
    M, C, G = (np.asarray(x) for x in fns["model_terms"](chi, th, dth))
    tau = _vec(fns["inverse_dynamics"](chi, th, dth, ddth))
    return M, _vec(C), _vec(G), tau


def _close(a, b, scale):
    return np.abs(np.asarray(a) - np.asarray(b)).max() / scale


# ------------------------------------------------------------------------- simplified
def test_simplified_payload_mass_is_the_lower_platform_moved_by_hand(nominal, by_hand, states):
    """The paper's model ignores the end-effector's own I_zz (eq 17), so only the mass moves:
    with inertia_zz = 0 the payload robot and the heavier platform are the same model."""
    mine = _simplified(nominal.with_payload(MP))
    hand = _simplified(by_hand)
    worst = 0.0
    for chi, th, dth, ddth in states:
        a, b = _terms(mine, chi, th, dth, ddth), _terms(hand, chi, th, dth, ddth)
        scale = np.abs(b[3]).max()
        worst = max(worst, *(_close(x, y, scale) for x, y in zip(a, b)))
    assert worst <= REL


def test_simplified_payload_and_rotors_equal_the_plant_variation(symbolic_robot, loaded, states):
    """Third derivation: the robustness study's Lagrangian terms on the nominal model."""
    import casadi as ca

    mine = _simplified(loaded)
    v = PlantVariation(
        payload_mass=MP,
        payload_inertia=IP,
        rotor_inertia=tuple(n * n * j for n, j in zip(GEAR, ROTOR)),
    ).vector(4)
    x, t, dt = (ca.SX.sym(n, 4) for n in ("chi", "theta", "dtheta"))
    f = ca.Function("v", [x, t, dt], list(varied_terms(symbolic_robot, "simplified")(x, t, dt, v)))
    worst = 0.0
    for chi, th, dth, ddth in states:
        M, C, G, _ = _terms(mine, chi, th, dth, ddth)
        Mv, Cv, Gv = (np.asarray(y) for y in f(chi, th, dth))
        scale = np.abs(M).max()
        worst = max(worst, _close(M, Mv, scale), _close(C, _vec(Cv), np.abs(G).max()))
        worst = max(worst, _close(G, _vec(Gv), np.abs(G).max()))
    assert worst <= REL
    # and the payload matters: a real change, not a no-op
    M0 = np.asarray(_simplified(symbolic_robot.params)["mass_matrix"](chi, th))
    assert np.abs(M - M0).max() > 0.1 * np.abs(M0).max()


def test_simplified_rotor_is_diag_of_reflected_inertia(nominal, states):
    acts = ActuatorParameters(gear_ratio=GEAR, rotor_inertia=ROTOR)
    with_r = _simplified(dataclasses.replace(nominal, actuators=acts))
    without = _simplified(nominal)
    d = np.diag(acts.reflected_inertia)
    for chi, th, dth, ddth in states[:4]:
        a, b = _terms(with_r, chi, th, dth, ddth), _terms(without, chi, th, dth, ddth)
        np.testing.assert_allclose(a[0] - b[0], d, rtol=0, atol=1e-15)  # M
        np.testing.assert_array_equal(a[1], b[1])  # C θ̇ unchanged
        np.testing.assert_array_equal(a[2], b[2])  # G unchanged
        np.testing.assert_allclose(a[3] - b[3], d @ ddth, rtol=0, atol=1e-12)


# ------------------------------------------------------------------------- complete
def test_complete_payload_is_the_platform_moved_by_hand(loaded, by_hand, states):
    """Payload body at the shaft's tip ≡ lower_mass + m_p and shaft I_zz + I_p; rotors are
    removed from ``loaded`` here (checked apart). (The lumped variant gives the shaft no
    inertia, so it is checked against the simplified model instead.)"""
    mine = CompleteModel(dataclasses.replace(loaded, actuators=ActuatorParameters()))
    hand = CompleteModel(by_hand)
    worst = 0.0
    for chi, th, dth, ddth in states:
        a = mine.inverse_dynamics(th, dth, ddth, chi=chi)
        b = hand.inverse_dynamics(th, dth, ddth, chi=chi)
        worst = max(worst, _close(a, b, np.abs(b).max()))
        Ma, ha = mine.reduced_dynamics(mine.assemble(th, dtheta=dth, chi=chi))
        Mb, hb = hand.reduced_dynamics(hand.assemble(th, dtheta=dth, chi=chi))
        worst = max(worst, _close(Ma, Mb, np.abs(Mb).max()), _close(ha, hb, np.abs(hb).max()))
    assert worst <= REL


def test_lumped_with_payload_and_rotors_equals_the_simplified_model(loaded, states):
    """The lumped complete model is the simplified model's physics; with the payload (mass
    and I_zz on the φ axis) and the rotors it still is."""
    lumped = CompleteModel(loaded, lumped=True)
    sid = _simplified(loaded)["inverse_dynamics"]
    worst = 0.0
    for chi, th, dth, ddth in states:
        ref = _vec(sid(chi, th, dth, ddth))
        tau = lumped.inverse_dynamics(th, dth, ddth, chi=chi)
        worst = max(worst, _close(tau, ref, np.abs(ref).max()))
    assert worst <= REL


@pytest.mark.parametrize("lumped", [False, True])
def test_complete_rotor_is_diag_of_reflected_inertia(nominal, states, lumped):
    acts = ActuatorParameters(gear_ratio=GEAR, rotor_inertia=ROTOR)
    with_r = CompleteModel(dataclasses.replace(nominal, actuators=acts), lumped=lumped)
    without = CompleteModel(nominal, lumped=lumped)
    for chi, th, dth, _ in states[:4]:
        Ma, ha = with_r.reduced_dynamics(with_r.assemble(th, dtheta=dth, chi=chi))
        Mb, hb = without.reduced_dynamics(without.assemble(th, dtheta=dth, chi=chi))
        np.testing.assert_allclose(Ma - Mb, np.diag(acts.reflected_inertia), rtol=0, atol=1e-13)
        np.testing.assert_allclose(ha, hb, rtol=0, atol=1e-12 * np.abs(hb).max())


def test_complete_energy_identities(nominal, loaded, states):
    """½θ̇ᵀM_red θ̇ = Pinocchio's kinetic energy of the assembled tree (rotors and payload
    included), and the payload's potential is m_p g z at the shaft's tip."""
    cm, c0 = CompleteModel(loaded), CompleteModel(nominal)
    L = nominal.platform.shaft_length
    for chi, th, dth, _ in states[:4]:
        asm = cm.assemble(th, dtheta=dth, chi=chi)
        M, _ = cm.reduced_dynamics(asm)
        import pinocchio as pin

        T = pin.computeKineticEnergy(cm.model, cm.data, asm.q, asm.v)
        assert 0.5 * dth @ M @ dth == pytest.approx(T, rel=1e-12)
        V = pin.computePotentialEnergy(cm.model, cm.data, asm.q)
        a0 = c0.assemble(th, chi=chi)
        V0 = pin.computePotentialEnergy(c0.model, c0.data, a0.q)
        assert V - V0 == pytest.approx(MP * nominal.gravity * (chi[2] - L), rel=1e-12)


def test_urdf_is_unchanged_without_payload_or_rotors(nominal):
    text = generate_urdf(nominal)
    assert "payload" not in text and "rotor" not in text
    zero = dataclasses.replace(
        nominal.with_payload(0.0), actuators=ActuatorParameters(gear_ratio=50.0)
    )
    # a gear without a rotor reflects nothing: the same bodies (the header names the robot)
    body = text.split("\n", 2)[2]
    assert generate_urdf(zero).split("\n", 2)[2] == body


def test_urdf_carries_payload_and_rotors(loaded):
    text = generate_urdf(loaded)
    assert text.count('<link name="rotor') == 3  # joint 3 has no rotor
    assert '<link name="payload">' in text
    assert "rotor" not in generate_urdf(loaded, rotors=False)


# ------------------------------------------------------------------------- exact
@pytest.mark.slow
def test_exact_model_with_payload_and_rotors_equals_numeric_pinocchio(
    tree_generator, loaded, states
):
    """The exact CasADi model is built from the Pinocchio tree, so the payload body and the
    rotor links carry through: against numeric Pinocchio of the same robot, 1e-10."""
    exact = Robot(loaded, compiled=False).model("complete")
    cm = CompleteModel(loaded)
    chi = np.array([s[0] for s in states])
    th, dth, ddth = (np.array([s[k] for s in states]) for k in (1, 2, 3))
    tau = exact.inverse_dynamics(th, dth, ddth, chi=chi)
    ref = cm.inverse_dynamics(th, dth, ddth, chi=chi)
    assert np.abs(tau - ref).max() <= 1e-10 * np.abs(ref).max()
    M = exact.mass_matrix(th, chi=chi)
    M0 = Robot(dataclasses.replace(loaded, actuators=ActuatorParameters()), compiled=False).model(
        "complete"
    )
    dM = M - M0.mass_matrix(th, chi=chi)
    np.testing.assert_allclose(
        dM, np.broadcast_to(np.diag(loaded.actuators.reflected_inertia), dM.shape), atol=1e-13
    )
