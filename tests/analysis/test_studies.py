"""The studies of what the results depend on: resume after an interruption gives the same
numbers, a finished study recomputes nothing, another configuration is refused; each study's
physics against an independent oracle; ``par4 study``; the report's extended section."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from par4_pino.analysis.studies import (
    CHECKPOINT,
    STUDIES,
    StudyCheckpointError,
    make_study,
    run_study,
)
from par4_pino.analysis.studies.attribution import ctc_error_fraction, min_time_bounds
from par4_pino.analysis.studies.generalisation import random_cycles
from par4_pino.analysis.studies.optimisers import sign_test
from par4_pino.analysis.studies.robustness import RobustnessBatch, sample_variations
from par4_pino.simulation import ClosedLoop, PlantVariation, SimulationSettings, simulate

ROOT = Path(__file__).resolve().parents[2]
#: A small robustness study (4 plants, two controllers): cheap, every code path.
SMALL = {"runs": 4, "controllers": ["TFPD", "CTC (exact model)"]}


class StopStudyError(Exception):
    pass


def _stop_after(k):
    def on_task(key, i, n):
        if i >= k:
            raise StopStudyError(key)

    return on_task


def _numbers(out: Path, name: str) -> dict:
    data = json.loads((out / f"{name}.json").read_text(encoding="utf-8"))
    data.pop("versions")
    return data


@pytest.mark.slow
def test_an_interrupted_study_resumes_to_the_same_numbers(robot, tmp_path):
    """Interrupted after 5 of its 13 tasks (the BA widths, then 3 protocols × 2 controllers ×
    (nominal + 1 chunk)) and run again, the robustness study writes the same JSON as an
    uninterrupted run, and only the missing tasks ran."""
    whole = run_study(make_study("robustness", robot, quick=True, **SMALL), tmp_path / "a")
    with pytest.raises(StopStudyError):
        run_study(
            make_study("robustness", robot, quick=True, **SMALL),
            tmp_path / "b",
            on_task=_stop_after(5),
        )
    saved = json.loads((tmp_path / "b" / CHECKPOINT).read_text(encoding="utf-8"))
    assert len(saved["done"]) == 5 and saved["finished"] is False
    resumed = run_study(make_study("robustness", robot, quick=True, **SMALL), tmp_path / "b")
    assert (whole.tasks, whole.ran, resumed.ran) == (13, 13, 8)
    assert _numbers(tmp_path / "a", "robustness") == _numbers(tmp_path / "b", "robustness")
    # finished: nothing recomputed, the same outputs
    again = run_study(make_study("robustness", robot, quick=True, **SMALL), tmp_path / "b")
    assert again.ran == 0
    assert _numbers(tmp_path / "b", "robustness") == _numbers(tmp_path / "a", "robustness")
    # another configuration is refused, naming the setting; restart discards the checkpoint
    other = make_study("robustness", robot, quick=True, runs=5, controllers=SMALL["controllers"])
    with pytest.raises(StudyCheckpointError, match="runs: 4 in the checkpoint, 5 now"):
        run_study(other, tmp_path / "b")
    assert run_study(other, tmp_path / "b", restart=True).ran == 13


@pytest.mark.slow
def test_robustness_through_worker_processes_is_the_same(robot, tmp_path):
    """The Monte-Carlo split over two worker processes (each building its own compiled loop)
    gives the numbers of the in-process run, bit for bit."""
    from par4_pino.optimisation import make_backend

    small = {"runs": 4, "controllers": ["TFPD"]}
    here = run_study(make_study("robustness", robot, quick=True, **small), tmp_path / "a")
    with make_backend("process", workers=2) as be:
        there = run_study(
            make_study("robustness", robot, quick=True, **small), tmp_path / "b", backend=be
        )
    assert here.data["results"] == there.data["results"]


@pytest.mark.slow
def test_robustness_batch_is_the_single_runs(robot):
    """A chunk of plants through the backend's callable equals each plant run alone, with
    the metrics recomputed here from the SimulationResult."""
    V, drawn = sample_variations(2, seed=3)
    batch = RobustnessBatch(robot.params, "TFPD", None, "smooth")
    m = batch(V)
    for k in range(2):
        var = PlantVariation.from_vector(V[k], 4, differenced_velocity=True)
        r = ClosedLoop(
            "tfpd",
            "complete",
            robot=robot,
            settings=SimulationSettings(initial_offset=0.0, velocity_uncertainty=False),
            variation=var,
        ).run("compiled")
        np.testing.assert_allclose(m[k, :4], np.sqrt(np.mean(r.error**2, axis=0)), rtol=1e-12)
        np.testing.assert_allclose(m[k, 4:8], np.max(np.abs(r.error), axis=0), rtol=1e-12)
        np.testing.assert_allclose(m[k, 8:12], np.max(np.abs(r.tau), axis=0), rtol=1e-12)
        # the gap range: g = Δz0 + pφ of the poses that forward kinematics gives for θ(t)
        p = robot.params
        chi = robot.forward_kinematics(r.theta, guess=robot.trajectory().chi)
        g = p.platform.height_offset + p.pitch * chi[:, 3]
        np.testing.assert_allclose(m[k, 13:15], [g.min(), g.max()], rtol=0, atol=1e-9)
    assert m[:, 12].tolist() == [1.0, 1.0] and m[:, 15].tolist() == [1.0, 1.0]
    # the sample: seeded, within its distributions
    V2, again = sample_variations(2, seed=3)
    np.testing.assert_array_equal(V, V2)
    assert np.all((drawn["payload_mass"] >= 0) & (drawn["payload_mass"] <= 0.5))
    assert np.all((drawn["encoder_bits"] >= 20) & (drawn["encoder_bits"] <= 26))


@pytest.mark.slow
def test_mean_error_identity_of_a_linear_pd(robot):
    """Unsaturated, without eq (50), exact feedforward on the exact plant: ∫e dt = (K_d/K_p)e₀
    to 1.5 % on every joint (the rest: e(T), [Mė] and the O(e²) model terms); CTC on its
    exact model: (K_cd/K_cp)e₀ to 0.5 %."""
    linear = SimulationSettings(torque_limit=1e9, uncertainty=0.0)
    for name, ratio, tol in (("tfpd", 2e2 / 2e4, 0.015), ("ctc", 4e2 / 2e4, 0.005)):
        r = simulate(
            name, "complete", robot=robot, settings=linear, engine="compiled", model="complete"
        )
        integral = np.trapezoid(r.error, r.t, axis=0) / r.error[0]
        np.testing.assert_allclose(integral, ratio, rtol=tol)


def test_ctc_fraction_is_its_error_dynamics():
    """Oracle: a fine explicit integration of ë + 400ė + 2·10⁴e = 0 from (1, 0)."""
    dt, e, de, t = 1e-7, 1.0, 0.0, 0.0
    while t < 0.0089 - 1e-12:
        dde = -400 * de - 2e4 * e
        e, de, t = e + dt * de + 0.5 * dt * dt * dde, de + dt * dde, t + dt
    assert ctc_error_fraction(0.0089) == pytest.approx(e, rel=1e-4)
    assert ctc_error_fraction(0.0089) == pytest.approx(0.707, abs=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["tfpd", "tffpd", "ctc"])
def test_no_run_enters_the_band_before_the_bound(robot, controller):
    """The reach-only estimate is consistent with the runs: no run at ±100 N m enters the
    2·10⁻³ rad band before it (the paper's setting, every joint; an estimate, not a bound:
    it leaves out the Coriolis terms). The single-joint estimate uses the complete model's
    effective inertia 1/(M⁻¹)_jj, which is below M_jj (M positive definite: (M⁻¹)_jj ≥
    1/M_jj): by 5–8 % at the default robot's physical start."""
    tr = robot.trajectory()
    b = min_time_bounds(robot, tr, offset=0.2, torque_limit=100.0, band=2e-3)
    r = simulate(controller, "complete", robot=robot, trajectory=tr, engine="compiled")
    first = np.array([r.t[np.argmax(np.abs(r.error[:, j]) <= 2e-3)] for j in range(4)])
    assert np.all(first >= b["reach"])
    assert np.all(b["reach"] < b["coupled"]) and np.all(b["coupled"] <= b["single_joint"] * 1.2)
    ratio = b["effective_inertia"] / b["mass_diagonal"]
    assert np.all((ratio > 0.85) & (ratio < 0.97)), ratio
    np.testing.assert_allclose(
        b["single_joint"], 2 * np.sqrt(0.198 * b["effective_inertia"] / 100.0), rtol=1e-12
    )


