"""Issue 12's examples, one test each: tracebacks, hangs, unclear messages, silent wrong
results, lost data and leaks (the Dask ones are in ``test_backends.py``; the table of
hostile inputs is ``test_hostile.py``)."""

from __future__ import annotations

import copy
import dataclasses
import errno
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
import tomllib
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from par4_pino._io import (
    atomic_open,
    atomic_write_text,
    clean_stale_temporaries,
    output_lock,
    read_text_input,
)
from par4_pino.cli import main
from par4_pino.codegen import CodegenWarning, compile_functions
from par4_pino.errors import (
    AssemblyModeError,
    ForwardKinematicsError,
    InterferenceError,
    NonFiniteError,
    OutputError,
    OutputLockedError,
    ParameterError,
    WorkspaceError,
)
from par4_pino.kinematics import INTERFERENCES, POSE_CONDITIONS, assembly_mode, mode_codes
from par4_pino.optimisation import OptimisationInputError, bat_optimize
from par4_pino.optimisation.checkpoint import CheckpointError
from par4_pino.optimisation.testfunctions import Sphere
from par4_pino.optimisation.widths import load_widths, save_widths
from par4_pino.params.robot import (
    DEFAULT_ROBOT_FILE,
    HOME_POSE,
    load_robot,
    parameters_from_dict,
)
from par4_pino.robot import Robot
from par4_pino.trajectory import MAX_SAMPLES, PickAndPlaceSpec
from tests.cli.test_cli import assert_one_error_line, run
from tests.conftest import other_robot, python_child

REPO = Path(__file__).resolve().parents[2]
DEFAULT = tomllib.loads(DEFAULT_ROBOT_FILE.read_text(encoding="utf-8"))


def robot_dict(**edits) -> dict:
    """The default robot's TOML structure with ``section.key = value`` edits."""
    data = copy.deepcopy(DEFAULT)
    for dotted, value in edits.items():
        section, key = dotted.split("__")
        data[section][key] = value
    return data


