"""The ``par4`` command line: outputs against the library, and one-line errors.

Most commands run in-process through :func:`par4_pino.cli.main` (pytest's capsys); a few
run as real processes (``python -m par4_pino`` and the ``par4`` entry point).
"""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from par4_pino._io import OutputError, atomic_open, atomic_write_text
from par4_pino.cli import main
from par4_pino.cli.dynamics import FEEDFORWARD_HEADER, trajectory_header
from par4_pino.cli.kinematics import PARAMETER_UNITS, parameter_table
from par4_pino.errors import WorkspaceError
from par4_pino.params.robot import DEFAULT_ROBOT_FILE, dataclass_field_names
from par4_pino.robot import Robot
from par4_pino.trajectory import PickAndPlaceSpec
from tests.conftest import workspace_sample

CHECK_DEG = (103.00, 69.03, -77.00, -110.97)


def run(capsys, *argv: str) -> tuple[int, str, str]:
    """Run ``par4 argv`` in-process; return (exit status, stdout, stderr)."""
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def run_process(*argv: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "par4_pino", *argv],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, **(env or {})},
    )


def assert_one_error_line(rc: int, out: str, err: str, status: int, *fragments: str) -> str:
    """The failure contract: given status, nothing on stdout, one ``par4: error:`` line."""
    assert rc == status, err
    assert "Traceback" not in err
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("par4: error: ")
    for fragment in fragments:
        assert fragment in lines[0]
    return lines[0][len("par4: error: ") :]


def read_csv(text: str) -> tuple[list[str], np.ndarray]:
    lines = text.splitlines()
    data = np.loadtxt(io.StringIO("\n".join(lines[1:])), delimiter=",", ndmin=2)
    return lines[0].split(","), data


def broken_robot_file(tmp_path: Path, old: str, new: str) -> Path:
    text = DEFAULT_ROBOT_FILE.read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / "robot.toml"
    path.write_text(text.replace(old, new), encoding="utf-8")
    return path


# ---------------------------------------------------------------------------------- info
def test_info_text_lists_parameters_versions_model_and_check_value(capsys, robot):
    rc, out, err = run(capsys, "info")
    assert rc == 0, err
    assert robot.params.name in out
    assert str(DEFAULT_ROBOT_FILE) in out
    for row in parameter_table(robot.params):
        assert row["name"] in out
    import casadi

    assert f"casadi       {casadi.__version__}" in out
    assert "pin " in out and "numpy " in out
    assert "compiled model" in out
    assert "theta = (103.00, 69.03, -77.00, -110.97) deg" in out


def test_info_json(capsys, robot):
    rc, out, err = run(capsys, "info", "--json")
    assert rc == 0, err
    info = json.loads(out)
    assert info["robot"]["name"] == robot.params.name
    assert info["robot"]["fingerprint"] == robot.params.fingerprint()
    np.testing.assert_allclose(info["check"]["theta_deg"], CHECK_DEG, atol=5e-3)
    np.testing.assert_array_equal(
        info["check"]["theta"], robot.inverse_kinematics(np.array([0.0, 0.0, -0.45, 0.0]))
    )
    params = {row["name"]: row for row in info["parameters"]}
    assert params["arms.rod_length"] == {"name": "arms.rod_length", "value": 0.55, "unit": "m"}
    np.testing.assert_allclose(params["base.beta"]["value"], np.radians([-45, 45, 45, -45]))
    assert info["versions"]["casadi"] is not None and info["versions"]["pin"] is not None
    model = info["model"]
    assert model["compiled"] == robot.library.compiled
    if model["compiled"]:
        assert Path(model["path"]).is_file()
        assert model["action"] in ("compiled now", "loaded from cache")


def test_every_parameter_has_a_unit(robot):
    """A new parameter field must get a unit in the CLI's table (and no stale entries)."""
    names = [row["name"] for row in parameter_table(robot.params)]
    assert set(names) == set(PARAMETER_UNITS)
    assert "arms.rod_mass" in names and "platform.shaft_inertia" in names
    for section in ("base", "arms", "platform"):
        cls = type(getattr(robot.params, section))
        for field in dataclass_field_names(cls):
            assert f"{section}.{field}" in names


def test_info_reports_the_symbolic_fallback():
    proc = run_process("info", "--json", env={"PAR4_NO_COMPILE": "1"})
    assert proc.returncode == 0, proc.stderr
    model = json.loads(proc.stdout)["model"]
    assert model["compiled"] is False and model["path"] is None
    assert "PAR4_NO_COMPILE" in model["reason"]
    assert "Traceback" not in proc.stderr


