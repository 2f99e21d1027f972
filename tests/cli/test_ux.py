"""What a user meets (issue 19): finite outputs, result formats, run files, staged outputs,
codegen's names and stale files, first-run progress, and the small items.

Runs of a plant are short (0.1 s cycles, a small initial error) and marked slow where they
take more than a few seconds.
"""

from __future__ import annotations

import fcntl
import io
import json
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from par4_pino.cli import main
from par4_pino.cli._core import (
    REGISTRY,
    FiniteGate,
    NonFiniteOutputError,
    check_printable,
    command,
    fmt_num,
    fmt_vec,
)
from par4_pino.errors import InvalidInputError, InvalidTypeError, Par4Error


def run(capsys, *argv) -> tuple[int, str, str]:
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


# ---------------------------------------------------------------------------------- finite
@pytest.mark.parametrize(
    "text", ["nan", "x = nan", "(1, -inf)", "inf s", "NaN", "Infinity", "[1.0, +inf]", "a,nan\n"]
)
def test_the_gate_finds_non_finite_numbers(text):
    with pytest.raises(NonFiniteOutputError, match="non-finite"):
        check_printable(text)


@pytest.mark.parametrize(
    "text",
    ["info", "infinite", "nano", "/tmp/inf/x.csv", "nan.csv", "run-nan", "n/a", "not converged"],
)
def test_the_gate_passes_words_and_paths(text):
    assert check_printable(text) == text


def test_fmt_num_missing_only_where_asked():
    assert fmt_num(float("nan"), "8.4f", "n/a") == "     n/a"
    assert fmt_num(None, ".3g", "not converged") == "not converged"
    assert fmt_num(1.5, "8.4f", "n/a") == "  1.5000"
    assert fmt_num(float("nan"), "8.4f") == "     nan"  # not hidden: the gate refuses it
    assert fmt_vec([1.0, float("inf")], ".2f", "n/a") == "(1.00, n/a)"


def test_finite_gate_holds_output_until_flush():
    sink = io.StringIO()
    gate = FiniteGate(sink)
    gate.write("a = 1\n")
    assert sink.getvalue() == ""
    gate.flush()
    assert sink.getvalue() == "a = 1\n"
    gate.write("b = nan\n")
    with pytest.raises(NonFiniteOutputError):
        gate.flush()
    assert sink.getvalue() == "a = 1\n"  # nothing of the refused text


@pytest.fixture
def nan_command():
    """A throw-away command that prints a NaN (as a buggy command would)."""

    @command("ux-test-nan")
    def _nan(args, ctx):
        """Print a NaN."""
        ctx.stdout.write(f"figure = {float('nan')}\n")
        return 0

    yield
    del REGISTRY["ux-test-nan"]


def test_a_command_about_to_print_nan_fails(nan_command, capsys):
    rc, out, err = run(capsys, "ux-test-nan")
    assert rc == 1 and out == ""
    assert err.count("\n") == 1 and err.startswith("par4: error: the output would hold")


# ---------------------------------------------------------------------------------- results
@pytest.fixture(scope="module")
def result():
    from par4_pino.simulation import SimulationSettings, simulate
    from par4_pino.trajectory import PickAndPlaceSpec

    return simulate(
        "tfpd",
        trajectory=PickAndPlaceSpec(duration=0.1, dt=1e-3),
        settings=SimulationSettings(initial_offset=0.01),
    )


def test_csv_result_round_trips_exactly_with_units(result, tmp_path):
    from par4_pino.simulation import SimulationResult
    from par4_pino.simulation.result import ARRAYS, UNITS

    path = result.save(tmp_path / "run.csv")
    header = path.read_text().splitlines()[0].split(",")
    assert header[:3] == ["t [s]", "theta1 [rad]", "theta2 [rad]"]
    assert "tau4 [N m]" in header and "kd1 [N m s/rad]" in header
    assert len(path.read_text().splitlines()) == len(result.t) + 1  # one row per sample
    back = SimulationResult.load(path)
    for k in ARRAYS:
        np.testing.assert_array_equal(getattr(back, k), getattr(result, k), err_msg=k)
    assert set(UNITS) == set(ARRAYS)
    assert back.controller["name"] == "unknown"  # no run file beside it
    (tmp_path / "run.csv.settings.toml").write_text('controller = "tfpd"\nplant = "simplified"\n')
    assert SimulationResult.load(path).name == "tfpd/simplified"


