"""The evaluation of §III-C: simplified vs complete torques, its table, figures, files and CLI.

Oracles: the table against a direct numpy computation on the stored series; the lumped
complete model against the simplified model (≤ 1e-8 relative, both built independently); the
error budget against linearity of the dynamics in the inertial parameters; the rod term
against the kinetic energy of the rods computed from Pinocchio's frame velocities.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import par4_pino.analysis as analysis
import par4_pino.cli.evaluate  # noqa: F401  (registers ``par4 evaluate``)
from par4_pino.analysis import (
    FIGURE_FILES,
    LUMPED_RTOL,
    PAPER_MAX_ERRORS,
    ModelEvaluation,
    OutputError,
    error_budget,
    evaluate_models,
    write_evaluation_figures,
)
from par4_pino.analysis.evaluation import _budget_variants
from par4_pino.analysis.figures import PNG_SIGNATURE, atomic_write_bytes, png_figure
from par4_pino.cli import main
from par4_pino.complete import CompleteModel

#: A PNG of one of Figs 4–7 is far larger than this [bytes] (an empty canvas is ~5 kB).
MIN_PNG_BYTES = 20_000


@pytest.fixture(scope="module")
def evaluation(robot) -> ModelEvaluation:
    """The evaluation along the paper's cycle at its full resolution (5001 samples)."""
    return evaluate_models(robot)


@pytest.fixture(scope="module")
def coarse(robot):
    """The paper's cycle sampled at 2 ms (251 samples), for the five-model error budget."""
    return robot.trajectory(dt=2e-3)


def _temp_files(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name.endswith(".tmp"))


# ---------------------------------------------------------------------------- evaluation
@pytest.mark.slow
def test_evaluation_runs_on_the_default_cycle(evaluation, robot):
    ev = evaluation
    n = robot.trajectory().spec.n_samples
    assert len(ev.trajectory) == n == 5001
    for a in (ev.tau_simplified, ev.tau_complete, ev.tau_lumped, ev.abs_error):
        assert a.shape == (n, 4)
        assert np.all(np.isfinite(a))
    np.testing.assert_array_equal(ev.tau_simplified, robot.feedforward(ev.trajectory))
    # The complete model really differs (rod inertia), but stays close (paper: "very close").
    err, peak = ev.max_abs_error, np.max(np.abs(ev.tau_simplified), axis=0)
    assert np.all(err > 0.05), err
    assert np.all(err < 0.2 * peak), (err, peak)
    assert ev.robot["fingerprint"] == robot.params.fingerprint()
    assert {"par4_pino", "numpy", "casadi", "pinocchio"} <= set(ev.versions)


@pytest.mark.slow
def test_lumped_complete_model_equals_the_simplified_model(evaluation):
    ev = evaluation
    direct = np.max(np.abs(ev.tau_lumped - ev.tau_simplified)) / np.max(np.abs(ev.tau_simplified))
    assert ev.lumped_rel_diff == pytest.approx(direct, rel=1e-12, abs=0.0)
    assert ev.lumped_rel_diff <= LUMPED_RTOL
    assert ev.lumped_ok
    assert "ok" in ev.table_markdown().splitlines()[-1]


@pytest.mark.slow
def test_table_equals_a_direct_numpy_computation(evaluation):
    ev = evaluation
    t, dd = ev.trajectory.t, ev.trajectory.ddtheta
    diff = ev.tau_complete - ev.tau_simplified
    k_err = np.argmax(np.abs(diff), axis=0)
    k_acc = np.argmax(np.abs(dd), axis=0)
    rows = ev.joints
    assert [r.joint for r in rows] == [1, 2, 3, 4]
    for j, r in enumerate(rows):
        assert r.max_abs_error == np.max(np.abs(diff[:, j]))
        assert r.t_max_error == t[k_err[j]]
        assert r.error_at_max == diff[k_err[j], j]
        assert r.max_abs_ddtheta == np.max(np.abs(dd[:, j]))
        assert r.t_max_ddtheta == t[k_acc[j]]
        assert r.abs_ddtheta_at_error == abs(dd[k_err[j], j])
        assert r.peak_abs_tau == np.max(np.abs(ev.tau_simplified[:, j]))
        assert r.paper_max_error == PAPER_MAX_ERRORS[j]
        assert r.relative_error == r.max_abs_error / r.peak_abs_tau
        assert r.at_max_ddtheta == (r.t_nearest_ddtheta_peak == r.t_max_ddtheta)


