"""Dynamic identification (issue 15) against independent oracles.

Oracles and tolerances:

* The closed-chain regressor Y (Pinocchio's tree regressor on CasADi symbols, reduced by
  Sᵀ, compiled) times the robot's own π against the complete model's inverse dynamics (the
  exact model's RNEA, and the numeric model's ``constraintDynamics``): the same physics
  through different algorithms, ≤ 1e-10 relative to the largest torque (measured ~1e-15).
* The numeric regressor (``computeJointTorqueRegressor`` at the numeric assembly) against
  the compiled one: ≤ 1e-10 (measured ~1e-13).
* The parametric model functions of π against the exact model's own M, G, C θ̇ at the
  robot's π: ≤ 1e-10; forward ∘ inverse dynamics = identity ≤ 1e-9 (a 4×4 solve).
* Base parameters: the dependence W₂ = W₁K found on one random sample holds on another
  (≤ 1e-10 relative); the grouping coefficients are the geometry's (b², 1/l², l·b⁻¹…).
* Recovery: exact states and the complete model's torques give β to 1e-8 (relative, the
  parameters above 10⁻³ of the largest; ≤ 1e-10 absolute for the others); noisy closed-loop
  data give errors consistent with the reported σ (RMS of the z-scores below 2).
* Validation: the identified model's torques along the pick-and-place cycle against the
  complete plant's, at least 5× closer than the simplified model's (measured ~200×).

The exact regressor needs the Pinocchio-CasADi generator (the session fixture
``tree_generator``); those tests skip only where no C++ toolchain exists.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from par4_pino.cli import main
from par4_pino.complete.exact import NumericModel
from par4_pino.control import Model
from par4_pino.errors import ParameterError
from par4_pino.identification import (
    DATA_HEADER,
    BaseParameters,
    DataError,
    ExcitationError,
    ExcitationLimits,
    FourierExcitation,
    Identification,
    IdentifiedModel,
    MeasurementNoise,
    MotionData,
    ParametricDynamics,
    StateEstimate,
    base_parameters,
    check_excitation,
    dynamics_of,
    estimate_states,
    excitation_trajectory,
    identify,
    identify_states,
    load_identified_model,
    random_states,
    read_motion,
    simulate_measurements,
    validate,
)
from par4_pino.identification.parameters import from_pseudo_inertia, pseudo_inertia
from par4_pino.robot import Robot
from par4_pino.simulation import ClosedLoop

pytestmark = pytest.mark.usefixtures("tree_generator")


def rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.fixture(scope="module")
def states(robot):
    return random_states(robot, 40, seed=3)


@pytest.fixture(scope="module")
def excitation(robot, design):
    """The exciting trajectory at the 10 kHz control period, 5 periods (10 s)."""
    return excitation_trajectory(robot, replace(design.spec, dt=1e-4, periods=5))


NOISE = MeasurementNoise(tau=0.02, encoder_bits=18)


@pytest.fixture(scope="module")
def measured(robot, excitation):
    """10 s at 1 kHz recorded on the complete plant (TFPD, simplified feedforward), noisy."""
    return simulate_measurements(robot, excitation, noise=NOISE, seed=0)


@pytest.fixture(scope="module")
def identification(robot, dynamics, base, measured) -> Identification:
    return identify(measured.data, robot, dynamics=dynamics, base=base)


# ---------------------------------------------------------------------------------- regressor
def test_regressor_times_pi_is_the_complete_inverse_dynamics(robot, dynamics, states):
    """Y(χ, θ, θ̇, θ̈)·π against the exact model's τ = Sᵀ rnea(q, Sθ̇, Sθ̈ + s)."""
    Y = dynamics.regressor(*states)
    assert Y.shape == (len(states[0]), 4, len(dynamics.parameters))
    tau = robot.model("complete").inverse_dynamics(*states[1:], chi=states[0])
    assert rel(Y @ dynamics.parameters.values, tau) <= 1e-10


