"""Any trajectory: ``Trajectory.spec`` None, its dt and duration, CSV files in the columns of
``par4 trajectory``, longer references (repeated cycles, dwells, a hold), and the closed loop
and the CLI on them.

Oracles: the CSV round trip is exact (numbers written with ``repr``); a run on the file of the
paper's cycle equals the run on the cycle itself bit for bit (the same reference and period);
the loop is causal, so a run on the cycle held longer starts with the run on the cycle, bit
for bit; the time-reversed leg is the cycle read backwards (χ(T − t), −χ̇(T − t)) and its
velocities are the finite differences of its positions (within 1e-5 rad/s at dt = 1e-4 s:
the centred difference's O(dt²) error, mirrored from the forward leg's to 1e-9).
"""

from __future__ import annotations

import numpy as np
import pytest

from par4_pino import simulate
from par4_pino.cli import main
from par4_pino.errors import InputFileNotFoundError, TrajectoryError, TrajectoryFileError
from par4_pino.trajectory import Trajectory
from par4_pino.trajectory.files import CSV_HEADER

FIELDS = ("chi", "dchi", "ddchi", "theta", "dtheta", "ddtheta")


@pytest.fixture(scope="module")
def cycle(robot):
    return robot.trajectory()


@pytest.fixture
def csv_file(cycle, tmp_path):
    return cycle.to_csv(tmp_path / "cycle.csv")


def test_csv_round_trip_and_properties(cycle, csv_file, capsys, tmp_path):
    back = Trajectory.from_csv(csv_file)
    assert back.spec is None and back.to_dict()["spec"] is None
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(back, f), getattr(cycle, f), err_msg=f)
    assert back.dt == cycle.dt == 1e-4 and back.duration == pytest.approx(0.5, abs=1e-15)
    # the file of `par4 trajectory` reads the same (its times rounded to dt's decimals)
    out = tmp_path / "cli.csv"
    assert main(["trajectory", "--out", str(out)]) == 0
    cli = Trajectory.from_csv(out)
    assert cli.dt == 1e-4 and np.array_equal(cli.theta, cycle.theta)
    assert out.read_text().splitlines()[0] == ",".join(CSV_HEADER)


def _write(path, rows):
    path.write_text("\n".join([",".join(CSV_HEADER), *(",".join(map(str, r)) for r in rows)]))
    return path


@pytest.mark.parametrize(
    ("edit", "error", "fragment"),
    [
        (lambda d: d[:, :-1], TrajectoryFileError, "column 'ddtheta4 [rad/s^2]'"),
        (lambda d: d[:1], TrajectoryFileError, "at least 2"),
        (lambda d: _set(d, (3, 0), d[2, 0]), TrajectoryFileError, "line 5, column 't [s]'"),
        (lambda d: _set(d, (3, 0), d[3, 0] + 3e-5), TrajectoryFileError, "not uniformly"),
        (lambda d: _set(d, (2, 7), np.nan), TrajectoryFileError, "line 4, column 'dz [m/s]'"),
        (lambda d: _set(d, (1, 13), np.inf), TrajectoryFileError, "not finite"),
    ],
    ids=["missing column", "one sample", "time repeats", "non-uniform", "nan", "inf"],
)
def test_bad_files_name_line_and_column(cycle, tmp_path, edit, error, fragment):
    d = np.column_stack([cycle.t[:10], *(getattr(cycle, f)[:10] for f in FIELDS)])
    d = edit(d.copy())
    path = tmp_path / "bad.csv"
    head = CSV_HEADER[: d.shape[1]]
    path.write_text("\n".join([",".join(head), *(",".join(map(repr, r)) for r in d.tolist())]))
    with pytest.raises(error, match=None) as info:
        Trajectory.from_csv(path)
    assert fragment in str(info.value) and "\n" not in str(info.value), str(info.value)
    assert isinstance(info.value, ValueError)


def _set(d, idx, v):
    d[idx] = v
    return d


def test_missing_and_empty_files(tmp_path):
    with pytest.raises(InputFileNotFoundError) as info:
        Trajectory.from_csv(tmp_path / "none.csv")
    assert isinstance(info.value, FileNotFoundError)
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(TrajectoryFileError, match="empty"):
        Trajectory.from_csv(tmp_path / "empty.csv")