def write_toml(path: Path, data: dict) -> Path:
    def fmt(v):
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(fmt(x) for x in v) + "]"
        return repr(v)

    lines = [f"name = {fmt(data['name'])}"]
    for section, table in data.items():
        if isinstance(table, dict):
            lines.append(f"[{section}]")
            lines += [f"{k} = {fmt(v)}" for k, v in table.items()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def home_theta(robot: Robot) -> np.ndarray:
    return robot.inverse_kinematics(np.array(HOME_POSE))


# ================================================================== 1. tracebacks
@pytest.mark.parametrize("value", ["1e300", "1" + "0" * 400, "1e400"])
def test_a_huge_toml_length_is_a_parameter_error(tmp_path, capsys, value):
    text = DEFAULT_ROBOT_FILE.read_text(encoding="utf-8").replace(
        "rod_length = 0.550", f"rod_length = {value}"
    )
    path = tmp_path / "huge.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ParameterError, match="arms.rod_length") as info:
        load_robot(path)
    assert str(path) in str(info.value)
    rc, out, err = run(capsys, "--robot", str(path), "ik", "0", "0", "-0.45", "0")
    assert_one_error_line(rc, out, err, 1, "arms.rod_length", str(path))


def test_deeply_nested_toml_and_json_are_parameter_errors(tmp_path):
    toml = tmp_path / "deep.toml"
    toml.write_text("x = " + "[" * 100_000 + "]" * 100_000 + "\n", encoding="utf-8")
    with pytest.raises(ParameterError, match="nested too deeply") as info:
        load_robot(toml)
    assert str(toml) in str(info.value)
    widths = tmp_path / "deep.json"
    widths.write_text("[" * 100_000 + "]" * 100_000, encoding="utf-8")
    with pytest.raises(ParameterError, match="nested too deeply"):
        load_widths(widths)


@pytest.mark.parametrize(
    "argv",
    [
        ("trajectory", "--dt", "1e-9"),
        ("trajectory", "--duration", "1e5"),
        ("feedforward", "--duration", "1e5"),
        ("simulate", "--duration", "1e5"),
    ],
)
def test_sample_counts_are_bounded_with_the_limit_in_the_message(capsys, argv):
    rc, out, err = run(capsys, *argv)
    assert_one_error_line(rc, out, err, 2, f"limit of {MAX_SAMPLES}", "MAX_SAMPLES")
    with pytest.raises(ValueError, match=f"limit of {MAX_SAMPLES}"):
        PickAndPlaceSpec(dt=1e-9)
    spec = PickAndPlaceSpec(duration=(MAX_SAMPLES - 1) * 1e-4, dt=1e-4)  # the largest allowed
    assert spec.n_samples == MAX_SAMPLES


@pytest.mark.slow
def test_a_closed_stdout_is_one_line():
    cmd = f'"{sys.executable}" -m par4_pino ik 0 0 -0.45 0 >&-'
    proc = subprocess.run(["sh", "-c", cmd], capture_output=True, text=True, timeout=300, cwd=REPO)
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.splitlines()
    assert lines == ["par4: error: [Errno 9] standard output is closed"], proc.stderr


@pytest.mark.slow
def test_a_closed_stdout_does_not_stop_a_command_writing_a_file(tmp_path):
    out = tmp_path / "t.csv"
    cmd = f'"{sys.executable}" -m par4_pino trajectory --duration 0.1 --dt 0.01 --out "{out}" >&-'
    proc = subprocess.run(["sh", "-c", cmd], capture_output=True, text=True, timeout=300, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    assert len(out.read_text().splitlines()) == 12  # header and 11 samples


def _tiny_functions(scale: float = 2.0) -> dict:
    x = ca.SX.sym("x", 2)
    return {"twice": ca.Function("twice", [x], [scale * x], ["x"], ["y"])}


def test_removing_the_cache_during_a_build_rebuilds_it(tmp_path, monkeypatch):
    import par4_pino.codegen.cache as build  # where the build cleans up before its scratch

    cache = tmp_path / "cache"
    real = build.clean_stale_temporaries
    removed = []

    def remove_first(directory, prefix):  # runs just before the build's temporary directory
        if not removed:
            removed.append(directory)
            import shutil

            shutil.rmtree(directory)
        return real(directory, prefix)

    monkeypatch.setattr(build, "clean_stale_temporaries", remove_first)
    lib = compile_functions(_tiny_functions(), name="vanish", cache_dir=cache)
    assert removed and lib.compiled and lib.origin == "compiled now"
    np.testing.assert_array_equal(lib.evaluator("twice")(np.array([1.0, 2.0])), [2.0, 4.0])


def test_a_cache_that_keeps_vanishing_falls_back_with_a_warning(tmp_path, monkeypatch):
    import shutil

    import par4_pino.codegen.build as build
    import par4_pino.codegen.cache as cache

    def always_remove(directory, prefix):
        shutil.rmtree(directory, ignore_errors=True)
        return []

    monkeypatch.setattr(cache, "clean_stale_temporaries", always_remove)
    monkeypatch.setattr(build, "_fallback_warned", False)
    with pytest.warns(CodegenWarning, match="vanished during the build"):
        lib = compile_functions(_tiny_functions(3.0), name="vanish2", cache_dir=tmp_path / "c")
    assert not lib.compiled
    np.testing.assert_array_equal(lib.evaluator("twice")(np.array([1.0, 2.0])), [3.0, 6.0])


# ================================================================== 3. unclear messages
@pytest.mark.parametrize(
    ("encode", "fragment"),
    [
        (lambda t: t.encode("utf-16"), "is UTF-16 text; save it as UTF-8"),
        (lambda t: t.encode("utf-16-le"), "NUL bytes"),
        (lambda t: t.replace("default", "défault").encode("latin-1"), "not UTF-8 text"),
        (lambda t: t.encode("utf-32"), "is UTF-32 text"),
    ],
    ids=["utf16-bom", "utf16-no-bom", "latin1", "utf32"],
)
def test_a_badly_encoded_file_names_the_file(tmp_path, capsys, encode, fragment):
    text = DEFAULT_ROBOT_FILE.read_text(encoding="utf-8")
    robot_file = tmp_path / "robot.toml"
    robot_file.write_bytes(encode(text))
    with pytest.raises(ParameterError, match=fragment) as info:
        load_robot(robot_file)  # the API: a ParameterError, not a UnicodeDecodeError
    assert info.value.source == str(robot_file) and info.value.field == "<file>"
    rc, out, err = run(capsys, "--robot", str(robot_file), "info")
    assert_one_error_line(rc, out, err, 1, fragment, str(robot_file))
    widths = tmp_path / "w.json"
    widths.write_bytes(encode(json.dumps({"note": "default", "widths": [0.1] * 21})))
    with pytest.raises(ParameterError, match=fragment) as info:
        load_widths(widths)
    assert info.value.field == "widths" and info.value.source == str(widths)
    rc, out, err = run(capsys, "simulate", "--widths", str(widths))
    assert_one_error_line(rc, out, err, 1, fragment, str(widths))


def test_the_not_utf8_message_gives_offset_and_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_bytes(b'name = "x"\n# \xff\n')
    with pytest.raises(ParameterError, match=r"byte 0xff at offset 13, line 2"):
        read_text_input(path)
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + DEFAULT_ROBOT_FILE.read_bytes())
    assert load_robot(bom) == load_robot()  # a UTF-8 byte-order mark is fine


def test_an_empty_batch_to_forward_kinematics_says_so(robot):
    with pytest.raises(ValueError, match=r"empty batch, shape \(0, 4\)"):
        robot.forward_kinematics(np.zeros((0, 4)))
    with pytest.raises(ValueError, match=r"theta must have shape \(4,\), got \(0, 4\)"):
        robot.complete_model().forward_kinematics(np.zeros((0, 4)))  # one sample only


def test_simulate_widths_of_the_wrong_length_names_21():
    from par4_pino import simulate

    with pytest.raises(ParameterError, match=r"expected 21 numbers \(eq 47, shared\)") as info:
        simulate("tffpd", widths=[0.1] * 5)
    assert info.value.field == "widths" and "got shape (5,)" in info.value.reason


@pytest.mark.parametrize(
    ("edits", "fragment"),
    [
        ({"arms__inner_length": 300.0, "arms__rod_length": 550.0}, "arms.rod_length = 550 m"),
        ({"arms__inner_length": 0.01, "arms__rod_length": 0.01}, "is too short"),
    ],
    ids=["lengths-in-mm", "b=l=0.01"],
)
def test_a_robot_that_cannot_reach_home_is_refused_at_load(tmp_path, capsys, edits, fragment):
    with pytest.raises(ParameterError) as info:
        parameters_from_dict(robot_dict(**edits))
    err = info.value
    assert err.field == "geometry"
    assert "limb 1 cannot reach the home pose chi = (0, 0, -0.45, 0)" in err.reason
    assert fragment in err.reason and "arms.inner_length" in err.reason
    path = write_toml(tmp_path / "r.toml", robot_dict(**edits))
    rc, out, err_text = run(capsys, "--robot", str(path), "trajectory")
    assert_one_error_line(rc, out, err_text, 1, "parameter 'geometry'", str(path))


def test_the_home_check_agrees_with_the_inverse_kinematics(robot):
    """The load-time reach check (numpy) is the IK's closed form (CasADi): same margins."""
    from par4_pino.params.robot import home_reach

    rng = np.random.default_rng(12)
    chis = np.array([-0.4, -0.4, -0.9, -7.0]) + np.array([0.8, 0.8, 0.9, 80.0]) * rng.random(
        (500, 4)
    )
    margin = robot.reach(chis).margin
    ours = np.array([home_reach(robot.params, c) for c in chis])
    np.testing.assert_allclose(ours, margin, rtol=1e-12, atol=1e-12)
    assert (ours >= 0).any() and (ours < 0).any()  # both kinds were sampled


def test_feedforward_at_a_coarse_dt_reports_no_branch_switch(capsys, robot):
    rc, out, err = run(capsys, "feedforward", "--dt", "0.5")
    assert rc == 0, err
    assert len(out.splitlines()) == 3  # header, t = 0 and t = 0.5
    for dt in (0.5, 0.1, 0.05):
        tr = robot.trajectory(dt=dt)
        np.testing.assert_allclose(tr.theta[-1], robot.trajectory().theta[-1], atol=1e-12)


def test_a_real_branch_switch_is_found_at_a_coarse_dt_too(robot):
    from par4_pino.errors import BranchSwitchError

    path = {"start": (0, 0.15, -0.45), "end": (0, 0.3, -0.45), "lift": 0.0, "rotation": 0.0}
    fine = pytest.raises(BranchSwitchError)
    with fine as exact:
        robot.trajectory(**path)
    with pytest.raises(BranchSwitchError) as coarse:
        robot.trajectory(**path, dt=0.05)
    assert coarse.value.limb == exact.value.limb
    assert abs(coarse.value.time - exact.value.time) < 1e-3  # re-sampled at 1e-4 s


def test_a_full_disk_names_the_path(tmp_path, monkeypatch, capsys):
    target = tmp_path / "out.csv"
    with pytest.raises(OutputError, match="No space left on device") as info:
        with atomic_open(target) as fh:
            fh.write("half")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))  # as a write would
    assert info.value.path == target and str(target) in str(info.value)
    assert list(tmp_path.iterdir()) == []

    import par4_pino.cli.dynamics as dyn

    def full(stream, *args, **kwargs):
        stream.write("t [s]\n")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(dyn, "write_csv", full)
    rc, out, err = run(
        capsys, "trajectory", "--duration", "0.1", "--dt", "0.01", "--out", str(target)
    )
    assert_one_error_line(rc, out, err, 1, f"cannot write '{target}'", "No space left")
    assert list(tmp_path.iterdir()) == []


