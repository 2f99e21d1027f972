"""Shared helpers of the benchmark scripts (run them as ``python benchmarks/bench_*.py``)."""

from __future__ import annotations

import os
import time
from collections.abc import Callable


def environment() -> str:
    """One line on what the figures depend on: cores, load, BLAS threads, CasADi version."""
    import casadi

    load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    blas = os.environ.get("OPENBLAS_NUM_THREADS", "unset")
    return (
        f"{os.cpu_count()} cores, load average {load}, OPENBLAS_NUM_THREADS={blas}, "
        f"casadi {casadi.__version__}"
    )


def best_of(fn: Callable[[], object], repeat: int, number: int = 1) -> float:
    """Best wall time of ``number`` calls of ``fn`` over ``repeat`` runs [s per call].

    One warm-up call first (it builds mapped functions, buffers and caches).
    """
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return min(times)


def wall_and_cpu(
    fn: Callable[[], object], repeat: int, *, warm_up: bool = True
) -> tuple[float, float, object]:
    """Best wall time, best process-CPU time [s] over ``repeat`` runs of ``fn()``, and its
    last result.

    On a shared machine the wall time includes waiting for a core; the CPU time does not.
    """
    if warm_up:
        fn()
    wall = cpu = float("inf")
    out = None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu, out