def test_regressor_against_numeric_pinocchio(robot, dynamics, states):
    """The compiled regressor against numeric ``computeJointTorqueRegressor`` (the fallback),
    and both times π against ``constraintDynamics``-based inverse dynamics."""
    chi, th, dth, ddth = (s[:3] for s in states)
    numeric = NumericModel(robot.complete_model())
    Yn = numeric.regressor(th, dth, ddth, chi=chi)[..., dynamics.parameters.columns]
    assert rel(Yn, dynamics.regressor(chi, th, dth, ddth)) <= 1e-10
    tau = robot.complete_model().inverse_dynamics(th, dth, ddth, chi=chi)
    assert rel(Yn @ dynamics.parameters.values, tau) <= 1e-10


def test_parametric_dynamics_at_the_robots_pi_is_the_exact_model(robot, dynamics, states):
    chi, th, dth, ddth = states
    pi = dynamics.parameters.values
    exact = robot.model("complete")
    assert rel(dynamics.mass_matrix(chi, th, pi), exact.mass_matrix(th, chi=chi)) <= 1e-10
    assert rel(dynamics.gravity(chi, th, pi), exact.gravity(th, chi=chi)) <= 1e-10
    assert (
        rel(dynamics.coriolis_dtheta(chi, th, dth, pi), exact.coriolis_dtheta(th, dth, chi=chi))
        <= 1e-10
    )
    tau = dynamics.inverse_dynamics(chi, th, dth, ddth, pi)
    assert rel(dynamics.forward_dynamics(chi, th, dth, tau, pi), ddth) <= 1e-9
    M, c, g = dynamics.terms(chi, th, dth, pi)
    assert rel(np.einsum("kij,kj->ki", M, ddth) + c + g, tau) <= 1e-10


def test_numeric_backend_gives_the_same_numbers(robot, dynamics, states):
    """The fallback (no generator) through numeric Pinocchio: every function, 2 samples."""
    chi, th, dth, ddth = (s[:2] for s in states)
    num = ParametricDynamics.__new__(ParametricDynamics)
    num.robot, num.parameters, num.library = robot, dynamics.parameters, None
    num.backend, num._complete = "numeric", robot.complete_model()
    pi = dynamics.parameters.values * 1.3  # any π
    for name, args in (
        ("inverse_dynamics", (chi, th, dth, ddth, pi)),
        ("mass_matrix", (chi, th, pi)),
        ("gravity", (chi, th, pi)),
        ("coriolis_dtheta", (chi, th, dth, pi)),
        ("forward_dynamics", (chi, th, dth, ddth, pi)),
    ):
        assert rel(getattr(num, name)(*args), getattr(dynamics, name)(*args)) <= 1e-9, name


def test_inertial_parameters_are_named_by_the_bodies(dynamics):
    p = dynamics.parameters
    assert len(p) == 150 and len(set(p.names)) == 150  # 15 bodies × 10
    assert {"arm1", "rod3_plus", "lower_platform", "shaft", "upper_platform"} <= set(p.bodies)
    # the helical merge put the upper sub-platform on the HZ joint: it is named, with its mass
    assert p.values[p.index("upper_platform.m")] == pytest.approx(0.955)
    assert p.values[p.index("shaft.Izz")] == pytest.approx(5e-6)
    with pytest.raises(KeyError, match="no inertial parameter"):
        p.index("gripper.m")
    for block in p.body_blocks(p.values):  # every body of the parameter file is consistent
        J = pseudo_inertia(block)
        assert np.linalg.eigvalsh(J)[0] >= -1e-12
        assert np.allclose(from_pseudo_inertia(J), block, rtol=0, atol=1e-15)