def test_concurrent_builds_say_who_compiled(tmp_path):
    funcs = _tiny_functions(5.0)
    barrier = threading.Barrier(3)
    origins, errors = [], []

    def build():
        try:
            barrier.wait()
            origins.append(compile_functions(funcs, name="race", cache_dir=tmp_path).origin)
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=build) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    assert not errors
    assert origins.count("compiled now") == 1, origins
    assert sorted(origins)[1:] in (
        ["reused (built by another process)"] * 2,
        ["loaded from cache", "reused (built by another process)"],
        ["loaded from cache"] * 2,
    ), origins
    assert compile_functions(funcs, name="race", cache_dir=tmp_path).origin == "loaded from cache"


def test_info_reports_the_origin_of_the_library(capsys, robot):
    rc, out, err = run(capsys, "info", "--json")
    assert rc == 0, err
    assert json.loads(out)["model"]["action"] == "loaded from cache"  # the session built it


def test_resume_with_overwrite_is_a_usage_error(capsys, tmp_path):
    out = tmp_path / "w.json"
    rc, o, err = run(capsys, "optimize", "--resume", "--overwrite", "--out", str(out))
    assert_one_error_line(rc, o, err, 2, "--resume and --overwrite contradict")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (("--seed", "-5"), "seed must be an integer >= 0, got -5"),
        (("--bats", "0"), "bats must be an integer >= 1, got 0"),
        (("--iterations", "-1"), "iterations must be an integer >= 0, got -1"),
    ],
)
def test_reproduce_rejects_bad_settings_before_any_stage(capsys, tmp_path, argv, fragment):
    out = tmp_path / "results"
    rc, o, err = run(capsys, "reproduce", "--out", str(out), *argv)
    assert_one_error_line(rc, o, err, 2, fragment)
    assert not out.exists() and list(tmp_path.iterdir()) == []


