"""Identification with joint friction, on data that did not come from the identified model
(issue 18, items 5 and 6).

Data and oracles:

* **MuJoCo** (:func:`~par4_pino.identification.mujoco.mujoco_measurements`): the robot's
  MJCF in MuJoCo's own engine (soft equality closures, its RK4, its constraint solver), dry
  friction as MuJoCo's ``frictionloss`` constraint and viscous friction as its ``damping``,
  tracked by TFPD with the simplified feedforward; torque noise 0.02 N m, an 18-bit encoder.
  The truth is the MJCF's inertias (the robot file) and the friction set in MuJoCo.
* **Varied plants** (:class:`~par4_pino.simulation.PlantVariation`): the complete plant
  with a payload and a joint friction law per joint; the truth is the robot file with the
  payload in the lower sub-platform's mass and the shaft's I_zz (the equivalence
  tests/simulation/test_variations.py checks), and the friction set.
* The validation cycle is the pick-and-place cycle, outside the excitation. The figure of
  merit is the torque RMS on it against the nominal simplified model's; the check that must
  hold (issue 18): at least 5x better on every joint.

Tolerances (stated, with the measured values in the asserts' comments): every parameter,
rigid body and friction, within its reported uncertainty: z-scores RMS ≤ 1.5 and
|z| ≤ 3.5 (57 parameters: a normal sample's largest |z| is about 2.9, and the MuJoCo
engine's soft closures and its dry friction's stick phases at reversals are not our model);
the validation RMS within 2.5x the 0.02 N m torque noise on MuJoCo, 0.12 N m on varied
plants. The σ are Newey–West's on parallel-filtered equations (docs/theory.md, §fit): the
textbook s²(WᵀW)⁻¹ on unfiltered torques gave rigid-body |z| up to 3.9 (MuJoCo) and
friction z up to 10 (varied plants), the bias of the state filter at reversals.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from par4_pino.cli import main
from par4_pino.identification import (
    FrictionModel,
    IdentifiedModel,
    MeasurementNoise,
    PoorFitError,
    estimate_states,
    excitation_trajectory,
    identify,
    load_identified_model,
    simulate_measurements,
    validate,
)
from par4_pino.identification.parameters import InertialParameters
from par4_pino.robot import Robot
from par4_pino.simulation import PlantVariation

pytestmark = pytest.mark.usefixtures("tree_generator")

NOISE = MeasurementNoise(tau=0.02, encoder_bits=18)
FC, FV = 0.5, 0.05  # the low end of the robustness study's friction [N m, N m s/rad]


@pytest.fixture(scope="module")
def excitation(robot, design):
    """Two periods (4 s) at the 10 kHz control period."""
    return excitation_trajectory(robot, replace(design.spec, dt=1e-4, periods=2))


def _z(est, truth, sigma):
    return (np.asarray(est) - np.asarray(truth)) / np.asarray(sigma)


# ---------------------------------------------------------------------------------- friction law
def test_friction_columns_are_the_law():
    """The regressor columns times the coefficients are the law, and tanh tends to sign."""
    fr = FrictionModel(4, 0.01)
    dth = np.array([[0.5, -0.002, 0.0, -3.0], [1e-4, 0.02, -0.3, 2.0]])
    k = np.array([0.5, 1.0, 1.5, 2.0, 0.05, 0.1, 0.2, 0.3])
    Y = fr.regressor(dth)
    assert Y.shape == (2, 4, 8)
    expected = k[:4] * np.tanh(dth / 0.01) + k[4:] * dth
    assert np.allclose(Y @ k, expected, rtol=0, atol=1e-15)
    assert np.allclose(fr.torque(dth, k), expected, rtol=0, atol=1e-15)
    sign = FrictionModel(4, 0.0)
    assert np.array_equal(sign.coulomb_shape(dth), np.sign(dth))
    assert fr.names[0] == "joint1.coulomb" and fr.units[-1] == "N m s/rad"
    assert FrictionModel.from_dict(fr.to_dict()) == fr


def test_identified_model_includes_friction_consistently(robot, dynamics, base):
    """Mθ̈ + (Cθ̇ + τ_f) + G = inverse dynamics; forward ∘ inverse = identity; the friction
    is what the feedforward adds to the rigid body's torque."""
    fr = FrictionModel(4)
    k = np.array([0.5, 1.0, 1.5, 2.0, 0.05, 0.1, 0.2, 0.3])
    beta = base.beta(dynamics.parameters.values)
    model = IdentifiedModel(dynamics, base, beta, friction=fr, friction_values=k)
    rigid = IdentifiedModel(dynamics, base, beta)
    cycle = robot.trajectory()
    chi = cycle.chi[::200]
    args = (cycle.theta[::200], cycle.dtheta[::200], cycle.ddtheta[::200])
    tau = model.inverse_dynamics(*args, chi=chi)
    friction = fr.torque(args[1], k)
    assert np.allclose(tau - rigid.inverse_dynamics(*args, chi=chi), friction, atol=1e-12)
    M, c, g = model.terms(*args[:2], chi=chi)
    assert np.allclose(np.einsum("kij,kj->ki", M, args[2]) + c + g, tau, atol=1e-10)
    assert np.allclose(model.forward_dynamics(*args[:2], tau, chi=chi), args[2], rtol=0, atol=1e-8)
    ff = robot.feedforward(cycle, model=model)
    assert np.allclose(ff[::200], tau, atol=1e-12)
    with pytest.raises(ValueError, match="no covariance"):
        model.predict(*args, chi=chi, with_std=True)