# ---------------------------------------------------------------------------------- base parameters
def test_base_parameters_rank_and_structure(robot, dynamics, base):
    assert base.rank == 49
    assert base.ratios[base.rank - 1] > 1e-3 and base.ratios[base.rank] < 1e-12  # the gap
    names = dict(zip(base.symbols, base.names))
    assert names["shaft.Izz"] == "shaft.Izz"
    assert names["rod1_minus.Ixx*"] == "rod1_minus.Ixx + rod1_plus.Ixx"
    # the coefficients are the geometry's: an arm's Izz takes its rods' masses at the elbow
    # (b²), a sub-platform's mass the rods' hinge inertia as a mass at their ends (1/l²)
    b = robot.params.arms.inner_length
    l = robot.params.arms.rod_length
    terms = dict(base.terms(base.symbols.index("arm1.Izz*")))
    assert terms["rod1_minus.m"] == pytest.approx(b**2, rel=1e-9)
    terms = dict(base.terms(base.symbols.index("upper_platform.m*")))
    assert terms["rod1_plus.Izz"] == pytest.approx(1 / l**2, rel=1e-9)
    assert {"arm1.m", "lower_platform.Izz", "upper_platform.Ixx"} <= set(base.unidentifiable)


def test_base_parameters_hold_on_other_states_and_other_samples(robot, dynamics, base):
    """τ = Y π = Y₁ β at states the QR never saw; another sample finds the same set."""
    states = random_states(robot, 30, seed=11)
    Y = dynamics.regressor(*states)
    pi = dynamics.parameters.values * np.random.default_rng(1).uniform(
        0.5, 2.0, len(base.parameters)
    )
    assert rel(base.select(Y) @ base.beta(pi), Y @ pi) <= 1e-10
    assert rel(Y @ base.embed(base.beta(pi)), Y @ pi) <= 1e-10
    other = base_parameters(dynamics, seed=7)
    assert np.array_equal(other.independent, base.independent)
    assert np.max(np.abs(other.K - base.K)) <= 1e-9 * np.max(np.abs(base.K))


def test_base_parameters_round_trip(base):
    back = BaseParameters.from_dict(json.loads(json.dumps(base.to_dict())), base.parameters)
    assert back.names == base.names and np.array_equal(back.K, base.K)
    wrong = replace(base.parameters, names=base.parameters.names[:-1] + ("x.m",))
    with pytest.raises(ValueError, match="other inertial parameters"):
        BaseParameters.from_dict(base.to_dict(), wrong)


# ---------------------------------------------------------------------------------- excitation
def test_fourier_motion_is_periodic_at_rest_and_differentiates_right():
    rng = np.random.default_rng(0)
    spec = FourierExcitation.from_free(np.ones(4), rng.uniform(-0.05, 0.05, 32), 5, period=2.0)
    th, dth, ddth = spec.motion(np.array([0.0, spec.period]))
    assert np.allclose(th[0], 1.0) and np.allclose(th[1], th[0], atol=1e-14)
    assert np.max(np.abs(dth)) <= 1e-14 and np.max(np.abs(ddth)) <= 1e-13  # at rest
    t, h = np.linspace(0.1, 1.9, 7), 1e-5  # central differences: error ~h²·θ''' ≈ 1e-8
    th, dth, ddth = spec.motion(t)
    fd = (spec.motion(t + h)[0] - spec.motion(t - h)[0]) / (2 * h)
    assert np.max(np.abs(fd - dth)) <= 1e-7
    fd2 = (spec.motion(t + h)[1] - spec.motion(t - h)[1]) / (2 * h)
    assert np.max(np.abs(fd2 - ddth)) <= 1e-6
    back = FourierExcitation.from_dict(json.loads(json.dumps(spec.to_dict())))
    assert back == spec and np.allclose(back.free(), spec.free())
    with pytest.raises(ValueError, match="must divide"):
        replace(spec, dt=0.3)