# ================================================================== 4. silent wrong results
@pytest.mark.parametrize(
    ("theta", "mode"),
    [
        ((0.0, 0.0, 0.0, 0.0), "sub-platforms too close"),
        ((1e300, 1e300, 1e300, 1e300), "sub-platforms too close"),
        ((3.0, 0.0, 3.0, 0.0), "platform above the base"),
    ],
)
def test_fk_refuses_an_unphysical_assembly_and_names_its_mode(capsys, robot, theta, mode):
    """Another branch of eq (1) is an AssemblyModeError (a ForwardKinematicsError); a pose of
    the working branch with the sub-platforms through each other is an InterferenceError."""
    interference = mode in INTERFERENCES
    with pytest.raises(InterferenceError if interference else AssemblyModeError) as info:
        robot.forward_kinematics(np.array(theta))
    err = info.value
    assert err.mode == mode
    assert isinstance(err, ForwardKinematicsError) is not interference
    assert assembly_mode(robot.params, err.chi) == mode
    if interference:
        assert isinstance(err, ValueError) and not err.gap > robot.params.gap_limits[0]
    else:
        assert err.residual <= 1e-12  # it did converge, to the wrong assembly
    rc, out, err_text = run(capsys, "fk", *map(repr, theta))
    text = f"interference, {mode}" if interference else f"assembly mode '{mode}'"
    assert_one_error_line(rc, out, err_text, 1, text)


def test_fk_from_a_guess_above_the_base_is_refused(capsys, robot):
    theta = home_theta(robot)
    guess = ("0", "0", "0.45", "0")
    with pytest.raises(AssemblyModeError) as info:
        robot.forward_kinematics(theta, guess=np.array([0.0, 0.0, 0.45, 0.0]))
    assert info.value.mode == "platform above the base" and info.value.chi[2] > 0
    rc, out, err = run(capsys, "fk", *map(repr, theta.tolist()), "--guess", *guess)
    assert_one_error_line(rc, out, err, 1, "'platform above the base'")


@pytest.mark.slow
def test_fk_prints_its_residual_and_mode(capsys, robot):
    theta = home_theta(robot)
    rc, out, err = run(capsys, "fk", "--json", *map(repr, theta.tolist()))
    assert rc == 0, err
    r = json.loads(out)
    assert r["assembly_mode"] == "working" and 0 <= r["residual"] <= 1e-12
    np.testing.assert_allclose(r["chi"], HOME_POSE, atol=1e-12)
    rc, out, err = run(capsys, "fk", *map(repr, theta.tolist()))
    assert "residual = " in out and "assembly mode: working: z = -0.45 m" in out


def test_a_batch_names_the_sample_in_another_mode(robot):
    thetas = np.stack([home_theta(robot), np.zeros(4)])
    guesses = np.stack([np.array(HOME_POSE), robot.library.evaluator("fk_guess")(np.zeros(4))])
    with pytest.raises(InterferenceError) as info:
        robot.forward_kinematics(thetas, guess=guesses)
    assert info.value.sample == 1 and "sample 1" in str(info.value)