def test_npz_result_round_trips(result, tmp_path):
    from par4_pino.simulation import SimulationResult

    back = SimulationResult.load(result.save(tmp_path / "run.npz"))
    np.testing.assert_array_equal(back.tau, result.tau)
    assert back.settings == result.settings


@pytest.mark.parametrize("name", ["run.h5", "run.txt", "run", "run.NPZX"])
def test_unknown_result_formats_are_refused(result, tmp_path, name):
    from par4_pino.simulation.result import ResultFormatError

    with pytest.raises(ResultFormatError, match="unknown result format") as info:
        result.save(tmp_path / name)
    assert isinstance(info.value, ValueError) and isinstance(info.value, Par4Error)
    assert list(tmp_path.iterdir()) == []


def test_parquet_without_pyarrow_names_the_extra(result, tmp_path):
    pytest.importorskip("pandas")
    try:
        import pyarrow  # noqa: F401

        pytest.skip("pyarrow is installed")
    except ImportError:
        pass
    from par4_pino.errors import MissingDependencyError

    with pytest.raises(MissingDependencyError, match=r"par4_pino\[dataframe\]") as info:
        result.save(tmp_path / "run.parquet")
    assert isinstance(info.value, ImportError)
    assert list(tmp_path.iterdir()) == []


def test_parquet_round_trip(result, tmp_path):
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    frame = pd.read_parquet(result.save(tmp_path / "run.parquet"))
    np.testing.assert_array_equal(frame["theta3 [rad]"].to_numpy(), result.theta[:, 2])


def test_to_dataframe(result):
    pytest.importorskip("pandas")
    frame = result.to_dataframe()
    assert len(frame) == len(result.t)
    np.testing.assert_array_equal(frame["t [s]"].to_numpy(), result.t)
    np.testing.assert_array_equal(frame["tau2 [N m]"].to_numpy(), result.tau[:, 1])
    assert frame.attrs["controller"]["name"] == "tfpd"


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("a,b\n1,2\n3,4\n", "no column 't [s]'"),
        ("", "rows"),
        ("\xff\xfe", "not a simulation result CSV"),
    ],
)
def test_a_csv_that_is_not_a_result_says_so(tmp_path, text, fragment):
    from par4_pino.simulation import SimulationResult
    from par4_pino.simulation.result import ResultFormatError

    path = tmp_path / "x.csv"
    path.write_bytes(text.encode("latin-1"))
    with pytest.raises(ResultFormatError, match="not a simulation result CSV") as info:
        SimulationResult.load(path)
    assert fragment in str(info.value) and "allow_pickle" not in str(info.value)


def test_load_names_what_it_reads(tmp_path):
    from par4_pino.simulation import SimulationResult

    with pytest.raises(ValueError, match=r"read from \.npz or \.csv"):
        SimulationResult.load(tmp_path / "x.h5")


# ---------------------------------------------------------------------------------- run files
def test_run_file_round_trips(tmp_path):
    from par4_pino.cli.runconfig import dumps, load_run_config

    (tmp_path / "robot.toml").write_text("")
    values = {
        "robot": str((tmp_path / "robot.toml").resolve()),
        "controller": "ctc",
        "plant": "complete",
        "duration": 0.25,
        "kp": 1234.5,
        "torque_limit": 80.0,
        "start": (-0.1, 0.0, -0.45),
        "dt": 5e-4,
        "widths": None,  # left out
    }
    path = tmp_path / "run.toml"
    path.write_text(dumps(values, "simulate", header="a test"))
    back = load_run_config(path, "simulate")
    assert back == {k: v for k, v in values.items() if v is not None}


