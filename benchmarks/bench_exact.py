"""Benchmark: the exact closed-chain model (Pinocchio on CasADi symbols), compiled.

Run:  python benchmarks/bench_exact.py [--repeat 5] [--numeric-repeat 1] [--no-loop]

On the paper's cycle (``Robot.default().trajectory()``, 5001 samples at 1e-4 s):

1. build costs: the generator program (compiled once per toolchain; figures from its
   sidecar: wall time and the compiler's peak memory), one run of it on the robot's tree,
   the symbolic reduction, and the C generation + compilation of the exact model's library
   (measured now, into an empty temporary cache) for both velocity maps;
2. instruction counts (``Function.n_instructions()``) of the exact model's functions, of the
   tree functions and of the simplified model;
3. inverse dynamics over the 5001 samples, best of ``repeat``: exact compiled from Python
   (χ given, and with the compiled forward kinematics), its raw block kernel, the exact model
   through the closures' velocity map, the numeric ``CompleteModel.inverse_dynamics`` (best
   of ``numeric-repeat``: ~2 s a run) and the simplified model compiled;
4. forward dynamics over the 5001 samples (the plant's rate);
5. unless ``--no-loop``: a 5000-step closed loop (TFFPD by default, ``--controller``) with
   the exact model (feedforward, or CTC's online terms) on the
   ``complete`` plant (the exact closed chain, RK4, 4 forward-dynamics calls per step, χ
   re-solved by Newton at each stage) on the compiled engine, against the same loop on the
   ``pinocchio`` plant (numeric ``constraintDynamics``, the reference engine) and on the
   ``complete`` plant's reference engine; the runs agree to ≤ 1e-6 rad first.

Everything compared is first checked to agree (≤ 1e-10 relative). Targets (issue 11): exact
inverse dynamics ≤ 5 µs per sample from Python and ≥ 90× the numeric model; the generator
build ≤ 5 min and ≤ 8 GB; the generated C for one robot ≤ 60 s; the complete-plant closed loop
≤ 50 ms per 5000 steps. Nothing is asserted about time: the figures depend on the machine.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import numpy as np
from _common import best_of, bound_buffer, environment, mapped_kernel, wall_and_cpu  # noqa: E402

from par4_pino.codegen import compile_functions
from par4_pino.complete import CompleteModel
from par4_pino.complete.exact import ExactModel, library_name
from par4_pino.complete.generator import generator
from par4_pino.robot import CompiledModel, Robot
from par4_pino.simplified import SimplifiedModel
from par4_pino.simulation import ClosedLoop

TARGET_US = 5.0
TARGET_RATIO = 90.0
TARGET_LOOP_MS = 50.0
AGREEMENT_RAD = 1e-6


def rel(a, b) -> float:
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / np.abs(np.asarray(b)).max())


def build_figures(params, cache_dir) -> dict:
    """Generator build (sidecar), generator run, symbolic build and C compile per map."""
    out = {}
    t0 = time.perf_counter()
    prog = generator(cache_dir)
    out["generator_lookup_s"] = time.perf_counter() - t0
    out["generator"] = {
        k: prog.meta.get(k) for k in ("compile_seconds", "compile_max_rss_mb", "built_at")
    }
    for vm in ("assembly", "closures"):
        t0 = time.perf_counter()
        em = ExactModel(params, velocity_map=vm, cache_dir=cache_dir)
        fns = em.functions()
        t1 = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix="par4-bench-exact-") as tmp:
            lib = compile_functions(fns, name=library_name(em), cache_dir=tmp)
            meta = json.loads(lib.path.with_suffix(".json").read_text())
        t2 = time.perf_counter()
        out[vm] = {
            "tree_run_s": em.tree.meta["run_seconds"],
            "symbolic_s": t1 - t0,
            "c_total_s": t2 - t1,
            "c_generate_s": meta["generate_seconds"],
            "c_compile_s": meta["compile_seconds"],
            "c_compile_mb": meta.get("compile_max_rss_mb"),
            "instructions": {k: f.n_instructions() for k, f in em.functions().items()},
        }
    out["tree_instructions"] = em.tree.meta["n_instructions"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5, help="best of this many runs")
    ap.add_argument("--numeric-repeat", type=int, default=1, help="runs of the numeric model")
    ap.add_argument("--cache-dir", default=None, help="compiled-artefact cache")
    ap.add_argument("--no-loop", action="store_true", help="skip the closed-loop benchmark")
    ap.add_argument("--controller", default="tffpd", help="controller of the closed loop")
    args = ap.parse_args()
    print(environment())
    robot = Robot.default(cache_dir=args.cache_dir)
    params = robot.params
    tr = robot.trajectory()
    n = len(tr.t)

    b = build_figures(params, args.cache_dir)
    g = b["generator"]
    print(
        f"generator: built {g['built_at']} in {g['compile_seconds']:.0f} s, compiler peak "
        f"{g['compile_max_rss_mb'] / 1024:.2f} GB (sidecar); cache lookup now "
        f"{b['generator_lookup_s'] * 1e3:.0f} ms"
    )
    print("tree functions, instructions:", b["tree_instructions"])
    for vm in ("assembly", "closures"):
        f = b[vm]
        print(
            f"exact model ({vm}): generator run {f['tree_run_s']:.2f} s, symbolic "
            f"{f['symbolic_s']:.2f} s, C generation {f['c_generate_s']:.2f} s + compile "
            f"{f['c_compile_s']:.1f} s (peak {f['c_compile_mb']:.0f} MB) = {f['c_total_s']:.1f} s"
        )
        print(f"  instructions: {f['instructions']}")
    simp = {k: f.n_instructions() for k, f in SimplifiedModel(params).functions().items()}
    print(f"simplified model, instructions: {simp}")

    exact = robot.model("complete")
    assert isinstance(exact, CompiledModel) and exact.library.compiled, exact
    em_cl = ExactModel(params, velocity_map="closures", cache_dir=args.cache_dir)
    lib_cl = compile_functions(
        em_cl.functions(), name=library_name(em_cl), cache_dir=args.cache_dir
    )
    closures = CompiledModel("complete", lib_cl)
    cm = CompleteModel(params)
    args_chi = (tr.chi, tr.theta, tr.dtheta, tr.ddtheta)

    def with_fk():
        return exact.inverse_dynamics(*args_chi[1:], chi=robot.forward_kinematics(tr.theta))

    tau = exact.inverse_dynamics(*args_chi[1:], chi=args_chi[0])
    t_num, c_num, ref = wall_and_cpu(
        lambda: cm.inverse_dynamics(*args_chi[1:], chi=tr.chi), args.numeric_repeat, warm_up=False
    )
    assert rel(tau, ref) <= 1e-10, rel(tau, ref)
    assert rel(closures.inverse_dynamics(*args_chi[1:], chi=args_chi[0]), ref) <= 1e-10
    assert rel(with_fk(), ref) <= 1e-10
    simplified = robot.feedforward(tr)

    t_ex = best_of(lambda: exact.inverse_dynamics(*args_chi[1:], chi=args_chi[0]), args.repeat)
    t_fk = best_of(with_fk, args.repeat)
    t_cl = best_of(lambda: closures.inverse_dynamics(*args_chi[1:], chi=args_chi[0]), args.repeat)
    t_sim = best_of(lambda: robot.feedforward(tr), args.repeat)
    kernel, count = mapped_kernel(exact, "inverse_dynamics", n)  # the raw C block kernel
    trigger, keep = bound_buffer(kernel, [a[:count] for a in args_chi])
    trigger()
    assert rel(keep[-2].reshape(-1, 4), tau[:count]) == 0.0
    t_raw = best_of(trigger, args.repeat, number=5) / count
    tau_fd = exact.forward_dynamics(tr.theta, tr.dtheta, tau, chi=tr.chi)
    assert rel(tau_fd, tr.ddtheta) <= 1e-10
    t_fd = best_of(
        lambda: exact.forward_dynamics(tr.theta, tr.dtheta, tau, chi=tr.chi), args.repeat
    )

    us = 1e6 / n
    print(
        f"\ninverse dynamics over the {n}-sample cycle (best of {args.repeat}; numeric best of "
        f"{args.numeric_repeat}); peak |tau| = {np.abs(tau).max():.2f} N m, "
        f"|exact - numeric| / |numeric| = {rel(tau, ref):.1e}, "
        f"|exact - simplified| / |simplified| = {rel(tau, simplified):.1e}"
    )
    print("                                       total [ms]   per sample [us]")
    print(f"  exact compiled, chi given          : {t_ex * 1e3:9.2f}   {t_ex * us:8.3f}")
    print(f"  exact compiled, with compiled FK   : {t_fk * 1e3:9.2f}   {t_fk * us:8.3f}")
    print(f"  exact, raw C block kernel          : {t_raw * n * 1e3:9.2f}   {t_raw * 1e6:8.3f}")
    print(f"  exact, closures' velocity map      : {t_cl * 1e3:9.2f}   {t_cl * us:8.3f}")
    print(f"  numeric CompleteModel (chi given)  : {t_num * 1e3:9.1f}   {t_num * us:8.1f}")
    print(f"  simplified compiled (feedforward)  : {t_sim * 1e3:9.2f}   {t_sim * us:8.3f}")
    print(f"  forward dynamics, exact compiled   : {t_fd * 1e3:9.2f}   {t_fd * us:8.3f}")
    ratio = t_num / t_ex
    met = t_ex * us <= TARGET_US and ratio >= TARGET_RATIO
    print(
        f"  ratios: numeric / exact {ratio:.0f}x (closures {t_num / t_cl:.0f}x), exact / "
        f"simplified {t_ex / t_sim:.1f}x; target <= {TARGET_US:g} us and >= "
        f"{TARGET_RATIO:g}x: {'met' if met else 'NOT met'}"
    )

    if args.no_loop:
        return
    t0 = time.perf_counter()
    c = args.controller
    fast = ClosedLoop(c, "complete", robot=robot, model="complete").compiled()
    t_build = time.perf_counter() - t0
    reference = ClosedLoop(c, "complete", robot=robot, model="complete")
    numeric = ClosedLoop(c, "pinocchio", robot=robot, model="complete")
    th_fast = fast.run_theta()
    th_ref = reference.run("reference").theta
    th_num = numeric.run("reference").theta
    agree = max(rel(th_fast, th_ref) * np.abs(th_ref).max(), np.abs(th_fast - th_num).max())
    assert agree <= AGREEMENT_RAD, agree
    slow = {"repeat": args.numeric_repeat, "warm_up": False}
    t_loop, c_loop, _ = wall_and_cpu(fast.run_theta, args.repeat)
    t_rl, c_rl, _ = wall_and_cpu(lambda: reference.run("reference"), **slow)
    t_nl, c_nl, _ = wall_and_cpu(lambda: numeric.run("reference"), **slow)
    steps = len(tr.t) - 1
    print(
        f"\nclosed loop, {c.upper()} with the exact model, {steps} steps of {tr.dt:g} s "
        f"(|complete - pinocchio| = {np.abs(th_fast - th_num).max():.1e} rad; compiled engine "
        f"built in {t_build:.1f} s):"
    )
    print("                                          wall [ms]   CPU [ms]   ratio (CPU)")
    print(f"  complete plant, compiled engine       : {t_loop * 1e3:9.1f} {c_loop * 1e3:9.1f}")
    print(
        f"  complete plant, reference engine      : {t_rl * 1e3:9.1f} {c_rl * 1e3:9.1f} "
        f"{c_rl / c_loop:9.0f}x"
    )
    print(
        f"  pinocchio plant, reference engine     : {t_nl * 1e3:9.1f} {c_nl * 1e3:9.1f} "
        f"{c_nl / c_loop:9.0f}x"
    )
    met = c_loop * 1e3 <= TARGET_LOOP_MS and c_nl / c_loop >= 10
    print(
        f"  target <= {TARGET_LOOP_MS:g} ms and >= 10x the pinocchio plant: "
        f"{'met' if met else 'NOT met'}"
    )


if __name__ == "__main__":
    main()
