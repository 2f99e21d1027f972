"""The objective of eq (48) on the compiled closed loop, and widths files."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest

from par4_pino.errors import ParameterError
from par4_pino.optimisation.objective import FORMS, WidthsObjective, default_bounds, score
from par4_pino.optimisation.widths import load_widths, optimize_widths, save_widths

SHORT = {"dt": 2e-4}  # the paper's cycle sampled at 5 kHz (2501 samples) keeps tests fast


@pytest.fixture(scope="module")
def objective():
    return WidthsObjective(trajectory=SHORT)


def test_score_forms_against_direct_computation():
    rng = np.random.default_rng(0)
    t = np.arange(11) * 0.01
    theta_d = rng.normal(size=(11, 4))
    theta = theta_d[None] + rng.normal(size=(3, 11, 4)) * 1e-3
    e = theta - theta_d[None]
    np.testing.assert_allclose(
        score(theta, theta_d, t, "max_after", 0.05),
        np.linalg.norm(np.abs(e[:, 5:]).max(axis=1), axis=1),
    )
    np.testing.assert_allclose(
        score(theta, theta_d, t, "signed_max", 0.0), np.linalg.norm(e.max(axis=1), axis=1)
    )
    np.testing.assert_allclose(
        score(theta, theta_d, t, "iae", 0.0), np.linalg.norm(np.abs(e).sum(axis=1) * 0.01, axis=1)
    )
    theta[1, 3, 2] = np.nan
    assert score(theta, theta_d, t, "abs_max", 0.0)[1] == np.inf
    with pytest.raises(ValueError, match="unknown objective form"):
        score(theta, theta_d, t, "median", 0.0)


@pytest.mark.slow
def test_abs_max_reading_is_degenerate(objective):
    """Every candidate starts with |e_i(0)| = 0.2 rad, so ‖max|e|‖₂ = 0.4 for all widths."""
    degenerate = WidthsObjective("abs_max", trajectory=SHORT)
    lo, hi = default_bounds()
    X = np.stack([np.full(21, 0.1), lo + (hi - lo) * np.random.default_rng(1).random(21)])
    np.testing.assert_allclose(degenerate(X), 0.4, rtol=1e-12)
    g = objective(X)
    assert g[0] != g[1]  # the default form discriminates


def test_rows_are_independent_and_match_single_runs(objective):
    rng = np.random.default_rng(2)
    lo, hi = default_bounds()
    X = lo + (hi - lo) * rng.random((5, 21))
    batch = objective(X)
    singles = np.array([objective(x[None])[0] for x in X])
    np.testing.assert_array_equal(batch, singles)
    theta = objective.loop.run_theta(X[3])
    tr = objective.loop.trajectory
    assert batch[3] == score(theta[None], tr.theta, tr.t, "max_after", 0.1)[0]


def test_invalid_candidates_score_inf_and_pickling_reuses_the_loop(objective):
    X = np.full((3, 21), 0.1)
    X[1, 4] = 0.0
    X[2, 7] = np.nan
    g = objective(X)
    assert np.isfinite(g[0]) and g[1] == np.inf and g[2] == np.inf
    clone = pickle.loads(pickle.dumps(objective))
    assert clone._loop is None and clone.loop is objective.loop
    assert clone.fingerprint() == objective.fingerprint()
    with pytest.raises(ValueError, match="21 widths"):
        objective(np.full((2, 20), 0.1))


def test_bad_objective_settings():
    with pytest.raises(ValueError, match="unknown objective form"):
        WidthsObjective("mean")
    with pytest.raises(ValueError, match="settle_time"):
        WidthsObjective(settle_time=0.2, trajectory={"duration": 0.1})
    assert set(FORMS) == {"max_after", "signed_max", "iae", "abs_max"}


def test_optimize_and_save_widths(objective, tmp_path):
    res = optimize_widths(iterations=1, bats=3, objective=objective)  # no checkpoint needed
    assert res.n_evaluations == 6
    path = save_widths(res, tmp_path / "w.json", objective)
    doc = json.loads(path.read_text())
    assert doc["widths"] == [float(v) for v in res.x] and doc["objective"] == res.f
    assert (tmp_path / "w.history.json").exists()
    np.testing.assert_array_equal(load_widths(path), res.x)
    lo, hi = default_bounds()
    assert np.all(res.evaluations >= lo) and np.all(res.evaluations <= hi)


@pytest.mark.parametrize(
    ("content", "field"),
    [
        ("{", "widths"),
        (json.dumps({"objective": 1.0}), "widths"),
        (json.dumps({"widths": [0.1] * 20}), "widths"),
        (json.dumps({"widths": [0.1] * 20 + [-0.1]}), "widths[20]"),
        (json.dumps({"widths": [0.1] * 20 + ["x"]}), "widths[20]"),
    ],
)
def test_bad_widths_files(tmp_path, content, field):
    p = tmp_path / "w.json"
    p.write_text(content)
    with pytest.raises(ParameterError) as exc:
        load_widths(p)
    assert exc.value.field == field
    with pytest.raises(ParameterError, match="cannot read"):
        load_widths(tmp_path / "missing.json")


def test_candidate_whose_plant_lost_forward_kinematics_scores_inf(objective, monkeypatch):
    import dataclasses

    from par4_pino.simulation import PLANTS

    kind = objective.loop.loop.plant_kind
    monkeypatch.setattr(
        objective.loop.loop, "plant_kind", dataclasses.replace(kind, drift_tolerance=-1.0)
    )
    assert PLANTS["simplified"].drift_tolerance > 0  # only this loop's copy is strict
    assert np.all(objective(np.full((2, 21), 0.1)) == np.inf)


def test_objective_identifies_the_robot_by_value():
    """Widths are optimised for the robot passed in, not for a file path it came from."""
    from dataclasses import replace

    from par4_pino.params import load_robot

    p = load_robot()
    heavier = replace(p, arms=replace(p.arms, rod_mass=0.5))
    a, b = WidthsObjective(robot=p), WidthsObjective(robot=heavier)
    assert a.fingerprint() != b.fingerprint()
    assert b.robot.arms.rod_mass == 0.5
    with pytest.raises(ValueError, match="not both"):
        WidthsObjective(robot=p, robot_file="x.toml")


def test_cli_optimize_resume_and_refusal(tmp_path, capsys):
    from par4_pino.cli import main

    out = tmp_path / "w.json"
    args = ["optimize", "--iterations", "1", "--bats", "3", "--no-progress", "--out", str(out)]
    assert main(args) == 0
    first = json.loads(out.read_text())
    assert len(first["widths"]) == 21 and first["n_evaluations"] == 6
    capsys.readouterr()
    assert main(args) == 0  # the same finished run again: its result, said so
    assert "already complete" in capsys.readouterr().err
    assert json.loads(out.read_text())["widths"] == first["widths"]
    assert main([*args[:2], "2", *args[3:]]) == 2  # more iterations: refused, nothing lost
    assert "--resume" in capsys.readouterr().err
    assert main([*args, "--seed", "5"]) == 2  # another run's finished checkpoint: refused
    assert "--overwrite" in capsys.readouterr().err
    assert json.loads(out.read_text())["widths"] == first["widths"]
    assert main([*args, "--resume"]) == 0  # a finished run resumes to the same result
    assert json.loads(out.read_text())["widths"] == first["widths"]
    assert main([*args[:2], "2", *args[3:], "--resume"]) == 0  # extended by one iteration
    assert json.loads(out.read_text())["n_evaluations"] == 9
