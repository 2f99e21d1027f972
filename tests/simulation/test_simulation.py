"""Controllers and the closed loop (§IV–V): stability, the designed CTC decay, saturation,
the compiled fast path against the reference loop, results that save and load, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from par4_pino.control import make_controller, saturate, uncertainty
from par4_pino.errors import ParameterError
from par4_pino.simulation import ClosedLoop, SimulationResult, SimulationSettings, simulate
from par4_pino.simulation.metrics import convergence_times

QUIET = SimulationSettings(uncertainty=0.0)


@pytest.mark.parametrize("name", ["tfpd", "tffpd", "ctc"])
def test_every_controller_drives_the_error_to_zero_without_uncertainty(robot, name):
    """On the simplified plant the feedforward is exact: once the transient is over the
    residual error is only the discretisation of the 10 kHz loop (≪ 1e-4 rad)."""
    r = simulate(name, "simplified", robot=robot, settings=QUIET)
    e = np.abs(r.error)
    assert e[0].max() == pytest.approx(0.2)
    assert e[r.t >= 0.15].max() < 1e-4
    assert np.all(np.abs(r.tau) <= 100.0 + 1e-12)


@pytest.mark.slow
def test_ctc_follows_the_designed_second_order_decay(robot):
    """Exact model, no uncertainty, no saturation: ë + K_cd ė + K_cp e = 0 with e(0) = ∓0.2
    (every elbow raised by 0.2 rad of its joint), ė(0) = 0 (θ̇_d(0) = 0). Roots
    −200 ± √(2·10⁴): e(t) is a sum of two exponentials.
    With a 10 kHz zero-order-hold loop the match is to the sampling error, ~1e-3 relative."""
    spec = robot.trajectory().spec
    traj = robot.trajectory(spec, duration=0.1, dt=1e-5)
    r = simulate(
        "ctc",
        "simplified",
        robot=robot,
        trajectory=traj,
        settings=SimulationSettings(uncertainty=0.0, torque_limit=1e9),
    )
    kp, kd = 2e4, 4e2
    s1, s2 = np.roots([1.0, kd, kp])
    # the physical convention: e(0) = θ(0) − θ_d(0) = 0.2 s_i, s = (−, +, −, +) the senses
    np.testing.assert_allclose(r.error[0], [-0.2, 0.2, -0.2, 0.2], rtol=0, atol=1e-15)
    for j in range(4):
        e0 = r.error[0, j]
        c1 = e0 * s2 / (s2 - s1)
        c2 = -e0 * s1 / (s2 - s1)
        expected = c1 * np.exp(s1 * r.t) + c2 * np.exp(s2 * r.t)
        assert np.max(np.abs(r.error[:, j] - expected)) < 2e-3 * 0.2


def test_saturation_and_uncertainty_blocks():
    tau = np.array([150.0, -150.0, 50.0, -100.0])
    np.testing.assert_array_equal(saturate(tau, 100.0), [100.0, -100.0, 50.0, -100.0])
    th, dth = np.array([0.3, -1.0, 2.0, 0.0]), np.array([5.0, -2.0, 0.0, 1.0])
    np.testing.assert_allclose(uncertainty(th, dth), 2 * np.sin(th) - 2 * np.sin(dth))
    with pytest.raises(ValueError):
        saturate(tau, -1.0)


def test_default_setting_saturates_and_respects_limits(robot):
    r = simulate("tfpd", "simplified", robot=robot)
    assert np.all(np.abs(r.tau) <= 100.0)
    assert np.max(np.abs(r.tau_command)) > 100.0  # the initial error drives it into saturation
    np.testing.assert_allclose(r.disturbance, 2 * np.sin(r.theta) - 2 * np.sin(r.dtheta))
    # every elbow raised by 0.2 rad (the physical convention): θ_i(0) = θ_d,i(0) + 0.2 s_i
    np.testing.assert_allclose(r.theta[0], r.theta_d[0] + 0.2 * np.array([-1, 1, -1, 1]))
    np.testing.assert_array_equal(r.dtheta[0], 0.0)


def test_fuzzy_gains_stay_in_their_ranges(robot):
    r = simulate("tffpd", "simplified", robot=robot)
    assert np.all(r.kp >= 2e4 - 4000 - 1e-9) and np.all(r.kp <= 2e4 + 4000 + 1e-9)
    assert np.all(r.kd >= 200 - 40 - 1e-9) and np.all(r.kd <= 200 + 40 + 1e-9)
    assert np.ptp(r.kp) > 0  # the tuner acts


@pytest.mark.slow
@pytest.mark.parametrize("name", ["tfpd", "tffpd", "ctc"])
def test_fast_path_equals_reference_loop(robot, name):
    """The compiled closed loop and the Python reference loop (numpy controllers, compiled
    plant step) agree to ≤ 1e-9 rad along the whole cycle, widths other than the default."""
    widths = np.linspace(0.05, 0.2, 21) if name == "tffpd" else None
    loop = ClosedLoop(name, robot=robot).compiled()
    fast = loop.run(widths)
    ref = simulate(name, "simplified", robot=robot, widths=widths)
    assert np.max(np.abs(fast.theta - ref.theta)) <= 1e-9
    for name_ in ("tau", "tau_command", "disturbance", "kp", "kd", "dtheta"):
        np.testing.assert_allclose(
            getattr(fast, name_), getattr(ref, name_), atol=1e-6, err_msg=name_
        )
    np.testing.assert_allclose(loop.run_theta(widths), fast.theta, atol=0)


@pytest.mark.slow
def test_fast_path_equals_reference_loop_off_the_default_setting(robot):
    """No saturation, a larger initial error, no uncertainty, and one widths set per fuzzy
    controller (42 widths): the two loops still agree."""
    settings = SimulationSettings(torque_limit=1e9, initial_offset=0.3, uncertainty=0.0)
    widths = np.r_[np.linspace(0.05, 0.2, 21), np.linspace(0.2, 0.05, 21)]
    spine = ClosedLoop("tffpd", robot=robot, settings=settings, widths=np.full(42, 0.1))
    assert spine.layout.n_parameters == 42  # the loop is built for the tuner it is given
    fast = spine.compiled().run(widths)
    ref = simulate("tffpd", "simplified", robot=robot, widths=widths, settings=settings)
    assert np.max(np.abs(fast.theta - ref.theta)) <= 1e-9
    np.testing.assert_allclose(fast.kp, ref.kp, atol=1e-6)


def test_lost_forward_kinematics_is_reported_by_both_loops(robot, monkeypatch):
    """The plant's FK error is checked in both engines (and a candidate of the bat algorithm
    whose run lost it scores +inf): force the check to fail with a negative tolerance."""
    import dataclasses

    import par4_pino.simulation.plants as plants
    from par4_pino.errors import DriftError

    strict = dataclasses.replace(plants.PLANTS["simplified"], drift_tolerance=-1.0)
    monkeypatch.setitem(plants.PLANTS, "simplified", strict)
    monkeypatch.setattr(plants, "FK_DRIFT_TOLERANCE", -1.0)
    loop = ClosedLoop("tfpd", robot=robot)
    with pytest.raises(DriftError, match="forward kinematics"):
        loop.run("compiled")
    with pytest.raises(DriftError, match="forward kinematics"):
        loop.run("reference")
    runs = loop.compiled().population(np.zeros((2, 0)))
    assert not runs.ok.any()


def test_complete_plant_run_is_close_to_simplified(robot):
    """Same controller on both plants: the complete model's extra rod inertia changes the
    torques by a few N m, so the trajectories differ but stay close (< 5 mrad after 0.1 s)."""
    a = simulate("tfpd", "simplified", robot=robot)
    b = simulate("tfpd", "pinocchio", robot=robot)
    assert b.plant == "pinocchio"
    late = a.t >= 0.1
    assert np.max(np.abs(a.theta[late] - b.theta[late])) < 5e-3
    assert np.max(np.abs(a.theta[late] - b.theta[late])) > 0  # not the same plant


@pytest.mark.slow
def test_result_saves_and_loads(robot, tmp_path):
    r = simulate("tffpd", "simplified", robot=robot)
    path = r.save(tmp_path / "run.npz")
    back = SimulationResult.load(path)
    np.testing.assert_array_equal(back.theta, r.theta)
    assert back.controller == r.controller and back.settings == r.settings
    assert back.versions["casadi"] == r.versions["casadi"]
    assert back.settings["robot_parameters"]["arms"]["rod_mass"] == robot.params.arms.rod_mass
    assert set(r.metrics().to_dict()) >= {"mean_error", "convergence_time", "peak_torque"}
    (tmp_path / "bad.npz").write_bytes(b"not a result")
    with pytest.raises(ValueError, match="not a par4_pino simulation result"):
        SimulationResult.load(tmp_path / "bad.npz")


def test_convergence_time_definition():
    t = np.arange(10) * 0.1
    e = np.zeros((10, 4))
    e[:3, 0] = 0.1
    e[5, 1] = -0.01
    e[:, 2] = 1.0
    tc = convergence_times(t, e, band=2e-3)
    assert tc[0] == pytest.approx(0.3) and tc[1] == pytest.approx(0.6)
    assert np.isnan(tc[2]) and tc[3] == 0.0


@pytest.mark.parametrize(
    ("kwargs", "err"),
    [
        ({"controller": "pid"}, "unknown controller"),
        ({"plant": "real"}, "unknown plant"),
        ({"controller": "tfpd", "widths": np.full(21, 0.1)}, "no fuzzy widths"),
    ],
)
def test_bad_names(robot, kwargs, err):
    with pytest.raises(ValueError, match=err):
        simulate(robot=robot, **kwargs)


@pytest.mark.parametrize(
    "widths",
    [
        np.full(20, 0.1),
        np.r_[np.full(20, 0.1), 0.0],
        np.r_[np.full(20, 0.1), np.nan],
        np.r_[np.full(20, 0.1), -0.1],
    ],
)
def test_bad_widths(widths):
    with pytest.raises(ValueError):
        make_controller("tffpd", widths=widths)


def test_bad_gains():
    with pytest.raises(ParameterError, match="kp"):
        make_controller("tfpd", kp=-1.0)
    with pytest.raises(ValueError, match="torque_limit"):
        SimulationSettings(torque_limit=0.0)


#: The first landing's initial error: the same offset on every joint coordinate.
COORDINATES = SimulationSettings(initial_error_convention="coordinates")
FIRST_LANDING = json.loads(
    (Path(__file__).resolve().parents[1] / "data" / "first_landing_runs.json").read_text()
)


@pytest.mark.parametrize(
    "key",
    [  # the numeric Pinocchio plant runs ~3 s a key: slow; the simplified ones stay quick
        pytest.param(k, marks=pytest.mark.slow) if "/pinocchio" in k else k
        for k in sorted(k for k in FIRST_LANDING if "/" in k)
    ],
)
def test_numbers_are_those_of_the_first_landing(robot, key):
    """The spine changed no number: θ, τ and K_p at eight samples of every controller on
    both plants (and TFFPD with other widths) equal what the first landing's separate loops
    computed (``tests/data/first_landing_runs.json``, written by that code; its numeric
    closed-chain plant is called ``pinocchio`` now). The simplified plant to 1e-9 rad (the
    issue's bound; in fact bit-equal); the Pinocchio plant to 1e-9 rad too (its start is
    assembled by Newton to 1e-13 m, the first landing's FK stopped at 1e-13 m of rod length
    and now stops at 1e-12 m before the same polish). The first landing applied the initial
    error in joint coordinates, so the run asks for that convention explicitly."""
    ref = FIRST_LANDING[key]
    controller, plant = key.split("/")[:2]
    widths = np.linspace(0.05, 0.2, 21) if key.endswith("widths") else None
    r = simulate(controller, plant, robot=robot, widths=widths, settings=COORDINATES)
    idx = ref["idx"]
    np.testing.assert_allclose(r.theta[idx], ref["theta"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.tau[idx], ref["tau"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(r.kp[idx], ref["kp"], rtol=0, atol=1e-6)


def test_feedforward_and_objective_are_those_of_the_first_landing(robot):
    from par4_pino.optimisation.objective import WidthsObjective

    tau = robot.feedforward(robot.trajectory())
    ff = FIRST_LANDING["feedforward"]
    np.testing.assert_allclose(tau[ff["idx"]], ff["tau"], rtol=0, atol=1e-12)
    w = np.linspace(0.05, 0.2, 21)
    X = np.vstack([np.full(21, 0.1), w, np.linspace(0.3, 0.01, 21)])
    objective = WidthsObjective(settings={"initial_error_convention": "coordinates"})
    np.testing.assert_allclose(objective(X), FIRST_LANDING["objective"], rtol=1e-12)