def test_designed_excitation_respects_its_limits_and_lowers_the_condition(robot, design):
    assert design.cond < 0.1 * design.cond_start
    again = check_excitation(robot, design.spec, design.limits)  # the fine grid, anew
    assert again.ok and again.samples == round(design.spec.period / design.spec.dt)
    assert np.all(again.peak_torque <= design.limits.torque)
    assert again.max_cond_chi <= design.limits.singularity
    tr = excitation_trajectory(robot, replace(design.spec, dt=1e-4, periods=1))
    # χ̇ = Jθ̇ and χ̈ = Jθ̈ + J̇θ̇ against central differences of χ (h = 1e-4 s: ~1e-5)
    fd = (tr.chi[2:] - tr.chi[:-2]) / 2e-4
    assert rel(fd, tr.dchi[1:-1]) <= 1e-5
    fd2 = (tr.dchi[2:] - tr.dchi[:-2]) / 2e-4
    assert rel(fd2, tr.ddchi[1:-1]) <= 1e-5


def test_excitation_check_names_the_broken_limits(robot, design):
    report = check_excitation(robot, design.spec, ExcitationLimits(torque=1.0, speed=0.5))
    assert not report.ok
    text = "; ".join(report.violations)
    assert "torque: joint" in text and "speed: joint" in text
    with pytest.raises(ExcitationError, match="torque"):
        report.require()
    far = check_excitation(robot, design.spec.scaled(8.0), samples=50)
    assert not far.ok  # reach, singularity or range: eight times the amplitudes is too much


# ---------------------------------------------------------------------------------- data
def _write(path, header, rows):
    path.write_text(header + "\n" + "\n".join(",".join(map(repr, r)) for r in rows) + "\n")
    return path


@pytest.mark.slow
def test_motion_csv_round_trip(tmp_path, measured):
    path = measured.data.write(tmp_path / "d.csv")
    assert path.read_text().splitlines()[0] == ",".join(DATA_HEADER)
    back = read_motion(path)
    assert np.array_equal(back.theta, measured.data.theta) and np.array_equal(
        back.tau, measured.data.tau
    )


@pytest.mark.parametrize(
    ("mutate", "fragment"),
    [
        (lambda h, r: ("t,theta1,theta2,theta3,theta4,tau1,tau2,tau3", r), "header"),
        (lambda h, r: (h, [*r[:10], [r[10][0] + 0.0004, *r[10][1:]], *r[11:]]), "uniformly"),
        (lambda h, r: (h, [*r[:5], [r[5][0], math.nan, *r[5][2:]], *r[6:]]), "not a finite"),
        (lambda h, r: (h, r[:20]), "too few samples"),
        (lambda h, r: (h, [*r[:3], r[3][:5], *r[4:]]), "values, expected 9"),
    ],
)
def test_bad_motion_data_is_refused_naming_the_file(tmp_path, mutate, fragment):
    rows = [[k * 1e-3, *[0.1] * 4, *[1.0] * 4] for k in range(100)]
    header, rows = mutate(",".join(DATA_HEADER), rows)
    path = _write(tmp_path / "bad.csv", header, rows)
    with pytest.raises(DataError, match=fragment) as info:
        read_motion(path)
    assert str(path) in str(info.value)


def test_non_utf8_data_is_refused(tmp_path):
    path = tmp_path / "latin1.csv"
    path.write_bytes(",".join(DATA_HEADER).encode() + b"\n\xe9\n")
    with pytest.raises(ParameterError, match="not UTF-8"):
        read_motion(path)


def test_state_estimation_of_a_clean_fourier_motion(design):
    """Zero-phase filter + central differences on an exact 1 kHz motion: the filter passes
    2.5 Hz unchanged (|H|² − 1 ~ 1e-8) and central differences err by h²θ''''/12 ~ 1e-3."""
    spec = design.spec
    t = spec.times()
    th, dth, ddth = spec.motion(t)
    est = estimate_states(MotionData(t, th, np.zeros_like(th)))
    k = slice(est.trim, len(t) - est.trim)
    assert rel(est.theta, th[k]) <= 1e-6
    assert rel(est.dtheta, dth[k]) <= 1e-4
    assert rel(est.ddtheta, ddth[k]) <= 1e-3
    with pytest.raises(DataError, match="Nyquist"):
        estimate_states(MotionData(t, th, th), cutoff=480.0)