def test_run_file_paths_are_relative_to_it(tmp_path):
    from par4_pino.cli.runconfig import load_run_config

    (tmp_path / "sub").mkdir()
    path = tmp_path / "sub" / "run.toml"
    path.write_text('robot = "r.toml"\nwidths = "../w.json"\nmodel = "ident.JSON"\n')
    got = load_run_config(path, "simulate")
    assert got["robot"] == str((tmp_path / "sub" / "r.toml").resolve())
    assert got["widths"] == str((tmp_path / "w.json").resolve())
    assert got["model"] == str((tmp_path / "sub" / "ident.JSON").resolve())


@pytest.mark.parametrize(
    ("command_name", "text", "key", "fragment"),
    [
        ("simulate", "speed = 1\n", "speed", "unknown key"),
        ("simulate", "iterations = 3\n", "iterations", "does not apply to 'par4 simulate'"),
        ("optimize", "[gains]\nkp = 1.0\n", "gains.kp", "does not apply to 'par4 optimize'"),
        ("simulate", '[gains]\nkp = "high"\n', "gains.kp", "expected a number, got 'high'"),
        ("simulate", "[gains]\nkd = true\n", "gains.kd", "expected a number"),
        ("simulate", "[gains]\nkd = -1.0\n", "gains.kd", "must not be negative"),
        ("simulate", "duration = nan\n", "duration", "must be finite"),
        ("simulate", "duration = -1.0\n", "duration", "duration must be positive"),
        ("simulate", "[limits]\ntorque = 0.0\n", "limits.torque", "torque_limit must be positive"),
        ("simulate", 'controller = "pid"\n', "controller", "unknown controller 'pid'"),
        ("simulate", 'plant = "real"\n', "plant", "choose one of simplified, complete"),
        ("optimize", 'plant = "pinocchio"\n', "plant", "unknown plant 'pinocchio'"),
        ("simulate", 'model = "exactish"\n', "model", "unknown model"),
        ("simulate", "[trajectory]\nstart = [0.0, 0.0]\n", "trajectory.start", "3 numbers"),
        ("simulate", "gains = 3\n", "gains", "expected a table [gains]"),
        ("simulate", "[trajectory]\ndt = 0.3\n", "trajectory.dt", "must divide"),
        ("optimize", "bats = 0\n", "bats", "must be at least 1"),
        ("optimize", "iterations = 1.5\n", "iterations", "expected an integer"),
        ("simulate", "robot = \n", "<run file>", "not valid TOML"),
    ],
)
def test_run_file_errors_name_the_key(tmp_path, command_name, text, key, fragment):
    from par4_pino.cli.runconfig import RunConfigError, load_run_config

    path = tmp_path / "run.toml"
    path.write_text(text)
    with pytest.raises((RunConfigError, ValueError)) as info:
        load_run_config(path, command_name)
    message = str(info.value)
    assert f"'{key}'" in message and str(path) in message and fragment in message, message
    assert isinstance(info.value, Par4Error) and "\n" not in message


def test_run_file_error_through_the_cli(tmp_path, capsys):
    (tmp_path / "run.toml").write_text('[gains]\nkp = "high"\n')
    rc, out, err = run(capsys, "simulate", "--config", tmp_path / "run.toml")
    assert rc == 1 and out == ""
    assert err == (
        f"par4: error: run file key 'gains.kp' in {tmp_path / 'run.toml'}: "
        "expected a number, got 'high'\n"
    )