def test_hand_made_trajectory_checks(cycle):
    kw = {f: getattr(cycle, f) for f in (*FIELDS, "jerk")}
    t = cycle.t.copy()
    t[100:] += 1e-5  # a gap
    tr = Trajectory(t=t, spec=None, **kw)
    with pytest.raises(TrajectoryError, match="not uniformly sampled"):
        _ = tr.dt
    with pytest.raises(TrajectoryError, match="increase strictly"):
        Trajectory(t=cycle.t[::-1].copy(), spec=None, **kw)
    with pytest.raises(TrajectoryError, match="time-first"):
        Trajectory(t=cycle.t[:-1], spec=None, **kw)


def test_repeated_back_and_forth_with_dwell(cycle):
    n = len(cycle)
    tr = cycle.repeated(3, dwell=0.01)
    wait = 100
    assert tr.spec is None and len(tr) == 3 * (n - 1) + 1 + 2 * wait
    assert tr.dt == 1e-4 and tr.duration == pytest.approx(1.52, abs=1e-12)
    np.testing.assert_array_equal(tr.theta[:n], cycle.theta)
    dwell = slice(n - 1, n + wait)
    assert np.all(tr.theta[dwell] == cycle.theta[-1]) and np.all(tr.dtheta[dwell] == 0)
    back = slice(n - 1 + wait, 2 * (n - 1) + wait + 1)
    np.testing.assert_array_equal(tr.chi[back], cycle.chi[::-1])
    np.testing.assert_array_equal(tr.dchi[back], -cycle.dchi[::-1])
    fd = np.gradient(tr.theta[back], tr.dt, axis=0)
    assert np.max(np.abs(fd - tr.dtheta[back])[1:-1]) < 1e-5  # a flipped sign: ~10 rad/s
    forward = np.gradient(cycle.theta, cycle.dt, axis=0) - cycle.dtheta
    np.testing.assert_allclose((fd - tr.dtheta[back])[1:-1], -forward[::-1][1:-1], atol=1e-9)
    np.testing.assert_array_equal(tr.theta[-n:], cycle.theta)  # the third leg: forward again
    assert cycle.repeated(1) is cycle
    with pytest.raises(TrajectoryError, match="multiple of the sample time"):
        cycle.repeated(2, dwell=1.5e-4)
    with pytest.raises(TrajectoryError, match="positive integer"):
        cycle.repeated(0)
    moving = Trajectory(**{**{f: getattr(cycle, f)[:2000] for f in (*FIELDS, "jerk")},
                           "t": cycle.t[:2000]}, spec=None)  # fmt: skip
    with pytest.raises(TrajectoryError, match="at rest"):
        moving.repeated(2)


def test_runs_on_files_and_longer_references(robot, cycle, csv_file):
    plain = simulate("tfpd", robot=robot)
    on_file = simulate("tfpd", robot=robot, trajectory=Trajectory.from_csv(csv_file))
    np.testing.assert_array_equal(on_file.theta, plain.theta)
    assert on_file.settings["trajectory"] is None and on_file.settings["dt"] == 1e-4
    held = simulate("tfpd", robot=robot, trajectory=cycle.held(0.8), engine="compiled")
    assert len(held.t) == 8001 and held.settings["duration"] == pytest.approx(0.8)
    np.testing.assert_allclose(held.theta[: len(cycle)], plain.theta, rtol=0, atol=1e-9)
    assert np.all(held.theta_d[len(cycle) :] == cycle.theta[-1])
    with pytest.raises(TrajectoryError, match="at least the reference's end"):
        cycle.held(0.3)


def test_cli_simulate_and_feedforward_take_a_file(csv_file, capsys, tmp_path):
    assert main(["feedforward", "--trajectory", str(csv_file), "--out", str(tmp_path / "a")]) == 0
    assert main(["feedforward", "--out", str(tmp_path / "b")]) == 0
    assert (tmp_path / "a").read_text() == (tmp_path / "b").read_text()
    capsys.readouterr()
    assert main(["simulate", "--controller", "tfpd", "--trajectory", str(csv_file)]) == 0
    out = capsys.readouterr().out
    assert "5001 samples" in out
    assert main(["simulate", "--trajectory", str(csv_file), "--duration", "0.4"]) == 2
    assert "drop --duration" in capsys.readouterr().err
    assert main(["feedforward", "--trajectory", str(csv_file), "--dt", "1e-3"]) == 2
    assert "drop --dt" in capsys.readouterr().err
    assert main(["simulate", "--trajectory", str(tmp_path / "none.csv")]) == 1
    err = capsys.readouterr().err
    assert "no such file" in err and len(err.strip().splitlines()) == 1