def test_warm_started_fk_keeps_the_working_mode_along_the_cycle(robot):
    tr = robot.trajectory(dt=1e-3)
    chi = tr.chi[0]
    for theta in tr.theta[1:]:
        chi = robot.forward_kinematics(theta, guess=chi)
    np.testing.assert_allclose(chi, tr.chi[-1], atol=1e-9)
    assert not mode_codes(robot.params, tr.chi).any()


@pytest.mark.parametrize(
    ("chi", "mode"),
    [
        ((0.0, 0.0, 0.45, 0.0), "platform above the base"),
        ((0.0, 0.0, -0.45, -20.0), "sub-platforms too close"),
        ((0.0, 0.0, -0.45, 1e300), "screw beyond its travel"),
    ],
)
def test_ik_refuses_a_pose_outside_the_working_mode(capsys, robot, chi, mode):
    with pytest.raises(WorkspaceError) as info:
        robot.inverse_kinematics(np.array(chi))
    assert info.value.mode == mode and info.value.limb is None
    rc, out, err = run(capsys, "ik", *map(repr, chi))
    assert_one_error_line(
        rc, out, err, 1, f"outside the working assembly mode or the interference limits ('{mode}')"
    )


@pytest.mark.slow
def test_a_plant_breaking_the_interference_limits_stops_both_engines_alike(
    tmp_path, capsys, tree_generator
):
    """The paper's cycle squeezed into 0.1 s on another robot: TFPD drives the simplified
    plant's sub-platforms into each other (the screw carries φ below φ_min). Both engines
    raise InterferenceError at the same sample and time, the population flags the run, and
    the CLI says so in one line. Before, the compiled engine returned the numbers. The
    full-cycle runs use the coordinates convention of the initial error (the one that turns
    the end-effector 4.7 turns at the start); the physical one (every elbow raised) is
    checked to run clean on the same robot in tests/simulation/test_interference.py."""
    from par4_pino.simulation import ClosedLoop, SimulationSettings

    coords = SimulationSettings(initial_error_convention="coordinates")

    robot = other_robot(tmp_path)
    short = robot.trajectory(duration=0.1)
    loop = ClosedLoop("tfpd", "simplified", robot=robot, trajectory=short, settings=coords)
    found = []
    for engine in ("reference", "compiled"):
        with pytest.raises(InterferenceError, match="simplified plant at t = ") as info:
            loop.run(engine)
        assert info.value.mode == "sub-platforms too close"
        assert info.value.chi[3] <= robot.params.phi_limits[0]
        found.append((info.value.sample, info.value.theta))
    assert found[0][0] == found[1][0] > 0
    np.testing.assert_allclose(found[0][1], found[1][1], atol=1e-9)
    runs = loop.compiled().population(np.tile(loop.parameters(), (2, 1)))
    assert not runs.ok.any() and np.all(runs.drift <= 1e-9)  # the mode, not the drift
    # At its own pace the simplified plant (no I_zz) stays in the working mode; the closed
    # chain's end-effector, 40x the default's I_zz, turned 4.7 turns by the 0.2 rad start,
    # swings φ to the sub-platforms' contact (measured at t = 0.1204 s): the same sample on
    # both engines of the exact plant, and within a sample or two on the Verlet one (another
    # integrator of the same physics).
    full = ClosedLoop("tfpd", "simplified", robot=robot, settings=coords)
    assert full.compiled().population(full.parameters()[None, :]).ok.all()
    full = ClosedLoop("tfpd", "complete", robot=robot, settings=coords)
    assert not full.compiled().population(full.parameters()[None, :]).ok.any()
    samples = []
    for plant, engine in [("complete", "compiled"), ("complete", "reference")]:
        with pytest.raises(InterferenceError, match=f"the {plant} plant at t = ") as info:
            ClosedLoop("tfpd", plant, robot=robot, settings=coords).run(engine)
        samples.append(info.value.sample)
    with pytest.raises(InterferenceError, match="the pinocchio plant at t = ") as info:
        ClosedLoop("tfpd", "pinocchio", robot=robot, settings=coords).run()
    assert samples[0] == samples[1] > 0 and abs(info.value.sample - samples[0]) <= 2
    argv = ["simulate", "--robot", str(robot.params.source), "--controller", "tfpd"]
    capsys.readouterr()  # what the runs above printed (a cold cache's build progress)
    rc = main([*argv, "--duration", "0.1", "--initial-error-convention", "coordinates"])
    out, err = capsys.readouterr()
    t = f"t = {short.t[found[0][0]]:.6g} s"  # the sample the API named
    assert_one_error_line(rc, out, err, 1, "sub-platforms too close", t)