# ---------------------------------------------------------------------------------- ik / fk
def test_ik_check_value_text(capsys):
    rc, out, err = run(capsys, "ik", "0", "0", "-0.45", "0")
    assert rc == 0, err
    assert "(102.9953, 69.0295, -77.0047, -110.9705) deg" in out
    assert "cond(J_chi)" in out and "limb 4" in out


@pytest.mark.parametrize(
    "argv",
    [
        ("ik", "0", "0", "-0.45", "0", "--json"),
        ("ik", "--json", "0", "0", "-4.5e-1", "0"),
        ("ik", "--json", "-0", "0", "-.45", "-0.0"),
        ("ik", "--json", "--degrees", "0", "0", "-0.45", "0"),
        ("--robot", str(DEFAULT_ROBOT_FILE), "ik", "0", "0", "-0.45", "0", "--json"),
    ],
)
def test_ik_json_matches_library_and_accepts_negative_numbers(capsys, robot, argv):
    rc, out, err = run(capsys, *argv)
    assert rc == 0, err
    r = json.loads(out)
    chi = np.array([0.0, 0.0, -0.45, 0.0])
    np.testing.assert_array_equal(r["chi"], chi)
    theta = robot.inverse_kinematics(chi)
    np.testing.assert_array_equal(r["theta"], theta)
    np.testing.assert_allclose(r["theta_deg"], CHECK_DEG, atol=5e-3)
    pts = robot.joint_positions(chi, theta)
    for key, arr in (("A", pts.a), ("B", pts.b), ("C", pts.c)):
        np.testing.assert_array_equal(r["joints"][key], arr)
    s = robot.singularity(theta, chi)
    assert r["singularity"]["cond_chi"] == pytest.approx(float(s.cond_chi), rel=1e-12)
    assert r["singularity"]["cond_theta"] == pytest.approx(float(s.cond_theta), rel=1e-12)
    assert r["singularity"]["singular"] is False


def test_ik_degrees_converts_phi(capsys, robot):
    rc, out, err = run(capsys, "ik", "--json", "--degrees", "0.01", "-0.02", "-0.47", "-30")
    assert rc == 0, err
    chi = np.array([0.01, -0.02, -0.47, np.radians(-30.0)])
    np.testing.assert_allclose(json.loads(out)["theta"], robot.inverse_kinematics(chi), atol=1e-15)


def test_fk_inverts_ik(capsys, robot):
    chis, thetas = workspace_sample(robot, 4, seed=3)
    for chi, theta in zip(chis, thetas):
        rc, out, err = run(
            capsys,
            "fk",
            "--json",
            *map(repr, theta.tolist()),
            "--guess",
            *map(repr, (chi + [0.01, -0.01, 0.01, 0.05]).tolist()),
        )
        assert rc == 0, err
        r = json.loads(out)
        np.testing.assert_allclose(r["chi"], chi, atol=1e-9)
        np.testing.assert_array_equal(r["theta"], theta)


def test_fk_default_guess_and_text(capsys, robot):
    theta = robot.inverse_kinematics(np.array([0.0, 0.0, -0.45, 0.0]))
    rc, out, err = run(capsys, "fk", *map(repr, theta.tolist()))
    assert rc == 0, err
    assert "chi   = (0.000000000, 0.000000000, -0.450000000, 0.000000000)" in out.replace(
        "-0.000000000", "0.000000000"
    )
    rc, out, err = run(capsys, "fk", "--json", "--degrees", *map(repr, np.degrees(theta).tolist()))
    assert rc == 0, err
    np.testing.assert_allclose(json.loads(out)["chi"], [0, 0, -0.45, 0], atol=1e-9)


# ---------------------------------------------------------------------------------- trajectory
def test_trajectory_csv_default_cycle(capsys, robot):
    rc, out, err = run(capsys, "trajectory")
    assert rc == 0, err
    header, data = read_csv(out)
    assert header == trajectory_header()
    assert header[:5] == ["t [s]", "x [m]", "y [m]", "z [m]", "phi [rad]"]
    assert data.shape == (5001, 25)
    tr = robot.trajectory()
    expected = np.column_stack([tr.t, tr.chi, tr.dchi, tr.ddchi, tr.theta, tr.dtheta, tr.ddtheta])
    np.testing.assert_array_equal(data[:, 1:], expected[:, 1:])  # repr round-trips float64
    np.testing.assert_array_equal(data[:, 0], np.round(tr.t, 4))  # times at the sample time
    assert np.max(np.abs(data[:, 0] - tr.t)) < 1e-15
    times = [line.split(",", 1)[0] for line in out.splitlines()[1:]]
    assert times[:4] == ["0.0", "0.0001", "0.0002", "0.0003"] and times[-1] == "0.5"
    assert ",-0.0," not in out and not any(line.startswith("-0.0,") for line in out.splitlines())