@pytest.mark.slow
def test_simulate_config_flags_override_and_settings_beside_the_result(tmp_path, capsys):
    from par4_pino.cli.runconfig import load_run_config

    (tmp_path / "run.toml").write_text(
        'controller = "tfpd"\nduration = 0.1\ninitial_error = 0.01\n'
        "[gains]\nkp = 15000.0\nkd = 150.0\n[limits]\ntorque = 90.0\n[trajectory]\ndt = 1e-3\n"
    )
    out_file = tmp_path / "r.csv"
    rc, out, err = run(
        capsys,
        *("simulate", "--config", tmp_path / "run.toml", "--kp", "21000"),
        *("--engine", "compiled", "--out", out_file, "--json"),
    )
    assert rc == 0, err
    data = json.loads(out)
    s = data["settings"]
    assert s["kp"] == 21000.0 and s["kd"] == 150.0  # the flag over the file
    assert (s["controller"], s["duration"], s["torque_limit"], s["dt"]) == ("tfpd", 0.1, 90.0, 1e-3)
    assert s["initial_error"] == 0.01 and s["engine"] == "compiled" and s["plant"] == "simplified"
    assert data["units"]["torque_limit"] == "N m" and data["units"]["kp"] == "N m/rad"  # TFPD
    assert data["samples"] == 101
    assert data["metrics"]["controller_us_per_step"] is None  # not measured: null, not NaN
    assert data["controller"]["kp"] == [21000.0] * 4
    resolved = load_run_config(Path(f"{out_file}.settings.toml"), "simulate")
    assert resolved["kp"] == 21000.0 and resolved["torque_limit"] == 90.0
    header = out_file.read_text().splitlines()[0]
    assert header.startswith("t [s],theta1 [rad]")


@pytest.mark.slow
def test_simulate_text_says_na_and_not_converged(tmp_path, capsys):
    rc, out, err = run(
        capsys,
        *("simulate", "--controller", "tfpd", "--duration", "0.1", "--initial-error", "0.01"),
        *("--engine", "compiled"),
    )
    assert rc == 0, err
    assert "nan" not in out.lower().replace("n/a", "")
    assert "controller cost [us/step]" in out and "n/a (not measured by the compiled engine)" in out
    first = out.splitlines()[0]
    for fragment in ("compiled engine", "T = 0.1 s", "torque limit 100 N m", "initial error"):
        assert fragment in first


def test_simulate_refuses_an_unknown_format_before_the_run(tmp_path, capsys):
    t0 = time.perf_counter()
    rc, out, err = run(capsys, "simulate", "--out", tmp_path / "res.xlsx")
    assert rc == 2 and "unknown result format '.xlsx'" in err and ".csv" in err
    assert time.perf_counter() - t0 < 30  # refused, not run (a run is ~4 s; generous bound)
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------- outputs
def test_staged_output_dir_appears_only_on_success(tmp_path):
    from par4_pino._io import staged_output_dir

    target = tmp_path / "a" / "b"
    with pytest.raises(RuntimeError), staged_output_dir(target) as stage:
        (stage / "x.txt").write_text("half")
        raise RuntimeError("the work failed")
    assert list(tmp_path.iterdir()) == []  # neither b, nor a, nor a temporary
    with staged_output_dir(target) as stage:
        (stage / "x.txt").write_text("1")
        (stage / "sub").mkdir()
        (stage / "sub" / "y.txt").write_text("2")
        assert not target.exists()
    assert (target / "x.txt").read_text() == "1" and (target / "sub" / "y.txt").read_text() == "2"
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["b"]
    (target / "mine.txt").write_text("kept")
    with staged_output_dir(target) as stage:
        (stage / "x.txt").write_text("new")
    assert (target / "x.txt").read_text() == "new" and (target / "mine.txt").read_text() == "kept"
    assert (target / "sub" / "y.txt").read_text() == "2"


def test_staged_output_dir_refuses_a_file(tmp_path):
    from par4_pino._io import staged_output_dir
    from par4_pino.errors import OutputError

    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match="not a directory"):
        with staged_output_dir(tmp_path / "f"):
            pass
    with pytest.raises(OutputError, match=r"f is not a directory"):  # at once, before the work
        with staged_output_dir(tmp_path / "f" / "sub" / "out"):
            raise AssertionError("not reached")
    assert [p.name for p in tmp_path.iterdir()] == ["f"]


def test_urdf_into_a_new_directory(tmp_path, capsys):
    rc, out, err = run(capsys, "urdf", tmp_path / "new" / "dir")
    assert rc == 0, err
    names = sorted(p.name for p in (tmp_path / "new" / "dir").iterdir())
    assert names == ["par4_pino.closures.json", "par4_pino.urdf", "par4_pino_lumped.urdf"]
    assert sorted(p.name for p in (tmp_path / "new").iterdir()) == ["dir"]  # no temporary left
    assert (tmp_path / "new" / "dir").stat().st_mode & 0o777 != 0o700  # as mkdir makes it


