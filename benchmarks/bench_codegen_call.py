"""Benchmark par4_pino.codegen: call cost of symbolic (SX VM) vs compiled functions.

Run:  python benchmarks/bench_codegen_call.py [--cache-dir DIR] [--n 5000]

The model is a robot-like SX function of (q, dq) in R^4 x R^4 with ~950 operations
(sin/cos of the joints once, then products and sums, as in rigid-body dynamics), returning
M (4x4), C·dq (4) and G (4). Prints times per call and the SX-VM / compiled ratios.
Nothing here is asserted; the figures depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import tempfile
import timeit

import casadi as ca
import numpy as np

from par4_pino.codegen import BatchEvaluator, compile_functions, symbolic_library


def robot_like() -> ca.Function:
    """A deterministic SX stand-in for M(q), C(q, dq)·dq, G(q) with ~950 operations."""
    q, dq = ca.SX.sym("q", 4), ca.SX.sym("dq", 4)
    s, c = ca.sin(q), ca.cos(q)
    basis = ca.vertcat(s, c, s * c[[1, 2, 3, 0]], c * c[[1, 2, 3, 0]], s * s[[2, 3, 0, 1]])
    rng = np.random.default_rng(0)
    W = rng.normal(size=(10, basis.numel())) * (rng.random((10, basis.numel())) < 0.3)
    E = ca.mtimes(ca.DM(W), basis)
    A = ca.reshape(ca.vertcat(E, E[:6] * basis[:6]), 4, 4)
    M = A.T @ A + ca.SX.eye(4)
    C = ca.jtimes(M @ dq, q, dq)
    G = ca.gradient(ca.sum1(E * E), q)
    return ca.Function("dyn", [q, dq], [M, C, G], ["q", "dq"], ["M", "C", "G"])


def best(stmt, number: int, repeat: int = 30) -> float:
    """Best time per call [s] over ``repeat`` runs of ``number`` calls (min filters out the
    interruptions of a loaded machine)."""
    return min(timeit.repeat(stmt, number=number, repeat=repeat)) / number


def raw_buffer_call(fn: ca.Function) -> float:
    """Time per call [s] of fn through a pre-bound Function.buffer() (no numpy work)."""
    buf, trigger = fn.buffer()
    rng = np.random.default_rng(2)
    keep = [rng.random(4), rng.random(4), np.empty(16), np.empty(4), np.empty(4)]
    buf.set_arg(0, memoryview(keep[0]))
    buf.set_arg(1, memoryview(keep[1]))
    for i in range(3):
        buf.set_res(i, memoryview(keep[2 + i]))
    return best(trigger, 1000)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache-dir", default=None, help="artefact cache (default: a temp dir)")
    parser.add_argument("--n", type=int, default=5000, help="batch size")
    args = parser.parse_args()
    cache = args.cache_dir or tempfile.mkdtemp(prefix="par4-bench-")

    fn = robot_like()
    sym = symbolic_library({"dyn": fn}, "bench")
    lib = compile_functions({"dyn": fn}, name="bench", cache_dir=cache)
    print(f"function: {fn}  ({fn.n_instructions()} instructions)")
    print(f"compiled: {lib.compiled}  ({lib.path})")

    rng = np.random.default_rng(1)
    q1, dq1 = rng.random(4), rng.random(4)
    Q, DQ = rng.random((args.n, 4)), rng.random((args.n, 4))
    rows = []

    for label, f in (("SX VM", sym.dyn), ("compiled", lib.dyn)):
        rows.append((f"{label}: raw buffer trigger, 1 sample", raw_buffer_call(f)))
        rows.append(
            (f"{label}: casadi call with numpy args, 1 sample", best(lambda f=f: f(q1, dq1), 100))
        )

    ev_sym, ev_lib = sym.evaluator("dyn"), lib.evaluator("dyn")
    plain = BatchEvaluator(lib.dyn)  # compiled, map over the external, no block kernel
    for label, ev in (("SX VM", ev_sym), ("compiled", ev_lib)):
        rows.append((f"{label}: BatchEvaluator, 1 sample", best(lambda ev=ev: ev(q1, dq1), 500)))
    for label, ev, number in (
        ("SX VM", ev_sym, 5),
        ("compiled, map over external", plain, 50),
        ("compiled, block kernels", ev_lib, 50),
    ):
        ev(Q, DQ)  # build and cache the maps first
        rows.append(
            (f"{label}: BatchEvaluator, {args.n} samples", best(lambda ev=ev: ev(Q, DQ), number))
        )

    width = max(len(r[0]) for r in rows)
    for label, t in rows:
        unit, scale = ("ms", 1e3) if t > 1e-4 else ("µs", 1e6)
        print(f"{label:<{width}}  {t * scale:9.3f} {unit}")
    times = dict(rows)
    print("ratios SX VM / compiled:")
    for what in ("raw buffer trigger, 1 sample", "BatchEvaluator, 1 sample"):
        print(f"  {what:<40} {times[f'SX VM: {what}'] / times[f'compiled: {what}']:6.1f}x")
    batch = f"BatchEvaluator, {args.n} samples"
    ratio = times[f"SX VM: {batch}"] / times[f"compiled, block kernels: {batch}"]
    print(f"  {batch:<40} {ratio:6.1f}x")


if __name__ == "__main__":
    main()