def test_trajectory_options_and_out_file(capsys, robot, tmp_path):
    out_file = tmp_path / "cycle.csv"
    argv = [
        "trajectory", "--start", "-0.1", "0.02", "-0.46", "--end", "0.08", "-0.01", "-0.44",
        "--lift", "0.01", "--rotation", "-1.5", "--phi0", "0.25", "--duration", "0.3",
        "--dt", "1e-3", "--out", str(out_file),
    ]  # fmt: skip
    rc, out, err = run(capsys, *argv)
    assert rc == 0, err
    assert out == ""
    assert f"wrote 301 samples to {out_file}" in err
    header, data = read_csv(out_file.read_text())
    spec = PickAndPlaceSpec(
        start=(-0.1, 0.02, -0.46), end=(0.08, -0.01, -0.44), lift=0.01, rotation=-1.5,
        phi0=0.25, duration=0.3, dt=1e-3,
    )  # fmt: skip
    tr = robot.trajectory(spec)
    assert data.shape == (301, 25)
    np.testing.assert_array_equal(data[:, 0], np.round(tr.t, 3))
    np.testing.assert_array_equal(data[:, 1:5], tr.chi)
    np.testing.assert_array_equal(data[:, 13:17], tr.theta)
    np.testing.assert_array_equal(data[:, 21:25], tr.ddtheta)
    assert not [p for p in tmp_path.iterdir() if p.name != "cycle.csv"]  # no temp left


def test_trajectory_json(capsys, robot):
    rc, out, err = run(capsys, "trajectory", "--json", "--duration", "0.1", "--dt", "0.01")
    assert rc == 0, err
    r = json.loads(out)
    tr = robot.trajectory(duration=0.1, dt=0.01)
    for key in ("t", "chi", "dchi", "ddchi", "theta", "dtheta", "ddtheta"):
        np.testing.assert_array_equal(r[key], getattr(tr, key))
    assert r["spec"]["duration"] == 0.1 and r["spec"]["start"] == [-0.1525, 0.0, -0.45]
    assert r["units"]["ddtheta"] == "rad/s^2"
    assert r["robot"]["fingerprint"] == robot.params.fingerprint()


def test_feedforward_csv_equals_library(capsys, robot):
    rc, out, err = run(capsys, "feedforward")
    assert rc == 0, err
    header, data = read_csv(out)
    assert header == FEEDFORWARD_HEADER
    tr = robot.trajectory()
    tau = robot.feedforward(tr)
    assert data.shape == (5001, 5)
    np.testing.assert_array_equal(data[:, 0], np.round(tr.t, 4))
    np.testing.assert_array_equal(data[:, 1:], tau)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("par4: peak |tau| per joint [N m]: ")
    for v in np.abs(tau).max(axis=0):
        assert f"{v:.4g} (t = " in lines[0]


def test_feedforward_json(capsys, robot):
    rc, out, err = run(capsys, "feedforward", "--json", "--lift", "0.03", "--dt", "1e-3")
    assert rc == 0, err
    assert err == ""
    r = json.loads(out)
    tr = robot.trajectory(lift=0.03, dt=1e-3)
    tau = robot.feedforward(tr)
    np.testing.assert_array_equal(r["tau"], tau)
    np.testing.assert_array_equal(r["peak_abs_tau"], np.abs(tau).max(axis=0))
    k = np.argmax(np.abs(tau), axis=0)
    np.testing.assert_array_equal(r["peak_time"], tr.t[k])
    assert r["spec"]["lift"] == 0.03


# ---------------------------------------------------------------------------------- codegen
@pytest.mark.slow
def test_codegen_writes_the_library(capsys, robot, tmp_path):
    outdir = tmp_path / "clib"
    rc, out, err = run(capsys, "codegen", str(outdir), "--name", "par4_test")
    assert rc == 0, err
    names = {"par4_test.c", "par4_test.h", "build.sh", "Makefile", "README.txt"}
    assert {p.name for p in outdir.iterdir()} == names
    for name in names:
        assert name in out
    header = (outdir / "par4_test.h").read_text()
    for fn in robot.symbolic_functions():
        assert fn in header
    rc, out, err = run(capsys, "codegen", str(outdir), "--name", "par4_test", "--json")
    assert rc == 0, err
    r = json.loads(out)
    assert {Path(f["path"]).name for f in r["files"]} == names
    assert r["functions"] == sorted(robot.symbolic_functions())


