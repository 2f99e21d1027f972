"""Benchmark: the default BA-TFFPD optimisation end to end, and evaluations/s of every backend.

Run:  python benchmarks/bench_optimisation.py [--iterations 50] [--backend-iterations 2]
                                              [--workers 2] [--rounds 2] [--skip-end-to-end]

1. **End to end**: ``optimize_widths()`` with the paper's 20 bats and ``--iterations``
   (default 50, the package's default: 20 × 51 = 1020 evaluations of eq 48 on the compiled
   TFFPD loop over the paper's cycle) on the ``batched`` backend, on the simplified plant and
   on the complete one (the exact closed chain, compiled: what ``par4 reproduce`` optimises
   on), each timed from a fresh objective (loading the compiled loop from the disk cache
   included). Reported: wall and CPU time, evaluations per second, the best value against
   the default widths', and the ratio of the two plants' costs.
2. **Backends**: for ``serial``, ``batched``, ``process`` and ``dask`` (a ``LocalCluster``
   of ``--workers`` processes): start the backend (timed separately), evaluate one warm-up
   population (each worker builds or loads the compiled loop), then time a short bat run
   (20 bats, ``--backend-iterations`` iterations), ``--rounds`` times, keeping the best. The
   runs are checked to be bit-identical to the serial one. The main process's CPU time is
   given for the in-process backends (the others work in other processes).

Nothing is asserted about time: the figures depend on the machine and its load (printed
first); on a shared 2-core machine the process and dask backends compete with the other
jobs for the same cores.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import environment  # noqa: E402

from par4_pino.control.fuzzy import DEFAULT_WIDTHS
from par4_pino.optimisation import BACKEND_NAMES, bat_optimize, make_backend
from par4_pino.optimisation.objective import WidthsObjective, default_bounds
from par4_pino.optimisation.widths import optimize_widths


def end_to_end(iterations: int, bats: int, plant: str) -> float:
    """Time ``optimize_widths`` on the batched backend from a fresh objective; wall [s]."""
    with tempfile.TemporaryDirectory() as tmp:
        t0, c0 = time.perf_counter(), time.process_time()
        objective = WidthsObjective(plant=plant)
        result = optimize_widths(
            iterations=iterations,
            bats=bats,
            backend="batched",
            objective=objective,
            checkpoint=Path(tmp) / "widths.checkpoint.npz",
        )
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    g0 = float(objective(np.asarray(DEFAULT_WIDTHS)[None])[0])
    n = result.n_evaluations
    print(
        f"end to end on the {plant} plant: {bats} bats x {iterations} iterations = {n} "
        "evaluations, batched"
    )
    print(
        f"  wall {wall:8.1f} s   CPU {cpu:8.1f} s   (bat_optimize's own {result.wall_time:.1f} s)"
    )
    print(f"  {n / wall:8.1f} evaluations/s wall, {n / cpu:8.1f} per CPU second")
    print(f"  best g = {result.f:.6g} (default widths {g0:.6g}, ratio {result.f / g0:.3f})")
    return wall


def backends(iterations: int, bats: int, workers: int, rounds: int) -> None:
    """Evaluations per second of every backend on a short bat run, bit-identical results.

    Each round starts every backend in turn (so a change in the machine's load spreads over
    all of them) and keeps its best run; the in-process backends also report the CPU time.
    """
    objective = WidthsObjective()
    lo, hi = default_bounds()
    warm = np.tile(0.5 * (lo + hi), (bats, 1))
    n_evals = bats * (iterations + 1)
    best: dict[str, list[float]] = {}
    reference = None
    for _ in range(rounds):
        for name in BACKEND_NAMES:
            kw = {"workers": workers} if name in ("process", "dask") else {}
            t0 = time.perf_counter()
            with make_backend(name, **kw) as be:
                startup = time.perf_counter() - t0
                t1 = time.perf_counter()
                be.evaluate(objective, warm)
                warm_up = time.perf_counter() - t1
                t2, c2 = time.perf_counter(), time.process_time()
                res = bat_optimize(
                    objective, lo, hi, n_bats=bats, n_iterations=iterations, seed=0, backend=be
                )
                wall, cpu = time.perf_counter() - t2, time.process_time() - c2
            if reference is None:
                reference = res
            elif not res.same_as(reference):
                raise SystemExit(f"backend {name}: result differs from {reference.backend}")
            old = best.get(name)
            if old is None:
                best[name] = [wall, cpu, startup, warm_up]
            else:
                old[0], old[1] = min(old[0], wall), min(old[1], cpu)
    print(
        f"\nbackends: bat run of {bats} bats x {iterations} iterations = {n_evals} evaluations, "
        f"workers={workers}, best of {rounds} rounds; results bit-identical on every backend"
    )
    head = f"{'backend':<9} {'evals/s':>9} {'vs serial':>10} {'per CPU s':>10}"
    print(f"  {head} {'start-up [s]':>13} {'warm-up [s]':>12}")
    base = n_evals / best["serial"][0]
    for name, (wall, cpu, startup, warm_up) in best.items():
        rate = n_evals / wall
        per_cpu = f"{n_evals / cpu:10.2f}" if name in ("serial", "batched") else f"{'-':>10}"
        print(
            f"  {name:<9} {rate:9.2f} {rate / base:9.2f}x {per_cpu} {startup:13.2f} {warm_up:12.2f}"
        )


def main() -> None:
    """Parse arguments, run and print."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=50, help="end-to-end iterations (50)")
    ap.add_argument("--bats", type=int, default=20, help="population (20)")
    ap.add_argument("--backend-iterations", type=int, default=2, help="per-backend run (2)")
    ap.add_argument("--workers", type=int, default=2, help="process/dask workers (2)")
    ap.add_argument("--rounds", type=int, default=2, help="backend rounds, best kept (2)")
    ap.add_argument("--skip-end-to-end", action="store_true", help="backends only")
    args = ap.parse_args()
    print(environment())
    if not args.skip_end_to_end:
        walls = {p: end_to_end(args.iterations, args.bats, p) for p in ("simplified", "complete")}
        ratio = walls["complete"] / walls["simplified"]
        print(f"  complete / simplified plant: {ratio:.2f}x the wall time (target <= 2 min)")
    backends(args.backend_iterations, args.bats, args.workers, args.rounds)
    print(f"\n{environment()} (at the end)")


if __name__ == "__main__":
    main()
