"""Benchmark: start-up when the cache is warm (issue 19, item 10).

Run:  python benchmarks/bench_startup.py [--repeat 5] [--cli-repeat 3]

In this process, after one warm-up call of each:

1. ``loop``: the compiled closed loop alone, ``ClosedLoop("tfpd", "complete").compiled().run()``:
   the baseline, what a simulation cannot avoid;
2. ``simulate``: ``simulate("tfpd", "complete")`` end to end (robot, reference, feedforward,
   engine choice, run, result), target ≤ 100 ms and a small ratio to ``loop``;
3. ``library by content``: a new robot's model library keyed by its content (every CasADi
   expression built and serialised: what every call paid before), against
   ``library by source``: the same library loaded by its source key (no expression built).

Then in subprocesses (wall time, the best of ``--cli-repeat``, against ``python -c pass``):
``par4 info`` (target ≤ 0.5 s) and ``par4 simulate --plant complete`` (target ≤ 1 s, warm).
Figures depend on the machine and its load (printed first); CPU times are the fair figure on
a shared machine. Nothing is asserted about time.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

from _common import environment, wall_and_cpu  # noqa: E402

from par4_pino import simulate
from par4_pino.codegen import compile_functions
from par4_pino.robot import Robot
from par4_pino.simulation import ClosedLoop


def _subprocess(cmd: list[str], repeat: int) -> tuple[float, float]:
    """Best wall time and best user+sys CPU time of ``cmd`` in a child process [s]."""
    best_wall = best_cpu = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        before = os.times()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        after = os.times()
        best_wall = min(best_wall, time.perf_counter() - t0)
        cpu = (after.children_user - before.children_user) + (
            after.children_system - before.children_system
        )
        best_cpu = min(best_cpu, cpu)
    return best_wall, best_cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cli-repeat", type=int, default=3)
    args = ap.parse_args()
    print(environment())

    simulate("tfpd", "complete", engine="compiled")  # warm the caches (compiles once if cold)
    loop = ClosedLoop("tfpd", "complete")
    engine = loop.compiled()
    t_loop, c_loop, _ = wall_and_cpu(engine.run, args.repeat)
    t_sim, c_sim, r = wall_and_cpu(lambda: simulate("tfpd", "complete"), args.repeat)
    print(
        f"\nin one process, warm (best of {args.repeat}; engine chosen: {r.settings['engine']!r})"
    )
    print(f"  {'loop (baseline)':<28} {1e3 * t_loop:8.1f} ms wall {1e3 * c_loop:8.1f} ms CPU")
    print(
        f"  {'simulate end to end':<28} {1e3 * t_sim:8.1f} ms wall {1e3 * c_sim:8.1f} ms CPU"
        f"   {t_sim / t_loop:5.2f}x the loop   target <= 100 ms"
    )

    def by_content():
        robot = Robot.default()
        return compile_functions(
            robot.symbolic_functions(), name=f"par4_model_{robot.params.fingerprint()}"
        )

    def by_source():
        return Robot.default().library

    t_content, c_content, a = wall_and_cpu(by_content, max(1, args.repeat // 2))
    t_source, c_source, b = wall_and_cpu(by_source, args.repeat)
    assert a.key == b.key  # the same artefact
    print(
        f"  {'library by content':<28} {1e3 * t_content:8.1f} ms wall {1e3 * c_content:8.1f} ms CPU"
    )
    print(
        f"  {'library by source':<28} {1e3 * t_source:8.1f} ms wall {1e3 * c_source:8.1f} ms CPU"
        f"   {t_content / t_source:5.1f}x faster"
    )

    py = sys.executable
    par4 = [py, "-m", "par4_pino"]
    base = _subprocess([py, "-c", "pass"], args.cli_repeat)
    info = _subprocess([*par4, "info"], args.cli_repeat)
    _subprocess([*par4, "simulate", "--plant", "complete"], 1)  # warm its compiled loop
    sim = _subprocess([*par4, "simulate", "--plant", "complete"], args.cli_repeat)
    print(f"\nsubprocesses, warm (best of {args.cli_repeat})")
    for label, (w, c), target in (
        ("python -c pass (baseline)", base, ""),
        ("par4 info", info, "target <= 0.5 s"),
        ("par4 simulate --plant complete", sim, "target <= 1 s"),
    ):
        print(f"  {label:<32} {w:6.3f} s wall {c:6.3f} s CPU   {target}")


if __name__ == "__main__":
    main()
