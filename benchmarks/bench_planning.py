"""Benchmark: time-optimal planning on a fixed path (issue 20), parts and whole.

Run:  python benchmarks/bench_planning.py [--repeat 5] [--grid 500] [--numeric-repeat 1]

On the paper's path one way and on the Adept cycle, 500 grid intervals, default limits
(100 N m, 30 rad/s):

1. the torque-constraint coefficients a, b, c of the whole grid (and its midpoints): one
   batched call of the compiled exact model (``path_coefficients``) against the same
   coefficients from Pinocchio's numeric closed-chain dynamics (``NumericModel``, one
   ``constraintDynamics``-based call per point), after checking they agree (≤ 1e-9
   relative);
2. TOPP-RA on those coefficients (``topp_ra``, the reachability LPs alone) and the whole
   TOPP (``plan_topp`` without the path check: coefficients, TOPP-RA with midpoint rows,
   certification, the result's torques) with the compiled model, against the whole TOPP
   with the numeric model (ratio);
3. our convex program (IPOPT) on the same grid, and the 4-5-6-7 law scaled in time;
4. a hook for the free-path OCP rows (``OCP_ROWS``: engineer ``ocp`` adds cold and warm).

Target (issue 20): TOPP on 500 grid points ≤ 50 ms. Nothing is asserted about time.
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import best_of, environment

from par4_pino.complete.exact import NumericModel
from par4_pino.planning import AdeptCycle, Limits, PaperPath, path_coefficients, plan_topp
from par4_pino.planning.paths import path_grid
from par4_pino.planning.scaled import plan_scaled
from par4_pino.planning.topp import topp_ra
from par4_pino.robot import Robot

TARGET_MS = 50.0

#: Rows added by the OCP's benchmark: callables (robot, path, limits, warm) -> (label, s).
OCP_ROWS: list = []


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--numeric-repeat", type=int, default=1)
    ap.add_argument("--grid", type=int, default=500)
    args = ap.parse_args()
    robot = Robot.default()
    numeric = NumericModel(robot.complete_model())
    lim = Limits.from_robot(robot)
    print(f"bench_planning: {environment()}; grid {args.grid}")
    for path in (PaperPath(), AdeptCycle()):
        bench_path(robot, numeric, lim, path, args)


def bench_path(robot, numeric, lim, path, args) -> None:
    """The rows of one path."""
    s = path_grid(path, args.grid)
    mid = 0.5 * (s[1:] + s[:-1])
    cf = path_coefficients(robot, "complete", path, s)
    cn = path_coefficients(robot, numeric, path, s)
    for f in ("a", "b", "c"):
        a, b = getattr(cf, f), getattr(cn, f)
        err = np.abs(a - b).max() / np.abs(b).max()
        assert err < 1e-9, (f, err)

    def coef_compiled():
        path_coefficients(robot, "complete", path, s)
        path_coefficients(robot, "complete", path, mid)

    def coef_numeric():
        path_coefficients(robot, numeric, path, s)
        path_coefficients(robot, numeric, path, mid)

    t_cc = best_of(coef_compiled, args.repeat)
    t_cn = best_of(coef_numeric, args.numeric_repeat)
    leg = s <= path.legs[0][1] + 1e-15
    cleg = path_coefficients(robot, "complete", path, s[leg])
    t_ra = best_of(lambda: topp_ra(cleg, lim), args.repeat)

    def whole(model, solver="toppra"):
        return plan_topp(robot, path, lim, model=model, grid=args.grid, solver=solver, check=False)

    res_c = whole("complete")
    res_n = whole(numeric)
    assert abs(res_c.cycle_time - res_n.cycle_time) <= 1e-9 * res_c.cycle_time
    t_wc = best_of(lambda: whole("complete"), args.repeat)
    t_wn = best_of(lambda: whole(numeric), args.numeric_repeat)
    t_nlp = best_of(lambda: whole("complete", "ipopt"), 1)
    t_sc = best_of(lambda: plan_scaled(robot, path, lim, grid=args.grid, check=False), args.repeat)
    T_nlp = whole("complete", "ipopt").cycle_time
    print(f"\n{path.name}: cycle {res_c.cycle_time:.6g} s (TOPP-RA), {T_nlp:.6g} s (IPOPT)")
    print(
        f"  coefficients, grid + midpoints: compiled {t_cc * 1e3:8.2f} ms, numeric "
        f"{t_cn * 1e3:8.1f} ms  (x{t_cn / t_cc:.0f})"
    )
    print(f"  TOPP-RA LPs, first leg        : {t_ra * 1e3:8.2f} ms")
    print(f"  TOPP whole, compiled model    : {t_wc * 1e3:8.2f} ms (target <= {TARGET_MS:g} ms)")
    print(f"  TOPP whole, numeric model     : {t_wn * 1e3:8.1f} ms  (x{t_wn / t_wc:.1f})")
    print(f"  our convex program (IPOPT)    : {t_nlp * 1e3:8.1f} ms  (x{t_nlp / t_wc:.1f})")
    print(f"  4-5-6-7 law scaled            : {t_sc * 1e3:8.2f} ms")
    for row in OCP_ROWS:
        label, t = row(robot, path, lim, res_c)
        print(f"  {label:<30}: {t * 1e3:8.1f} ms")


if __name__ == "__main__":
    main()