# ---------------------------------------------------------------------------------- identification
@pytest.mark.slow
def test_noise_free_recovery_of_the_nominal_robot(robot, dynamics, base, excitation):
    """Exact states, the complete model's torques: β to ~1e-8."""
    tr = excitation
    k = slice(0, None, 10)
    tau = robot.model("complete").inverse_dynamics(
        tr.theta[k], tr.dtheta[k], tr.ddtheta[k], chi=tr.chi[k]
    )
    st = StateEstimate.given(tr.t[k], tr.theta[k], tr.dtheta[k], tr.ddtheta[k], tau)
    out = identify_states(st, robot, dynamics=dynamics, base=base, physical=False, chi=tr.chi[k])
    truth = base.beta(dynamics.parameters.values)
    big = np.abs(truth) >= 1e-3 * np.max(np.abs(truth))
    assert np.max(np.abs(out.beta - truth)[big] / np.abs(truth[big])) <= 1e-8
    assert np.max(np.abs(out.beta - truth)[~big]) <= 1e-10 * np.max(np.abs(truth))


@pytest.mark.slow
def test_noisy_identification_errors_match_their_sigma(identification, dynamics, base):
    ident = identification
    truth = base.beta(dynamics.parameters.values)
    z = (ident.beta - truth) / ident.sigma
    assert np.sqrt(np.mean(z**2)) <= 2.0 and np.max(np.abs(z)) <= 5.0  # measured 1.25, 2.7
    # the residual is the torque noise, and the first pass's weights saw it
    assert np.allclose(ident.residual_rms, NOISE.tau, rtol=0.05)
    assert np.allclose(ident.noise_sigma, NOISE.tau, rtol=0.05)
    assert 1e3 < ident.cond < 1e7 and ident.cond_scaled < ident.cond
    assert ident.physical.consistent and ident.physical.chi2 <= ident.physical.chi2_limit
    assert len(ident.physical.sign_checks) == 7
    assert all(c.value > -4 * c.sigma for c in ident.physical.sign_checks)
    assert ident.physical.min_eigenvalue >= 0.0


@pytest.mark.slow
def test_identified_model_is_a_model_and_beats_the_simplified_one(robot, identification, dynamics):
    """On the pick-and-place cycle (not the data's motion): the identified model's torques
    against the complete plant's, ≥ 5× closer than the simplified model's."""
    model = identification.model(dynamics)
    assert isinstance(model, Model)
    cycle = robot.trajectory()
    args = (cycle.chi, cycle.theta, cycle.dtheta, cycle.ddtheta)
    plant = robot.model("complete").inverse_dynamics(*args[1:], chi=args[0])
    ff = robot.feedforward(cycle, model=model)
    assert np.array_equal(ff, model.inverse_dynamics(*args[1:], chi=args[0]))
    rms_id = np.sqrt(np.mean((ff - plant) ** 2, axis=0))
    rms_simplified = np.sqrt(np.mean((robot.feedforward(cycle) - plant) ** 2, axis=0))
    assert np.all(5 * rms_id <= rms_simplified), (rms_id, rms_simplified)  # measured ~200×
    M = model.mass_matrix(cycle.theta[::500], chi=cycle.chi[::500])
    assert np.allclose(M, np.swapaxes(M, 1, 2), atol=1e-14) and np.all(np.linalg.eigvalsh(M) > 0)
    a = model.forward_dynamics(*args[1:3], ff, chi=args[0])
    assert rel(a, cycle.ddtheta) <= 1e-9


@pytest.mark.slow
def test_validation_on_noisy_cycle_data(robot, identification, dynamics):
    cycle = robot.trajectory()
    valid = simulate_measurements(robot, cycle, noise=NOISE, seed=5).data
    v = validate(identification.model(dynamics), valid, robot)
    assert np.all(np.asarray(v["ratio"]) >= 5.0)  # measured 10-17× (noise floor 0.02 N m)
    assert np.allclose(v["rms_identified"], NOISE.tau, rtol=0.25)