@pytest.mark.slow
def test_inertia_sweep_is_the_complete_model(robot, tmp_path):
    """The linear formula of the sweep against direct complete-model evaluations (the study's
    own checks, ≤ 1e-10 N m) and, here, the review's I_zz = 3·10⁻⁴ kg m² row recomputed with
    Pinocchio's model rebuilt with that I_zz."""
    from par4_pino.complete import CompleteModel

    study = make_study("inertia", robot, quick=True)
    run = run_study(study, tmp_path / "inertia")
    d = run.data
    assert d["linear_residual"] <= 1e-10
    p = robot.params
    heavy = replace(p, platform=replace(p.platform, shaft_inertia=3e-4))
    tr = robot.trajectory()
    direct = CompleteModel(heavy).inverse_dynamics(tr.theta, tr.dtheta, tr.ddtheta, chi=tr.chi)
    peaks = np.max(np.abs(direct - robot.feedforward(tr)), axis=0)
    row = next(r for r in d["review"] if r["izz"] == 3e-4)
    np.testing.assert_allclose(row["ours"], peaks, rtol=1e-9)
    np.testing.assert_allclose(row["ours"], row["review"], atol=0.006)  # the review's table
    assert (tmp_path / "inertia" / "inertia_sweeps.png").stat().st_size > 10_000


