"""A hostile user's tour, as a table: bad inputs and faults through the CLI and the API.

Every CLI row asserts the failure contract: the given exit status, no traceback, and for a
failure one ``par4: error:`` line on stderr naming the problem and nothing on stdout; for a
success no NaN or inf in the output. Every API row asserts the specific exception and a
one-line message naming the problem. Every row runs in an empty directory and leaves no file
behind, there or among its inputs.
"""

from __future__ import annotations

import json
import os
import re
import socket
import threading
from pathlib import Path

import numpy as np
import pytest

from par4_pino import errors
from par4_pino.cli import main
from par4_pino.optimisation import OptimisationInputError, SchedulerError
from par4_pino.optimisation.checkpoint import CheckpointError
from par4_pino.params.robot import DEFAULT_ROBOT_FILE, HOME_POSE

DEFAULT_TEXT = DEFAULT_ROBOT_FILE.read_text(encoding="utf-8")


def _robot(old: str, new: str) -> str:
    assert old in DEFAULT_TEXT, old
    return DEFAULT_TEXT.replace(old, new)


#: name -> bytes of a hostile input file.
FILES: dict[str, bytes] = {
    "utf16.toml": DEFAULT_TEXT.encode("utf-16"),
    "utf16le.toml": DEFAULT_TEXT.encode("utf-16-le"),
    "utf32.toml": DEFAULT_TEXT.encode("utf-32"),
    "latin1.toml": DEFAULT_TEXT.replace("default", "défault").encode("latin-1"),
    "binary.toml": bytes(range(256)) * 4,
    "nested.toml": ("x = " + "[" * 50_000 + "]" * 50_000).encode(),
    "syntax.toml": _robot("rod_mass = 0.421", "rod_mass = = 0.421").encode(),
    "empty.toml": b"",
    "huge_len.toml": _robot("rod_length = 0.550", "rod_length = 1e300").encode(),
    "bigint.toml": _robot("rod_length = 0.550", "rod_length = 1" + "0" * 400).encode(),
    "inf_len.toml": _robot("rod_length = 0.550", "rod_length = inf").encode(),
    "nan_mass.toml": _robot("rod_mass = 0.421", "rod_mass = nan").encode(),
    "neg_mass.toml": _robot("rod_mass = 0.421", "rod_mass = -0.421").encode(),
    "str_mass.toml": _robot("rod_mass = 0.421", 'rod_mass = "heavy"').encode(),
    "huge_mass.toml": _robot("rod_mass = 0.421", "rod_mass = 1e300").encode(),
    "tiny_lead.toml": _robot("screw_lead = 0.040", "screw_lead = 1e-300").encode(),
    "zero_lead.toml": _robot("screw_lead = 0.040", "screw_lead = 0.0").encode(),
    "mm.toml": _robot("inner_length = 0.300", "inner_length = 300.0")
    .replace("rod_length = 0.550", "rod_length = 550.0")
    .encode(),
    "tiny_arms.toml": _robot("inner_length = 0.300", "inner_length = 0.01")
    .replace("rod_length = 0.550", "rod_length = 0.01")
    .encode(),
    "neg_offset.toml": _robot("height_offset = 0.050", "height_offset = -0.05").encode(),
    "big_offset.toml": _robot("height_offset = 0.050", "height_offset = 0.6").encode(),
    "unknown.toml": (DEFAULT_TEXT + "\n[extra]\nspeed = 1\n").encode(),
    "three_limbs.toml": _robot(
        "alpha_deg = [-15.0, 15.0, -15.0, 15.0]", "alpha_deg = [-15.0, 15.0, -15.0]"
    ).encode(),
    "lifted_base.toml": _robot("[0.280, 0.114, 0.0]", "[0.280, 0.114, 0.1]").encode(),
    "robot_copy.toml": DEFAULT_TEXT.encode(),
    "w_utf16.json": json.dumps({"widths": [0.1] * 21}).encode("utf-16"),
    "w_latin1.json": json.dumps(
        {"note": "défaut", "widths": [0.1] * 21}, ensure_ascii=False
    ).encode("latin-1"),
    "w_nested.json": ("[" * 100_000 + "]" * 100_000).encode(),
    "w_short.json": json.dumps([0.1] * 5).encode(),
    "w_nan.json": b"[" + b", ".join([b"0.1"] * 20 + [b"NaN"]) + b"]",
    "w_huge.json": b"[" + b", ".join([b"0.1"] * 20 + [b"1e400"]) + b"]",
    "w_neg.json": json.dumps([0.1] * 20 + [-0.1]).encode(),
    "w_str.json": json.dumps([0.1] * 20 + ["wide"]).encode(),
    "w_notjson.json": b"widths: 0.1",
    "w_empty.json": b"",
    "w_object.json": json.dumps({"kind": "par4_pino widths"}).encode(),
    "afile": b"not a directory\n",
}


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, robot) -> dict[str, str]:
    """Every hostile file, the motion data of ``par4 identify``, a directory, a path that
    does not exist."""
    d = tmp_path_factory.mktemp("hostile-inputs")
    paths = {}
    for name, data in FILES.items():
        (d / name).write_bytes(data)
        paths[name.replace(".", "_")] = str(d / name)
    for name, (header, rows) in _identify_files(robot).items():
        _csv(d / name, header, rows)
        paths[name.replace(".", "_")] = str(d / name)
    (d / "adir").mkdir()
    paths["adir"] = str(d / "adir")
    paths["missing"] = str(d / "missing.toml")
    paths["root"] = str(d)
    return paths


