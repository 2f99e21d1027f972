"""Benchmark: the free-path minimum-time OCP (issue 20, item 9), cold and warm.

Run:  python benchmarks/bench_ocp.py [--repeat 3] [--nodes 40] [--cycle paper|adept]

In one process, on the default robot with its limits: TOPP-RA on the fixed path (the
baseline and the warm start), then the OCP from the cold guess (the path under the 4-5-6-7
law), warm-started from TOPP (primal only), and re-solved at margin 0.95 from the OCP's own
optimum (primal, dual and refinement points). Prints wall and CPU time (best of
``repeat``; the compiled per-node library is loaded first, outside the timing: its one-off
build is reported from the first call), IPOPT iterations, the cycle times and ratios
against TOPP's solve time.
Targets: cold <= 10 s, warm <= 1 s on this machine. Nothing is asserted about time.
"""

from __future__ import annotations

import argparse
import time

from _common import environment, wall_and_cpu  # noqa: E402

from par4_pino import Robot
from par4_pino.planning import Limits, make_path, plan_topp
from par4_pino.planning._ocp_model import node_function
from par4_pino.planning.ocp import solve_ocp

TARGET_COLD, TARGET_WARM = 10.0, 1.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--nodes", type=int, default=40)
    ap.add_argument("--cycle", default="paper")
    args = ap.parse_args()
    print(environment())
    robot = Robot.default()
    path, lim = make_path(args.cycle), Limits.from_robot(robot)
    t0 = time.perf_counter()
    node_function(robot)
    robot.model("complete")
    print(f"per-node library loaded (or built) in {time.perf_counter() - t0:.2f} s")
    w_topp, c_topp, topp = wall_and_cpu(lambda: plan_topp(robot, path, lim), args.repeat)
    rows = [("TOPP-RA (fixed path, 500 grid)", w_topp, c_topp, topp.cycle_time, "-")]
    for name, warm in (("OCP cold", None), ("OCP warm (from TOPP)", topp)):
        w, c, res = wall_and_cpu(
            lambda warm=warm: solve_ocp(robot, path, lim, warm_start=warm, nodes=args.nodes),
            args.repeat,
            warm_up=False,
        )
        rows.append(
            (name, w, c, res.cycle_time, "+".join(map(str, res.settings["ipopt_iterations"])))
        )
    lim95 = Limits.from_robot(robot, margin=0.95)
    w, c, res95 = wall_and_cpu(
        lambda: solve_ocp(robot, path, lim95, warm_start=res, nodes=args.nodes),
        args.repeat,
        warm_up=False,
    )
    its = "+".join(map(str, res95.settings["ipopt_iterations"]))
    rows.append(("OCP at margin 0.95 from the OCP", w, c, res95.cycle_time, its))
    print(f"cycle {args.cycle!r}, nodes {args.nodes}, best of {args.repeat}")
    head = ("wall [s]", "cpu [s]", "x TOPP", "T [s]")
    print(f"{'':32s} " + " ".join(f"{h:>9s}" for h in head) + f" {'iter (rounds)':>14s}")
    for name, w, c, T, it in rows:
        print(f"{name:32s} {w:9.3f} {c:9.3f} {w / w_topp:8.1f} {T:9.5f} {it!s:>14s}")
    cold, warm = rows[1][1], rows[2][1]
    print(
        f"targets: cold {cold:.2f} s (<= {TARGET_COLD} s), warm {warm:.2f} s (<= {TARGET_WARM} s)"
    )
    print(f"free path vs TOPP: {rows[2][3] / topp.cycle_time - 1:+.1%}")


if __name__ == "__main__":
    main()
