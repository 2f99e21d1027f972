r"""Does the bat algorithm earn its place? (``par4 study optimisers``)

Eq (48) (and the IAE) minimised by BA (eqs 41–46), DE, CMA-ES and random search.
See docs/results-depend-on.md, §Optimisers
(Module notes: `par4_pino.analysis.studies.optimisers`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ...errors import InvalidInputError
from ..optimisers import METHOD_LABELS, METHODS, OptimiserComparison, write_comparison_figure
from ._common import BA_BUDGET, ba_widths, bootstrap_ci
from .base import Block, Study

if TYPE_CHECKING:  # pragma: no cover
    from ...optimisation import Backend
    from ...robot import Robot

__all__ = ["CONFIGURATIONS", "OptimisersStudy", "sign_test"]

#: The configurations: name → (objective form, lower bound, upper bound).
CONFIGURATIONS = {
    "default": ("max_after", 0.01, 0.3),
    "iae": ("iae", 0.01, 0.3),
    "wide": ("max_after", 0.001, 1.0),
}
POPULATION = 20
#: Two values this close (relative) are the same for the sign test and the bound count.
TIE = 1e-9


def sign_test(diff: np.ndarray) -> float:
    """Two-sided exact sign test of paired differences (zeros dropped): the p-value."""
    d = np.asarray(diff, dtype=float)
    d = d[d != 0]
    n, k = d.size, int(np.sum(d > 0))
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(0, min(k, n - k) + 1)) / 2**n
    return float(min(1.0, 2 * tail))


def _last_improvement(history: np.ndarray) -> int:
    h = np.asarray(history, dtype=float)
    better = np.flatnonzero(np.diff(h) < 0)
    return int(better[-1] + 1) if better.size else 0


def _on_bounds(x, lo: float, hi: float) -> int:
    x = np.asarray(x, dtype=float)
    return int(np.sum(np.isclose(x, lo, rtol=TIE, atol=0) | np.isclose(x, hi, rtol=TIE, atol=0)))


class OptimisersStudy(
    Study,
    name="optimisers",
    title="Optimisers: does the bat algorithm earn its place?",
    uses_backend=True,
):
    """The study of the module docstring.

    Args:
        robot: the robot.
        quick: 2 seeds, 40 evaluations per run and a 10 × 3 long BA run (full: 10 seeds,
            100 evaluations, 20 × 50).
        seeds: the number of seeds (default: by ``quick``).
        budget: evaluations per run (a multiple of 20; default: by ``quick``).
        ba_dir: where the long BA run's checkpoint lives (default: the study's output
            directory); the robustness and generalisation studies' BA run is the same one.
    """

    def __init__(
        self,
        robot: Robot,
        *,
        quick: bool = False,
        seeds: int | None = None,
        budget: int | None = None,
        ba_dir: str | Path | None = None,
    ) -> None:
        super().__init__(robot, quick=quick)
        self.n_seeds = int(seeds) if seeds is not None else (2 if quick else 10)
        self.budget = int(budget) if budget is not None else (40 if quick else 100)
        if self.n_seeds < 1:
            raise InvalidInputError(f"seeds must be at least 1, got {seeds!r}")
        if self.budget < POPULATION or self.budget % POPULATION:
            raise InvalidInputError(
                f"budget must be a positive multiple of {POPULATION}, got {budget!r}"
            )
        self.long = BA_BUDGET[self.quick]
        self.ba_dir = None if ba_dir is None else Path(ba_dir)

    def config(self) -> dict[str, Any]:
        return {
            "seeds": self.n_seeds,
            "budget": self.budget,
            "population": POPULATION,
            "methods": list(METHODS),
            "configurations": {k: list(v) for k, v in CONFIGURATIONS.items()},
            "long_ba": list(self.long),
            "plant": "complete",
        }

    def tasks(self) -> list[str]:
        keys = [f"reference/{c}" for c in CONFIGURATIONS]
        for c in CONFIGURATIONS:
            keys += [f"run/{c}/{m}/{s}" for s in range(self.n_seeds) for m in METHODS]
        return [*keys, "long_ba"]

    def objective(self, configuration: str):
        """The objective of a configuration (the complete plant, the paper's cycle)."""
        from ...optimisation.objective import WidthsObjective

        form = CONFIGURATIONS[configuration][0]
        return WidthsObjective(form, robot=self.robot.params, plant="complete")

    def box(self, configuration: str) -> tuple[np.ndarray, np.ndarray]:
        """The search box of a configuration."""
        _, lo, hi = CONFIGURATIONS[configuration]
        return np.full(21, lo), np.full(21, hi)

    def run_task(self, key: str, done: dict[str, Any], backend: Backend | None) -> Any:
        import time

        from ...control.fuzzy import DEFAULT_WIDTHS
        from ...optimisation.objective import score
        from ...simulation import simulate
        from ..optimisers import _run_method

        kind, *rest = key.split("/")
        if kind == "reference":
            (c,) = rest
            obj = self.objective(c)
            g_default = float(backend.evaluate(obj, np.asarray(DEFAULT_WIDTHS)[None])[0])
            r = simulate("tfpd", "complete", robot=self.robot, engine="compiled")
            g_tfpd = float(score(r.theta[None], r.theta_d, r.t, obj.form, obj.settle_time)[0])
            return {"default_widths": g_default, "tfpd": g_tfpd}
        if kind == "long_ba":
            where = self.ba_dir if self.ba_dir is not None else self.out
            return ba_widths(self.robot.params, where, quick=self.quick, seed=0, backend=backend)
        c, method, seed = rest
        lo, hi = self.box(c)
        c0 = time.process_time()
        r = _run_method(
            method, self.objective(c), lo, hi, self.budget, POPULATION, int(seed), backend
        )
        return _run_record(r, time.process_time() - c0)

    # ------------------------------------------------------------------ outputs
    def comparison(self, done: dict[str, Any], configuration: str) -> OptimiserComparison:
        """The :class:`~par4_pino.analysis.optimisers.OptimiserComparison` of a configuration,
        rebuilt from the checkpointed runs (without the evaluated points)."""
        from ...optimisation import OptimisationResult

        seeds = tuple(range(self.n_seeds))
        results, cpu = {}, {}
        for m in METHODS:
            for s in seeds:
                rec = done[f"run/{configuration}/{m}/{s}"]
                results[(m, s)] = OptimisationResult(
                    x=np.asarray(rec["x"], dtype=float),
                    f=_float(rec["f"]),
                    history_best=np.array([_float(v) for v in rec["history_best"]]),
                    history_evaluations=np.asarray(rec["history_evaluations"], dtype=float),
                    evaluations=np.zeros((0, 21)),
                    values=np.array([_float(v) for v in rec["values"]]),
                    settings=rec["settings"],
                    backend=rec["backend"],
                    versions={},
                    wall_time=rec["wall_time"],
                    n_evaluations=rec["n_evaluations"],
                    n_nan=rec["n_nan"],
                )
                cpu[(m, s)] = rec["cpu_time"]
        lo, hi = self.box(configuration)
        return OptimiserComparison(
            results=results,
            methods=METHODS,
            seeds=seeds,
            budget=self.budget,
            requested_budget=self.budget,
            population=POPULATION,
            backend=next(iter(results.values())).backend,
            objective=self.objective(configuration).describe(),
            lower=lo,
            upper=hi,
            reference_value=done[f"reference/{configuration}"]["default_widths"],
            cpu_times=cpu,
        )

    def finish(self, done: dict[str, Any], out: Path) -> tuple[dict[str, Any], list[Block]]:
        summary, figures = {}, []
        for c, (_, lo, hi) in CONFIGURATIONS.items():
            comp = self.comparison(done, c)
            ref = done[f"reference/{c}"]
            ba = comp.best_values("bat")
            per = {}
            for m in METHODS:
                v = comp.best_values(m)
                rel = (v - ba) / ba
                per[m] = {
                    "median": float(np.median(v)),
                    "ci95": bootstrap_ci(v),
                    "min": float(np.min(v)),
                    "max": float(np.max(v)),
                    "vs_bat_median": float(np.median(rel)),
                    "vs_bat_ci95": bootstrap_ci(rel) if m != "bat" else (0.0, 0.0),
                    "bat_better_seeds": int(np.sum(rel > TIE)),
                    "bat_worse_seeds": int(np.sum(rel < -TIE)),
                    "sign_test_p": sign_test(np.where(np.abs(rel) <= TIE, 0.0, rel)),
                    "vs_tfpd_median": float(np.median(v / ref["tfpd"])),
                    "mean_rank": float(np.mean(comp.ranks()[list(METHODS).index(m)])),
                }
            bat_runs = [comp.result("bat", s) for s in comp.seeds]
            per["bat"]["last_improvement"] = [_last_improvement(r.history_best) for r in bat_runs]
            per["bat"]["widths_on_bounds"] = [_on_bounds(r.x, lo, hi) for r in bat_runs]
            summary[c] = {"methods": per, "reference": ref}
            name = f"optimisers_{c}.png"
            write_comparison_figure(comp, out / name)
            figures.append(name)
        long_run = done["long_ba"]
        h = np.array([_float(v) for v in long_run["history_best"]])
        gain = h[0] - h[-1]
        lo, hi = self.box("default")[0][0], self.box("default")[1][0]
        long_summary = {
            "bats": self.long[0],
            "iterations": self.long[1],
            "history_best": h,
            "last_improvement": _last_improvement(h),
            "share_of_gain_by_iteration_3": float((h[0] - h[min(3, h.size - 1)]) / gain)
            if gain > 0
            else None,
            "widths_on_bounds": _on_bounds(long_run["widths"], lo, hi),
            "f": _float(long_run["g"]),
            "x": long_run["widths"],
            "tfpd": done["reference/default"]["tfpd"],
        }
        data = {"summary": summary, "long_ba": long_summary}
        return data, self._section(data, figures)

    def _section(self, d: dict[str, Any], figures: list[str]) -> list[Block]:
        blocks: list[Block] = [
            (
                "p",
                f"{self.n_seeds} seeds per method, {self.budget} evaluations per run in "
                f"populations of {POPULATION}, the complete plant. Medians with bootstrap 95 % "
                "intervals; 'vs BA' is (g − g_BA)/g_BA seed by seed (the same first population "
                "for BA, DE and random search), with the sign test's p-value.",
            )
        ]
        for (c, (form, lo, hi)), figure in zip(CONFIGURATIONS.items(), figures):
            s = d["summary"][c]
            ref = s["reference"]
            rows = [
                [
                    "method",
                    "best g: median [95 % CI]",
                    "min – max",
                    "vs BA: median [95 % CI]",
                    "BA better / worse (seeds)",
                    "sign test p",
                    "/ TFPD",
                    "mean rank",
                ]
            ]
            for m, v in s["methods"].items():
                lo_ci, hi_ci = v["ci95"]
                a, b = v["vs_bat_ci95"]
                rows.append(
                    [
                        METHOD_LABELS[m],
                        f"{v['median']:.5g} [{lo_ci:.5g}–{hi_ci:.5g}]",
                        f"{v['min']:.5g} – {v['max']:.5g}",
                        "—"
                        if m == "bat"
                        else f"{100 * v['vs_bat_median']:+.2f} % [{100 * a:+.2f}–{100 * b:+.2f}]",
                        "—" if m == "bat" else f"{v['bat_better_seeds']} / {v['bat_worse_seeds']}",
                        "—" if m == "bat" else f"{v['sign_test_p']:.3f}",
                        f"{v['vs_tfpd_median']:.4f}",
                        f"{v['mean_rank']:.2f}",
                    ]
                )
            bat = s["methods"]["bat"]
            blocks += [
                ("h3", f"{c}: {form}, box [{lo:g}, {hi:g}]²¹"),
                ("table", rows),
                (
                    "p",
                    f"Default widths: g = {ref['default_widths']:.5g}; plain TFPD (no fuzzy "
                    f"tuning) under the same objective: {ref['tfpd']:.5g}. BA's last improvement "
                    f"(population index, per seed): {bat['last_improvement']}; its widths on the "
                    f"bounds of the box: {bat['widths_on_bounds']} of 21.",
                ),
                (
                    "figure",
                    (
                        figure,
                        f"Convergence (median and range over the seeds) and final "
                        f"best values, configuration {c}.",
                    ),
                ),
            ]
        lb = d["long_ba"]
        share = lb["share_of_gain_by_iteration_3"]
        blocks.append(
            (
                "p",
                f"One long BA run at the paper's budget ({lb['bats']} bats × {lb['iterations']} "
                f"iterations, default configuration, seed 0): g = {lb['f']:.5g} (plain TFPD: "
                f"{lb['tfpd']:.5g}); last improvement at iteration {lb['last_improvement']}, "
                + (f"{100 * share:.0f} % of its gain by iteration 3; " if share is not None else "")
                + f"{lb['widths_on_bounds']} of its 21 widths on the bounds.",
            )
        )
        return blocks


def _float(v: Any) -> float:
    return float("inf") if v is None else float(v)


def _run_record(r, cpu: float) -> dict[str, Any]:
    """An optimisation run as checkpoint data (the evaluated points left out)."""
    return {
        "x": r.x,
        "f": r.f,
        "history_best": r.history_best,
        "history_evaluations": r.history_evaluations,
        "values": r.values,
        "settings": r.settings,
        "backend": r.backend,
        "wall_time": r.wall_time,
        "cpu_time": cpu,
        "n_evaluations": r.n_evaluations,
        "n_nan": r.n_nan,
    }