def test_the_mode_limits_are_documented_numbers(robot):
    p = robot.params
    lo, hi = p.phi_limits
    dz0, pitch, rod = p.platform.height_offset, p.pitch, p.arms.rod_length
    assert lo == pytest.approx(-0.99 * dz0 / pitch, rel=1e-12)
    assert hi == pytest.approx((rod - dz0) / pitch, rel=1e-12)
    eps = 1e-9
    for phi, code in ((lo + eps, 0), (lo - eps, 2), (hi - eps, 0), (hi + eps, 3)):
        assert POSE_CONDITIONS[int(mode_codes(p, [0, 0, -0.45, phi]))] == POSE_CONDITIONS[code]
    assert mode_codes(p, [0, 0, 0.0, 0]) == 1  # z = 0: the base plane itself is not below it
    # the coordinates start (0.2 rad below θ_d(0) on every coordinate) is a working assembly
    # within the default interference limits, far up the screw
    tr = robot.trajectory()
    chi0 = robot.forward_kinematics(tr.theta[0] - 0.2, guess=tr.chi[0])
    assert 20 < chi0[3] < hi and robot.assembly_mode(chi0) == "working"


def _scaled(robot: Robot, **arms) -> Robot:
    p = robot.params
    return Robot(dataclasses.replace(p, arms=dataclasses.replace(p.arms, **arms)), compiled=False)


@pytest.mark.parametrize(
    ("edit", "value", "fragment"),
    [
        ("arms.rod_mass", 1e300, "must be at most 1e+06"),
        ("platform.upper_mass", 1e300, "must be at most 1e+06"),
        ("platform.screw_lead", 1e-300, "must be at least 1e-09"),
    ],
)
def test_huge_masses_and_tiny_leads_are_refused_at_load(tmp_path, capsys, edit, value, fragment):
    section, key = edit.split(".")
    path = write_toml(tmp_path / "r.toml", robot_dict(**{f"{section}__{key}": value}))
    for argv in (("feedforward",), ("feedforward", "--json"), ("trajectory",)):
        rc, out, err = run(capsys, "--robot", str(path), *argv)
        assert_one_error_line(rc, out, err, 1, edit, fragment)


def test_a_huge_mass_given_in_code_raises_instead_of_nan(robot):
    heavy = _scaled(robot, rod_mass=1e307, inner_mass=1e307)
    tr = heavy.trajectory(dt=1e-2)
    with pytest.raises(NonFiniteError) as info:
        heavy.feedforward(tr)
    assert info.value.quantity == "inverse_dynamics" and "theta" in info.value.inputs


def test_huge_inputs_raise_instead_of_returning_non_finite(robot):
    theta = home_theta(robot)
    huge = np.full(4, 1e200)
    with pytest.raises(NonFiniteError, match="forward_dynamics") as info:
        robot.forward_dynamics(theta, huge, np.zeros(4))
    assert info.value.inputs["dtheta"] == (1e200,) * 4
    with pytest.raises(NonFiniteError, match="jdot_dtheta"):
        robot.jdot_dtheta(theta, huge)
    with pytest.raises(NonFiniteError, match="inverse_dynamics"):
        robot.inverse_dynamics(theta, huge, np.zeros(4))
    with pytest.raises(NonFiniteError, match="coriolis_dtheta"):
        robot.model().coriolis_dtheta(theta, huge, chi=np.array(HOME_POSE))
    batch = np.stack([theta, theta])
    rates = np.stack([np.zeros(4), huge])
    with pytest.raises(NonFiniteError) as info:
        robot.jdot_dtheta(batch, rates)
    assert info.value.index[0] == 1 and info.value.inputs["dtheta"] == (1e200,) * 4
    with pytest.raises(NonFiniteError, match="complete inverse_dynamics"):
        robot.complete_model().inverse_dynamics(theta, huge, np.zeros(4))
    # finite results pass the gate unchanged
    chi = robot.forward_kinematics(theta)
    np.testing.assert_array_equal(
        robot.forward_dynamics(theta, np.zeros(4), np.zeros(4)),
        robot.library.evaluator("forward_dynamics")(chi, theta, np.zeros(4), np.zeros(4)),
    )


def test_bat_with_bounds_of_1e308_is_refused():
    with pytest.raises(OptimisationInputError, match="box too wide at index 0"):
        bat_optimize(Sphere(), [-1e308] * 3, [1e308] * 3, n_bats=4, n_iterations=1)
    res = bat_optimize(Sphere(), [-1e150] * 3, [1e150] * 3, n_bats=4, n_iterations=2)
    assert math.isfinite(res.f)