# ---------------------------------------------------------------------------------- MuJoCo
@pytest.fixture(scope="module")
def mujoco_data(robot, excitation):
    from par4_pino.identification.mujoco import mujoco_measurements

    pytest.importorskip("mujoco", reason="mujoco is in the test extra")
    exc = mujoco_measurements(robot, excitation, coulomb=FC, viscous=FV, noise=NOISE, seed=0)
    cyc = mujoco_measurements(
        robot, robot.trajectory(), coulomb=FC, viscous=FV, noise=NOISE, seed=1
    )
    return exc, cyc


@pytest.fixture(scope="module")
def mujoco_ident(robot, dynamics, base, mujoco_data):
    return identify(mujoco_data[0].data, robot, dynamics=dynamics, base=base)


@pytest.mark.slow
def test_mujoco_data_identified_with_friction(robot, dynamics, base, mujoco_ident):
    ident = mujoco_ident
    assert ident.n_parameters == 57 and ident.friction is not None
    assert ident.quality.ok, ident.quality.reasons  # residual/noise measured 1.3-2.3
    assert np.all(ident.quality.residual_ratio <= 3.0)
    z_rigid = _z(ident.beta, base.beta(dynamics.parameters.values), ident.sigma)
    # measured RMS 0.97, max 1.77
    assert np.sqrt(np.mean(z_rigid**2)) <= 1.5 and np.max(np.abs(z_rigid)) <= 3.5, z_rigid
    truth = np.r_[np.full(4, FC), np.full(4, FV)]
    z_friction = _z(ident.friction_values, truth, ident.friction_sigma)
    # measured |z| ≤ 1.39; F_c within 1.2 %, F_v within 6.4 %
    assert np.max(np.abs(z_friction)) <= 3.5, z_friction
    assert np.allclose(ident.friction_values, truth, rtol=0.1), ident.friction_values


@pytest.mark.slow
def test_mujoco_validation_cycle_at_least_5x_better_than_nominal(
    robot, dynamics, mujoco_ident, mujoco_data
):
    """The check that must hold: data from a model that is not ours, with friction and
    noise; the unseen pick-and-place cycle predicted ≥ 5x better than the simplified model,
    within 2.5x the torque noise, and the excitation covers the cycle's states."""
    model = mujoco_ident.model(dynamics)
    v = validate(model, mujoco_data[1].data, robot)
    ratio = np.asarray(v["ratio"])
    assert np.all(ratio >= 5.0), ratio  # measured 17-26x
    assert np.all(np.asarray(v["rms_identified"]) <= 2.5 * NOISE.tau), v["rms_identified"]
    assert v["coverage"]["fraction_inside"] == 1.0, v["coverage"]
    std = np.asarray(v["prediction_std_rms"])
    assert np.all(std > 0) and np.all(std < NOISE.tau)  # the parameters' share, not the noise
    # the case: noise-free validation on the cycle (there 4.5x): measured 24-48x,
    # 0.014-0.025 N m RMS. Every prediction carries its σ from the covariance: the
    # parameters' share only; the unmodelled stick at reversals exceeds it (measured:
    # |e| <= 3σ on 40-71 % of the samples, max |e| 0.1-0.27 N m at reversals)
    clean = estimate_states(mujoco_data[1].clean)
    chi = robot.forward_kinematics(clean.theta)
    state = (clean.theta, clean.dtheta, clean.ddtheta)
    pred = model.predict(*state, chi=chi, with_std=True)
    assert pred.std.shape == pred.tau.shape and np.all(np.isfinite(pred.std))
    nominal = clean.tau - robot.model("simplified").inverse_dynamics(*state, chi=chi)
    rms = np.sqrt(np.mean((clean.tau - pred.tau) ** 2, axis=0))
    assert np.all(np.sqrt(np.mean(nominal**2, axis=0)) >= 5 * rms), rms
    assert np.all(np.mean(np.abs(clean.tau - pred.tau) <= 3 * pred.std, axis=0) >= 0.25)
    assert np.array_equal(pred.tau, model.inverse_dynamics(*state, chi=chi))