@pytest.mark.slow
def test_nearest_acceleration_peak_is_the_nearest_local_maximum(evaluation):
    ev = evaluation
    t, a = ev.trajectory.t, np.abs(ev.trajectory.ddtheta)
    for j, r in enumerate(ev.joints):
        peaks = [
            k for k in range(1, len(t) - 1) if a[k, j] > a[k - 1, j] and a[k, j] >= a[k + 1, j]
        ]
        assert peaks, "|θ̈| has no interior maximum"
        nearest = min(abs(t[k] - r.t_max_error) for k in peaks)
        kn = int(np.flatnonzero(t == r.t_nearest_ddtheta_peak)[0])
        assert kn in peaks
        assert abs(r.t_nearest_ddtheta_peak - r.t_max_error) == pytest.approx(nearest, abs=1e-15)


@pytest.mark.slow
def test_table_csv_and_markdown_carry_the_table(evaluation):
    ev = evaluation
    rows = list(csv.reader(io.StringIO(ev.table_csv())))
    header, body = rows[0], rows[1:]
    assert len(body) == 4
    assert "max_abs_error [N m]" in header and "t_max_error [s]" in header
    col = {name: i for i, name in enumerate(header)}
    for r, line in zip(ev.joints, body):
        assert int(line[col["joint"]]) == r.joint
        assert float(line[col["max_abs_error [N m]"]]) == r.max_abs_error  # repr round-trips
        assert float(line[col["t_max_error [s]"]]) == r.t_max_error
        assert float(line[col["paper_max_error [N m]"]]) == r.paper_max_error
        assert line[col["at_max_ddtheta"]] == ("true" if r.at_max_ddtheta else "false")
    md = ev.table_markdown().splitlines()
    table = [ln for ln in md if ln.startswith("| ") and ln[2].isdigit()]
    assert len(table) == 4
    for r, ln in zip(ev.joints, table):
        cells = [c.strip() for c in ln.strip("|").split(" | ")]
        assert cells[0] == str(r.joint)
        assert cells[1] == f"{r.max_abs_error:.3f}"
        assert cells[2] == f"{r.paper_max_error:.1f}"
        assert cells[3] == f"{r.t_max_error:.4f}"


@pytest.mark.slow
def test_to_dict_is_json_and_save_load_round_trips(evaluation, tmp_path):
    ev = evaluation
    d = json.loads(json.dumps(ev.to_dict(), allow_nan=False))
    assert d["lumped_check"]["ok"] is True
    assert [row["max_abs_error"] for row in d["joints"]] == list(ev.max_abs_error)
    assert d["paper_max_errors"] == list(PAPER_MAX_ERRORS)
    assert "series" not in d
    assert len(ev.to_dict(series=True)["series"]["tau_complete"]) == len(ev.trajectory)
    files = ev.save(tmp_path / "new" / "dir")
    assert [f.name for f in files] == [
        "evaluation_table.csv",
        "evaluation_table.md",
        "evaluation.json",
        "evaluation.npz",
    ]
    assert all(f.is_file() and f.stat().st_size > 0 for f in files)
    back = ModelEvaluation.load(tmp_path / "new" / "dir")
    for name in ("tau_simplified", "tau_complete", "tau_lumped"):
        np.testing.assert_array_equal(getattr(back, name), getattr(ev, name))
    np.testing.assert_array_equal(back.trajectory.ddtheta, ev.trajectory.ddtheta)
    assert back.trajectory.spec == ev.trajectory.spec
    assert back.table() == ev.table()
    assert back.table_markdown() == ev.table_markdown()