def test_random_cycles_are_feasible_and_seeded(robot):
    from par4_pino.trajectory import PickAndPlaceSpec

    a, b = random_cycles(robot, 3, seed=7), random_cycles(robot, 3, seed=7)
    assert a == b
    for spec in a:
        s = PickAndPlaceSpec(
            **{k: tuple(v) if isinstance(v, list | tuple) else v for k, v in spec.items()}
        )
        tr = robot.trajectory(s)
        assert np.max(np.abs(robot.feedforward(tr))) <= 80.0
        assert 0.2 - 1e-12 <= math.dist(s.start, s.end) <= 0.35 + 1e-12


def test_sign_test_is_the_binomial_test():
    """Oracle: scipy's exact binomial test (p = ½, two-sided)."""
    scipy_stats = pytest.importorskip("scipy.stats")
    for k, n in ((0, 10), (2, 10), (5, 10), (9, 10), (3, 7)):
        diff = np.r_[np.ones(k), -np.ones(n - k), np.zeros(3)]  # ties are dropped
        want = scipy_stats.binomtest(k, n, 0.5).pvalue
        assert sign_test(diff) == pytest.approx(want, rel=1e-12)


def test_every_study_has_a_quick_configuration(robot):
    for name in STUDIES:
        quick, full = make_study(name, robot, quick=True), make_study(name, robot)
        assert quick.config() != full.config(), name
        assert len(quick.tasks()) <= len(full.tasks()), name
    with pytest.raises(ValueError, match="unknown study"):
        make_study("nope", robot)
    with pytest.raises(ValueError, match="controllers"):
        make_study("robustness", robot, controllers=["PID"])


def _cli(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "par4_pino", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env={**__import__("os").environ, "PYTHONPATH": str(ROOT)},
        timeout=600,
    )