# ---------------------------------------------------------------------------------- codegen
@pytest.mark.parametrize(
    ("name", "fragment"),
    [
        ("main", "main.c"),
        ("int", "C keyword"),
        ("while", "C keyword"),
        ("math", "<math.h>"),
        ("stdio", "<stdio.h>"),
        ("m", "system library"),
        ("rt", "system library"),
        ("pthread", "<pthread.h>"),
        ("printf", "C library function"),
        ("malloc", "C library function"),
        ("casadi_model", "CasADi"),
        ("9lives", "starting with a letter"),
        ("my-lib", "letters, digits"),
        ("_x", "starting with a letter"),
    ],
)
def test_codegen_name_refused(name, fragment, tmp_path, capsys):
    from par4_pino.codegen import LibraryNameError, check_library_name

    with pytest.raises(LibraryNameError, match="is not valid") as info:
        check_library_name(name)
    assert fragment in str(info.value) and isinstance(info.value, ValueError)
    rc, out, err = run(capsys, "codegen", tmp_path / "out", "--name", name)
    assert rc == 2 and out == "" and err.count("\n") == 1 and fragment in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["par4_model", "robot", "mainly", "main2", "Math", "cosine"])
def test_codegen_names_accepted(name):
    from par4_pino.codegen import check_library_name

    assert check_library_name(name) == name


def _fake_export(directory: Path, name: str) -> None:
    from par4_pino.codegen.export import build_products, export_files

    directory.mkdir(parents=True, exist_ok=True)
    for f in (*export_files(name), *build_products(name)):
        (directory / f).write_text("old")
    readme = f"{name}: C code generated by CasADi 3.7 (par4_pino.codegen.export_c_library)\n"
    (directory / "README.txt").write_text(readme)


def test_codegen_plan_removes_an_earlier_exports_files(tmp_path):
    from par4_pino.cli.dynamics import _codegen_plan

    _fake_export(tmp_path / "d", "foo")
    (tmp_path / "d" / "main.c").write_text("the user's")
    earlier, stale = _codegen_plan(tmp_path / "d", "bar", force=False)
    assert earlier == "foo"
    assert stale == ["foo.c", "foo.h", "foo.o", "libfoo.a", "libfoo.so"]  # not main.c
    earlier, stale = _codegen_plan(tmp_path / "d", "foo", force=False)
    assert earlier == "foo" and stale == ["foo.o", "libfoo.a", "libfoo.so"]  # outdated builds


def test_codegen_plan_refuses_foreign_files_without_force(tmp_path):
    from par4_pino.cli._core import UsageError
    from par4_pino.cli.dynamics import _codegen_plan

    (tmp_path / "Makefile").write_text("all:\n")
    with pytest.raises(UsageError, match=r"holds Makefile, not of an earlier .*--force"):
        _codegen_plan(tmp_path, "foo", force=False)
    assert _codegen_plan(tmp_path, "foo", force=True) == (None, [])
    (tmp_path / "Makefile").unlink()
    (tmp_path / "notes.txt").write_text("other files are fine")
    assert _codegen_plan(tmp_path, "foo", force=False) == (None, [])


@pytest.mark.slow
def test_codegen_into_an_earlier_export(tmp_path, capsys):
    out = tmp_path / "lib"
    rc, _, err = run(capsys, "codegen", out, "--name", "foo")
    assert rc == 0, err
    (out / "libfoo.so").write_text("built from foo.c")
    (out / "main.c").write_text("the user's program")
    rc, stdout, err = run(capsys, "codegen", out, "--name", "bar", "--json")
    assert rc == 0, err
    assert "replaced the earlier export 'foo'" in err and "libfoo.so" in err
    names = sorted(p.name for p in out.iterdir())
    assert names == ["Makefile", "README.txt", "bar.c", "bar.h", "build.sh", "main.c"]
    data = json.loads(stdout)
    assert data["replaced_export"] == "foo" and "foo.c" in data["removed"]
    assert (out / "README.txt").read_text().startswith("bar: C code generated by CasADi")


