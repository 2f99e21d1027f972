"""The optimiser comparison (BA vs random search, CMA-ES, DE): budgets, bounds, statistics, CLI.

The closed-loop runs use a short cycle (0.2 s, 2001 samples: a faster one drives the
sub-platforms into each other in the paper's 0.2 rad transient) and ``settle_time = 0.05`` s
so that the ``max_after`` form of eq (48) has samples to measure; the statistics and validation
tests use the cheap :class:`~par4_pino.optimisation.testfunctions.Sphere`.
"""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest

from par4_pino.analysis.figures import PNG_SIGNATURE
from par4_pino.analysis.optimisers import (
    METHOD_LABELS,
    METHODS,
    OUTPUT_FILES,
    compare_optimisers,
    write_comparison_outputs,
)
from par4_pino.cli import main
from par4_pino.control.fuzzy import DEFAULT_WIDTHS
from par4_pino.optimisation.objective import WidthsObjective, default_bounds
from par4_pino.optimisation.testfunctions import Sphere

BUDGET, POPULATION, SEEDS = 20, 5, (0, 1)
SHORT = {"duration": 0.2}


@pytest.fixture(scope="module")
def objective() -> WidthsObjective:
    return WidthsObjective(trajectory=SHORT, settle_time=0.05)


@pytest.fixture(scope="module")
def comparison(objective):
    return compare_optimisers(objective, budget=BUDGET, seeds=SEEDS, population=POPULATION)


@pytest.mark.slow
def test_short_trajectory_option_reaches_the_loop(objective):
    """The trajectory option is passed to PickAndPlaceSpec: 0.2 s at 1e-4 s, 2001 samples."""
    assert objective.loop.trajectory.spec.duration == pytest.approx(0.2)
    assert objective.loop.n_samples == 2001


@pytest.mark.slow
def test_every_method_spends_the_budget_inside_the_bounds(comparison):
    lo, hi = default_bounds()
    assert comparison.methods == METHODS and comparison.seeds == SEEDS
    assert comparison.budget == BUDGET
    for (method, seed), r in comparison.results.items():
        assert r.n_evaluations == BUDGET, (method, seed)
        assert r.evaluations.shape == (BUDGET, 21) and r.values.shape == (BUDGET,)
        assert np.all(r.evaluations >= lo) and np.all(r.evaluations <= hi), (method, seed)
        assert np.all(np.isfinite(r.values)) and r.n_nan == 0, (method, seed)
        # The reported best is the best evaluated point, and it evaluates to its value.
        assert r.f == np.min(r.values)
        np.testing.assert_array_equal(r.x, r.evaluations[np.argmin(r.values)])
        assert np.all(np.diff(r.history_best) <= 0)
        assert r.wall_time > 0 and 0 < comparison.cpu_times[(method, seed)] < np.inf


@pytest.mark.slow
def test_best_values_are_those_of_the_runs(comparison, objective):
    for m in METHODS:
        best = comparison.best_values(m)
        assert best.shape == (len(SEEDS),) and np.all(np.isfinite(best))
        np.testing.assert_array_equal(best, [comparison.result(m, s).f for s in SEEDS])
    r = comparison.result("bat", 0)
    # Re-evaluating the best point gives its value (batch invariance of the objective).
    assert objective(r.x[None])[0] == pytest.approx(r.f, rel=1e-12)
    assert comparison.reference_value == pytest.approx(objective(DEFAULT_WIDTHS[None])[0])


@pytest.mark.slow
def test_runs_are_reproducible_per_seed(comparison, objective):
    again = compare_optimisers(objective, budget=BUDGET, seeds=(1,), population=POPULATION)
    for m in METHODS:
        assert again.result(m, 1).same_as(comparison.result(m, 1)), m
        # ... and the seed matters: seed 0 evaluated other points.
        a, b = comparison.result(m, 0).evaluations, comparison.result(m, 1).evaluations
        assert not np.array_equal(a, b), m


@pytest.mark.slow
def test_convergence_is_the_running_best(comparison):
    for m in METHODS:
        curves = comparison.convergence(m)
        assert curves.shape == (len(SEEDS), BUDGET)
        assert np.all(np.diff(curves, axis=1) <= 0)
        np.testing.assert_array_equal(curves[:, -1], comparison.best_values(m))
        # BA and the baselines record one history entry per batch of `population`.
        for k, s in enumerate(SEEDS):
            r = comparison.result(m, s)
            idx = r.history_evaluations.astype(int) - 1
            np.testing.assert_array_equal(curves[k, idx], r.history_best)


@pytest.mark.slow
def test_tables_and_json(comparison):
    md = comparison.table_markdown()
    rows = list(csv.DictReader(io.StringIO(comparison.table_csv())))
    assert [r["method"] for r in rows] == list(METHODS)
    for r in rows:
        best = comparison.best_values(r["method"])
        assert float(r["median"]) == np.median(best)
        assert float(r["minimum"]) == best.min() and float(r["maximum"]) == best.max()
        assert int(r["evaluations"]) == BUDGET and int(r["runs"]) == len(SEEDS)
        line = next(
            ln for ln in md.splitlines() if ln.startswith(f"| {METHOD_LABELS[r['method']]} ")
        )
        assert f"{np.median(best):.6g} [{best.min():.6g} – {best.max():.6g}]" in line
    ranks = [float(r["mean_rank"]) for r in rows]
    assert sum(ranks) == pytest.approx(len(METHODS) * (len(METHODS) + 1) / 2)
    runs = list(csv.DictReader(io.StringIO(comparison.table_csv(per_run=True))))
    assert len(runs) == len(METHODS) * len(SEEDS)
    for r in runs:
        key = (r["method"], int(r["seed"]))
        assert float(r["best"]) == comparison.result(*key).f
        assert float(r["cpu_time_s"]) == comparison.cpu_times[key]
    doc = json.loads(json.dumps(comparison.to_dict(), allow_nan=False))
    assert doc["budget"] == BUDGET and doc["objective"]["trajectory"] == SHORT
    assert {(r["method"], r["seed"]) for r in doc["runs"]} == set(comparison.results)


