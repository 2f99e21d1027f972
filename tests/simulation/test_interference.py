"""Interference limits (issue 18.2): robot-file parameters, refused at t = 0, not an
assembly mode; and the issue's check that the paper's (physical) protocol runs clean."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from par4_pino.errors import (
    AssemblyModeError,
    InterferenceError,
    Par4Error,
    ParameterError,
)
from par4_pino.kinematics import gaps, pose_codes
from par4_pino.params import DEFAULT_ROBOT_FILE, InterferenceParameters, load_robot
from par4_pino.robot import Robot
from par4_pino.simulation import ClosedLoop, SimulationSettings

COORDINATES = SimulationSettings(initial_error_convention="coordinates")


def _robot_file(tmp_path, section: str | None) -> str:
    text = DEFAULT_ROBOT_FILE.read_text()
    head, _, _ = text.partition("[interference]")
    path = tmp_path / "robot.toml"
    path.write_text(head + ("" if section is None else "[interference]\n" + section))
    return str(path)


def test_the_default_limits_are_todays():
    p = load_robot()
    assert p.interference == InterferenceParameters(min_gap=0.0005, screw_travel=0.55)
    dz0, rod = p.platform.height_offset, p.arms.rod_length
    assert p.gap_limits == pytest.approx((dz0 / 100, rod), rel=1e-12)


def test_a_file_without_the_section_gets_the_defaults(tmp_path):
    p = load_robot(_robot_file(tmp_path, None))
    assert p.interference is None
    assert p.gap_limits == pytest.approx(load_robot().gap_limits, rel=1e-12)
    assert p.fingerprint() == load_robot().fingerprint()  # the limits change no model


def test_the_limits_are_read_and_move_phi_limits(tmp_path):
    p = load_robot(_robot_file(tmp_path, "min_gap = 0.01\nscrew_travel = 0.1\n"))
    assert p.gap_limits == (0.01, 0.1)
    lo, hi = p.phi_limits
    assert gaps(p, [0, 0, -0.45, lo]) == pytest.approx(0.01, abs=1e-15)
    assert gaps(p, [0, 0, -0.45, hi]) == pytest.approx(0.1, abs=1e-15)
    assert pose_codes(p, [0, 0, -0.45, lo - 1e-9]) == 2
    assert pose_codes(p, [0, 0, -0.45, hi + 1e-9]) == 3


@pytest.mark.parametrize(
    ("section", "field", "reason"),
    [
        ("min_gap = 0.01\n", "interference.screw_travel", "missing"),
        ("min_gap = -0.01\nscrew_travel = 0.1\n", "interference.min_gap", "positive"),
        ("min_gap = 0.2\nscrew_travel = 0.1\n", "interference.screw_travel", "must exceed"),
        ("min_gap = 0.06\nscrew_travel = 0.1\n", "interference", "home pose's gap"),
        ("min_gap = 0.01\nscrew_travel = 0.04\n", "interference", "home pose's gap"),
        ("min_gap = 0.01\nscrew_travel = 0.1\nlead = 1\n", "interference.lead", "unknown"),
        ('min_gap = "x"\nscrew_travel = 0.1\n', "interference.min_gap", "number"),
    ],
)
def test_bad_limits_name_the_field(tmp_path, section, field, reason):
    with pytest.raises(ParameterError, match=reason) as info:
        load_robot(_robot_file(tmp_path, section))
    assert info.value.field == field


def _short_screw(robot: Robot, travel: float) -> Robot:
    p = robot.params
    limits = InterferenceParameters(min_gap=p.gap_limits[0], screw_travel=travel)
    return Robot(dataclasses.replace(p, interference=limits))


def test_a_start_beyond_the_screw_is_refused_at_t0(robot):
    """A 0.1 m screw: the coordinates start (the end-effector 21.8 rad round, the sub-platforms
    0.189 m apart) is refused at t = 0 with one InterferenceError naming the convention; the
    physical start (φ(0) ≈ −0.33 rad, 48 mm apart) is within the limits."""
    short = _short_screw(robot, 0.1)
    loop = ClosedLoop("tfpd", robot=short, settings=COORDINATES)
    with pytest.raises(InterferenceError, match="refused at t = 0") as info:
        _ = loop.initial_state
    err = info.value
    assert err.condition == "screw beyond its travel" and err.sample == 0 and err.time == 0.0
    assert isinstance(err, Par4Error) and isinstance(err, ValueError)
    assert not isinstance(err, AssemblyModeError)
    assert err.gap == pytest.approx(0.189, abs=1e-3) and err.limits[1] == 0.1
    assert "coordinates convention" in str(err)
    x0 = ClosedLoop("tfpd", robot=short).initial_state
    assert 0.01 < gaps(short.params, x0.chi) < 0.1 and x0.chi[3] == pytest.approx(-0.334, abs=1e-3)


def test_the_cli_refuses_that_start_in_one_line(tmp_path, capsys):
    from par4_pino.cli import main

    path = _robot_file(tmp_path, "min_gap = 0.0005\nscrew_travel = 0.1\n")
    argv = ["simulate", "--robot", path, "--initial-error-convention", "coordinates"]
    rc = main(argv)
    out, err = capsys.readouterr()
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert rc == 1 and "screw beyond its travel" in lines[-1] and "t = 0" in lines[-1]


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["tfpd", "tffpd"])
def test_the_physical_protocol_runs_clean_with_a_heavy_end_effector(robot, controller):
    """Issue 18's check: the nominal robot with shaft I_zz = 3e-4 kg m² runs TFPD and TFFPD on
    the complete plant through the whole cycle with the paper's (physical) start; the
    coordinates start makes the sub-platforms meet (the failure the robustness study counted)."""
    p = robot.params
    heavy = Robot(
        dataclasses.replace(p, platform=dataclasses.replace(p.platform, shaft_inertia=3e-4))
    )
    loop = ClosedLoop(controller, "complete", robot=heavy)
    r = loop.run("compiled")
    assert np.all(pose_codes(heavy.params, heavy.forward_kinematics(r.theta[::100])) == 0)
    late = r.t >= 0.2
    assert np.max(np.abs(r.error[late])) < 5e-3
    coords = ClosedLoop(controller, "complete", robot=heavy, settings=COORDINATES)
    assert not coords.compiled().population(coords.parameters()[None, :]).ok.any()