class MinusInf:
    def __call__(self, X):
        out = np.sum(X**2, axis=1)
        out[0] = -np.inf
        return out


def test_an_objective_returning_minus_inf_is_refused():
    with pytest.raises(ValueError, match="returned -inf for candidate 0"):
        bat_optimize(MinusInf(), [-1.0], [1.0], n_bats=3, n_iterations=1)


@pytest.mark.parametrize(
    ("array", "index", "value"),
    [
        ("positions", (0, 1), np.nan),
        ("best_f", (), -np.inf),
        ("fitness", (2,), np.nan),
        ("values", (3,), -np.inf),
    ],
)
def test_a_checkpoint_holding_nan_or_minus_inf_is_refused(tmp_path, array, index, value):
    from par4_pino.optimisation.checkpoint import read_checkpoint, write_checkpoint

    ck = tmp_path / "ck.npz"
    kw = {"n_bats": 4, "seed": 1}
    box = ([-1.0] * 2, [1.0] * 2)
    bat_optimize(Sphere(), *box, n_iterations=2, checkpoint=ck, **kw)
    good = read_checkpoint(ck)
    arrays = dict(good.arrays)
    arrays[array] = arrays[array].copy()
    arrays[array][index] = value
    meta = {k: v for k, v in good.meta.items() if k != "format"}
    write_checkpoint(ck, arrays, meta)
    before = ck.read_bytes()
    with pytest.raises(CheckpointError, match=f"array '{array}' holds") as info:
        bat_optimize(
            Sphere(), [-1.0] * 2, [1.0] * 2, n_iterations=3, checkpoint=ck, resume=True, **kw
        )
    assert str(ck) in str(info.value)
    assert ck.read_bytes() == before  # left untouched


def test_widths_json_is_strict(tmp_path):
    from par4_pino.optimisation.objective import WidthsObjective

    res = bat_optimize(Sphere(), [0.01] * 21, [1.0] * 21, n_bats=3, n_iterations=1)
    res.history_best[0] = np.inf  # an iteration before any evaluation succeeded
    out = tmp_path / "w.json"
    save_widths(res, out, WidthsObjective())

    def refuse(constant):
        raise AssertionError(f"{constant} in {out}")

    doc = json.loads(out.read_text(), parse_constant=refuse)  # strict JSON: no NaN, Infinity
    assert doc["history_best"][0] is None
    np.testing.assert_array_equal(load_widths(out), res.x)
    res.f = -np.inf
    with pytest.raises(NonFiniteError, match="objective"):
        save_widths(res, tmp_path / "bad.json", WidthsObjective())
    res.f = np.inf
    with pytest.raises(NonFiniteError, match="every evaluation of the run failed"):
        save_widths(res, tmp_path / "bad.json", WidthsObjective())
    assert not (tmp_path / "bad.json").exists()


def test_csv_output_refuses_non_finite_columns():
    import io

    from par4_pino.cli._core import write_csv

    buf = io.StringIO()
    with pytest.raises(NonFiniteError, match=r"column 'tau2 \[N m\]'") as info:
        write_csv(buf, ["t [s]", "tau2 [N m]"], [np.array([0.0, 0.1]), np.array([1.0, np.nan])])
    assert info.value.index == (1,) and info.value.inputs == {"t [s]": (0.1,)}
    assert buf.getvalue() == ""


# ================================================================== 5. lost data
_HOLDER = """
import sys, time
from par4_pino._io import output_lock
with output_lock(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(120)
"""


def _hold_lock(path: Path) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-c", _HOLDER, str(path)],
        cwd=REPO,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout.readline().strip() == "locked"
    return proc


def _stop(proc: subprocess.Popen) -> None:
    proc.kill()
    proc.wait(timeout=30)
    proc.stdout.close()


@pytest.mark.parametrize(
    ("argv", "locked"),
    [
        (("optimize", "--out", "{dir}/w.json"), "w.json"),
        (("optimize", "--out", "{dir}/w.json"), "w.checkpoint.npz"),
        (("reproduce", "--out", "{dir}/results"), "results"),
        (("compare-optimizers", "--out", "{dir}/cmp"), "cmp"),
    ],
)
def test_a_second_run_on_the_same_output_is_refused(capsys, tmp_path, argv, locked):
    holder = _hold_lock(tmp_path / locked)
    try:
        rc, out, err = run(capsys, *(a.format(dir=tmp_path) for a in argv))
        line = assert_one_error_line(rc, out, err, 1, f"another run (pid {holder.pid})")
        assert str(tmp_path / locked) in line
    finally:
        _stop(holder)
    assert not (tmp_path / "w.json").exists()  # nothing of the refused run's
    # the kernel released the dead holder's lock: the output is free again
    with output_lock(tmp_path / locked):
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) in ([], ["cmp"], ["results"])