@pytest.fixture(scope="module")
def silent():
    """A TCP listener that accepts and never speaks (not a Dask scheduler)."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(16)
    sock.settimeout(0.1)
    conns, stop = [], threading.Event()

    def accept():
        while not stop.is_set():
            try:
                conns.append(sock.accept()[0])
            except TimeoutError:
                continue
            except OSError:
                return

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    yield f"tcp://127.0.0.1:{sock.getsockname()[1]}"
    stop.set()
    sock.close()
    for c in conns:
        c.close()
    thread.join(timeout=10)


def snapshot(root: Path) -> dict[str, int]:
    return {str(p.relative_to(root)): p.stat().st_size for p in sorted(root.rglob("*"))}


H = "1.7976072384939395 1.2047913874993535 -1.343985413089564 -1.9368012640013567"  # IK(home)
#: IK(home) [rad] as the argv words {t1} ... {t4} of the cases.
HOME_THETA = dict(zip(("t1", "t2", "t3", "t4"), H.split(), strict=True))

#: (argv, exit status, fragment of the error line; for status 0, of stdout).
CLI_CASES: list[tuple[str, int, str]] = [
    # ---- ik: poses
    ("ik 0 0 nan 0", 2, "argument Z: must be a finite number"),
    ("ik 0 0 -inf 0", 2, "must be a finite number"),
    ("ik 0 0 1e309 0", 2, "must be a finite number"),
    ("ik 0 zero -0.45 0", 2, "not a number: 'zero'"),
    ("ik 0 0 -0.45", 2, "required: PHI"),
    ("ik 1 0 -0.45 0", 1, "limb 1 cannot reach pose"),
    ("ik 1e300 0 -0.45 0", 1, "cannot reach pose"),
    ("ik 0 0 0.45 0", 1, "('platform above the base')"),
    ("ik 0 0 0 0", 1, "('platform above the base')"),
    ("ik 0 0 -0.45 -20", 1, "('sub-platforms too close')"),
    ("ik 0 0 -0.45 1e300", 1, "('screw beyond its travel')"),
    ("ik --degrees 0 0 -0.45 1e6", 1, "('screw beyond its travel')"),
    # ---- fk: joint angles
    ("fk 0 0 0 0", 1, "interference, sub-platforms too close"),
    ("fk 1e300 1e300 1e300 1e300", 1, "interference, sub-platforms too close"),
    ("fk 3 0 3 0", 1, "assembly mode 'platform above the base'"),
    ("fk {t1} {t2} {t3} {t4} --guess 0 0 0.45 0", 1, "assembly mode 'platform above the base'"),
    ("fk 0 1e300 0 0", 1, "forward kinematics did not converge"),
    ("fk nan 0 0 0", 2, "argument T1: must be a finite number"),
    ("fk {t1} {t2} {t3} {t4} --guess 0 0 nan 0", 2, "argument --guess"),
    ("fk 0.1 0.2 0.3", 2, "required: T4"),
    # ---- trajectory and feedforward: bounded, reachable
    ("trajectory --dt 1e-9", 2, "limit of 1000000 (MAX_SAMPLES)"),
    ("trajectory --duration 1e5", 2, "limit of 1000000 (MAX_SAMPLES)"),
    ("trajectory --duration 1e300 --dt 1e-300", 2, "limit of 1000000"),
    ("trajectory --dt 0", 2, "dt must be in"),
    ("trajectory --dt 0.3", 2, "must divide duration"),
    ("trajectory --duration -1", 2, "duration must be positive"),
    ("trajectory --lift 1.0", 1, "limb 3 cannot reach"),
    ("trajectory --start 0 0 0.1", 1, "('platform above the base')"),
    ("trajectory --phi0 100 --rotation 0", 1, "('screw beyond its travel')"),
    ("trajectory --rotation 1e3", 1, "limb 3 cannot reach"),
    ("trajectory --end 0 0 1e300", 1, "at t = "),
    ("trajectory --out {adir}", 1, "is a directory"),
    ("trajectory --out {afile}/x.csv", 1, "Not a directory"),
    ("trajectory --out nowhere/x.csv", 1, "No such file or directory"),
    ("feedforward --duration 1e5", 2, "MAX_SAMPLES"),
    ("--robot {huge_mass_toml} feedforward", 1, "must be at most 1e+06"),
    ("--robot {tiny_lead_toml} feedforward --json", 1, "must be at least 1e-09"),
    # ---- robot files
    ("--robot {utf16_toml} info", 1, "is UTF-16 text; save it as UTF-8"),
    ("--robot {utf16le_toml} info", 1, "NUL bytes"),
    ("--robot {utf32_toml} info", 1, "is UTF-32 text"),
    ("--robot {latin1_toml} info", 1, "not UTF-8 text (byte 0xe9"),
    ("--robot {binary_toml} info", 1, "not UTF-8 text"),
    ("--robot {nested_toml} info", 1, "nested too deeply"),
    ("--robot {syntax_toml} info", 1, "not valid TOML"),
    ("--robot {empty_toml} info", 1, "parameter 'name'"),
    ("--robot {huge_len_toml} ik 0 0 -0.45 0", 1, "'arms.rod_length'"),
    ("--robot {bigint_toml} ik 0 0 -0.45 0", 1, "must be finite"),
    ("--robot {inf_len_toml} info", 1, "must be finite, got inf"),
    ("--robot {nan_mass_toml} info", 1, "'arms.rod_mass'"),
    ("--robot {neg_mass_toml} info", 1, "must be positive"),
    ("--robot {str_mass_toml} info", 1, "expected a number, got 'heavy'"),
    ("--robot {zero_lead_toml} info", 1, "'platform.screw_lead'"),
    ("--robot {mm_toml} trajectory", 1, "parameter 'geometry'"),
    ("--robot {tiny_arms_toml} info", 1, "limb 1 cannot reach the home pose"),
    ("--robot {neg_offset_toml} info", 1, "'platform.height_offset'"),
    ("--robot {big_offset_toml} info", 1, "limb 1 cannot reach the home pose"),
    ("--robot {unknown_toml} info", 1, "parameter 'extra'"),
    ("--robot {three_limbs_toml} info", 1, "expected 4 entries"),
    ("--robot {lifted_base_toml} info", 1, "base plane z = 0"),
    ("--robot {adir} info", 1, "cannot read"),
    ("--robot {missing} info", 1, "cannot read"),
    # ---- widths files
    ("simulate --widths {w_utf16_json}", 1, "is UTF-16 text"),
    ("simulate --widths {w_latin1_json}", 1, "not UTF-8 text"),
    ("simulate --widths {w_nested_json}", 1, "nested too deeply"),
    ("simulate --widths {w_short_json}", 1, "expected 21 numbers"),
    ("simulate --widths {w_nan_json}", 1, "'widths[20]'"),
    ("simulate --widths {w_huge_json}", 1, "must be a finite number, got inf"),
    ("simulate --widths {w_neg_json}", 1, "must be positive"),
    ("simulate --widths {w_str_json}", 1, "'widths[20]'"),
    ("simulate --widths {w_notjson_json}", 1, "not valid JSON"),
    ("simulate --widths {w_empty_json}", 1, "not valid JSON"),
    ("simulate --widths {w_object_json}", 1, "missing"),
    ("simulate --widths {missing}", 1, "cannot read"),
    ("simulate --controller ctc --widths {w_short_json}", 2, "--widths applies to"),
    ("simulate --duration 1e5", 2, "MAX_SAMPLES"),
    ("simulate --torque-limit -1", 2, "torque_limit must be positive"),
    ("simulate --controller nope", 2, "unknown controller 'nope'"),
    # ---- optimisation
    ("optimize --resume --overwrite --out w.json", 2, "contradict each other"),
    ("optimize --bats 0 --out w.json", 2, "bats must be an integer >= 1"),
    ("optimize --seed -1 --out w.json", 2, "seed must be an integer >= 0"),
    ("optimize --backend process --scheduler tcp://x:1 --out w.json", 2, "'dask' backend only"),
    ("optimize --out nowhere/w.json", 1, "does not exist"),
    ("optimize --backend dask --scheduler {silent} --no-progress --out w.json", 1, "handshake"),
    ("optimize --backend dask --scheduler tcp://[bad --no-progress --out w.json", 1, "connect"),
    ("reproduce --seed -5", 2, "seed must be an integer >= 0, got -5"),
    ("reproduce --bats 0", 2, "bats must be an integer >= 1"),
    ("reproduce --iterations -1", 2, "iterations must be an integer >= 0"),
    ("compare-optimizers --population 0", 2, "population"),
    ("compare-optimizers --methods nope", 2, "nope"),
    # ---- outputs and commands
    ("codegen out --name 9lives", 2, "library name '9lives' is not valid"),
    ("codegen {afile}", 1, "not a directory"),
    ("no-such-command", 2, "invalid choice"),
    # ---- what must succeed, and print no NaN
    ("feedforward --dt 0.5", 0, "t [s],tau1 [N m]"),
    ("fk {t1} {t2} {t3} {t4} --json", 0, '"assembly_mode": "working"'),
    ("ik 0 0 -0.45 20", 0, "theta"),
    ("trajectory --json --duration 0.1 --dt 0.01", 0, '"ddtheta"'),
    # ---- issue 19 (ux): result formats, codegen names, run files, view/plot inputs
    ("simulate --out res.h5", 2, "unknown result format '.h5'; use one of .npz, .csv"),
    ("simulate --out res", 2, "unknown result format '(no suffix)'"),
    ("simulate --out res.npz.bak", 2, "unknown result format '.bak'"),
    ("simulate --config {ux_run_unknown_toml}", 1, "run file key 'speed'"),
    ("simulate --config {ux_run_type_toml}", 1, "run file key 'gains.kp'"),
    ("simulate --config {ux_run_range_toml}", 1, "torque_limit must be positive"),
    ("simulate --config {ux_run_other_toml}", 1, "does not apply to 'par4 simulate'"),
    ("simulate --config {ux_run_utf16_toml}", 1, "is UTF-16 text"),
    ("simulate --config {missing}", 1, "cannot read"),
    ("optimize --config {ux_run_unknown_toml} --out w.json", 1, "run file key 'speed'"),
    ("codegen out --name main", 2, "main.c is the user's own program"),
    ("codegen out --name int", 2, "it is a C keyword"),
    ("codegen out --name math", 2, "<math.h>"),
    ("codegen out --name m", 2, "system library"),
    ("view --result {ux_not_result_csv} --html v.html", 1, "not a simulation result CSV"),
    ("view --result {ux_nan_result_csv} --html v.html", 1, "not a simulation result CSV"),
    ("view --result {ux_result_h5} --html v.html", 1, "read from .npz or .csv"),
    ("view --result {ux_pickle_npz} --html v.html", 1, "not a par4_pino simulation result"),
    ("plot {ux_not_result_csv} --out figs", 1, "no column 't [s]'"),
    ("plot {missing} --out figs", 1, "read from .npz or .csv"),
    ("plot {adir}/x.npz --out figs", 1, "not a par4_pino simulation result"),
    ("--robot {neg_mass_toml} compare-optimizers --out d", 1, "must be positive"),
    ("urdf {afile}", 1, "not a directory"),
    # ---- identify (issue 18.6, issue 19's identify rows): the motion data files
    ("identify {rest_csv} --out o", 1, "the robot is at rest"),
    ("identify {huge_tau_csv} --out o", 1, "tau1 = 1e+300 N m at t = 0 s is beyond 1e+06 N m"),
    ("identify {huge_theta_csv} --out o", 1, "is beyond 1000 rad"),
    ("identify {degrees_csv} --out o", 1, "are the angles in degrees?"),
    ("identify {milliseconds_csv} --out o", 1, "reads like milliseconds"),
    ("identify {deg_unit_csv} --out o", 1, "column theta1 is in [deg], expected [rad]"),
    ("identify {ms_unit_csv} --out o", 1, "column t is in [ms], expected [s]"),
    ("identify {excite_csv} --out o", 1, "--simulate --excitation"),
    ("identify {excite_csv} --out o", 1, "needs the torques tau1..tau4"),
    ("identify {moving_csv} --cutoff 460 --out o", 1, "below 0.9 x the Nyquist"),
    ("identify {moving_csv} --cutoff -1 --out o", 2, "--cutoff must be a positive"),
    ("identify {moving_csv} --no-friction --friction-velocity 0.1 --out o", 2, "applies to"),
    ("identify {moving_csv} --friction-velocity -1 --out o", 2, "non-negative"),
    ("identify {moving_csv} --out {moving_csv}", 1, "exists and is not a directory"),
    ("identify {moving_csv} --out {root}", 1, "no identification's"),
    ("identify {moving_csv} --out o", 1, "the data do not excite the parameters: cond"),
    ("identify {moving_csv} --out nowhere/o", 1, "No such file or directory"),
    ("identify --simulate --encoder-bits 1 --out o", 2, "--encoder-bits must be 0 (exact"),
    ("identify --simulate --encoder-bits 60 --out o", 2, "8 to 52 bits"),
    ("identify --simulate --cutoff -1 --out o", 2, "--cutoff must be a positive"),
    ("identify --simulate --cutoff 1e6 --out o", 2, "Nyquist"),
    ("identify --simulate --noise -1 --out o", 2, "--noise must be non-negative"),
    ("identify --simulate --true-coulomb -1 --out o", 2, "--true-coulomb must be"),
    ("identify --simulate --periods 0 --out o", 2, "--periods must be at least 1"),
    ("identify --simulate --excitation {moving_csv} --out o", 1, "which does not exist"),
]

_NON_FINITE = re.compile(r"\b(nan|inf|infinity)\b", re.IGNORECASE)


@pytest.mark.parametrize(
    ("argv", "status", "fragment"), CLI_CASES, ids=[c[0][:60] for c in CLI_CASES]
)
def test_hostile_cli_input(argv, status, fragment, inputs, silent, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("PAR4_DASK_TIMEOUT", "1")
    before = snapshot(Path(inputs["root"]))
    args = [a.format(**inputs, **HOME_THETA, silent=silent) for a in argv.split()]
    rc = main(args)
    out, err = capsys.readouterr()
    assert rc == status, err
    assert "Traceback" not in err
    if status:
        # progress notes ("par4: identifying from ...", and on a cold cache the one-off
        # build of the regressor, "par4_pino: compiling ...") may precede; one error line
        # ends it
        notes = ("par4: identifying", "par4_pino: compiling")
        lines = [line for line in err.splitlines() if not line.startswith(notes)]
        assert len(lines) == 1, err
        assert lines[0].startswith("par4: error: ") and fragment in lines[0], lines[0]
        assert out == ""
    else:
        assert fragment in out and "error" not in err
        assert not _NON_FINITE.search(out), _NON_FINITE.search(out)
    assert list(tmp_path.iterdir()) == []  # no output, no temporary, no lock left behind
    assert snapshot(Path(inputs["root"])) == before


# ---------------------------------------------------------------------------------- the API
def _home(robot):
    return robot.inverse_kinematics(np.array(HOME_POSE))


def _heavy(robot):
    import dataclasses

    from par4_pino.robot import Robot

    p = robot.params
    arms = dataclasses.replace(p.arms, rod_mass=1e307, inner_mass=1e307)
    return Robot(dataclasses.replace(p, arms=arms), compiled=False)


def _checkpoint_with_nan(tmp: Path):
    from par4_pino.optimisation import bat_optimize
    from par4_pino.optimisation.checkpoint import read_checkpoint, write_checkpoint
    from par4_pino.optimisation.testfunctions import Sphere

    ck = tmp / "ck.npz"
    box = ([-1.0, -1.0], [1.0, 1.0])
    bat_optimize(Sphere(), *box, n_bats=3, n_iterations=1, checkpoint=ck)
    good = read_checkpoint(ck)
    arrays = {k: v.copy() for k, v in good.arrays.items()}
    arrays["velocities"][0, 0] = np.nan
    write_checkpoint(ck, arrays, {k: v for k, v in good.meta.items() if k != "format"})
    try:
        bat_optimize(Sphere(), *box, n_bats=3, n_iterations=2, checkpoint=ck, resume=True)
    finally:
        ck.unlink()


def _full_disk(tmp: Path):
    import errno

    from par4_pino._io import atomic_open

    with atomic_open(tmp / "out.csv") as fh:
        fh.write("x")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def _locked_twice(tmp: Path):
    from par4_pino._io import output_lock

    with output_lock(tmp / "w.json"), output_lock(tmp / "w.json"):
        pass


def _load(name):
    from par4_pino.params import load_robot

    return lambda inp, robot, tmp: load_robot(inp[name])


def _widths(name):
    from par4_pino.optimisation.widths import load_widths

    return lambda inp, robot, tmp: load_widths(inp[name])


def _bat(lower, upper, objective=None):
    from par4_pino.optimisation import bat_optimize
    from par4_pino.optimisation.testfunctions import Sphere

    return lambda inp, robot, tmp: bat_optimize(
        objective or Sphere(), lower, upper, n_bats=3, n_iterations=1
    )


class _MinusInf:
    def __call__(self, X):
        return np.full(len(X), -np.inf)


def _spec(**kw):
    from par4_pino.trajectory import PickAndPlaceSpec

    return lambda inp, robot, tmp: PickAndPlaceSpec(**kw)


HUGE = np.full(4, 1e200)

#: (id, call(inputs, robot, tmp dir), exception type, message fragment).
API_CASES = [
    ("load utf16", _load("utf16_toml"), errors.ParameterError, "is UTF-16 text"),
    ("load latin1", _load("latin1_toml"), errors.ParameterError, "not UTF-8 text"),
    ("load nested", _load("nested_toml"), errors.ParameterError, "nested too deeply"),
    ("load 1e300", _load("huge_len_toml"), errors.ParameterError, "must be at most 1e+06"),
    ("load mm", _load("mm_toml"), errors.ParameterError, "limb 1 cannot reach the home pose"),
    ("load b=l=0.01", _load("tiny_arms_toml"), errors.ParameterError, "is too short"),
    ("load binary", _load("binary_toml"), errors.ParameterError, "not UTF-8 text"),
    ("widths utf16", _widths("w_utf16_json"), errors.ParameterError, "is UTF-16 text"),
    ("widths nested", _widths("w_nested_json"), errors.ParameterError, "nested too deeply"),
    ("widths 1e400", _widths("w_huge_json"), errors.ParameterError, "finite"),
    (
        "fk empty batch",
        lambda inp, r, tmp: r.forward_kinematics(np.zeros((0, 4))),
        ValueError,
        "empty batch",
    ),
    (
        "fk zeros",
        lambda inp, r, tmp: r.forward_kinematics(np.zeros(4)),
        errors.InterferenceError,
        "interference, sub-platforms too close",
    ),
    (
        "fk guess above base",
        lambda inp, r, tmp: r.forward_kinematics(_home(r), guess=np.array([0, 0, 0.45, 0.0])),
        errors.AssemblyModeError,
        "'platform above the base'",
    ),
    (
        "fk unreachable",
        lambda inp, r, tmp: r.forward_kinematics(np.array([0, 1e300, 0, 0])),
        errors.ForwardKinematicsError,
        "did not converge",
    ),
    (
        "complete fk zeros",
        lambda inp, r, tmp: r.complete_model().forward_kinematics(np.zeros(4)),
        errors.InterferenceError,
        "interference, sub-platforms too close",
    ),
    (
        "ik above base",
        lambda inp, r, tmp: r.inverse_kinematics(np.array([0, 0, 0.45, 0.0])),
        errors.WorkspaceError,
        "'platform above the base'",
    ),
    (
        "ik batch, one above base",
        lambda inp, r, tmp: r.inverse_kinematics(np.array([HOME_POSE, (0, 0, 0.1, 0)])),
        errors.WorkspaceError,
        "chi = (0, 0, 0.1, 0)",
    ),
    (
        "a chi that does not close eq (1)",
        lambda inp, r, tmp: r.mass_matrix(_home(r), chi=np.array([0, 0, -0.45, -7.85398163])),
        ValueError,
        "does not close",
    ),
    (
        "forward_dynamics 1e200",
        lambda inp, r, tmp: r.forward_dynamics(_home(r), HUGE, np.zeros(4)),
        errors.NonFiniteError,
        "forward_dynamics is not finite",
    ),
    (
        "jdot_dtheta 1e200",
        lambda inp, r, tmp: r.jdot_dtheta(_home(r), HUGE),
        errors.NonFiniteError,
        "jdot_dtheta is not finite",
    ),
    (
        "coriolis 1e307",
        lambda inp, r, tmp: r.coriolis(_home(r), np.full(4, 1e307)),
        errors.NonFiniteError,
        "coriolis is not finite",
    ),
    (
        "complete inverse_dynamics 1e200",
        lambda inp, r, tmp: r.complete_model().inverse_dynamics(_home(r), HUGE, np.zeros(4)),
        errors.NonFiniteError,
        "complete inverse_dynamics is not finite",
    ),
    (
        "feedforward of a 1e307 kg robot",
        lambda inp, r, tmp: _heavy(r).feedforward(_heavy(r).trajectory(dt=0.01)),
        errors.NonFiniteError,
        "inverse_dynamics is not finite",
    ),
    ("spec dt 1e-9", _spec(dt=1e-9), ValueError, "MAX_SAMPLES"),
    ("spec duration 1e5", _spec(duration=1e5), ValueError, "MAX_SAMPLES"),
    (
        "trajectory lift 1",
        lambda inp, r, tmp: r.trajectory(lift=1.0),
        errors.WorkspaceError,
        "at t = ",
    ),
    (
        "simulate 5 widths",
        lambda inp, r, tmp: __import__("par4_pino").simulate("tffpd", widths=[0.1] * 5),
        errors.ParameterError,
        "expected 21 numbers",
    ),
    ("bat bounds 1e308", _bat([-1e308], [1e308]), OptimisationInputError, "box too wide"),
    ("bat bounds inverted", _bat([1.0], [-1.0]), OptimisationInputError, "inverted"),
    ("bat bounds nan", _bat([np.nan], [1.0]), OptimisationInputError, "not finite"),
    ("bat objective -inf", _bat([-1.0], [1.0], _MinusInf()), ValueError, "returned -inf"),
    (
        "checkpoint with NaN",
        lambda inp, r, tmp: _checkpoint_with_nan(tmp),
        CheckpointError,
        "array 'velocities' holds nan",
    ),
    (
        "silent scheduler",
        lambda inp, r, tmp: __import__("par4_pino.optimisation").optimisation.make_backend(
            "dask", scheduler=inp["silent"], timeout=1.0
        ),
        SchedulerError,
        "no Dask handshake within 1 s",
    ),
    ("full disk", lambda inp, r, tmp: _full_disk(tmp), errors.OutputError, "No space left"),
    ("two locks", lambda inp, r, tmp: _locked_twice(tmp), errors.OutputLockedError, "another run"),
]


#: Rows that compile a library for a new robot (seconds each): slow.
SLOW_CASES = {"feedforward of a 1e307 kg robot", "export a library named main"}


def _cases(cases) -> list:
    """The rows as pytest params, those in :data:`SLOW_CASES` marked slow."""
    slow = (pytest.mark.slow,)
    return [pytest.param(*c[1:], id=c[0], marks=slow if c[0] in SLOW_CASES else ()) for c in cases]


@pytest.mark.parametrize(("call", "error", "fragment"), _cases(API_CASES))
def test_hostile_api_input(call, error, fragment, inputs, silent, robot, tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    before = snapshot(Path(inputs["root"]))
    with pytest.raises(error) as info:
        call({**inputs, "silent": silent}, robot, work)
    exc = info.value
    assert isinstance(exc, errors.Par4Error) or type(exc) is ValueError, type(exc)
    message = str(exc)
    assert fragment in message and "\n" not in message, message
    assert list(work.iterdir()) == []
    assert snapshot(Path(inputs["root"])) == before


def test_the_table_is_large():
    assert len(CLI_CASES) + len(API_CASES) >= 60
    assert len({c[::2] for c in CLI_CASES}) == len(CLI_CASES)  # no duplicated row


# ================================================================================ issue 19: ux
# Rows of issue 19's table on the CLI's side (exit 0 only with finite numbers, one error
# contract, result formats, codegen names, run files, view/plot inputs) and the API errors
# converted at their source. The rows that run a plant (simulate --engine compiled prints
# "n/a", --json carries the settings, --out res.csv is a CSV, codegen into an earlier
# export) are in tests/cli/test_ux.py, marked slow. The CLI rows are the last of CLI_CASES;
# these are their files.
FILES.update(
    {
        "ux_run_unknown.toml": b"speed = 3\n",
        "ux_run_type.toml": b'[gains]\nkp = "high"\n',
        "ux_run_range.toml": b"[limits]\ntorque = -1.0\n",
        "ux_run_other.toml": b"iterations = 3\n",
        "ux_run_utf16.toml": "duration = 0.5\n".encode("utf-16"),
        "ux_not_result.csv": b"a,b\n1,2\n3,4\n",
        "ux_nan_result.csv": b"t [s],theta1 [rad]\nnan,1\n0.1,2\n",
        "ux_result.h5": b"\x89HDF\r\n\x1a\n",
        "ux_pickle.npz": b"PK\x03\x04 not really",
    }
)


UX_API_CASES = [
    (
        "feedforward of an array",
        lambda inp, r, tmp: r.feedforward(np.zeros((10, 4))),
        TypeError,
        "expected a Trajectory (from Robot.trajectory()), got ndarray of shape (10, 4)",
    ),
    (
        "ik of nan",
        lambda inp, r, tmp: r.inverse_kinematics(np.array([np.nan, 0.0, -0.45, 0.0])),
        ValueError,
        "chi must be finite, got nan at index (0,)",
    ),
    (
        "trajectory of a negative duration",
        lambda inp, r, tmp: r.trajectory(duration=-1),
        ValueError,
        "duration must be positive",
    ),
    (
        "simulate an unknown controller",
        lambda inp, r, tmp: __import__("par4_pino").simulate("foo"),
        ValueError,
        "unknown controller 'foo'",
    ),
    (
        "save a result as .h5",
        lambda inp, r, tmp: _ux_result().save(tmp / "r.h5"),
        ValueError,
        "unknown result format '.h5'",
    ),
    (
        "load a CSV that is not a result",
        lambda inp, r, tmp: _load_result(inp["ux_not_result_csv"]),
        ValueError,
        "not a simulation result CSV",
    ),
    (
        "export a library named main",
        lambda inp, r, tmp: _export(r, tmp / "out", "main"),
        ValueError,
        "main.c is the user's own program",
    ),
]


def _ux_result():
    from par4_pino.simulation import SimulationResult

    z = np.zeros((3, 4))
    return SimulationResult(
        np.arange(3.0), z, z, z, z, z, z, z, z, z, z, {"name": "x"}, "simplified", {}
    )


def _load_result(path):
    from par4_pino.simulation import SimulationResult

    return SimulationResult.load(path)


def _export(robot, out, name):
    from par4_pino.codegen import export_c_library

    return export_c_library(robot.symbolic_functions("simplified"), out, name=name)


@pytest.mark.parametrize(("call", "error", "fragment"), _cases(UX_API_CASES))
def test_hostile_api_input_ux(call, error, fragment, inputs, silent, robot, tmp_path):
    test_hostile_api_input(call, error, fragment, inputs, silent, robot, tmp_path)
    with pytest.raises(errors.Par4Error):  # every one of them a Par4Error too (issue 19, item 2)
        call({**inputs, "silent": silent}, robot, tmp_path / "again")


# ============================================================================ end of ux's block
# ==================================================================================
# identification (issue 18.6, issue 19's identify rows): engineer ident's block
# ==================================================================================
def _motion_rows(theta: np.ndarray, tau: np.ndarray, dt: float = 1e-3) -> list[list[float]]:
    return [[k * dt, *th, *ta] for k, (th, ta) in enumerate(zip(theta.tolist(), tau.tolist()))]


def _csv(path: Path, header: str, rows: list[list[float]]) -> None:
    path.write_text(header + "\n" + "\n".join(",".join(map(repr, r)) for r in rows) + "\n")


def _identify_files(robot) -> dict[str, tuple[str, list[list[float]]]]:
    """Motion data files for ``par4 identify``: at rest, overflowing, in the wrong units,
    the torque-less motion of ``par4 excite``, and a small valid motion."""
    from par4_pino.cli.identify import excitation_header
    from par4_pino.identification import DATA_HEADER
    from par4_pino.identification.excitation import DEFAULT_CENTRE

    header = ",".join(DATA_HEADER)
    n = 400
    home = robot.inverse_kinematics(np.array(DEFAULT_CENTRE))
    rest = np.tile(home, (n, 1))
    t = np.arange(n) * 1e-3
    moving = home + 0.05 * np.sin(2 * np.pi * np.outer(t, [1.0, 1.3, 0.7, 1.1]))
    tau = np.ones((n, 4))
    return {
        "rest.csv": (header, _motion_rows(rest, tau)),
        "huge_tau.csv": (header, _motion_rows(moving, 1e300 * tau)),
        "huge_theta.csv": (header, _motion_rows(1e300 * moving, tau)),
        "degrees.csv": (header, _motion_rows(np.degrees(moving), tau)),
        "milliseconds.csv": (header, _motion_rows(moving, tau, dt=1.0)),
        "deg_unit.csv": (header.replace("theta1", "theta1 [deg]"), _motion_rows(moving, tau)),
        "ms_unit.csv": (header.replace("t,", "t [ms],", 1), _motion_rows(moving, tau)),
        "moving.csv": (header, _motion_rows(moving, tau)),
        "excite.csv": (
            ",".join(excitation_header()),
            [[k * 1e-3, *moving[k].tolist(), *[0.0] * 8] for k in range(n)],
        ),
    }


@pytest.mark.parametrize("fault", [KeyboardInterrupt, errors.ParameterError])
def test_identify_interrupted_or_failed_leaves_no_directory(
    fault, inputs, tmp_path, monkeypatch, capsys
):
    """A run stopped inside the fit leaves no DIR (nor its temporary sibling), and an earlier
    identification in DIR stays as it was."""
    import par4_pino.identification as ident

    def boom(*args, **kwargs):
        raise KeyboardInterrupt if fault is KeyboardInterrupt else fault("fit", "stopped")

    monkeypatch.setattr(ident, "identify", boom)
    monkeypatch.chdir(tmp_path)
    rc = main(["identify", inputs["moving_csv"], "--out", "fresh"])
    capsys.readouterr()
    assert rc == (130 if fault is KeyboardInterrupt else 1)
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "identification.json").write_text("{}")
    rc = main(["identify", inputs["moving_csv"], "--out", "old"])
    capsys.readouterr()
    assert rc != 0
    assert [p.name for p in tmp_path.iterdir()] == ["old"]
    assert (tmp_path / "old" / "identification.json").read_text() == "{}"


def test_hostile_identify_api(robot):
    from par4_pino.identification import (
        DataError,
        FrictionModel,
        MotionData,
        StateEstimate,
        UnexcitedDataError,
        identify_states,
    )

    t = np.arange(300) * 1e-3
    home = np.tile(robot.inverse_kinematics(np.array(HOME_POSE)), (300, 1))
    still = StateEstimate.given(t, home, 0 * home, 0 * home, np.ones_like(home))
    cases = [
        (lambda: identify_states(still, robot), UnexcitedDataError, "the robot is at rest"),
        (lambda: MotionData(t, home, 1e300 * home), DataError, "beyond 1e+06 N m"),
        (lambda: MotionData(t, np.degrees(home), home), None, ""),  # readable: refused later
        (
            lambda: identify_states(
                StateEstimate.given(t, np.degrees(home), home, home, home), robot
            ),
            DataError,
            "are the angles in degrees?",
        ),
        (lambda: FrictionModel(4, -1.0), errors.ParameterError, "'friction_velocity'"),
    ]
    for call, error, fragment in cases:
        if error is None:
            call()
            continue
        with pytest.raises(error) as info:
            call()
        assert isinstance(info.value, errors.Par4Error) and isinstance(info.value, ValueError)
        assert fragment in str(info.value) and "\n" not in str(info.value), str(info.value)


# ============================================================ end of engineer ident's block
# ------------------------------------------------------- the closed loop at its limits (#19.1)
LOOP_CASES = [
    ("simulate --kd 0", 1, "sub-platforms too close"),  # physical start: they meet at 0.315 s
    ("simulate --uncertainty 1e6", 1, "uncertainty a [N m] = 1e+06"),
    ("simulate --torque-limit 1e-12", 1, "grew past the bound 1 rad"),
    ("simulate --engine compiled --kd 0", 1, "at t = 0.3154 s left the robot's poses"),
    ("simulate --uncertainty -2", 2, "must be non-negative"),
    ("simulate --duration 1e-4", 0, "(     n/a,      n/a,      n/a,      n/a)"),
    ("simulate --kp 0", 0, "not converged"),
    ("simulate --kd 1e308", 0, "(  0.5000,   0.5000,   0.5000,   0.5000)"),
    ("simulate --engine compiled", 0, "controller cost [us/step]         n/a"),
    ("simulate --engine compiled --json", 0, '"controller_us_per_step": null'),
]


@pytest.mark.parametrize(("argv", "status", "fragment"), LOOP_CASES, ids=[c[0] for c in LOOP_CASES])
def test_hostile_loop_input(argv, status, fragment, inputs, silent, tmp_path, monkeypatch, capsys):
    test_hostile_cli_input(argv, status, fragment, inputs, silent, tmp_path, monkeypatch, capsys)


# ================================================================= hostile library input, again
# Found by probing the public API with input no earlier row shows: each was a raw numpy or
# Python error, or a silently wrong answer, before.
def _hand_built(robot, spec):
    from par4_pino.trajectory import Trajectory

    tr = robot.trajectory(dt=1e-3)
    fields = ("t", "chi", "dchi", "ddchi", "jerk", "theta", "dtheta", "ddtheta")
    return Trajectory(**{f: getattr(tr, f)[::10] for f in fields}, spec=tr.spec if spec else None)


def _plan(robot, cycle="paper", method="topp", **kw):
    from par4_pino.planning import plan

    return plan(robot, cycle, method, grid=50, **kw)


def _limits(*args, **kw):
    from par4_pino.planning import Limits

    return Limits(*args, **kw)


def _still_spec():
    from par4_pino.trajectory import PickAndPlaceSpec

    return PickAndPlaceSpec(start=(0.0, 0.0, -0.45), end=(0.0, 0.0, -0.45), lift=0.0, rotation=0.0)


_POSE = np.array(HOME_POSE)
PROBE_API_CASES = [
    (
        "reach beyond float64",
        lambda inp, r, tmp: r.reach([0.0, 0.0, -1e300, 0.0]),
        errors.NonFiniteError,
        "reach margin is not finite",
    ),
    (
        "assembly mode of an infinite pose",
        lambda inp, r, tmp: r.assembly_mode([0.0, 0.0, -np.inf, 0.0]),
        ValueError,
        "chi must be finite",
    ),
    (
        "assembly mode of a batch",
        lambda inp, r, tmp: r.assembly_mode(np.zeros((2, 4))),
        ValueError,
        "chi must be one pose (4,)",
    ),
    (
        "forward kinematics of a string",
        lambda inp, r, tmp: r.forward_kinematics("abc"),
        ValueError,
        "theta must be real numbers",
    ),
    (
        "forward kinematics from an empty guess",
        lambda inp, r, tmp: r.forward_kinematics(np.zeros(4), guess=np.zeros((0, 4))),
        ValueError,
        "guess is an empty batch, shape (0, 4)",
    ),
    # empty batches: refused by every Robot method, as the dynamics always did
    (
        "inverse kinematics of an empty batch",
        lambda inp, r, tmp: r.inverse_kinematics(np.zeros((0, 4))),
        ValueError,
        "chi is an empty batch, shape (0, 4)",
    ),
    (
        "reach of an empty batch",
        lambda inp, r, tmp: r.reach(np.zeros((0, 4))),
        ValueError,
        "chi is an empty batch, shape (0, 4)",
    ),
    (
        "rod residual of an empty batch",
        lambda inp, r, tmp: r.rod_residual(np.zeros((0, 4)), np.zeros((0, 4))),
        ValueError,
        "chi is an empty batch, shape (0, 4)",
    ),
    (
        "joint positions of an empty batch",
        lambda inp, r, tmp: r.joint_positions(np.zeros((0, 4))),
        ValueError,
        "chi is an empty batch, shape (0, 4)",
    ),
    (
        "mass matrix at a ragged chi",
        lambda inp, r, tmp: r.mass_matrix(r.inverse_kinematics(_POSE), chi=[[1.0, 2.0], [3.0]]),
        ValueError,
        "chi must be an array of numbers",
    ),
    (
        "trajectory whose times are not its spec's",
        lambda inp, r, tmp: _hand_built(r, spec=True),
        errors.TrajectoryError,
        "trajectory times are not its spec's (501 samples",
    ),
    (
        "limits of an infinite torque",
        lambda inp, r, tmp: _limits(np.inf, 30.0),
        ValueError,
        "peak_torque of joint 1: must be a positive finite number, got inf",
    ),
    (
        "limits of a margin that is no number",
        lambda inp, r, tmp: _limits(100.0, 30.0, margin="x"),
        ValueError,
        "margin: must be in (0, 1], got 'x'",
    ),
    (
        "plan with limits of five joints",
        lambda inp, r, tmp: _plan(r, limits=_limits([100.0] * 5, [30.0] * 5)),
        ValueError,
        "has 5 joints, the robot has 4",
    ),
    (
        "plan with limits of a string",
        lambda inp, r, tmp: _plan(r, limits="x"),
        TypeError,
        "limits must be a Limits, got str",
    ),
    (
        "plan TOPP with an option of the OCP",
        lambda inp, r, tmp: _plan(r, nodes=10),
        ValueError,
        "options nodes apply to method 'ocp' only, not 'topp'",
    ),
    (
        "plan a path that does not move",
        lambda inp, r, tmp: _plan(r, _still_spec()),
        ValueError,
        "leg 1 (s in [0, 1]) does not move the joints",
    ),
]


def _simulate(robot, *args, **kw):
    from par4_pino import simulate

    return simulate(*args, robot=robot, **kw)


def _motion(t, theta, tau):
    from par4_pino.identification import MotionData

    return MotionData(t, theta, tau)


def _states(robot, **kw):
    from par4_pino.identification import MotionData, estimate_states

    t = np.arange(2000) * 1e-3
    theta = 0.1 * np.sin(np.outer(t, [1.0, 2.0, 3.0, 4.0]))
    return estimate_states(MotionData(t, theta, np.zeros_like(theta)), **kw)


PROBE_API_CASES += [
    (
        "repeat a cycle past MAX_SAMPLES",
        lambda inp, r, tmp: r.trajectory(dt=1e-3).repeated(10**9),
        errors.TrajectoryError,
        "would have 5e+11 samples, more than MAX_SAMPLES",
    ),
    (
        "hold a cycle for 1e300 s",
        lambda inp, r, tmp: r.trajectory(dt=1e-3).held(1e300),
        errors.TrajectoryError,
        "samples, more than MAX_SAMPLES",
    ),
    (
        "dwell of NaN seconds",
        lambda inp, r, tmp: r.trajectory(dt=1e-3).repeated(2, dwell=np.nan),
        errors.TrajectoryError,
        "dwell must be a finite number of seconds, got nan",
    ),
    (
        "hold until a string",
        lambda inp, r, tmp: r.trajectory(dt=1e-3).held("x"),
        errors.TrajectoryError,
        "the time held must be a finite number of seconds, got 'x'",
    ),
    (
        "cycle lift of a string",
        lambda inp, r, tmp: r.trajectory(lift="abc"),
        ValueError,
        "trajectory lift must be a finite number, got 'abc'",
    ),
    (
        "cycle start of a string of three digits",
        lambda inp, r, tmp: r.trajectory(start="123"),
        ValueError,
        "trajectory start must be 3 finite numbers",
    ),
    (
        "cycle with an unknown field",
        lambda inp, r, tmp: r.trajectory(foo=1),
        ValueError,
        "unknown trajectory field 'foo': choose start, end",
    ),
    (
        "cycle of 1e-300 s",
        lambda inp, r, tmp: r.trajectory(duration=1e-300, dt=1e-300),
        ValueError,
        "is not finite",
    ),
    (
        "pick and place on a string",
        lambda inp, r, tmp: __import__("par4_pino").pick_and_place("x"),
        TypeError,
        "robot must be a Robot or None, got str",
    ),
    (
        "simulate on a string robot",
        lambda inp, r, tmp: __import__("par4_pino").simulate(robot="x"),
        TypeError,
        "robot must be a Robot or None, got str",
    ),
    (
        "simulate with settings of a dict",
        lambda inp, r, tmp: _simulate(r, settings={"torque_limit": 100.0}),
        TypeError,
        "settings must be a SimulationSettings or None, got dict",
    ),
    (
        "simulate with an unknown variation field",
        lambda inp, r, tmp: _simulate(r, variation={"foo": 1.0}),
        ValueError,
        "unknown variation field 'foo': choose payload_mass",
    ),
    (
        "simulate a payload float64 cannot carry",
        lambda inp, r, tmp: _simulate(r, "tfpd", variation={"payload_mass": 1e200}),
        errors.ParameterError,
        "make the plant's mass matrix singular to float64",
    ),
    (
        "simulate fuzzy widths of a string",
        lambda inp, r, tmp: _simulate(r, "tffpd", widths="x"),
        ValueError,
        "widths must be real numbers, got 'x'",
    ),
    (
        "a torque limit of True",
        lambda inp, r, tmp: __import__("par4_pino.simulation").simulation.SimulationSettings(
            torque_limit=True
        ),
        ValueError,
        "simulation setting torque_limit must be a number, got True",
    ),
    (
        "motion data of strings",
        lambda inp, r, tmp: _motion(np.arange(3.0), "abc", np.zeros((3, 4))),
        ValueError,
        "motion data theta must be real numbers",
    ),
    (
        "a state filter of order 0",
        lambda inp, r, tmp: _states(r, order=0),
        ValueError,
        "filter order must be a positive integer, got 0",
    ),
    (
        "a state filter of a string cut-off",
        lambda inp, r, tmp: _states(r, cutoff="x"),
        ValueError,
        "filter cut-off 'x' Hz must be positive",
    ),
]


def _fields(tr, **change):
    from par4_pino.trajectory import Trajectory

    names = ("t", "chi", "dchi", "ddchi", "jerk", "theta", "dtheta", "ddtheta")
    return Trajectory(**{**{f: getattr(tr, f) for f in names}, **change})


def _paper_plan(robot):
    from par4_pino.planning import plan

    return plan(robot, "paper", "scaled", model="simplified", grid=50)


PROBE_API_CASES += [
    (
        "trajectory chi of three columns",
        lambda inp, r, tmp: _fields(
            (tr := r.trajectory(dt=1e-3)), chi=tr.chi[:, :3], dchi=tr.dchi[:, :3]
        ),
        errors.TrajectoryError,
        "trajectory chi must be time-first (501, 4), got (501, 3)",
    ),
    (
        "trajectory theta of strings",
        lambda inp, r, tmp: _fields((tr := r.trajectory(dt=1e-3)), theta=tr.theta.astype(str)),
        errors.TrajectoryError,
        "trajectory theta must be numbers",
    ),
    (
        "trajectory chi with a NaN",
        lambda inp, r, tmp: _fields(
            (tr := r.trajectory(dt=1e-3)), chi=np.where(tr.t[:, None] > 0.2, np.nan, tr.chi)
        ),
        errors.NonFiniteError,
        "trajectory chi is not finite",
    ),
    (
        "feedforward of a chi that is not theta's",
        lambda inp, r, tmp: r.feedforward(
            _fields((tr := r.trajectory(dt=1e-3)), chi=tr.chi[::-1].copy())
        ),
        ValueError,
        "chi does not close limb 1's loop for theta (sample 0)",
    ),
    (
        "plan evaluated at a string",
        lambda inp, r, tmp: _paper_plan(r).evaluate("x"),
        ValueError,
        "t must be real numbers, got 'x'",
    ),
    (
        "plan evaluated at a NaN time",
        lambda inp, r, tmp: _paper_plan(r).evaluate(np.nan),
        ValueError,
        "t must be finite, got nan",
    ),
    (
        "plan evaluated at (2, 3) times",
        lambda inp, r, tmp: _paper_plan(r).evaluate(np.zeros((2, 3))),
        ValueError,
        "t must be a number or (N,) times [s], got shape (2, 3)",
    ),
    (
        "trajectory CSV separated by tabs",
        lambda inp, r, tmp: __import__("par4_pino").Trajectory.from_csv(inp["tabs_csv"]),
        ValueError,
        "the columns are separated by tabs: use commas",
    ),
    (
        "plan sampled at 1e-300 s",
        lambda inp, r, tmp: _paper_plan(r).sample(1e-300),
        ValueError,
        "s would give 1.4",
    ),
    (
        "trajectory CSV of None",
        lambda inp, r, tmp: __import__("par4_pino").Trajectory.from_csv(None),
        TypeError,
        "trajectory CSV: a path must be a non-empty str or Path, got None",
    ),
]
FILES["tabs.csv"] = b"t [s]\tx [m]\n0\t0\n"


def _api(module: str, name: str):
    return getattr(__import__(module, fromlist=[name]), name)


PROBE_API_CASES += [
    (
        "a robot of a string",
        lambda inp, r, tmp: _api("par4_pino", "Robot")("x"),
        TypeError,
        "Robot params must be RobotParameters",
    ),
    (
        "a singularity limit of a string",
        lambda inp, r, tmp: _api("par4_pino", "Robot")(singularity_limit="x"),
        ValueError,
        "singularity_limit must be a positive number, got 'x'",
    ),
    (
        "a complete model lumped 'no'",
        lambda inp, r, tmp: r.complete_model(lumped="no"),
        TypeError,
        "lumped must be True or False, got 'no'",
    ),
    (
        "a trajectory written to None",
        lambda inp, r, tmp: r.trajectory(dt=1e-3).to_csv(None),
        TypeError,
        "trajectory CSV: a path must be a non-empty str or Path, got None",
    ),
    (
        "motion data read from None",
        lambda inp, r, tmp: _api("par4_pino.identification", "read_motion")(None),
        TypeError,
        "data: a path must be a non-empty str or Path",
    ),
    (
        "a robot file of 5",
        lambda inp, r, tmp: _api("par4_pino", "load_robot")(5),
        TypeError,
        "robot parameter file: a path must be a non-empty str or Path, got 5",
    ),
    (
        "identify with its arguments swapped",
        lambda inp, r, tmp: _api("par4_pino.identification", "identify_states")(r, r),
        TypeError,
        "states must be a StateEstimate",
    ),
    (
        "a state filter whose trims eat the data",
        lambda inp, r, tmp: _states(r, cutoff=1e-3),
        ValueError,
        "filter cut-off 0.001 Hz too low for 2 s of data",
    ),
]


def _opt(name: str):
    return getattr(__import__("par4_pino.optimisation", fromlist=[name]), name)


def _sphere(X):
    return np.sum(np.asarray(X) ** 2, axis=1)


PROBE_API_CASES += [
    (
        "an objective of complex values",
        lambda inp, r, tmp: _opt("bat_optimize")(
            lambda X: X.sum(1) + 1j, [-1, -1], [1, 1], n_bats=5, n_iterations=3
        ),
        ValueError,
        "returned complex128 values; expected real numbers",
    ),
    (
        "bounds of strings",
        lambda inp, r, tmp: _opt("random_search")(_sphere, ["a", "b"], [1, 1], 10),
        ValueError,
        "lower bound must be real numbers",
    ),
    (
        "bat frequencies that overflow the velocities",
        lambda inp, r, tmp: _opt("bat_optimize")(
            _sphere, [-1, -1], [1, 1], n_bats=3, n_iterations=8, f_min=-1e308, f_max=1e308
        ),
        ValueError,
        "overflow the velocities of (42)",
    ),
    (
        "DE of an unknown strategy",
        lambda inp, r, tmp: _opt("differential_evolution")(
            _sphere, [-1, -1], [1, 1], 20, batch=5, strategy="nope"
        ),
        ValueError,
        "unknown DE strategy 'nope'; choose one of best1bin",
    ),
    (
        "DE of an objective of the wrong shape",
        lambda inp, r, tmp: _opt("differential_evolution")(
            lambda X: np.zeros((len(X), 2)), [-1, -1], [1, 1], 20, batch=5
        ),
        ValueError,
        "returned shape (5, 2) for 5 candidates",
    ),
    (
        "nevergrad of an unhashable optimiser",
        lambda inp, r, tmp: _opt("nevergrad_optimize")(
            _sphere, [-1, -1], [1, 1], 10, optimizer=["CMA"]
        ),
        ValueError,
        "unknown nevergrad optimizer ['CMA']",
    ),
    (
        "a library's function that is not there",
        lambda inp, r, tmp: r.library.evaluator("nope"),
        KeyError,
        "unknown function of library",
    ),
    (
        "export functions f and f_work",
        lambda inp, r, tmp: _api("par4_pino.codegen", "export_c_library")(
            _f_and_f_work(), tmp / "out", name="fw"
        ),
        ValueError,
        "function 'f_work' has the C name of the helper CasADi generates for 'f' (_work)",
    ),
    (
        "a library name with a trailing newline",
        lambda inp, r, tmp: _api("par4_pino.codegen", "export_c_library")(
            _f_and_f_work(), tmp / "out", name="a\n"
        ),
        ValueError,
        "library name 'a\\n' is not valid",
    ),
    (
        "a study with a fractional seed",
        lambda inp, r, tmp: _api("par4_pino.analysis.studies", "make_study")(
            "robustness", r, seed=2.7
        ),
        ValueError,
        "seed must be an integer >= 0, got 2.7",
    ),
    (
        "a study with widths the tuner refuses",
        lambda inp, r, tmp: _api("par4_pino.analysis.studies", "make_study")(
            "robustness", r, widths=[1.0] * 5
        ),
        ValueError,
        "expected 21 numbers",
    ),
    (
        "a viewer animating string times",
        lambda inp, r, tmp: _viewer_call(r, lambda v: v.animate("abc", np.zeros((3, 4)))),
        ValueError,
        "times must be real numbers",
    ),
]


def _f_and_f_work():
    import casadi as ca

    x = ca.SX.sym("x")
    return {"f": ca.Function("f", [x], [x * x]), "f_work": ca.Function("f_work", [x], [x])}


def _viewer_call(robot, call):
    from par4_pino.viewer import RobotViewer

    with RobotViewer(robot) as viewer:
        return call(viewer)


@pytest.mark.parametrize(("call", "error", "fragment"), _cases(PROBE_API_CASES))
def test_hostile_api_input_probed(call, error, fragment, inputs, silent, robot, tmp_path):
    test_hostile_api_input_ux(call, error, fragment, inputs, silent, robot, tmp_path)


def test_a_hand_built_trajectory_takes_its_sampling_from_its_times(robot):
    """No spec by default: dt and duration are the times' (0.01 s, 0.5 s), not the paper's
    (1e-4 s), and repeating it re-times by its own step."""
    h = _hand_built(robot, spec=False)
    assert h.spec is None
    assert h.dt == pytest.approx(0.01, rel=1e-12) and h.duration == pytest.approx(0.5)
    assert h.repeated(2).t[-1] == pytest.approx(1.0, rel=1e-12)


def _npz(meta, **change) -> bytes:
    """A result file's bytes: 10 samples of zeros, ``meta`` as its metadata, arrays changed."""
    import io

    z = np.zeros((10, 4))
    names = ("theta", "dtheta", "theta_d", "dtheta_d", "tau", "tau_command", "tau_d")
    arrays = {"t": np.arange(10) * 1e-3, **dict.fromkeys(names, z)}
    arrays.update(disturbance=z, kp=z, kd=z, **change)
    buf = io.BytesIO()
    np.savez(buf, meta=np.array(json.dumps(meta)), **arrays)
    return buf.getvalue()