# ---------------------------------------------------------------------------------- plot, view
@pytest.mark.slow
def test_plot_a_saved_csv(result, tmp_path, capsys):
    from par4_pino.analysis.figures import PNG_SIGNATURE
    from par4_pino.analysis.run_figures import RUN_FIGURES

    saved = result.save(tmp_path / "run.csv")
    rc, out, err = run(capsys, "plot", saved, "--out", tmp_path / "figs")
    assert rc == 0, err
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == sorted(RUN_FIGURES)
    for name in RUN_FIGURES:
        assert (tmp_path / "figs" / name).read_bytes()[:8] == PNG_SIGNATURE
    assert out.splitlines() == [str(tmp_path / "figs" / n) for n in RUN_FIGURES]


def test_end_effector_path_is_the_reference_for_a_perfect_run(result):
    """FK of θ_d gives the cycle's χ (the IK that made θ_d inverted: an oracle)."""
    from dataclasses import replace

    from par4_pino import Robot
    from par4_pino.analysis.run_figures import end_effector_path
    from par4_pino.trajectory import PickAndPlaceSpec

    robot = Robot.default()
    perfect = replace(result, theta=result.theta_d)
    t, chi, chi_d = end_effector_path(perfect, robot, samples=11)
    tr = robot.trajectory(PickAndPlaceSpec(duration=0.1, dt=1e-3))
    k = np.searchsorted(tr.t, t)
    np.testing.assert_allclose(chi_d, tr.chi[k], atol=1e-9)  # FK tolerance, far below 1 um
    np.testing.assert_allclose(chi, chi_d, atol=1e-9)


# ---------------------------------------------------------------------------------- first run
def test_a_process_waiting_on_a_build_lock_says_so(tmp_path, capfd):
    from par4_pino.codegen.cache import Artefact, cached_build

    art = Artefact.at(tmp_path, "thing", "k")
    held = open(art.lock, "w")  # noqa: SIM115 - held across the thread below
    fcntl.flock(held, fcntl.LOCK_EX)
    built = {}

    def build(scratch: Path):
        p = scratch / "thing"
        p.write_text("x")
        return p, {"key": "k"}

    def load():
        return (art.path.read_text(), "") if art.path.exists() else (None, "missing")

    def work():
        built["value"] = cached_build(art, load, build, what="the test artefact")

    thread = threading.Thread(target=work)
    thread.start()
    time.sleep(0.5)
    fcntl.flock(held, fcntl.LOCK_UN)
    held.close()
    thread.join(timeout=30)
    assert built["value"] == "x"
    err = capfd.readouterr().err
    assert "waiting for another process building the test artefact" in err
    assert "done in 0:0" in err  # how long it waited


def test_a_quick_step_shows_no_progress(capfd):
    from par4_pino.codegen.toolchain import progress

    with progress("par4_pino: compiling x", delay=30.0):
        pass
    assert capfd.readouterr().err == ""
    with progress("par4_pino: compiling y"):
        pass
    err = capfd.readouterr().err
    assert "compiling y" in err and "done in" in err


# ---------------------------------------------------------------------------------- small
def test_dir_has_no_annotations():
    import par4_pino

    assert "annotations" not in dir(par4_pino)


def test_api_errors_at_their_source():
    import par4_pino
    from par4_pino import Robot

    robot = Robot.default()
    with pytest.raises(
        InvalidTypeError, match=r"expected a Trajectory .*ndarray of shape \(10, 4\)"
    ):
        robot.feedforward(np.zeros((10, 4)))
    assert issubclass(InvalidTypeError, TypeError) and issubclass(InvalidTypeError, Par4Error)
    with pytest.raises(InvalidInputError, match=r"chi must be finite, got nan at index \(0,\)"):
        robot.inverse_kinematics(np.array([np.nan, 0.0, -0.45, 0.0]))
    with pytest.raises(InvalidInputError, match="duration must be positive"):
        robot.trajectory(duration=-1)
    with pytest.raises(InvalidInputError, match="unknown controller 'foo'"):
        par4_pino.simulate("foo")
    assert issubclass(InvalidInputError, ValueError)