def test_the_lock_is_removed_and_reentrant_across_runs(tmp_path):
    target = tmp_path / "w.json"
    with output_lock(target):
        assert (tmp_path / "w.json.lock").read_text().strip() == str(os.getpid())
        with pytest.raises(OutputLockedError) as info, output_lock(target):
            pass
        assert info.value.pid == os.getpid() and isinstance(info.value, OSError)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(OutputError, match="No such file"):
        with output_lock(tmp_path / "missing" / "w.json"):
            pass


# ================================================================== 6. leaks
_WRITER = """
import sys, time
from par4_pino._io import atomic_open
with atomic_open(sys.argv[1]) as fh:
    fh.write("x" * 1_000_000)
    fh.flush()
    print("writing", flush=True)
    time.sleep(120)
"""


def test_a_writer_killed_mid_write_is_cleaned_up_by_the_next(tmp_path):
    target = tmp_path / "out.csv"
    for _ in range(3):
        proc = subprocess.Popen(
            [sys.executable, "-c", _WRITER, str(target)], cwd=REPO, stdout=subprocess.PIPE
        )
        assert proc.stdout.readline().strip() == b"writing"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        proc.stdout.close()
    left = [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert len(left) == 1 and left[0].stat().st_size == 1_000_000  # each writer cleaned up
    foreign = tmp_path / ".out.csv.abcdefgh.tmp"  # not ours to judge: young, no pid
    foreign.write_text("y")
    atomic_write_text(target, "fresh\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.csv.abcdefgh.tmp", "out.csv"]
    old = time.time() - 2 * 24 * 3600
    os.utime(foreign, (old, old))  # a day old: stale whoever wrote it
    assert clean_stale_temporaries(tmp_path, ".out.csv.") == [foreign]
    assert target.read_text() == "fresh\n"


def test_a_running_writer_is_not_disturbed(tmp_path):
    target = tmp_path / "out.csv"
    proc = subprocess.Popen(
        [sys.executable, "-c", _WRITER, str(target)], cwd=REPO, stdout=subprocess.PIPE
    )
    try:
        assert proc.stdout.readline().strip() == b"writing"
        atomic_write_text(target, "other\n")
        assert len([p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]) == 1
    finally:
        proc.kill()
        proc.wait(timeout=30)
        proc.stdout.close()


def test_a_cli_run_killed_mid_write_is_cleaned_up_by_the_next(tmp_path):
    target = tmp_path / "cycle.csv"
    proc = python_child(
        *("-m", "par4_pino", "trajectory", "--dt", "1e-6", "--out", str(target)),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if any(p.name.endswith(".tmp") for p in tmp_path.iterdir()):
                break
            time.sleep(0.01)
        assert proc.poll() is None  # killed while writing
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    rc = main(["trajectory", "--duration", "0.1", "--dt", "0.01", "--out", str(target)])
    assert rc == 0
    assert [p.name for p in tmp_path.iterdir()] == ["cycle.csv"]


_COMPILER = """#!/bin/sh
if [ "$1" = "--version" ]; then echo "slowcc 1"; exit 0; fi
sleep 120
"""


def test_a_build_killed_mid_compile_is_cleaned_up_by_the_next(tmp_path):
    cc = tmp_path / "slowcc"
    cc.write_text(_COMPILER)
    cc.chmod(0o755)
    cache = tmp_path / "cache"
    child = (
        "import sys, casadi as ca\n"
        "from par4_pino.codegen import compile_functions\n"
        "x = ca.SX.sym('x', 2)\n"
        "compile_functions({'twice': ca.Function('twice', [x], [2 * x], ['x'], ['y'])},\n"
        "                  name='killed', cache_dir=sys.argv[1])\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", child, str(cache)],
        cwd=REPO,
        env={**os.environ, "CC": str(cc)},
        start_new_session=True,  # the compiler is its child: kill both
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if cache.is_dir() and any(p.name.endswith(".tmp") for p in cache.iterdir()):
                break
            time.sleep(0.01)
        assert proc.poll() is None
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    stale = [p for p in cache.iterdir() if p.name.endswith(".tmp")]
    assert len(stale) == 1 and stale[0].is_dir() and stale[0].name.startswith(".killed-")
    lib = compile_functions(
        {"twice": ca.Function("twice", [ca.SX.sym("x", 2)], [ca.SX.zeros(2)], ["x"], ["y"])},
        name="killed",
        cache_dir=cache,
    )
    assert lib.compiled and lib.origin == "compiled now"
    assert not [p for p in cache.iterdir() if p.name.endswith(".tmp")]