# ---------------------------------------------------------------------------------- errors
def test_unreachable_pose(capsys):
    rc, out, err = run(capsys, "ik", "1", "0", "-0.45", "0")
    assert_one_error_line(rc, out, err, 1, "limb 1 cannot reach", "(1, 0, -0.45, 0)")


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (("ik", "0", "0", "nan", "0"), "argument Z: must be a finite number"),
        (("ik", "0", "0", "-inf", "0"), "argument Z: must be a finite number"),
        (("ik", "0", "zero", "-0.45", "0"), "argument Y: not a number: 'zero'"),
        (("ik", "0", "0", "-0.45"), "required: PHI"),
        (("ik", "0", "0", "-0.45", "0", "1"), "unrecognized arguments: 1"),
        (("fk", "0.1", "0.2", "0.3"), "required: T4"),
        (("fk", "0", "0", "0", "0", "--guess", "0", "0", "-0.45"), "--guess"),
        (("trajectory", "--start", "0", "nan", "-0.45"), "argument --start"),
        (("trajectory", "--start", "0", "-0.45"), "argument --start"),
        (("trajectory", "--dt", "0"), "dt must be in"),
        (("trajectory", "--dt", "1", "--duration", "0.5"), "dt must be in"),
        (("feedforward", "--duration", "-1"), "duration must be positive"),
        (("no-such-command",), "invalid choice: 'no-such-command'"),
        ((), "required: COMMAND"),
    ],
)
def test_usage_errors_are_one_line_exit_2(capsys, argv, fragment):
    rc, out, err = run(capsys, *argv)
    assert_one_error_line(rc, out, err, 2, fragment)


def test_bad_library_name(capsys, tmp_path):
    rc, out, err = run(capsys, "codegen", str(tmp_path / "out"), "--name", "9lives")
    assert_one_error_line(rc, out, err, 2, "library name '9lives' is not valid")
    assert not (tmp_path / "out").exists()


def test_bad_robot_file_names_the_field(capsys, tmp_path):
    bad = broken_robot_file(tmp_path, "rod_mass = 0.421", "rod_mass = -0.421")
    for argv in (
        ("--robot", str(bad), "info"),
        ("ik", "--robot", str(bad), "0", "0", "-0.45", "0"),
    ):
        rc, out, err = run(capsys, *argv)
        assert_one_error_line(rc, out, err, 1, "arms.rod_mass", "must be positive", str(bad))
    syntax = broken_robot_file(tmp_path, "rod_mass = 0.421", "rod_mass = = 0.421")
    rc, out, err = run(capsys, "--robot", str(syntax), "info")
    assert_one_error_line(rc, out, err, 1, "not valid TOML")
    rc, out, err = run(capsys, "--robot", str(tmp_path / "missing.toml"), "trajectory")
    assert_one_error_line(rc, out, err, 1, "missing.toml", "cannot read")


def test_robot_option_changes_the_robot(capsys, tmp_path):
    longer = broken_robot_file(tmp_path, "rod_length = 0.550", "rod_length = 0.600")
    rc, out, err = run(capsys, "ik", "--json", "--robot", str(longer), "0", "0", "-0.45", "0")
    assert rc == 0, err
    other = Robot.from_file(longer)
    chi = np.array([0.0, 0.0, -0.45, 0.0])
    np.testing.assert_array_equal(json.loads(out)["theta"], other.inverse_kinematics(chi))
    assert json.loads(out)["robot"]["source"] == str(longer)
    assert not np.allclose(json.loads(out)["theta_deg"], CHECK_DEG, atol=0.1)