@pytest.mark.slow
def test_mujoco_data_without_friction_is_a_poor_fit(robot, dynamics, base, mujoco_data):
    """The rigid-body fit of the same data: residual far above the noise, refused."""
    ident = identify(mujoco_data[0].data, robot, dynamics=dynamics, base=base, friction=False)
    assert not ident.quality.ok
    assert np.all(ident.quality.residual_ratio > 10.0)  # measured 17-22x
    with pytest.raises(PoorFitError, match="residual far above the torque noise"):
        ident.quality.require()
    v = validate(ident.model(dynamics), mujoco_data[1].data, robot)
    assert np.min(v["ratio"]) < 2.0  # measured 0.90-1.38x: the 0.87-1.36x


@pytest.mark.slow
def test_cli_refuses_a_poor_fit_unless_asked(capsys, tmp_path, mujoco_data):
    data = mujoco_data[0].data.write(tmp_path / "mj.csv")
    out = tmp_path / "id"
    rc = main(["identify", str(data), "--no-friction", "--out", str(out)])
    _, err = capsys.readouterr()
    errors = [line for line in err.splitlines() if not line.startswith("par4: identifying")]
    assert rc == 1 and len(errors) == 1 and "does not explain its data" in errors[0]
    assert "--accept-poor-fit" in err and not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mj.csv"]  # no temporary left
    rc = main(["identify", str(data), "--no-friction", "--accept-poor-fit", "--out", str(out)])
    text, err = capsys.readouterr()
    assert rc == 0, err
    assert "POOR FIT" in text
    doc = json.loads((out / "identification.json").read_text())
    assert doc["quality"]["ok"] is False and doc["friction"] is None
    rc = main(["identify", str(data), "--out", str(out)])  # with friction: replaces it
    text, err = capsys.readouterr()
    assert rc == 0, err
    assert "joint 1: Coulomb +0.50" in text and "N m s/rad" in text
    doc = json.loads((out / "identification.json").read_text())
    assert doc["quality"]["ok"] is True and doc["n_parameters"] == 57
    assert len(doc["friction"]["coulomb"]) == 4 and doc["friction"]["units"]["coulomb"] == "N m"
    assert np.asarray(doc["covariance"]).shape == (57, 57)


# ---------------------------------------------------------------------------------- varied plants
def _truth(robot, variation: PlantVariation) -> np.ndarray:
    """π of the robot with the payload moved into its parameter file."""
    p = robot.params
    platform = replace(
        p.platform,
        lower_mass=p.platform.lower_mass + variation.payload_mass,
        shaft_inertia=p.platform.shaft_inertia + variation.payload_inertia,
    )
    return InertialParameters.of(replace(p, platform=platform)).values


@pytest.mark.slow
@pytest.mark.parametrize(
    ("payload", "coulomb", "viscous"),
    [(0.3, (0.5, 1.0, 1.5, 0.8), (0.05, 0.2, 0.1, 0.3)), (0.0, 1.5, 0.5)],
    ids=["payload+mixed-friction", "heavy-friction"],
)
def test_varied_plant_with_friction(robot, dynamics, base, excitation, payload, coulomb, viscous):
    variation = PlantVariation(
        payload_mass=payload,
        payload_inertia=2e-4 if payload else 0.0,
        coulomb=coulomb,
        viscous=viscous,
    )
    meas = simulate_measurements(robot, excitation, noise=NOISE, seed=3, variation=variation)
    ident = identify(meas.data, robot, dynamics=dynamics, base=base)
    assert ident.quality.ok, ident.quality.reasons
    z = _z(ident.beta, base.beta(_truth(robot, variation)), ident.sigma)
    # measured RMS 0.97-1.22, max 1.97-2.71
    assert np.sqrt(np.mean(z**2)) <= 1.5 and np.max(np.abs(z)) <= 3.5, (z, base.symbols)
    # the friction within its σ too (measured |z| ≤ 1.73) and within 2 % (measured ≤ 0.5 %):
    # without the parallel filter F_v came out up to 17 % high (the state filter smooths the
    # motion's kink where the friction steps, the torques kept it)
    truth = np.r_[np.broadcast_to(coulomb, 4), np.broadcast_to(viscous, 4)]
    z_friction = _z(ident.friction_values, truth, ident.friction_sigma)
    assert np.max(np.abs(z_friction)) <= 3.5, z_friction
    assert np.allclose(ident.friction_values, truth, rtol=0.02), (ident.friction_values, truth)
    cycle = simulate_measurements(
        robot, robot.trajectory(), noise=NOISE, seed=4, variation=variation
    )
    v = validate(ident.model(dynamics), cycle.data, robot)
    assert np.all(np.asarray(v["ratio"]) >= 5.0), v["ratio"]  # measured 15-71x
    # measured 0.037-0.089 N m: the sensor's 0.02 plus the reversals' transients
    assert np.all(np.asarray(v["rms_identified"]) <= 0.12), v["rms_identified"]