_META = {"controller": {"name": "tfpd"}, "plant": "simplified", "settings": {}}
FILES.update(
    {
        "r_nometa.npz": _npz({"plant": "simplified", "settings": {}}),
        "r_listmeta.npz": _npz([1, 2]),
        "r_strtheta.npz": _npz(_META, theta=np.full((10, 4), "x")),
        "r_shape.npz": _npz(_META, theta=np.zeros((11, 4))),
        "r_back.npz": _npz(_META, t=np.arange(10)[::-1] * 1e-3),
        "r_good.npz": _npz(_META),
        "w_still.csv": b"t,x,y,z,phi\n0,-0.1,0,-0.45,0\n1,-0.1,0,-0.45,0\n",
    }
)
PROBE_CLI_CASES = [
    ("feedforward --trajectory {robot_copy_toml} --out {robot_copy_toml}", 2, "also the input"),
    ("--robot {robot_copy_toml} mjcf {robot_copy_toml}", 2, "FILE '"),
    ("--robot {robot_copy_toml} trajectory --out {robot_copy_toml}", 2, "also the input --robot"),
    ("simulate --duration 0.1 --sim-time 1e9", 2, "1e+13 samples, more than MAX_SAMPLES"),
    ("simulate --duration 0.1 --cycles 100000000", 2, "1e+11 samples, more than MAX_SAMPLES"),
    ("simulate --duration 0.1 --cycles 2 --dwell 1e9", 2, "samples, more than MAX_SAMPLES"),
    ("plot {r_nometa_npz} --out p", 1, "(no 'controller' in its metadata)"),
    ("plot {r_listmeta_npz} --out p", 1, "(its metadata is a list, not a table)"),
    ("plot {r_strtheta_npz} --out p", 1, "(theta holds <U1 values, not numbers)"),
    ("plot {r_shape_npz} --out p", 1, "(theta has shape (11, 4), expected (10, 4))"),
    ("plot {r_back_npz} --out p", 1, "(t is not two or more strictly increasing times)"),
    ("view --result {r_nometa_npz} --html v.html", 1, "(no 'controller' in its metadata)"),
    ("optimize --bats 100000000 --iterations 1 --out w.json", 2, "more than MAX_EVALUATIONS"),
    ("compare-optimizers --budget 100000000 --population 20 --out co", 2, "MAX_EVALUATIONS"),
    ("excite --harmonics 100000000 --out ex.csv", 2, "at or above the Nyquist frequency"),
    ("plan --method scaled --grid 100000000 --out px", 2, "must be at most 100000 (MAX_GRID)"),
    ("plan --cycle {w_still_csv} --out px", 1, "leg 1 (s in [0, 1]) does not move the joints"),
    ("--rob {missing} ik 0 0 -0.45 0", 1, "missing.toml"),
    ("study attribution --scheduler tcp://127.0.0.1:1 --quick --out st", 2, "applies to"),
    ("excite --design-seed -5 --out e.csv", 2, "--design-seed must be a non-negative integer"),
    ("identify --validate {missing} {moving_csv} --out o", 1, "parameter '--validate' in"),
    ("identify --simulate --excitation {empty_json} --out o", 1, "missing field 'theta0'"),
    (
        "identify --simulate --excitation {empty_json} --harmonics 3 --out o",
        2,
        "--harmonics designs the motion, and --excitation gives it",
    ),
    (
        "identify --simulate --excitation {empty_json} --torque-limit 9 --period 2 --out o",
        2,
        "--period, --torque-limit design the motion",
    ),
    ("feedforward --trajectory {tabs_csv}", 1, "separated by tabs: use commas"),
    ("feedforward --trajectory {adir}", 1, "a directory, not a file"),
    ("ik --bogus 0 0 -0.45 0", 2, "ik: unrecognized arguments: --bogus (see 'par4 ik --help')"),
    ("plan --model bogus --out x", 2, "unknown model 'bogus'; choose one of simplified"),
    ("study attribution --quick --out {robot_copy_toml}", 1, "it exists and is not a directory"),
]
FILES["empty.json"] = b"{}"


