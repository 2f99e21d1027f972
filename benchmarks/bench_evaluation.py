"""Benchmark the §III-C evaluation: where its time goes.

Run:  python benchmarks/bench_evaluation.py [--dt 1e-4] [--out DIR]

Times the trajectory, the simplified model's batched feedforward, the complete model's
inverse dynamics (one assembly + RNEA per sample, per sample and in total), the lumped one,
and the four figures. Nothing here is asserted; the figures depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import tempfile
import time

from par4_pino.analysis import ModelEvaluation, write_evaluation_figures
from par4_pino.robot import Robot


def timed(fn, *args, **kwargs):
    """(result, seconds) of one call."""
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dt", type=float, default=1e-4, help="sample time [s] (default 1e-4)")
    parser.add_argument("--out", default=None, help="figure directory (default: a temp dir)")
    args = parser.parse_args()
    out = args.out or tempfile.mkdtemp(prefix="par4-bench-eval-")

    robot = Robot.default()
    robot.library  # compile / load before timing  # noqa: B018
    tr, t_traj = timed(robot.trajectory, dt=args.dt)
    n = len(tr)
    tau_s, t_ff = timed(robot.feedforward, tr)
    cm, t_build = timed(robot.complete_model)
    cl = robot.complete_model(lumped=True)
    args_id = (tr.theta, tr.dtheta, tr.ddtheta)
    tau_c, t_c = timed(cm.inverse_dynamics, *args_id, chi=tr.chi)
    tau_l, t_l = timed(cl.inverse_dynamics, *args_id, chi=tr.chi)
    ev = ModelEvaluation(tr, tau_s, tau_c, tau_l)
    _, t_fig = timed(write_evaluation_figures, ev, out)

    def row(label: str, seconds: float, per_sample: bool = False, extra: str = "") -> None:
        per = f"  {seconds / n * 1e6:8.2f} µs/sample" if per_sample else ""
        print(f"{label:<35}{seconds * 1e3:9.1f} ms{per}{extra}")

    print(f"{n} samples (dt = {args.dt:g} s)")
    row("trajectory (IK + joint motion)", t_traj)
    row("simplified feedforward (batched)", t_ff, True)
    row("complete model build", t_build)
    row("complete inverse dynamics", t_c, True)
    row("lumped complete inverse dynamics", t_l, True)
    row("figures 4-7 (4 PNG files)", t_fig, extra=f"  -> {out}")
    print(f"complete / simplified per sample: {t_c / t_ff:.0f}x")


if __name__ == "__main__":
    main()
