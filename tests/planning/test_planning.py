"""Planning (issue 20): paths, limits, TOPP two ways, the scaled 4-5-6-7 law, the checks.

Oracles: finite differences for path derivatives and the chain rule; the paper's own
trajectory (Robot.trajectory) for the scaled law at T = 0.5 s; the numeric Pinocchio
closed chain (NumericModel) for the torques of every plan; the two TOPP solvers for each
other (TOPP-RA's reachability LPs against IPOPT on our convex program).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from par4_pino.complete.exact import NumericModel
from par4_pino.errors import Par4Error
from par4_pino.planning import (
    AdeptCycle,
    LimitError,
    Limits,
    PaperPath,
    PathError,
    PlanResult,
    WaypointError,
    WaypointFileError,
    WaypointPath,
    check_path,
    path_coefficients,
    plan,
    plan_topp,
)
from par4_pino.planning.ocp import solve_ocp
from par4_pino.planning.result import PolynomialPiece, TimeLaw, build_result
from par4_pino.trajectory import PickAndPlaceSpec

#: Relative tolerance on |τ| of a plan resampled 10x finer than its grid (the issue's).
TORQUE_RTOL = 1e-3
GRID = 500


@pytest.fixture(scope="module")
def plans(robot):
    """Every fixed-path method on both cycles, default limits (100 N m, 30 rad/s)."""
    return {
        (c, m): plan(robot, c, m, grid=GRID)
        for c in ("paper", "adept")
        for m in ("scaled", "topp", "topp-ipopt")
    }


def _fd(path, s, order, h=1e-6):
    return (path(s + h, order - 1) - path(s - h, order - 1)) / (2 * h)


# ------------------------------------------------------------------------------ paths
@pytest.mark.parametrize(
    "path",
    [
        PaperPath(),
        PaperPath(PickAndPlaceSpec(start=(-0.1, 0.05, -0.47), end=(0.12, -0.04, -0.43))),
        AdeptCycle(),
        AdeptCycle(rotation=1.0, radius=0.025),
    ],
    ids=["paper", "spec", "adept", "adept-turn"],
)
def test_path_derivatives_match_finite_differences(path):
    # away from the stops and the corners (where chi_ss jumps), central differences of
    # step 1e-6 are accurate to ~1e-6 relative (truncation h^2 * chi''', rounding eps/h)
    s = np.linspace(0.003, 0.997, 157)
    s = s[np.min(np.abs(s[:, None] - np.array([0.5, *path.breaks])), axis=1) > 1e-4]
    for order in (1, 2):
        exact, fd = path(s, order), _fd(path, s, order)
        scale = np.abs(exact).max()
        assert np.abs(exact - fd).max() < 1e-5 * scale, order


def test_paper_path_is_the_papers_curve():
    # chi(u(t)) with u = s(t/T) is the paper's cycle at every time (its own task motion)
    spec = PickAndPlaceSpec()
    t = np.linspace(0, spec.duration, 2001)
    chi_t = spec.task_motion(t)[0]
    u = (chi_t[:, 0] - spec.start[0]) / (spec.end[0] - spec.start[0])
    assert np.abs(PaperPath(spec)(np.clip(u, 0, 1)) - chi_t).max() < 1e-12
    # and the curve's curvature is unbounded at pick and place, finite inside
    cz = PaperPath(spec)(np.array([0.0, 1e-8, 0.5, 1.0]), 2)[:, 2]
    assert np.isinf(cz[[0, 3]]).all() and np.isfinite(cz[1:3]).all()


def test_adept_cycle_geometry():
    c = AdeptCycle()
    s = np.linspace(0, 1, 20001)
    chi = c(s)
    assert np.allclose(chi[0], [-0.1525, 0, -0.45, 0]) and np.allclose(chi[-1], chi[0])
    assert np.allclose(c(np.array([0.5]))[0], [0.1525, 0, -0.45, 0])
    assert chi[:, 2].max() == pytest.approx(-0.45 + 0.025, abs=1e-12)
    # arc length of the out leg by the polygon through fine samples
    out = chi[s <= 0.5]
    length = np.sum(np.linalg.norm(np.diff(out[:, :3], axis=0), axis=1))
    assert length == pytest.approx(c.leg_length, rel=1e-6)
    assert c.leg_length == pytest.approx(2 * 0.015 + 0.285 + math.pi * 0.01)
    with pytest.raises(ValueError, match="radius"):
        AdeptCycle(radius=0.03)


def test_waypoint_path_interpolates(tmp_path):
    t = np.linspace(0, 1, 9)
    w = np.column_stack([0.1 * np.sin(3 * t), 0.02 * t, -0.45 + 0.02 * np.sin(np.pi * t), 0.5 * t])
    p = WaypointPath(t, w)
    assert np.abs(p(t) - w).max() < 1e-14
    f = tmp_path / "w.csv"
    rows = np.column_stack([t, w]).tolist()
    f.write_text(
        "t [s],x [m],y [m],z [m],phi [rad]\n" + "\n".join(",".join(map(repr, r)) for r in rows)
    )
    q = WaypointPath.from_csv(f)
    assert np.array_equal(q.waypoints, w)
    s = np.linspace(0.01, 0.99, 50)
    assert np.abs(q(s, 1) - _fd(q, s, 1)).max() < 1e-6 * np.abs(q(s, 1)).max()


@pytest.mark.parametrize(
    "text, match, row",
    [
        ("", "empty", None),
        ("t,x,y,z,phi\n", "no waypoints", None),
        ("t,x,y,z\n0,0,0,-0.45\n", "lacks column", None),
        ("t,x,y,z,phi\n0,0,0,-0.45,0\n1,0.1,0,nan,0\n", "non-finite", 2),
        ("t,x,y,z,phi\n0,0,0,-0.45,0\n1,0.1,0,-0.45,0\n1,0.1,0,-0.44,0\n", "increase", 3),
        ("t,x,y,z,phi\n0,0,0,-0.45,0\n1,zero,0,-0.45,0\n", "not 5 numbers", 2),
        ("t,x,y,z,phi\n0,0,0,-0.45,0\n", "at least 2", None),
    ],
)
def test_bad_waypoint_csv(tmp_path, text, match, row):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(WaypointError, match=match) as info:
        WaypointPath.from_csv(f)
    assert info.value.row == row and str(f) in str(info.value)
    assert isinstance(info.value, ValueError) and isinstance(info.value, Par4Error)


def test_missing_waypoint_file(tmp_path):
    with pytest.raises(WaypointFileError) as info:
        WaypointPath.from_csv(tmp_path / "none.csv")
    assert isinstance(info.value, FileNotFoundError)


@pytest.mark.slow
def test_unreachable_waypoint_names_its_row(robot, tmp_path):
    f = tmp_path / "far.csv"
    f.write_text("t,x,y,z,phi\n0,0,0,-0.45,0\n1,0.05,0,-0.45,0\n2,0.9,0,-0.45,0\n")
    with pytest.raises(WaypointError, match="unreachable.*workspace") as info:
        check_path(robot, WaypointPath.from_csv(f))
    assert info.value.row == 2  # the segment from row 2 to row 3 leaves the workspace


def test_check_path_names_the_first_bad_s(robot):
    far = PaperPath(PickAndPlaceSpec(end=(0.9, 0.0, -0.45)))
    with pytest.raises(PathError, match="workspace") as info:
        check_path(robot, far)
    s = info.value.s
    assert 0 < s < 1
    # just before s the path is reachable, at s it is not (grid step 1/2000)
    reach = robot.reach(far(np.array([s - 1e-3, s])))
    assert reach.reachable.tolist() == [True, False]
    lo, hi = robot.params.phi_limits
    spun = PaperPath(PickAndPlaceSpec(rotation=lo - 0.5))  # the sub-platforms would touch
    with pytest.raises(PathError, match="interference limits.*too close") as info:
        check_path(robot, spun)
    phi = spun(np.array([info.value.s - 1e-3, info.value.s]))[:, 3]
    assert phi[0] > lo >= phi[1]


# ------------------------------------------------------------------------------ limits
@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"peak_torque": 0.0}, "peak_torque"),
        ({"peak_torque": -5.0}, "peak_torque"),
        ({"peak_torque": [100, 100, float("nan"), 100]}, "peak_torque"),
        ({"max_speed": 0.0}, "max_speed"),
        ({"margin": 0.0}, "margin"),
        ({"margin": 1.5}, "margin"),
        ({"margin": float("nan")}, "margin"),
        ({"knee_speed": 40.0}, "knee_speed"),
    ],
)
def test_bad_limits(kwargs, field):
    args = {"peak_torque": 100.0 * np.ones(4), "max_speed": 30.0 * np.ones(4), **kwargs}
    with pytest.raises(LimitError) as info:
        Limits(**args)
    assert info.value.field == field and isinstance(info.value, ValueError)


def test_limits_from_robot_fallback_and_envelope(robot):
    lim = Limits.from_robot(robot, margin=0.9)
    assert np.allclose(lim.torque, 90.0) and np.allclose(lim.speed, 27.0)
    env = Limits(np.full(4, 100.0), np.full(4, 20.0), np.full(4, 10.0))
    w = np.array([[0, 5, 10, 15], [20, 25, -15, -10]], dtype=float)
    assert np.allclose(env.torque_limit(w), [[100, 100, 100, 50], [0, 0, 50, 100]])


@pytest.mark.slow
def test_gravity_alone_exceeding_the_limit_is_refused(robot):
    weak = Limits(np.full(4, 1.0), np.full(4, 30.0))  # |G| ~ 2.9 N m on the path
    with pytest.raises(LimitError, match="gravity alone") as info:
        plan(robot, "paper", "topp", limits=weak, grid=100)
    assert info.value.joint in (1, 2, 3, 4) and info.value.s == 0.0
    with pytest.raises(LimitError, match="gravity alone"):
        plan(robot, "adept", "scaled", limits=weak, grid=100)


def test_bad_plan_arguments(robot):
    with pytest.raises(ValueError, match="unknown planning method"):
        plan(robot, "paper", "fastest")
    with pytest.raises(ValueError, match="unknown cycle"):
        plan(robot, "zigzag")
    with pytest.raises(ValueError, match="grid"):
        plan(robot, "paper", grid=2)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"objective": "jerk"}, "objective must be 'time' or 'energy', got 'jerk'"),
        ({"objective": "energy"}, "objective 'energy' needs cycle_time"),
        ({"cycle_time": 0.5}, "cycle_time fixes the time that objective 'time' minimises"),
        ({"objective": "energy", "cycle_time": 0.0}, "cycle_time must be a positive number"),
        ({"objective": "energy", "cycle_time": "fast"}, "cycle_time must be .*'fast'"),
        ({"objective": "energy", "cycle_time": math.nan}, "cycle_time must be"),
        ({"objective": "energy", "cycle_time": True}, "cycle_time must be"),
        ({"rms_limit": -1.0}, "rms_limit must be one or 4 positive numbers"),
        ({"rms_limit": [1.0, 2.0]}, "rms_limit must be one or 4"),
        ({"rms_limit": "hot"}, "rms_limit must be"),
        ({"rms_limit": [1.0, 1.0, math.inf, 1.0]}, "rms_limit must be"),
    ],
)
def test_bad_ocp_objective(robot, kwargs, match):
    """Each bad objective option is refused, by name, before any problem is built."""
    with pytest.raises(Par4Error, match=match) as exc:
        solve_ocp(robot, PaperPath(), Limits.from_robot(robot), **kwargs)
    assert isinstance(exc.value, ValueError)


# ------------------------------------------------------------------------------ TOPP
def test_coefficients_give_the_inverse_dynamics(robot):
    # tau(theta, theta_s sd, theta_s sdd + theta_ss sd^2) = a sdd + b sd^2 + c, the model
    # called at the full velocity (C quadratic in it), and theta_s by differences of the IK
    path = AdeptCycle(rotation=0.7)
    s = np.linspace(0.01, 0.99, 22)  # not the stop at 0.5, where theta_s turns back
    cf = path_coefficients(robot, "complete", path, s)
    rng = np.random.default_rng(1)
    sd, sdd = rng.uniform(0.5, 4, s.size), rng.uniform(-50, 50, s.size)
    dth = cf.theta_s * sd[:, None]
    ddth = cf.theta_s * sdd[:, None] + cf.theta_ss * (sd**2)[:, None]
    tau = robot.model("complete").inverse_dynamics(cf.theta, dth, ddth, chi=cf.chi)
    lin = cf.a * sdd[:, None] + cf.b * (sd**2)[:, None] + cf.c
    assert np.abs(tau - lin).max() < 1e-9 * np.abs(tau).max()
    h = 1e-6
    step = robot.inverse_kinematics(path(s + h)) - robot.inverse_kinematics(path(s - h))
    fd = ((step + np.pi) % (2 * np.pi) - np.pi) / (2 * h)  # IK angles wrap at ±pi
    assert np.abs(fd - cf.theta_s).max() < 1e-6 * np.abs(cf.theta_s).max()


@pytest.mark.slow
@pytest.mark.parametrize("cycle", ["paper", "adept"])
def test_the_two_topp_methods_agree(plans, cycle):
    ra, nlp = plans[cycle, "topp"], plans[cycle, "topp-ipopt"]
    # the same rows (ends and midpoint of every interval) on the same grid: the two
    # algorithms find the same optimum, to the solvers' tolerances (issue: within 1 %)
    assert nlp.cycle_time == pytest.approx(ra.cycle_time, rel=1e-3)


@pytest.mark.slow
def test_toppra_own_interpolation_scheme_is_close(robot):
    # toppra's own scheme (both ends of each interval) holds fewer rows than the NLP's
    # three points: a slightly shorter cycle that exceeds the limit inside intervals, within
    # 1 % of the NLP's; certification (re-solving with the peak torque divided by the excess)
    # brings it within the limit at the cost of a slightly longer cycle
    lim = Limits.from_robot(robot)
    two = plan_topp(robot, AdeptCycle(), lim, grid=GRID, midpoints=False, certify=False)
    nlp = plan_topp(robot, AdeptCycle(), lim, grid=GRID, solver="ipopt", certify=False)
    assert two.cycle_time <= nlp.cycle_time * (1 + 1e-6)
    assert two.cycle_time == pytest.approx(nlp.cycle_time, rel=1e-2)
    cert = plan_topp(robot, AdeptCycle(), lim, grid=GRID, midpoints=False)
    assert cert.cycle_time > two.cycle_time and max(cert.settings["torque_tightening"]) > 1


@pytest.mark.slow
def test_topp_is_shorter_than_the_scaled_law(plans):
    # bang-bang against a smooth polynomial: 2 sqrt(D/a) vs sqrt(7.5 D/a) for a double
    # integrator (27 %). Measured: 26.2 % on the paper's path, 54 % on the Adept cycle (one
    # polynomial per leg over the arc length: it crawls through the 25 mm verticals too)
    for cycle, gain in (("paper", 0.25), ("adept", 0.25)):
        t_topp = plans[cycle, "topp"].cycle_time
        t_scaled = plans[cycle, "scaled"].cycle_time
        assert t_topp < (1 - gain) * t_scaled, cycle


@pytest.mark.slow
def test_probe_figures(plans):
    # issue 20's probe: ~0.10 s (TOPP) and ~0.14 s (scaled) on the paper's path, 100 N m
    assert plans["paper", "topp"].cycle_time == pytest.approx(0.10, rel=0.1)
    assert plans["paper", "scaled"].cycle_time == pytest.approx(0.14, rel=0.05)


@pytest.mark.slow
@pytest.mark.parametrize("cycle", ["paper", "adept"])
@pytest.mark.parametrize("method", ["scaled", "topp", "topp-ipopt"])
def test_plans_keep_their_limits_resampled_finely(robot, plans, cycle, method):
    res = plans[cycle, method]
    tr = res.sample(res.cycle_time / (10 * GRID))  # 10x finer than the grid
    assert tr.spec is None and np.allclose(np.diff(tr.t), tr.t[1])
    tau = robot.model("complete").inverse_dynamics(tr.theta, tr.dtheta, tr.ddtheta, chi=tr.chi)
    use_t, use_w = res.limits.usage(tr.dtheta, tau)
    assert use_t.max() <= 1 + TORQUE_RTOL
    assert use_w.max() <= 1 + 1e-9
    assert use_t.max() > 0.99  # the plan does use the torque it has
    # the numeric Pinocchio closed chain, independent of the codegen, at the worst samples
    worst = np.argsort(use_t.max(axis=1))[-8:]
    num = NumericModel(robot.complete_model()).inverse_dynamics(
        tr.theta[worst], tr.dtheta[worst], tr.ddtheta[worst], chi=tr.chi[worst]
    )
    assert np.abs(num - tau[worst]).max() < 1e-8 * 100


def test_scaled_law_at_half_a_second_is_the_papers_trajectory(robot):
    # the 4-5-6-7 law on the stroke fraction, T = 0.5 s: the paper's cycle, sample for sample
    path = PaperPath()
    law = TimeLaw((PolynomialPiece(0.0, 1.0, 0.5),))
    res = build_result(
        robot,
        path,
        law,
        Limits.from_robot(robot),
        model="complete",
        method="scaled",
        solve_time=0.0,
        settings={},
    )
    tr = res.sample(1e-3)
    ref = robot.trajectory(dt=1e-3)
    for name in ("chi", "dchi", "ddchi", "theta", "dtheta", "ddtheta"):
        a, b = getattr(tr, name), getattr(ref, name)
        assert np.abs(a - b).max() < 1e-8 * max(1.0, np.abs(b).max()), name


@pytest.mark.slow
def test_scaled_law_is_exactly_the_shortest(robot, plans):
    res = plans["paper", "scaled"]
    piece = res.law.pieces[0]
    for factor, ok in ((1.0, True), (1 - 1e-4, False)):
        law = TimeLaw((PolynomialPiece(0.0, 1.0, piece.T * factor, samples=4001),))
        r = build_result(
            robot,
            res.path,
            law,
            res.limits,
            model="complete",
            method="scaled",
            solve_time=0.0,
            settings={},
        )
        assert (np.abs(r.tau).max() <= 100.0 * (1 + 1e-9)) == ok, factor


@pytest.mark.slow
def test_speed_and_envelope_limits(robot):
    # a speed limit and a torque-speed envelope that bind on the Adept cycle: both TOPP
    # methods agree, and the plan keeps the envelope resampled finely
    lim = Limits(np.full(4, 100.0), np.full(4, 12.0), np.full(4, 6.0))
    ra = plan(robot, "adept", "topp", limits=lim, grid=300)
    nlp = plan(robot, "adept", "topp-ipopt", limits=lim, grid=300)
    assert nlp.cycle_time == pytest.approx(ra.cycle_time, rel=1e-2)
    assert {"torque-speed envelope"} <= {b["limit"] for b in ra.binding}
    for res in (ra, nlp):
        tr = res.sample(res.cycle_time / 3000)
        tau = robot.model("complete").inverse_dynamics(tr.theta, tr.dtheta, tr.ddtheta, chi=tr.chi)
        use_t, use_w = lim.usage(tr.dtheta, tau)
        assert use_t.max() <= 1 + TORQUE_RTOL and use_w.max() <= 1 + 1e-9
    slow = Limits(np.full(4, 100.0), np.full(4, 5.0))
    res = plan(robot, "adept", "topp", limits=slow, grid=300)
    assert "speed" in {b["limit"] for b in res.binding}
    assert np.abs(res.dtheta).max() <= 5.0 * (1 + 1e-9)  # at the grid and midpoints
    tr = res.sample(res.cycle_time / 3000)  # between them, the chain rule's curvature
    assert np.abs(tr.dtheta).max() <= 5.0 * (1 + TORQUE_RTOL)


@pytest.mark.slow
def test_margin_and_dwell(robot, plans):
    full = plans["paper", "topp"]
    lim = Limits.from_robot(robot, margin=0.8)
    res = plan(robot, PaperPath(dwell=0.05), "topp", limits=lim, grid=GRID)
    assert res.settings["limits"]["margin"] == 0.8
    assert np.abs(res.tau).max() <= 80.0 * (1 + 1e-6)
    # less torque is a longer motion, plus the dwell at place
    assert res.cycle_time > full.cycle_time + 0.05
    assert np.all(res.sdot[res.times > res.cycle_time - 0.05 + 1e-12] == 0)


def test_result_summary_and_robot_entry_point(robot):
    res = robot.plan("paper", "topp", grid=100)
    assert isinstance(res, PlanResult)
    d = json.loads(json.dumps(res.summary(), allow_nan=False))
    assert d["picks_per_minute"] == pytest.approx(60 / d["cycle_time"])
    assert d["binding"] and {"joint", "limit", "s", "t"} <= set(d["binding"][0])


@pytest.mark.slow
def test_a_speed_bound_plan_takes_the_joint_travel_over_the_speed(robot):
    # at rest, gravity is within the limits (else LimitError), so a fixed path is always
    # feasible slowly; with a low speed limit the cycle is the joint travel over the speed:
    # T >= max_j integral |theta_s,j| ds / omega, nearly equal when speed binds throughout
    lim = Limits(np.full(4, 100.0), np.full(4, 0.5))
    res = plan(robot, "paper", "topp", limits=lim, grid=400)
    s = np.linspace(0, 1, 4001)
    th_s = path_coefficients(robot, "complete", PaperPath(), s).theta_s
    travel = np.abs(th_s).max(axis=1)  # the fastest joint sets the pace at each s
    bound = np.trapezoid(travel, s) / 0.5
    assert bound <= res.cycle_time <= 1.02 * bound


@pytest.mark.slow
def test_topp_rides_under_its_limit_curve_at_the_torque_limit(robot, plans):
    # the classic picture: the time-optimal sdot(s) never exceeds the maximum-velocity
    # curve (largest sdot at which some sddot keeps every torque in its limit; an LP per
    # point, independent of TOPP-RA's reachability sets); on the paper's path it stays well
    # under it (0.59 of it at most), bang-bang: some joint at its torque limit all along
    from par4_pino.analysis.cycle_time import limit_curve, phase_plane_figure

    res = plans["paper", "topp"]
    inner = slice(1, -1)
    curve = limit_curve(robot, res.path, res.limits, res.s[inner])
    assert (res.sdot[inner] <= curve * (1 + 1e-6)).all()
    use = res.limits.usage(res.dtheta, res.tau)[0].max(axis=1)
    assert np.mean(use > 0.99) > 0.95
    fig = phase_plane_figure(res, n=60)
    assert fig.axes and fig.axes[0].get_xlabel() == "path parameter s"


def test_limits_from_the_actuators_section():
    from dataclasses import replace

    from par4_pino.params import ActuatorParameters, load_robot
    from par4_pino.robot import Robot

    act = ActuatorParameters(peak_torque=80.0, max_speed=(20, 21, 22, 23), knee_speed=10.0)
    robot = Robot(replace(load_robot(), actuators=act))  # nothing compiles until used
    lim = Limits.from_robot(robot, margin=0.5)
    assert np.allclose(lim.torque, 40) and np.allclose(lim.speed, [10, 10.5, 11, 11.5])
    # the envelope at the joint speeds agrees with the parameters' own torque_limit
    w = np.array([[0.0, 8.0, 12.0, 19.0], [5.0, 10.0, 15.0, 30.0]])
    assert np.allclose(Limits.from_robot(robot).torque_limit(w), act.torque_limit(w))


def test_a_scaled_plan_evaluates_up_to_its_end(robot):
    """The 4-5-6-7 polynomial rounds past 1 (up to 1.5e-14) just below τ = 1; the plan is
    still defined at every time up to its end (s clipped to its leg), ends at the path's
    end, and sampling at any dt keeps both ends."""
    res = plan(robot, "paper", "scaled", model="simplified", grid=50)
    t = np.linspace(res.cycle_time - 1e-6, res.cycle_time, 400)
    m = res.evaluate(t)
    np.testing.assert_allclose(m["chi"][-1], PaperPath().spec.task_motion(0.5)[0][0], atol=1e-12)
    tr = res.sample()
    assert tr.t[-1] >= res.cycle_time
    big = res.sample(1e9)
    np.testing.assert_array_equal(big.t, [0.0, 1e9])
    np.testing.assert_allclose(big.chi[-1], m["chi"][-1], atol=1e-12)
    assert plan(robot, "paper", "scaled", model="simplified", grid=np.int64(50)).cycle_time == (
        res.cycle_time
    )