@pytest.mark.slow
def test_evaluation_rejects_series_of_the_wrong_shape(evaluation):
    ev = evaluation
    with pytest.raises(ValueError, match="tau_complete"):
        ModelEvaluation(ev.trajectory, ev.tau_simplified, ev.tau_complete[:-1], ev.tau_lumped)


# ---------------------------------------------------------------------------- figures
def _check_pngs(paths: list[Path]) -> None:
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == PNG_SIGNATURE, p
        assert len(data) > MIN_PNG_BYTES, (p, len(data))


@pytest.mark.slow
def test_figures_are_written_and_replaced_atomically(evaluation, tmp_path):
    out = tmp_path / "figs"
    paths = write_evaluation_figures(evaluation, out)
    assert [p.name for p in paths] == list(FIGURE_FILES.values())
    assert sorted(p.name for p in out.iterdir()) == sorted(FIGURE_FILES.values())
    _check_pngs(paths)
    before = {p.name: (os.stat(p).st_ino, p.read_bytes()) for p in paths}
    again = write_evaluation_figures(evaluation, out)
    assert again == paths
    assert sorted(p.name for p in out.iterdir()) == sorted(FIGURE_FILES.values())  # no temps
    _check_pngs(again)
    for p in again:
        ino, data = before[p.name]
        assert os.stat(p).st_ino != ino, f"{p.name} was rewritten in place, not replaced"
        assert p.read_bytes() == data  # same evaluation, same picture


def test_a_failed_drawing_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "f.png"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError, match="drawing failed"):
        with png_figure(target) as (_fig, ax):
            ax.plot([0, 1], [0, 1])
            raise RuntimeError("drawing failed")
    assert target.read_bytes() == b"old"
    assert _temp_files(tmp_path) == []