def test_unwritable_out(capsys, tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("x")
    for cmd in ("trajectory", "feedforward"):
        target = afile / "out.csv"
        rc, out, err = run(capsys, cmd, "--out", str(target))
        assert_one_error_line(rc, out, err, 1, f"cannot write '{target}'", "Not a directory")
    rc, out, err = run(capsys, "trajectory", "--out", str(tmp_path))
    assert_one_error_line(rc, out, err, 1, "is a directory")
    rc, out, err = run(capsys, "codegen", str(afile))
    assert_one_error_line(rc, out, err, 1, "not a directory")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


@pytest.mark.parametrize(
    "changes",
    [
        {"lift": 1.0},
        {"start": (1.0, 0.0, -0.45)},
        {"end": (0.1525, 0.0, -0.9)},
    ],
)
def test_unreachable_trajectory_names_time_and_limb(capsys, robot, tmp_path, changes):
    with pytest.raises(WorkspaceError) as info:
        robot.trajectory(**changes)
    assert info.value.time is not None
    argv = []
    for key, value in changes.items():
        argv += [f"--{key}", *map(repr, np.atleast_1d(value).tolist())]
    out_file = tmp_path / "ff.csv"
    out_file.write_text("previous result\n")
    rc, out, err = run(capsys, "feedforward", *argv, "--out", str(out_file))
    msg = assert_one_error_line(rc, out, err, 1, f"limb {info.value.limb}", " at t = ")
    assert msg == str(info.value)
    # the failed run left the previous file untouched and no temporary file behind
    assert out_file.read_text() == "previous result\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ff.csv"]


def test_help_and_version(capsys):
    rc, out, _ = run(capsys, "--help")
    assert rc == 0
    for name in ("info", "ik", "fk", "trajectory", "feedforward", "codegen"):
        assert name in out
    rc, out, _ = run(capsys, "trajectory", "--help")
    assert rc == 0 and "--rotation" in out and "--out" in out
    rc, out, _ = run(capsys, "--version")
    assert rc == 0 and out.startswith("par4 ")


# ---------------------------------------------------------------------------------- processes
def test_module_entry_point_ik_json(robot):
    proc = run_process("ik", "0", "0", "-0.45", "0", "--json")
    assert proc.returncode == 0, proc.stderr
    np.testing.assert_array_equal(
        json.loads(proc.stdout)["theta"], robot.inverse_kinematics(np.array([0, 0, -0.45, 0.0]))
    )


@pytest.mark.slow
def test_module_entry_point_errors_without_traceback(tmp_path):
    proc = run_process("trajectory", "--lift", "1.0")
    assert_one_error_line(proc.returncode, proc.stdout, proc.stderr, 1, "limb 3", "t = ")
    proc = run_process("ik", "0", "0", "--", "-0.45", "x")
    assert_one_error_line(proc.returncode, proc.stdout, proc.stderr, 2, "argument PHI")


def test_console_script():
    script = Path(sys.executable).with_name("par4")
    assert script.is_file(), "the par4 entry point is not installed (pip install -e .)"
    proc = subprocess.run([str(script), "ik", "0", "0", "-0.45", "0"], capture_output=True,
                          text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "(102.9953, 69.0295, -77.0047, -110.9705) deg" in proc.stdout


def test_closed_pipe_is_quiet():
    proc = subprocess.Popen(
        [sys.executable, "-m", "par4_pino", "trajectory"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    first = proc.stdout.readline()
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.wait(timeout=300)
    assert first.startswith(b"t [s],")
    assert "Traceback" not in err and "BrokenPipe" not in err


# ---------------------------------------------------------------------------------- _io
def test_atomic_open_replaces_or_leaves_untouched(tmp_path):
    target = tmp_path / "result.txt"
    atomic_write_text(target, "first\n")
    target.chmod(0o640)
    with pytest.raises(RuntimeError), atomic_open(target) as fh:
        fh.write("half")
        raise RuntimeError("boom")
    assert target.read_text() == "first\n"
    atomic_write_text(target, "second\n")
    assert target.read_text() == "second\n"
    assert target.stat().st_mode & 0o777 == 0o640  # an existing file keeps its mode
    fresh = tmp_path / "fresh.txt"
    atomic_write_text(fresh, "x")
    mask = os.umask(0)
    os.umask(mask)
    assert fresh.stat().st_mode & 0o777 == 0o666 & ~mask
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fresh.txt", "result.txt"]
    with pytest.raises(OutputError, match="cannot write") as info:
        atomic_write_text(tmp_path / "no" / "such" / "dir.txt", "x")
    assert isinstance(info.value, OSError)
    atomic_write_text(tmp_path / "made" / "here.txt", "x", make_parents=True)
    assert (tmp_path / "made" / "here.txt").read_text() == "x"


def test_json_output_is_strict():
    """Non-finite numbers (cond = inf exactly at a singularity) are written as null."""
    from par4_pino.cli._core import dump_json

    buf = io.StringIO()
    dump_json({"cond": np.float64(np.inf), "w": np.array([0.5, np.nan]), "n": np.arange(2)}, buf)
    assert json.loads(buf.getvalue()) == {"cond": None, "w": [0.5, None], "n": [0, 1]}