@pytest.mark.parametrize(
    ("argv", "status", "fragment"), PROBE_CLI_CASES, ids=[c[0][:60] for c in PROBE_CLI_CASES]
)
def test_hostile_cli_input_probed(
    argv, status, fragment, inputs, silent, tmp_path, monkeypatch, capsys
):
    """Each refused with one line, nothing written and the inputs unchanged (an output
    naming an input used to replace it; a crafted result file was a traceback)."""
    test_hostile_cli_input(argv, status, fragment, inputs, silent, tmp_path, monkeypatch, capsys)


def test_outputs_never_replace_a_device_or_a_pipe_and_follow_links(tmp_path, monkeypatch, capsys):
    """--out a FIFO: refused, the FIFO kept; --out a symlink: its target written, the link
    kept; OUTDIR '.': written into the current directory."""
    monkeypatch.chdir(tmp_path)
    os.mkfifo("fifo")
    assert main(["trajectory", "--duration", "0.01", "--out", "fifo"]) == 1
    assert "fifo': it is not a regular file" in capsys.readouterr().err
    assert Path("fifo").is_fifo()
    Path("real.csv").write_text("old\n")
    Path("link.csv").symlink_to("real.csv")
    assert main(["trajectory", "--duration", "0.01", "--out", "link.csv"]) == 0
    assert Path("link.csv").is_symlink() and Path("real.csv").read_text().startswith("t [s]")
    (tmp_path / "here").mkdir()
    monkeypatch.chdir(tmp_path / "here")
    assert main(["urdf", "."]) == 0
    assert sorted(p.name for p in Path(".").iterdir()) == [
        "par4_pino.closures.json",
        "par4_pino.urdf",
        "par4_pino_lumped.urdf",
    ]