@pytest.mark.slow
@pytest.mark.parametrize("shaft_izz", [1e-5, 1e-4])
def test_shaft_inertia_of_a_real_screw_is_recovered_under_friction(
    robot, dynamics, base, excitation, shaft_izz
):
    """The shaft's I_zz of a real screw shaft and flange (1e-5 to 1e-4 kg m², against the
    default 5e-6: a choice, docs/parameters.md), with 1.5 N m of Coulomb friction (where
    the rigid-body fit made it negative): recovered within 3σ, positive, and told apart from
    the default."""
    p = robot.params
    true = Robot(replace(p, platform=replace(p.platform, shaft_inertia=shaft_izz)))
    variation = PlantVariation(coulomb=1.5, viscous=0.1)
    meas = simulate_measurements(true, excitation, noise=NOISE, seed=5, variation=variation)
    ident = identify(meas.data, robot, dynamics=dynamics, base=base)
    k = base.symbols.index("shaft.Izz")
    assert ident.quality.ok, ident.quality.reasons
    assert abs(ident.beta[k] - shaft_izz) <= 3 * ident.sigma[k], (ident.beta[k], ident.sigma[k])
    assert ident.beta[k] > 0
    assert abs(ident.beta[k] - p.platform.shaft_inertia) >= 3 * ident.sigma[k]


# ---------------------------------------------------------------------------------- files
@pytest.mark.slow
def test_friction_and_covariance_round_trip(tmp_path, robot, dynamics, mujoco_ident):
    path = mujoco_ident.save(tmp_path / "identification.json")
    model = load_identified_model(path, robot)
    assert np.array_equal(model.friction_values, mujoco_ident.friction_values)
    assert model.friction == mujoco_ident.friction
    assert np.allclose(model.covariance, mujoco_ident.covariance, rtol=1e-15, atol=0)
    cycle = robot.trajectory()
    chi, args = cycle.chi[::100], (cycle.theta[::100], cycle.dtheta[::100], cycle.ddtheta[::100])
    a = model.predict(*args, chi=chi, with_std=True)
    b = mujoco_ident.model(dynamics).predict(*args, chi=chi, with_std=True)
    assert np.allclose(a.tau, b.tau, atol=1e-12) and np.allclose(a.std, b.std, rtol=1e-9)


@pytest.mark.slow
def test_excite_and_identify_chain(capsys, tmp_path, design):
    """The CSV of 'par4 excite' is refused as data, saying how to get torques; given to
    --excitation (its JSON beside it) it is simulated, with plant friction, and identified;
    --encoder-bits 0 is reported as exact angles."""
    exc = tmp_path / "exc.csv"
    exc.write_text(
        "t [s],theta1 [rad],theta2 [rad],theta3 [rad],theta4 [rad],dtheta1 [rad/s],"
        "dtheta2 [rad/s],dtheta3 [rad/s],dtheta4 [rad/s],ddtheta1 [rad/s^2],"
        "ddtheta2 [rad/s^2],ddtheta3 [rad/s^2],ddtheta4 [rad/s^2]\n"
    )
    (tmp_path / "exc.json").write_text(json.dumps({"excitation": design.spec.to_dict()}))
    rc = main(["identify", str(exc), "--out", str(tmp_path / "bad")])
    _, err = capsys.readouterr()
    assert rc == 1 and f"--simulate --excitation {tmp_path / 'exc.json'}" in err
    out = tmp_path / "sim"
    argv = ["identify", "--simulate", "--excitation", str(exc), "--periods", "2"]
    argv += ["--encoder-bits", "0", "--true-coulomb", "0.5", "--true-viscous", "0.05"]
    rc = main([*argv, "--out", str(out)])
    text, err = capsys.readouterr()
    assert rc == 0, err
    assert "exact angles (no encoder)" in err and "0-bit" not in err + text
    doc = json.loads((out / "identification.json").read_text())
    assert doc["quality"]["ok"]
    assert np.allclose(doc["friction"]["coulomb"], 0.5, rtol=0.05)
    me = doc["validation"]["model_error"]
    assert np.all(np.asarray(me["ratio"]) >= 5.0)
    sim = json.loads((out / "simulation.json").read_text())
    assert sim["data"]["variation"]["coulomb"] == 0.5
    assert sorted(p.name for p in out.iterdir()) == [
        "data.csv",
        "identification.json",
        "simulation.json",
        "validation.csv",
    ]