def test_quiet_silences_commentary(tmp_path, capsys):
    rc, out, err = run(
        capsys,
        "--quiet",
        "trajectory",
        "--duration",
        "0.1",
        "--dt",
        "0.01",
        "--out",
        tmp_path / "t.csv",
    )
    assert rc == 0 and err == "" and out == ""
    rc, out, err = run(
        capsys, "trajectory", "--duration", "0.1", "--dt", "0.01", "--out", tmp_path / "t.csv"
    )
    assert rc == 0 and "wrote 11 samples" in err


def test_table3_csv_has_units_and_no_nan(result):
    import csv

    from par4_pino.analysis.comparison import TABLE_UNITS, ControllerComparison

    comparison = ControllerComparison({("TFPD", "simplified"): result})
    text = comparison.table_csv()
    rows = list(csv.DictReader(io.StringIO(text)))
    assert set(TABLE_UNITS) | {"controller", "plant"} == set(comparison.rows()[0])
    assert "mean_e1 [1e-3 rad]" in rows[0] and "peak_torque [N m]" in rows[0]
    m = result.metrics()
    assert float(rows[0]["mean_e2 [1e-3 rad]"]) == 1e3 * m.mean_error[1]
    assert not np.isfinite(m.convergence_time).all()  # this short run never converges...
    assert rows[0]["conv_time_max [s]"] == ""  # ...said as an empty cell
    assert "nan" not in text.lower()
    if not np.isfinite(m.convergence_time[1]):
        assert "not converged" in comparison.table_markdown()
    assert "nan" not in comparison.table_markdown().lower()


@pytest.fixture
def nan_note_command():
    """A throw-away command whose commentary holds a NaN."""

    @command("ux-test-nan-note")
    def _nan(args, ctx):
        """Say a NaN."""
        ctx.note(f"best objective {float('nan')}")
        ctx.stdout.write("done\n")
        return 0

    yield
    del REGISTRY["ux-test-nan-note"]


def test_a_note_with_nan_fails_the_command(nan_note_command, capsys):
    rc, out, err = run(capsys, "ux-test-nan-note")
    assert rc == 1 and out == ""  # stdout's report is not printed
    lines = err.splitlines()
    assert lines[0] == "par4: best objective nan"  # said, as it is...
    assert lines[1].startswith("par4: error: the output would hold the non-finite number")


@pytest.mark.slow
def test_optimize_config_reaches_the_objective(tmp_path, capsys):
    from par4_pino.cli.runconfig import load_run_config

    (tmp_path / "run.toml").write_text(
        "iterations = 1\nbats = 2\nduration = 0.2\ninitial_error = 0.01\n[limits]\ntorque = 90.0\n"
    )
    out = tmp_path / "w.json"
    rc, _, err = run(
        capsys, "--quiet", "optimize", "--config", tmp_path / "run.toml", "--bats", "3",
        "--out", out,
    )  # fmt: skip
    assert rc == 0, err
    doc = json.loads(out.read_text())
    definition = doc["objective_definition"]
    assert definition["trajectory"] == {"duration": 0.2}
    assert definition["settings"] == {"torque_limit": 90.0, "initial_offset": 0.01}
    assert doc["n_evaluations"] == 6  # 3 bats (the flag over the file's 2) x (1 + 1)
    resolved = load_run_config(Path(f"{out}.settings.toml"), "optimize")
    assert resolved["bats"] == 3 and resolved["torque_limit"] == 90.0
    assert resolved["duration"] == 0.2 and resolved["objective"] == "max_after"


def test_quiet_silences_build_progress(capfd):
    from par4_pino._progress import quiet
    from par4_pino.codegen.toolchain import progress

    with quiet(), progress("par4_pino: compiling z"):
        pass
    assert capfd.readouterr().err == ""