def test_a_result_and_its_run_file_appear_together(tmp_path, monkeypatch, capsys):
    """The run file cannot be written (its name is too long, the result's is not): neither
    appears (the result used to be left without its run file)."""
    monkeypatch.chdir(tmp_path)
    name = "d" * (255 - len(".npz.settings.toml") + 1) + ".npz"  # result 242 chars: legal
    assert len(name) <= 255 < len(name + ".settings.toml")
    assert main(["--quiet", "simulate", "--duration", "0.01", "--out", name]) == 1
    assert "File name too long" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_the_crafted_results_differ_from_a_good_one_only_in_their_defect(inputs):
    from par4_pino.simulation import SimulationResult

    res = SimulationResult.load(inputs["r_good_npz"])
    assert res.theta.shape == (10, 4) and res.controller == {"name": "tfpd"}


def test_an_overflowed_loop_says_so_not_nan_grew_past():
    err = errors.UnstableLoopError(1e-4, float("nan"), 1.0, {"kp": 20000.0})
    assert "the error is not finite (the state overflowed float64" in str(err)
    assert "nan rad grew" not in str(err)
    assert "max |e| = 2 rad grew past" in str(errors.UnstableLoopError(1e-4, 2.0, 1.0, {}))


def test_a_long_legal_output_name_is_written(tmp_path, monkeypatch, capsys):
    """A 250-byte name is legal; its temporary (name + ~40 bytes) was not: cut and hashed."""
    monkeypatch.chdir(tmp_path)
    name = "d" * 246 + ".csv"
    assert main(["--quiet", "trajectory", "--duration", "0.01", "--out", name]) == 0
    assert [p.name for p in tmp_path.iterdir()] == [name]