@pytest.mark.slow
def test_tfpd_on_the_complete_plant_with_the_identified_feedforward(
    robot, identification, dynamics
):
    """§V's TFPD on the complete plant: the identified feedforward tracks as well as the
    exact one (within 1 %) and better than the simplified one after the transient."""
    errors = {}
    for name, model in (
        ("simplified", "simplified"),
        ("identified", identification.model(dynamics)),
        ("complete", "complete"),
    ):
        run = ClosedLoop("tfpd", "complete", robot=robot, model=model).run("compiled")
        errors[name] = run.metrics().max_abs_error_after
    assert np.all(errors["identified"] < errors["simplified"]), errors
    assert np.allclose(errors["identified"], errors["complete"], rtol=0.01), errors


@pytest.mark.slow
def test_perturbed_robot_is_recovered(robot, dynamics, base, design):
    """The true robot's shaft (the end-effector's rotating part) has 20× the nominal I_zz.
    Its torques come from numeric Pinocchio (``constraintDynamics``, an independent code
    path) along 4 s of the exciting trajectory at 1 kHz, with noise; identified with the
    nominal robot's regressor, they give the true value."""
    p = robot.params
    true_izz = 20 * p.platform.shaft_inertia
    true = Robot(replace(p, platform=replace(p.platform, shaft_inertia=true_izz)))
    tr = excitation_trajectory(robot, replace(design.spec, dt=1e-3, periods=2))
    plant = NumericModel(true.complete_model())
    meas = simulate_measurements(true, tr, noise=NOISE, seed=2, loop="open", plant=plant)
    ident = identify(meas.data, robot, dynamics=dynamics, base=base)
    k = base.symbols.index("shaft.Izz")
    assert abs(ident.beta[k] - true_izz) <= 4 * ident.sigma[k]
    assert abs(ident.beta[k] - p.platform.shaft_inertia) >= 50 * ident.sigma[k]
    assert abs(ident.nominal[k] - p.platform.shaft_inertia) <= 1e-15  # nominal = the file's
    others = np.arange(base.rank) != k  # the rest is the nominal robot's
    z = (ident.beta - base.beta(dynamics.parameters.values))[others] / ident.sigma[others]
    assert np.sqrt(np.mean(z**2)) <= 2.0


@pytest.mark.slow
def test_identification_saves_and_loads_for_the_same_geometry_only(
    tmp_path, robot, identification, dynamics
):
    path = identification.save(tmp_path / "identification.json")
    data = json.loads(path.read_text())
    assert data["n_base_parameters"] == 49 and len(data["base_parameters"]) == 49
    assert {"name", "value", "sigma", "nominal"} <= set(data["base_parameters"][0])
    model = load_identified_model(path, robot)
    assert isinstance(model, IdentifiedModel) and np.array_equal(model.beta, identification.beta)
    other = Robot(replace(robot.params, arms=replace(robot.params.arms, rod_length=0.56)))
    with pytest.raises(ParameterError, match="another robot"):
        load_identified_model(path, other)


def test_too_few_samples_for_the_base_parameters(robot, dynamics, base, excitation):
    tr = excitation
    k = np.linspace(0, len(tr.t) - 1, 10).astype(int)  # 10 samples of a moving robot
    st = StateEstimate.given(tr.t[k], tr.theta[k], tr.dtheta[k], tr.ddtheta[k], tr.theta[k])
    with pytest.raises(DataError, match="too few samples"):
        identify_states(st, robot, dynamics=dynamics, base=base)


# ---------------------------------------------------------------------------------- CLI
def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def one_error(rc, out, err, status, fragment):
    assert rc == status, err
    assert out == "" and "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("par4: error: "), err
    assert fragment in lines[0], lines[0]