@pytest.mark.slow
def test_unwritable_figure_directory_raises_output_error(evaluation, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    with pytest.raises(OutputError) as info:
        write_evaluation_figures(evaluation, blocker / "figs")
    assert info.value.path == blocker / "figs"
    with pytest.raises(OutputError):
        atomic_write_bytes(blocker / "x.png", b"data")
    assert isinstance(info.value, OSError)


# ---------------------------------------------------------------------------- error budget
@pytest.mark.slow
def test_error_budget_is_exact_and_dominated_by_rod_inertia(robot, coarse):
    ev = evaluate_models(robot, coarse)
    budget = error_budget(robot, coarse)
    scale = np.max(np.abs(budget.total))
    assert np.max(np.abs(budget.residual)) <= 1e-9 * scale  # linear in the inertias
    np.testing.assert_allclose(budget.total, ev.difference, atol=1e-9 * scale, rtol=0)
    parts = budget.max_abs()
    assert set(parts) == set(analysis.BUDGET_SOURCES) | {"total"}
    assert np.all(parts["rod_inertia"] >= 0.8 * parts["total"])
    for k in ("rod_radius", "arm_radius", "shaft_inertia"):
        assert np.all(parts[k] < 0.1 * parts["total"]), k
    # The dumbbell has more rotational inertia than the uniform rod: the complete model needs
    # less torque to accelerate, so Δτ opposes θ̈ on the whole.
    for j in range(4):
        assert (
            np.corrcoef(budget.contributions["rod_inertia"][:, j], coarse.ddtheta[:, j])[0, 1]
            < -0.5
        )
    assert budget.table_markdown().count("\n") == 2 + 5


def test_rod_term_is_the_rods_missing_rotational_energy(robot, coarse):
    """½θ̇ᵀ(M_base − M_lumped)θ̇ = Σ_rods ½ (m l²/12 − m l²/4) |ω⊥|², ω from Pinocchio."""
    p = robot.params
    base = CompleteModel(_budget_variants(p)["base"])
    lumped = CompleteModel(p, lumped=True)
    m, l = p.arms.rod_mass, p.arms.rod_length
    d_inertia = m * l**2 / 12 - m * l**2 / 4
    rods = [f"rod{i}_{s}" for i in (1, 2, 3, 4) for s in ("plus", "minus")]
    checked = 0
    for k in range(10, len(coarse) - 10, 40):  # in motion: θ̇ = 0 at both ends
        th, dth, chi = coarse.theta[k], coarse.dtheta[k], coarse.chi[k]
        a_b = base.assemble(th, dtheta=dth, chi=chi)
        a_l = lumped.assemble(th, dtheta=dth, chi=chi)
        Mb, _ = base.reduced_dynamics(a_b)
        Ml, _ = lumped.reduced_dynamics(a_l)
        d_t = 0.5 * dth @ (Mb - Ml) @ dth
        mdl = base.model
        data = mdl.createData()
        pin.forwardKinematics(mdl, data, a_b.q, a_b.v)
        w2 = 0.0
        for name in rods:
            fid = mdl.getFrameId(name)
            vel = pin.getFrameVelocity(mdl, data, fid, pin.LOCAL)  # frame x along the rod
            w = np.array(vel.angular)
            w2 += w[1] ** 2 + w[2] ** 2
        expected = 0.5 * d_inertia * w2
        assert expected < 0
        assert d_t == pytest.approx(expected, rel=1e-9, abs=1e-12)
        checked += 1
    assert checked >= 5


# ---------------------------------------------------------------------------- CLI
@pytest.mark.slow
def test_cli_writes_figures_and_tables_and_prints_json(tmp_path, capsys):
    out = tmp_path / "results" / "evaluation"
    assert main(["evaluate", "--out", str(out), "--json"]) == 0
    captured = capsys.readouterr()
    d = json.loads(captured.out)
    assert len(d["joints"]) == 4 and d["lumped_check"]["ok"] is True
    names = {Path(f).name for f in d["files"]}
    expected = set(FIGURE_FILES.values()) | {
        "evaluation_table.csv",
        "evaluation_table.md",
        "evaluation.json",
        "evaluation.npz",
    }
    assert names == expected
    assert {p.name for p in out.iterdir()} == expected
    _check_pngs([out / n for n in FIGURE_FILES.values()])
    back = ModelEvaluation.load(out)
    assert [r["max_abs_error"] for r in d["joints"]] == list(back.max_abs_error)


@pytest.mark.slow
def test_cli_prints_a_summary_and_writes_the_table(evaluation, tmp_path, capsys, monkeypatch):
    def fake(robot, progress=None):
        progress("a stage")
        return evaluation

    monkeypatch.setattr(analysis, "evaluate_models", fake)
    out = tmp_path / "out"
    assert main(["evaluate", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.out.splitlines() == evaluation.summary()
    for j in evaluation.joints:  # each joint's figure beside the paper's
        line = captured.out.splitlines()[j.joint]
        assert f"{j.max_abs_error:.3f} N m" in line and f"paper {j.paper_max_error:g}" in line
    assert "par4: a stage" in captured.err and "wrote 8 files" in captured.err
    table = (out / "evaluation_table.md").read_text(encoding="utf-8")
    assert table == evaluation.table_markdown()


@pytest.mark.slow
def test_cli_unwritable_directory_is_one_error_line(tmp_path, capsys):
    blocker = tmp_path / "regular_file"
    blocker.write_text("x")
    status = main(["evaluate", "--out", str(blocker / "sub")])
    captured = capsys.readouterr()
    assert status == 1
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("par4: error: ")
    assert str(blocker / "sub") in lines[0]


def test_cli_bad_robot_file_is_one_error_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[arms]\nrod_length = -1\n')
    out = tmp_path / "out"
    status = main(["--robot", str(bad), "evaluate", "--out", str(out)])
    captured = capsys.readouterr()
    assert status == 1
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("par4: error: ") and "parameter" in lines[0]
    assert not out.exists()