def test_a_frame_rate_above_the_sample_rate_shows_every_sample():
    from par4_pino.viewer.viewer import frame_indices

    t = np.arange(11) * 0.1
    np.testing.assert_array_equal(frame_indices(t, 1e300), np.arange(11))
    np.testing.assert_array_equal(frame_indices(t, 5.0), [0, 2, 4, 6, 8, 10])


def test_sigterm_stops_a_command_as_ctrl_c_does_and_leaves_nothing(tmp_path, monkeypatch, capsys):
    """SIGTERM while planning: exit 143, one line 'terminated', no output directory, no
    temporary, no lock; the process's SIGTERM handler is restored afterwards."""
    import signal
    import time

    from par4_pino import Robot

    def terminated(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler raises in this frame
        raise AssertionError("SIGTERM was not delivered")

    monkeypatch.setattr(Robot, "plan", terminated)
    monkeypatch.chdir(tmp_path)
    before = signal.getsignal(signal.SIGTERM)
    assert main(["plan", "--out", "p"]) == 143
    assert capsys.readouterr().err.splitlines()[-1] == "par4: error: terminated"
    assert list(tmp_path.iterdir()) == []
    assert signal.getsignal(signal.SIGTERM) is before


def test_de_keeps_its_budget_and_runs_it_all():
    """A population that fails everywhere (NaN) used to be re-evaluated by scipy past the
    budget (190 of 100); a constant objective stopped after two generations (std 0 <= 0)."""
    de = _opt("differential_evolution")
    failing = de(lambda X: np.full(len(X), np.nan), [-1, -1], [1, 1], 100, batch=10)
    assert failing.n_evaluations == 100
    assert de(lambda X: np.zeros(len(X)), [-1, -1], [1, 1], 20, batch=5).n_evaluations == 20


def test_an_objective_writing_into_its_input_changes_nothing():
    """The optimiser's positions are not the objective's to change: the same result as a
    well-behaved objective, on every backend."""

    def rude(X):
        v = np.sum(X * X, axis=1)
        X[:, 0] = 0.5
        return v

    bat = _opt("bat_optimize")
    a = bat(rude, [-1, -1], [1, 1], n_bats=4, n_iterations=3)
    b = bat(_sphere, [-1, -1], [1, 1], n_bats=4, n_iterations=3)
    assert a.f == b.f and np.array_equal(a.x, b.x)


def test_reach_keeps_minus_infinity_for_a_far_pose(robot):
    """A pose 1e150 m away is unreachable with margin −inf (a fair answer, no error); only
    NaN (1e300: inf − inf) is refused."""
    assert np.all(robot.reach([0.0, 0.0, -1e150, 0.0]).margin == -np.inf)