def test_statistics_and_rounded_budget_on_a_cheap_objective():
    lo, hi = -np.ones(3), 2 * np.ones(3)
    c = compare_optimisers(Sphere(), budget=153, seeds=(0, 1, 2), population=10, bounds=(lo, hi))
    assert c.requested_budget == 153 and c.budget == 150 and c.reference_value is None
    for s in c.summary():
        best = c.best_values(s.method)
        assert s.evaluations == 150
        np.testing.assert_allclose([s.q1, s.median, s.q3], np.percentile(best, [25, 50, 75]))
        assert s.median_wall_time == np.median(c.wall_times(s.method))
        assert s.median_cpu_time == np.median(c.cpu_time_values(s.method))
        for r in (c.result(s.method, k) for k in c.seeds):
            assert r.n_evaluations == 150
            assert np.all(r.evaluations >= lo) and np.all(r.evaluations <= hi)
    # The sphere's minimum (0 at the origin) is inside the box: with 15 populations every
    # method beats random search's median.
    med = {s.method: s.median for s in c.summary()}
    assert med["random"] > 0 and all(med[m] < med["random"] for m in ("bat", "cma", "de"))
    ranks = c.ranks()
    np.testing.assert_array_equal(np.sort(ranks, axis=0), np.tile([[1], [2], [3], [4]], 3))


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"methods": ("bat", "pso")}, "unknown method 'pso'"),
        ({"methods": ("bat", "bat")}, "repeat"),
        ({"seeds": ()}, "seeds is empty"),
        ({"seeds": (0, -1)}, "seeds must be integers"),
        ({"budget": 5, "population": 10}, "at least population"),
        ({"population": 4}, "differential evolution"),
        ({"reference": np.zeros(2)}, "reference must have shape"),
    ],
)
def test_bad_arguments_are_named(kwargs, fragment):
    args = {"budget": 20, "population": 10, "bounds": (-np.ones(3), np.ones(3)), **kwargs}
    with pytest.raises(ValueError, match=fragment):
        compare_optimisers(Sphere(), **args)


@pytest.mark.slow
def test_outputs_are_written(comparison, tmp_path):
    paths = write_comparison_outputs(comparison, tmp_path)
    assert {p.name for p in paths.values()} == set(OUTPUT_FILES.values())
    assert paths["figure"].read_bytes()[:8] == PNG_SIGNATURE
    assert paths["markdown"].read_text(encoding="utf-8") == comparison.table_markdown()
    assert paths["csv"].read_text(encoding="utf-8") == comparison.table_csv()
    assert json.loads(paths["json"].read_text(encoding="utf-8"))["kind"] == "OptimiserComparison"


def test_cli_writes_its_files(tmp_path, capsys):
    out = tmp_path / "study"
    rc = main(
        [
            "compare-optimizers",
            "--budget", "10",
            "--seeds", "1",
            "--population", "5",
            "--duration", "0.2",
            "--settle-time", "0.05",
            "--out", str(out),
        ]
    )  # fmt: skip
    stdout, stderr = capsys.readouterr()
    assert rc == 0, stderr
    for name in OUTPUT_FILES.values():
        assert (out / name).is_file(), name
    assert (out / OUTPUT_FILES["figure"]).read_bytes()[:8] == PNG_SIGNATURE
    assert stdout == (out / OUTPUT_FILES["markdown"]).read_text(encoding="utf-8")
    rows = list(csv.DictReader((out / OUTPUT_FILES["csv"]).open(encoding="utf-8")))
    assert [r["method"] for r in rows] == list(METHODS)
    assert all(int(r["evaluations"]) == 10 for r in rows)
    assert stderr.count("seed 0: best") == len(METHODS)


@pytest.mark.slow
def test_a_comparison_where_every_run_fails_says_so(tmp_path, capsys):
    """The cycle in 0.05 s from the coordinates start (a 3.5-turn screw motion): every
    candidate's loop drives the sub-platforms into each other (the interference limits), so
    no objective value is finite; the comparison stops with one line instead of ranking
    infinities. (From the physical start, the default, even a 0.02 s cycle fails none.)"""
    argv = ["compare-optimizers", "--budget", "10", "--seeds", "1", "--population", "5"]
    argv += ["--duration", "0.05", "--settle-time", "0.02", "--out", str(tmp_path / "x")]
    argv += ["--initial-error-convention", "coordinates"]
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc == 1 and out == "" and len(err.splitlines()) == 1
    assert "every one of the 10 evaluations of bat (seed 0) failed" in err


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--methods", "bat,pso"], "unknown method 'pso'"),
        (["--budget", "3"], "budget (3) must be at least population (20)"),
        (["--duration", "0.05"], "settle_time must be in [0, 0.05) s"),
    ],
)
def test_cli_usage_errors_are_one_line(argv, fragment, capsys, tmp_path):
    rc = main(["compare-optimizers", *argv, "--out", str(tmp_path / "x")])
    out, err = capsys.readouterr()
    assert rc == 2 and out == ""
    assert len(err.splitlines()) == 1 and err.startswith("par4: error: ")
    assert fragment in err
    assert not (tmp_path / "x").exists()