@pytest.mark.slow
def test_cli_identify_validate_and_feedforward(capsys, tmp_path, robot, measured, identification):
    data = measured.data.write(tmp_path / "data.csv")
    valid = simulate_measurements(robot, robot.trajectory(), noise=NOISE, seed=5).data
    vpath = valid.write(tmp_path / "valid.csv")
    rc, out, err = run(capsys, "identify", data, "--validate", vpath, "--out", tmp_path / "id")
    assert rc == 0, err
    result = json.loads((tmp_path / "id" / "identification.json").read_text())
    assert np.allclose(result["beta"], identification.beta, rtol=0, atol=1e-12)
    assert len(result["residual_rms"]) == 4 and result["condition_number"] > 1
    v = result["validation"]
    assert np.all(np.asarray(v["rms_simplified"]) >= 5 * np.asarray(v["rms_identified"]))
    assert "49 base parameters" in out
    rc, out, err = run(
        capsys, "feedforward", "--model", tmp_path / "id" / "identification.json", "--json"
    )
    assert rc == 0, err
    tau = np.asarray(json.loads(out)["tau"])
    model = identification.model(dynamics_of(robot))
    cycle = robot.trajectory()
    assert (
        rel(tau, model.inverse_dynamics(cycle.theta, cycle.dtheta, cycle.ddtheta, chi=cycle.chi))
        <= 1e-12
    )


def test_cli_identify_bad_inputs(capsys, tmp_path):
    rows = [[k * 1e-3, *[0.1] * 4, *[1.0] * 4] for k in range(100)]
    header = ",".join(DATA_HEADER)
    cases = {
        "header.csv": ("t,a,b", rows, "header"),
        "jitter.csv": (
            header,
            [*rows[:9], [rows[9][0] + 5e-4, *rows[9][1:]], *rows[10:]],
            "uniformly",
        ),
        "nan.csv": (
            header,
            [*rows[:5], [rows[5][0], 0.1, math.nan, *rows[5][3:]], *rows[6:]],
            "finite",
        ),
        "short.csv": (header, rows[:10], "too few samples"),
    }
    for name, (h, r, fragment) in cases.items():
        path = _write(tmp_path / name, h, r)
        one_error(*run(capsys, "identify", path, "--out", tmp_path / "o"), 1, fragment)
    latin = tmp_path / "latin.csv"
    latin.write_bytes(b"t,theta1\n\xe9\n")
    one_error(*run(capsys, "identify", latin, "--out", tmp_path / "o"), 1, "not UTF-8")
    one_error(
        *run(capsys, "identify", tmp_path / "missing.csv", "--out", tmp_path / "o"),
        1,
        "cannot read",
    )
    one_error(*run(capsys, "identify", "--out", tmp_path / "o"), 2, "DATA.csv, or --simulate")
    one_error(*run(capsys, "identify", latin, "--simulate", "--out", tmp_path / "o"), 2, "exclude")
    one_error(
        *run(capsys, "identify", latin, "--noise", "0.1", "--out", tmp_path / "o"), 2, "--noise"
    )
    assert not (tmp_path / "o").exists()  # refused before the output directory is made


def test_cli_excite_writes_the_motion_and_its_coefficients(capsys, tmp_path):
    rc, out, err = run(
        capsys, "excite", "--out", tmp_path / "exc.csv", "--iterations", "2", "--periods", "1"
    )
    assert rc == 0, err
    lines = (tmp_path / "exc.csv").read_text().splitlines()
    assert lines[0].startswith("t [s],theta1 [rad]") and len(lines) == 2002
    doc = json.loads((tmp_path / "exc.json").read_text())
    spec = FourierExcitation.from_dict(doc["excitation"])
    row = np.array(lines[501].split(","), dtype=float)
    th, dth, ddth = spec.motion(np.array([row[0]]))
    assert np.allclose(row[1:], np.concatenate([th[0], dth[0], ddth[0]]), rtol=0, atol=1e-12)
    assert doc["check"]["ok"] and "cond(Y_base)" in out


