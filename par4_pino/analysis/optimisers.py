r"""Does the bat algorithm earn its place? BA against random search, CMA-ES and DE on eq (48).

Every method (``bat``, ``random``, ``cma``, ``de``) minimises the same objective (default:
:class:`~par4_pino.optimisation.objective.WidthsObjective`, eq 48) over the same box with the
same number of evaluations (the budget rounded down to a multiple of ``population``), in
batches of the same size, on the same backend. The closed loop is compiled before the first
run, and the default widths of Figs 9/10 are the reference. Convergence curves are the best
value so far per evaluation, summarised over seeds by the median and the min–max band.

The methods' settings: docs/results-depend-on.md, §Optimisers (Module notes:
``par4_pino.analysis.optimisers``).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.ticker import MaxNLocator

from .._io import atomic_write_text
from ..errors import InvalidInputError
from ..optimisation import (
    Backend,
    Objective,
    OptimisationResult,
    bat_optimize,
    differential_evolution,
    nevergrad_optimize,
    random_search,
)
from ..optimisation.backends import OptimisationInputError, objective_identity
from ..optimisation.run import (
    check_box,
    check_evaluations,
    fitness_from_values,
    resolved_backend,
    versions,
)
from .figures import png_figure

__all__ = [
    "METHODS",
    "METHOD_LABELS",
    "OUTPUT_FILES",
    "MethodSummary",
    "OptimiserComparison",
    "compare_optimisers",
    "write_comparison_figure",
    "write_comparison_outputs",
]

#: Methods understood by :func:`compare_optimisers`, in table order.
METHODS: tuple[str, ...] = ("bat", "random", "cma", "de")
#: Human names of the methods (tables and figures).
METHOD_LABELS: dict[str, str] = {
    "bat": "bat algorithm",
    "random": "random search",
    "cma": "CMA-ES (nevergrad)",
    "de": "differential evolution (scipy)",
}
#: Files written by :func:`write_comparison_outputs`: key → file name.
OUTPUT_FILES: dict[str, str] = {
    "markdown": "optimisers.md",
    "csv": "optimisers.csv",
    "runs_csv": "optimisers_runs.csv",
    "json": "optimisers.json",
    "figure": "optimisers_convergence.png",
}
_MIN_DE_POPULATION = 5  # scipy's smallest differential-evolution population

RunCallback = Callable[[str, int, OptimisationResult], None]


def _plain_float(v: float) -> float | str:
    """A float for strict JSON: non-finite values as their repr (``"inf"``)."""
    v = float(v)
    return v if math.isfinite(v) else repr(v)


@dataclass(frozen=True)
class MethodSummary:
    """Statistics of one method over the seeds.

    Attributes:
        method: the method's key (see :data:`METHODS`).
        runs: number of seeds.
        evaluations: evaluations per run.
        median: median of the best values.
        minimum: best of the best values.
        maximum: worst of the best values.
        q1: first quartile of the best values (linear interpolation).
        q3: third quartile.
        mean_rank: mean over seeds of the method's rank among the methods (1 = best).
        median_wall_time: median wall-clock time of a run [s].
        median_cpu_time: median CPU time of the main process during a run [s] (on a shared
            machine the fairer cost; excludes the workers of the process/dask backends).
        evaluations_per_second: ``evaluations / median_wall_time``.
        median_vs_reference: ``median / reference`` (None without a reference value).
    """

    method: str
    runs: int
    evaluations: int
    median: float
    minimum: float
    maximum: float
    q1: float
    q3: float
    mean_rank: float
    median_wall_time: float
    median_cpu_time: float
    evaluations_per_second: float
    median_vs_reference: float | None


@dataclass(frozen=True)
class OptimiserComparison:
    """The runs of every method and seed under one objective, box and budget.

    Attributes:
        results: ``(method, seed)`` → the method's
            :class:`~par4_pino.optimisation.OptimisationResult`.
        methods: the methods, in table order.
        seeds: the seeds.
        budget: evaluations spent by every run (a multiple of ``population``).
        requested_budget: the budget asked for.
        population: candidates per backend call (bats, DE population, CMA workers).
        backend: the evaluation backend's name.
        objective: the objective's description (``describe()`` if it has one, else its
            identity).
        lower: lower bounds of the box, ``(d,)``.
        upper: upper bounds, ``(d,)``.
        reference_value: objective at the reference point (default widths), or None.
        cpu_times: ``(method, seed)`` → CPU time of the main process during the run [s].
        warm_up_time: wall-clock time of the uncounted warm-up evaluation [s].
        versions: python/numpy/par4_pino versions.
    """

    results: dict[tuple[str, int], OptimisationResult]
    methods: tuple[str, ...]
    seeds: tuple[int, ...]
    budget: int
    requested_budget: int
    population: int
    backend: str
    objective: Any
    lower: np.ndarray
    upper: np.ndarray
    reference_value: float | None = None
    cpu_times: dict[tuple[str, int], float] = field(default_factory=dict)
    warm_up_time: float = 0.0
    versions: dict[str, str] = field(default_factory=versions)

    def result(self, method: str, seed: int) -> OptimisationResult:
        """The run of ``method`` with ``seed``."""
        return self.results[(method, seed)]

    def best_values(self, method: str) -> np.ndarray:
        """Best value reached by ``method`` for each seed, ``(n_seeds,)``."""
        return np.array([self.results[(method, s)].f for s in self.seeds], dtype=float)

    def wall_times(self, method: str) -> np.ndarray:
        """Wall-clock time of each run of ``method`` [s], ``(n_seeds,)``."""
        return np.array([self.results[(method, s)].wall_time for s in self.seeds], dtype=float)

    def cpu_time_values(self, method: str) -> np.ndarray:
        """CPU time of the main process during each run of ``method`` [s] (NaN if unknown)."""
        return np.array([self.cpu_times.get((method, s), np.nan) for s in self.seeds])

    def convergence(self, method: str) -> np.ndarray:
        """Best value so far after each evaluation, per seed: ``(n_seeds, budget)``."""
        rows = []
        for s in self.seeds:
            fit = fitness_from_values(np.asarray(self.results[(method, s)].values, dtype=float))
            rows.append(np.minimum.accumulate(fit))
        return np.vstack(rows)

    def ranks(self) -> np.ndarray:
        """Rank of each method (rows, table order) for each seed (columns); 1 = best, ties
        share the mean rank."""
        best = np.vstack([self.best_values(m) for m in self.methods])  # (n_methods, n_seeds)
        out = np.empty_like(best)
        for j in range(best.shape[1]):
            col = best[:, j]
            for i, v in enumerate(col):
                out[i, j] = 1.0 + np.sum(col < v) + 0.5 * (np.sum(col == v) - 1)
        return out

    def summary(self) -> list[MethodSummary]:
        """One :class:`MethodSummary` per method, in table order."""
        ranks = self.ranks()
        out = []
        for i, m in enumerate(self.methods):
            best, wall = self.best_values(m), self.wall_times(m)
            med = float(np.median(best))
            wall_med = float(np.median(wall))
            ref = self.reference_value
            out.append(
                MethodSummary(
                    method=m,
                    runs=len(self.seeds),
                    evaluations=self.budget,
                    median=med,
                    minimum=float(np.min(best)),
                    maximum=float(np.max(best)),
                    q1=float(np.percentile(best, 25)),
                    q3=float(np.percentile(best, 75)),
                    mean_rank=float(np.mean(ranks[i])),
                    median_wall_time=wall_med,
                    median_cpu_time=float(np.median(self.cpu_time_values(m))),
                    evaluations_per_second=self.budget / wall_med if wall_med > 0 else math.inf,
                    median_vs_reference=(med / ref if ref not in (None, 0.0) else None),
                )
            )
        return out

    def table_markdown(self) -> str:
        """The summary as a Markdown table: median [min – max] of the best value, the
        interquartile range, mean rank, median wall and CPU time, evaluations per second."""
        ref = self.reference_value
        head = (
            f"{self.budget} evaluations per run (population {self.population}), "
            f"{len(self.seeds)} seeds {list(self.seeds)}, backend {self.backend}"
        )
        if ref is not None:
            head += f"; default widths: g = {ref:.6g}"
        lines = [
            head,
            "",
            "| method | best g: median [min – max] | IQR | median / default | mean rank |"
            " median wall [s] | median CPU [s] | evals/s |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for s in self.summary():
            vs = "—" if s.median_vs_reference is None else f"{s.median_vs_reference:.3f}"
            lines.append(
                f"| {METHOD_LABELS.get(s.method, s.method)} | {s.median:.6g} "
                f"[{s.minimum:.6g} – {s.maximum:.6g}] | {s.q3 - s.q1:.3g} | {vs} | "
                f"{s.mean_rank:.2f} | {s.median_wall_time:.2f} | {s.median_cpu_time:.2f} | "
                f"{s.evaluations_per_second:.1f} |"
            )
        return "\n".join(lines) + "\n"

    def table_csv(self, *, per_run: bool = False) -> str:
        """The summary as CSV (one row per method), or one row per run if ``per_run``.

        Numbers are written with ``repr`` (shortest round trip).
        """
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        if per_run:
            names = [
                "method",
                "seed",
                "best",
                "wall_time_s",
                "cpu_time_s",
                "n_evaluations",
                "n_nan",
            ]
            w.writerow(names)
            for m in self.methods:
                for s in self.seeds:
                    r = self.results[(m, s)]
                    cpu = float(self.cpu_times.get((m, s), np.nan))
                    row = [m, s, repr(float(r.f)), repr(float(r.wall_time)), repr(cpu)]
                    w.writerow([*row, r.n_evaluations, r.n_nan])
            return buf.getvalue()
        names = [f.name for f in fields(MethodSummary)]
        w.writerow(names)
        for s in self.summary():
            row = []
            for n in names:
                v = getattr(s, n)
                row.append(repr(float(v)) if isinstance(v, float) else ("" if v is None else v))
            w.writerow(row)
        return buf.getvalue()

    def to_dict(self) -> dict[str, Any]:
        """Plain data for strict JSON (non-finite floats as strings): settings, summary and
        every run (best point, value, wall time, best-so-far history)."""
        runs = []
        for m in self.methods:
            for s in self.seeds:
                r = self.results[(m, s)]
                runs.append(
                    {
                        "method": m,
                        "seed": s,
                        "best": _plain_float(r.f),
                        "x": [float(v) for v in r.x],
                        "wall_time_s": float(r.wall_time),
                        "cpu_time_s": _plain_float(self.cpu_times.get((m, s), math.nan)),
                        "n_evaluations": int(r.n_evaluations),
                        "n_nan": int(r.n_nan),
                        "history_evaluations": [int(v) for v in r.history_evaluations],
                        "history_best": [_plain_float(v) for v in r.history_best],
                        "settings": r.settings,
                        "versions": r.versions,
                    }
                )
        summary = []
        for s in self.summary():
            d = asdict(s)
            summary.append(
                {k: _plain_float(v) if isinstance(v, float) else v for k, v in d.items()}
            )
        ref = self.reference_value
        return {
            "kind": type(self).__name__,
            "methods": list(self.methods),
            "seeds": list(self.seeds),
            "budget": self.budget,
            "requested_budget": self.requested_budget,
            "population": self.population,
            "backend": self.backend,
            "objective": self.objective,
            "lower": self.lower.tolist(),
            "upper": self.upper.tolist(),
            "reference_value": None if ref is None else _plain_float(ref),
            "warm_up_time_s": self.warm_up_time,
            "summary": summary,
            "runs": runs,
            "versions": self.versions,
        }


def _check_methods(methods: Sequence[str]) -> tuple[str, ...]:
    if isinstance(methods, str):
        methods = (methods,)
    out = tuple(str(m).lower() for m in methods)
    if not out:
        raise InvalidInputError("methods is empty; choose from " + ", ".join(METHODS))
    bad = [m for m in out if m not in METHODS]
    if bad:
        raise InvalidInputError(f"unknown method {bad[0]!r}; choose from {', '.join(METHODS)}")
    if len(set(out)) != len(out):
        raise InvalidInputError(f"methods repeat: {list(out)}")
    return out


def _check_seeds(seeds: Sequence[int]) -> tuple[int, ...]:
    out = []
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 0:
            raise InvalidInputError(f"seeds must be integers >= 0, got {s!r}")
        out.append(int(s))
    if not out:
        raise InvalidInputError("seeds is empty")
    if len(set(out)) != len(out):
        raise InvalidInputError(f"seeds repeat: {out}")
    return tuple(out)


def check_comparison(
    methods: Sequence[str], seeds: Sequence[int], population: Any, budget: Any
) -> tuple[tuple[str, ...], tuple[int, ...], int, int]:
    """The arguments of :func:`compare_optimisers`, checked before any run.

    Returns:
        (methods, seeds, population, budget), normalised.

    Raises:
        ValueError: naming the bad argument (see :func:`compare_optimisers`).
    """
    methods = _check_methods(methods)
    seeds = _check_seeds(seeds)
    for name, v in (("budget", budget), ("population", population)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
            raise InvalidInputError(f"{name} must be a positive integer, got {v!r}")
    population, requested = int(population), int(budget)
    if "de" in methods and population < _MIN_DE_POPULATION:
        raise InvalidInputError(
            f"population must be >= {_MIN_DE_POPULATION} for differential evolution, "
            f"got {population}"
        )
    if requested < population:
        raise InvalidInputError(f"budget ({requested}) must be at least population ({population})")
    check_evaluations(requested, "budget")
    return methods, seeds, population, requested


def _run_method(
    method: str,
    objective: Objective,
    lo: np.ndarray,
    hi: np.ndarray,
    budget: int,
    population: int,
    seed: int,
    backend: Backend,
) -> OptimisationResult:
    if method == "bat":
        n_iterations = budget // population - 1
        return bat_optimize(
            objective,
            lo,
            hi,
            n_bats=population,
            n_iterations=n_iterations,
            seed=seed,
            backend=backend,
        )
    if method == "random":
        return random_search(objective, lo, hi, budget, seed, backend, batch=population)
    if method == "cma":
        return nevergrad_optimize(objective, lo, hi, budget, seed, "CMA", backend, population)
    return differential_evolution(objective, lo, hi, budget, seed, backend, population)


def compare_optimisers(
    objective: Objective | None = None,
    *,
    budget: int = 200,
    seeds: Sequence[int] = (0, 1, 2),
    methods: Sequence[str] = METHODS,
    backend: str | Backend = "batched",
    population: int = 20,
    bounds: tuple[Any, Any] | None = None,
    reference: Any = "default",
    on_run: RunCallback | None = None,
) -> OptimiserComparison:
    """Run every method with every seed on one objective, box and evaluation budget.

    Args:
        objective: batched objective ``(P, d) -> (P,)`` (default: ``WidthsObjective()``,
            eq 48 in its ``"max_after"`` form on the paper's cycle).
        budget: evaluations per run; rounded down to a multiple of ``population``
            (≥ ``population``). The full-budget study of the paper's setting is 1020
            (20 bats × 51 populations, i.e. ``bat_optimize``'s default 50 iterations).
        seeds: one run per method and seed.
        methods: a subset of :data:`METHODS`.
        backend: a :class:`~par4_pino.optimisation.Backend` (left open) or a name for
            :func:`~par4_pino.optimisation.make_backend` (made once, closed at the end).
        population: candidates per backend call: BA's bats, DE's population, CMA's
            workers, random search's batch (§V: 20 bats; ≥ 5 with ``"de"``).
        bounds: ``(lower, upper)`` (default: :func:`~par4_pino.optimisation.objective.
            default_bounds`, the 21 widths).
        reference: a point whose value every method should beat, evaluated once and
            reported beside the table; ``"default"``: the default widths when the box has 21
            coordinates; None: none.
        on_run: called as ``on_run(method, seed, result)`` after each run (progress).

    Returns:
        The :class:`OptimiserComparison`; each run is reproducible from its seed.

    Raises:
        ValueError: unknown or repeated method, bad seeds, a budget below ``population``,
            ``population < 5`` with ``"de"``, or a reference of the wrong length;
            :class:`~par4_pino.optimisation.OptimisationInputError` if every evaluation of
            a run failed (no finite objective value to compare).
    """
    from ..control.fuzzy import DEFAULT_WIDTHS, N_WIDTHS
    from ..optimisation.objective import WidthsObjective, default_bounds

    methods, seeds, population, requested = check_comparison(methods, seeds, population, budget)
    budget = population * (requested // population)
    objective = objective if objective is not None else WidthsObjective()
    if not callable(objective):
        raise InvalidInputError(f"objective must be callable, got {type(objective).__name__}")
    lo, hi = check_box(*(bounds if bounds is not None else default_bounds()))
    if isinstance(reference, str) and reference == "default":
        reference = DEFAULT_WIDTHS if lo.size == N_WIDTHS else None
    if reference is not None:
        reference = np.asarray(reference, dtype=float)
        if reference.shape != lo.shape:
            raise InvalidInputError(f"reference must have shape {lo.shape}, got {reference.shape}")
    describe = getattr(objective, "describe", None)
    identity = describe() if callable(describe) else objective_identity(objective)

    results: dict[tuple[str, int], OptimisationResult] = {}
    cpu_times: dict[tuple[str, int], float] = {}
    with resolved_backend(backend) as be:
        t0 = time.perf_counter()
        # Uncounted warm-up: build/compile the closed loop (in every worker) for this batch.
        be.evaluate(objective, np.tile(0.5 * (lo + hi), (population, 1)))
        warm = time.perf_counter() - t0
        ref_value = None
        if reference is not None:
            ref_value = float(fitness_from_values(be.evaluate(objective, reference[None]))[0])
        for seed in seeds:
            for m in methods:
                c0 = time.process_time()
                res = _run_method(m, objective, lo, hi, budget, population, seed, be)
                if not math.isfinite(res.f):
                    raise OptimisationInputError(
                        f"every one of the {res.n_evaluations} evaluations of {m} (seed "
                        f"{seed}) failed (a non-finite objective: the closed loop left the "
                        "working assembly mode or lost its forward kinematics in each run), so "
                        "there is nothing to compare; use a slower cycle or a smaller "
                        "initial error"
                    )
                cpu_times[(m, seed)] = time.process_time() - c0
                results[(m, seed)] = res
                if on_run is not None:
                    on_run(m, seed, res)
        backend_name = be.name
    return OptimiserComparison(
        results=results,
        methods=methods,
        seeds=seeds,
        budget=budget,
        requested_budget=requested,
        population=population,
        backend=backend_name,
        objective=json.loads(json.dumps(identity, default=str)),
        lower=lo,
        upper=hi,
        reference_value=ref_value,
        cpu_times=cpu_times,
        warm_up_time=warm,
    )


def write_comparison_figure(comparison: OptimiserComparison, path: str | os.PathLike) -> Path:
    """Convergence (best so far vs evaluations: median over seeds, min–max band) and the
    final best value of every run, as one PNG."""
    c = comparison
    n = np.arange(1, c.budget + 1)
    with png_figure(path, 1, 2, size=(11.0, 4.2), width_ratios=(2.2, 1.0)) as (fig, axes):
        ax, ax_final = axes
        for k, m in enumerate(c.methods):
            curves = c.convergence(m)
            color = f"C{k}"
            label = METHOD_LABELS.get(m, m)
            with np.errstate(invalid="ignore"):
                ax.plot(n, np.median(curves, axis=0), color=color, label=label)
                lo_band, hi_band = curves.min(axis=0), curves.max(axis=0)
                ax.fill_between(n, lo_band, hi_band, color=color, alpha=0.15, lw=0)
            best = c.best_values(m)
            ax_final.plot(np.full(best.size, k), best, "o", color=color, ms=5, alpha=0.8)
            ax_final.plot([k - 0.25, k + 0.25], [np.median(best)] * 2, color=color, lw=2)
        if c.reference_value is not None and math.isfinite(c.reference_value):
            for a in axes:
                a.axhline(c.reference_value, color="0.3", ls="--", lw=1, label="default widths")
        finite = np.concatenate([c.convergence(m).ravel() for m in c.methods])
        finite = finite[np.isfinite(finite) & (finite > 0)]
        scale = "log" if finite.size and finite.max() > 20 * finite.min() else "linear"
        title = f"Convergence: median over {len(c.seeds)} seeds, band min–max"
        ax.set(xlabel="evaluations", ylabel="best g so far (eq 48)", title=title, yscale=scale)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.legend(loc="upper right")
        ax_final.set_xticks(range(len(c.methods)), list(c.methods))
        ax_final.set(ylabel="best g", title=f"Final best ({c.budget} evaluations)", yscale=scale)
    return Path(path)


def write_comparison_outputs(
    comparison: OptimiserComparison, out_dir: str | os.PathLike
) -> dict[str, Path]:
    """Write the tables (Markdown, CSV per method and per run), the JSON and the figure
    into ``out_dir`` (which must exist), atomically; returns key → path (:data:`OUTPUT_FILES`).
    """
    out = Path(out_dir)
    paths = {k: out / name for k, name in OUTPUT_FILES.items()}
    atomic_write_text(paths["markdown"], comparison.table_markdown())
    atomic_write_text(paths["csv"], comparison.table_csv())
    atomic_write_text(paths["runs_csv"], comparison.table_csv(per_run=True))
    text = json.dumps(comparison.to_dict(), indent=1, allow_nan=False)
    atomic_write_text(paths["json"], text + "\n")
    write_comparison_figure(comparison, paths["figure"])
    return paths
