"""``par4 plan`` (issue 20): files, their columns, exit codes, nothing half-written."""

from __future__ import annotations

import csv
import importlib.util
import json

import numpy as np
import pytest

from par4_pino.cli import main
from par4_pino.cli.dynamics import trajectory_header


def run(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.slow
def test_plan_writes_trajectory_and_summary(capsys, tmp_path):
    out = tmp_path / "adept"
    rc, stdout, err = run(capsys, "plan", "--cycle", "adept", "--grid", "120", "--out", str(out))
    assert rc == 0, err
    assert "cycle time" in stdout and "picks/min" in stdout and "planning" in err
    summary = json.loads((out / "summary.json").read_text())
    T = summary["cycle_time"]
    assert summary["picks_per_minute"] == pytest.approx(60 / T)
    assert summary["binding"] and summary["settings"]["grid"] == 120
    with open(out / "trajectory.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == trajectory_header()
    data = np.array(rows[1:], dtype=float)
    assert data[0, 0] == 0 and data[-1, 0] == pytest.approx(np.ceil(T / 1e-4) * 1e-4)
    assert np.allclose(data[-1, 1:5], data[0, 1:5], atol=1e-12)  # a round trip
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporaries


@pytest.mark.slow
def test_plan_reads_its_own_csv_as_waypoints(capsys, tmp_path):
    rc, _, err = run(capsys, "plan", "--grid", "60", "--dt", "1e-3", "--out", str(tmp_path / "a"))
    assert rc == 0, err
    src = tmp_path / "a" / "trajectory.csv"
    rc, _, err = run(
        capsys, "plan", "--cycle", str(src), "--grid", "60", "--out", str(tmp_path / "b")
    )
    assert rc == 0, err
    first = json.loads((tmp_path / "a" / "summary.json").read_text())["cycle_time"]
    again = json.loads((tmp_path / "b" / "summary.json").read_text())["cycle_time"]
    # the waypoints are the first plan's samples at 1 ms, the same curve, but spaced by its
    # time law: they crowd at the rests, where a uniform grid in s then resolves less of the
    # path (8 % longer at 60 intervals); never shorter than the optimum on the curve
    assert first * (1 - 1e-3) <= again <= 1.10 * first


@pytest.mark.parametrize(
    "argv, code, match",
    [
        (["--cycle", "zigzag"], 2, "not paper, adept or an existing CSV"),
        (["--margin", "1.5"], 2, "must be in (0, 1]"),
        (["--grid", "2"], 2, "at least 4"),
        (["--method", "fastest"], 2, "method"),
        (["--dwell", "-1"], 2, ">= 0"),
        pytest.param(
            ["--method", "ocp"],
            2,
            "not installed",
            marks=pytest.mark.skipif(
                importlib.util.find_spec("par4_pino.planning.ocp") is not None,
                reason="the OCP is installed",
            ),
        ),
    ],
)
def test_plan_usage_errors(capsys, tmp_path, argv, code, match):
    out = tmp_path / "o"
    rc, _, err = run(capsys, "plan", *argv, "--out", str(out))
    assert rc == code and match in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_plan_data_errors_leave_nothing(capsys, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x,y,z,phi\n0,0,0,-0.45,0\n0,0.1,0,-0.45,0\n")
    out = tmp_path / "o"
    rc, _, err = run(capsys, "plan", "--cycle", str(bad), "--out", str(out))
    assert rc == 1 and "row 2" in err and "increase" in err
    assert not list(out.glob("*"))
    rc, _, err = run(capsys, "--payload", "-1", "plan", "--out", str(out))
    assert rc == 2