@pytest.mark.slow
def test_cli_identify_simulate(capsys, tmp_path, design):
    exc = tmp_path / "exc.json"
    exc.write_text(json.dumps({"excitation": design.spec.to_dict()}))
    rc, out, err = run(
        capsys,
        "identify",
        "--simulate",
        "--noise",
        "0.02",
        "--excitation",
        exc,
        "--periods",
        "3",
        "--out",
        tmp_path / "sim",
    )
    assert rc == 0, err
    result = json.loads((tmp_path / "sim" / "identification.json").read_text())
    me = result["validation"]["model_error"]
    assert np.all(np.asarray(me["ratio"]) >= 5.0)
    assert (tmp_path / "sim" / "data.csv").is_file() and (
        tmp_path / "sim" / "validation.csv"
    ).is_file()


@pytest.mark.slow
def test_reported_sigma_is_the_spread_over_noise_draws(robot, dynamics, base, design):
    """A Monte-Carlo oracle of the covariance, sharing nothing with its formula: exact
    torques along 4 s of the excitation at 1 kHz plus coloured noise (white noise of
    0.02 N m through a 5 ms first-order lag), 40 draws; every draw's states go through the
    20 Hz filter's parallel filtering as measured data do. The spread of β̂ and of the
    friction over the draws against the σ each fit reports: measured median ratio 1.20,
    0.93-1.46 over the 57 parameters (a 40-draw SD is good to ±11 %): the σ are about 20 %
    small on such noise (the Bartlett kernel's leakage and the residuals' lost low
    frequencies), where the textbook s²(W̃ᵀW̃)⁻¹ on the same equations is about 6x small."""
    traj = excitation_trajectory(robot, replace(design.spec, dt=1e-3, periods=2))
    state = (traj.theta, traj.dtheta, traj.ddtheta)
    tau = dynamics.inverse_dynamics(traj.chi, *state, dynamics.parameters.values)
    a = math.exp(-1e-3 / 5e-3)
    rng = np.random.default_rng(7)
    est, sig = [], []
    for _ in range(40):
        w = rng.normal(0.0, 0.02 * math.sqrt(1 - a * a), tau.shape)
        noise = np.zeros_like(w)
        for k in range(1, len(w)):
            noise[k] = a * noise[k - 1] + w[k]
        st = StateEstimate(traj.t, *state, tau + noise, cutoff=20.0, order=4, trim=100, dt=1e-3)
        ident = identify_states(
            st, robot, dynamics=dynamics, base=base, physical=False, chi=traj.chi
        )
        est.append(np.r_[ident.beta, ident.friction_values])
        sig.append(np.r_[ident.sigma, ident.friction_sigma])
    ratio = np.std(est, axis=0, ddof=1) / np.median(sig, axis=0)
    assert 0.8 <= np.median(ratio) <= 1.35, np.median(ratio)
    assert np.all((ratio >= 0.6) & (ratio <= 1.8)), ratio


@pytest.mark.slow
def test_saturated_closed_loop_data_are_judged_not_crashed(robot):
    """The paper's TFPD run from its 0.2 rad error (saturated at first), then held at rest
    for 0.5 s: frictionless data of our own model whose scores nearly span fewer directions
    than parameters. The sandwich covariance is then nearly singular and its plain inverse
    was indefinite (a LinAlgError from the physical check's Cholesky factor). Now the fit is
    judged: poor, with its reasons, every σ finite."""
    from par4_pino import simulate
    from par4_pino.identification import MotionData, estimate_states, identify_states

    res = simulate("tfpd", robot=robot, trajectory=robot.trajectory().held(1.0))
    states = estimate_states(MotionData(res.t, res.theta, res.tau))
    fit = identify_states(states, robot)
    assert not fit.quality.consistent and fit.quality.reasons
    assert np.all(np.isfinite(fit.sigma)) and np.all(fit.sigma > 0)
