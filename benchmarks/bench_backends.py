"""Evaluations per second of every evaluation backend, as ratios against ``serial``.

Two CPU-bound objectives of ~5-50 ms per population chunk (20 bats, d = 21):

* ``vectorised`` — :class:`~par4_pino.optimisation.testfunctions.Oscillator`: a 2000-step
  Euler simulation of all rows at once; a call costs about the same for 1 row or 20 (numpy
  overhead dominates), like a population-vectorised closed-loop simulation.
* ``per-row`` — :func:`~par4_pino.optimisation.testfunctions.busy_rosenbrock` through
  :class:`~par4_pino.optimisation.backends.Pointwise`: pure Python, ~3 ms per row, like one
  compiled simulation per bat.

Each backend is started once (start-up time reported separately), warmed up with one
population, then timed over ``--populations`` population evaluations; the results are checked
to be bit-identical to ``serial``. Run::

    .venv/bin/python benchmarks/bench_backends.py [--populations 10] [--workers 2]
"""

from __future__ import annotations

import argparse
import functools
import time

import numpy as np

from par4_pino.optimisation import BACKEND_NAMES, Pointwise, make_backend
from par4_pino.optimisation.testfunctions import Oscillator, busy_rosenbrock


def _objectives():
    return {
        "vectorised": Oscillator(n_steps=2000),
        "per-row": Pointwise(functools.partial(busy_rosenbrock, repeats=300)),
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--populations", type=int, default=10, help="timed population evaluations")
    ap.add_argument("--n-bats", type=int, default=20)
    ap.add_argument("--dimension", type=int, default=21)
    ap.add_argument("--workers", type=int, default=2, help="process/dask workers")
    args = ap.parse_args(argv)

    rng = np.random.default_rng(0)
    pops = [rng.uniform(0.0, 50.0, (args.n_bats, args.dimension)) for _ in range(args.populations)]
    objectives = _objectives()
    rows: dict[str, dict[str, tuple[float, float]]] = {k: {} for k in objectives}
    reference: dict[str, list[np.ndarray]] = {}
    for name in BACKEND_NAMES:
        kw = {"workers": args.workers} if name in ("process", "dask") else {}
        t0 = time.perf_counter()
        with make_backend(name, **kw) as be:
            startup = time.perf_counter() - t0
            for label, obj in objectives.items():
                be.evaluate(obj, pops[0])  # warm-up (imports, first pickling, worker caches)
                t1 = time.perf_counter()
                out = [be.evaluate(obj, X) for X in pops]
                dt = time.perf_counter() - t1
                if name == "serial":
                    reference[label] = out
                elif not all(np.array_equal(a, b) for a, b in zip(out, reference[label])):
                    raise SystemExit(f"{name}/{label}: results differ from serial")
                rows[label][name] = (args.n_bats * args.populations / dt, startup)

    print(
        f"population {args.n_bats} x d={args.dimension}, {args.populations} populations, "
        f"workers={args.workers}; results bit-identical to serial on every backend"
    )
    for label, per_backend in rows.items():
        ms_chunk = 1e3 / per_backend["batched"][0] * args.n_bats
        print(f"\nobjective: {label} (batched: {ms_chunk:.1f} ms per population call)")
        print(f"{'backend':<9} {'evals/s':>10} {'vs serial':>10} {'start-up [s]':>13}")
        base = per_backend["serial"][0]
        for name, (rate, startup) in per_backend.items():
            print(f"{name:<9} {rate:>10.1f} {rate / base:>9.2f}x {startup:>13.2f}")


if __name__ == "__main__":
    main()