@pytest.mark.slow
def test_cli_study_writes_resumes_and_refuses(tmp_path):
    r = _cli("study", "inertia", "--quick", "--out", "inertia", "--json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out[0]["study"] == "inertia" and out[0]["ran"] == 1
    data = json.loads((tmp_path / "inertia" / "inertia.json").read_text(encoding="utf-8"))
    assert data["study"] == "inertia"  # strict JSON: json.loads would accept NaN, the writer not
    r = _cli("study", "inertia", "--quick", "--out", "inertia", cwd=tmp_path)
    assert r.returncode == 0 and "was finished: nothing recomputed" in r.stderr
    r = _cli("study", "inertia", "--out", "inertia", cwd=tmp_path)  # full config, same DIR
    last = r.stderr.splitlines()[-1]
    assert r.returncode == 1 and last.startswith("par4: error:") and "another config" in last
    assert r.stderr.count("error") == 1
    for argv, fragment in (
        (("study", "nope"), "unknown study 'nope'"),
        (("study", "inertia", "--widths", "w.json"), "w.json"),
        (("study", "inertia", "--workers", "2"), "workers"),
    ):
        r = _cli(*argv, cwd=tmp_path)
        assert r.returncode in (1, 2) and fragment in r.stderr and r.stderr.count("\n") == 1


@pytest.mark.slow
def test_report_gathers_the_sections(robot, tmp_path):
    """The extended report's "What the results depend on": each section, its figures linked
    in report.md and embedded in report.html."""
    from par4_pino.report.reproduce import _with_studies, render_html, render_markdown

    run = run_study(make_study("inertia", robot, quick=True), tmp_path / "studies" / "inertia")
    blocks = [("h1", "report"), ("h2", "Figures")]
    blocks = _with_studies(blocks, [run], tmp_path)
    md = render_markdown(blocks)
    assert md.index("## What the results depend on") < md.index("## Figures")
    assert "](studies/inertia/inertia_sweeps.png)" in md
    assert "| 3e-04 |" in md
    page = render_html(blocks, tmp_path)
    assert page.count("data:image/png;base64,") == 2 and "<h3>Inertia" in page


@pytest.mark.slow
def test_generalisation_with_the_default_widths_is_tffpd(robot, tmp_path):
    """Given the default widths as "BA" widths, BA-TFFPD is TFFPD on every cycle: the ratios
    are exactly 1; and TFPD from a smooth start tracks within a milliradian."""
    from par4_pino.control.fuzzy import DEFAULT_WIDTHS

    study = make_study("generalisation", robot, quick=True, cycles=1, widths=DEFAULT_WIDTHS)
    d = run_study(study, tmp_path / "g").data
    for protocol in ("paper", "smooth"):
        r = d["summary"][protocol]["g"]["ratio_to_ba"]["TFFPD"]
        assert r["median"] == 1.0 and r["ci95"] == [1.0, 1.0]
    assert all(run["smooth"]["TFPD"]["max_after"] < 1e-3 for run in d["runs"])
    assert len(d["cycles"]) == 2 and d["cycles"][0]["lift"] == 0.025  # the paper's, then one


@pytest.mark.slow
def test_optimisers_study_spends_the_budget(robot, tmp_path):
    """One seed, one population per run: every run spends exactly the budget, its best is the
    least of its raw values, and BA's widths on the bounds are counted from its best point."""
    pytest.importorskip("nevergrad")
    study = make_study("optimisers", robot, quick=True, seeds=1, budget=20)
    run = run_study(study, tmp_path / "o")
    done = json.loads((tmp_path / "o" / CHECKPOINT).read_text(encoding="utf-8"))["done"]
    for c in ("default", "iae", "wide"):
        for m in ("bat", "random", "cma", "de"):
            rec = done[f"run/{c}/{m}/0"]
            assert rec["n_evaluations"] == 20
            assert rec["f"] == min(v for v in rec["values"] if v is not None)
        bat = done[f"run/{c}/bat/0"]
        lo, hi = study.box(c)
        on = int(
            np.sum(
                np.isclose(bat["x"], lo[0], rtol=1e-9, atol=0)
                | np.isclose(bat["x"], hi[0], rtol=1e-9, atol=0)
            )
        )
        assert run.data["summary"][c]["methods"]["bat"]["widths_on_bounds"] == [on]
    assert (tmp_path / "o" / "optimisers_wide.png").exists()


def test_a_checkpoint_of_runs_judged_before_the_mode_check_is_refused(robot, tmp_path):
    """A checkpoint whose runs were judged without the plants' assembly-mode check (no
    ``run_checks`` in its identity: collisions were scored as errors) is refused, naming
    the difference; ``restart`` starts afresh."""
    from par4_pino.analysis.studies import base

    study = make_study("robustness", robot, quick=True)
    old = {k: v for k, v in study.identity().items() if k != "run_checks"}
    path = tmp_path / "checkpoint.json"
    path.write_text(json.dumps({"format": base._FORMAT, "identity": old, "done": {}}))
    with pytest.raises(base.StudyCheckpointError, match="run_checks: None in the checkpoint"):
        base._load_checkpoint(path, study.identity(), restart=False)
    assert base._load_checkpoint(path, study.identity(), restart=True) == {}
