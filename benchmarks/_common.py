"""Shared helpers of the benchmark scripts (run them as ``python benchmarks/bench_*.py``)."""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import numpy as np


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


def mapped_kernel(robot, name: str, n: int):
    """The compiled ``name`` mapped serially over (up to) ``n`` samples, and that count.

    The 64-sample block kernel mapped over ``n // block_size`` blocks when the library has one
    for ``name``; otherwise the single-sample function mapped ``n`` times.
    """
    lib = robot.library
    block = lib.blocks.get(name)
    if block is not None and lib.block_size and n >= lib.block_size:
        chunks = n // lib.block_size
        return block.map(chunks, "serial"), chunks * lib.block_size
    return lib[name].map(n, "serial"), n


def bound_buffer(fn, args: list[np.ndarray]):
    """``fn.buffer()`` with every argument and result bound once.

    Returns:
        (trigger, keep): calling ``trigger()`` evaluates ``fn``; ``keep`` holds the bound
        arrays (results last) and the buffer itself, which must stay alive as long as
        ``trigger`` is used.
    """
    buf, trigger = fn.buffer()
    keep = [np.ascontiguousarray(a) for a in args]
    keep += [np.empty(fn.nnz_out(i)) for i in range(fn.n_out())]
    for i in range(fn.n_in()):
        buf.set_arg(i, memoryview(keep[i]))
    for i in range(fn.n_out()):
        buf.set_res(i, memoryview(keep[fn.n_in() + i]))
    return trigger, [*keep, buf]
