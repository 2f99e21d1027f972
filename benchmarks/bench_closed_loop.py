"""Benchmark: one closed-loop run of the paper's cycle, compiled fast path vs reference vs numpy.

Run:  python benchmarks/bench_closed_loop.py [--repeat 5] [--slow-repeat 1] [--skip-complete]

The default cycle (T = 0.5 s at dt = 1e-4 s: 5001 samples, 5000 control steps) with TFFPD and
the default widths in the §V setting (saturation ±100 N m, uncertainty of eq 50,
θ(0) = θ_d(0) − 0.2 rad), timed as:

1. ``fast``: ``ClosedLoop("tffpd").compiled().run_theta()``: the whole loop as one compiled C
   function (``mapaccum`` over the samples), numpy in and out;
2. ``reference``: ``simulate("tffpd", "simplified")``: the Python loop of
   :mod:`par4_pino.simulation.reference` calling the compiled plant step and the numpy fuzzy tuner
   once per sample;
3. ``numpy``: the same maths in plain numpy, one sample at a time in a Python loop: the loop
   written here (:class:`NumpyClosedLoop`: TFFPD, eqs 31, 33–34, saturation, eq 50) on the
   benchmarks' one numpy port of the model (``benchmarks/_numpy_model.py``): fuzzy tuner
   (eqs 35–40, Table II) and one RK4 step of the simplified plant (eqs 22–25, with forward
   kinematics re-solved by two Newton steps on eq (1) at every stage);
4. ``complete``: ``simulate("tfpd", "complete")``, the Pinocchio closed-chain plant.

The numpy loop is checked against the reference loop (max |Δθ| ≤ 1e-6 rad) and the fast path
against the reference before anything is timed, and the numpy forward dynamics against the
compiled one at seeded states (relative difference < 1e-10); the differences found are
printed (θ̈ ~1e-15 relative, θ(t) ~1e-13 rad). Targets: ≤ 20 ms per simplified run and ≥ 50×
the numpy loop; ≤ 1 s on the complete plant. Figures are the best wall and the best CPU time
(of this process) over the runs, measured in this run; on a shared machine the CPU time is the
fair figure. Nothing is asserted about time (it depends on the machine and its load, printed
first).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import environment, wall_and_cpu  # noqa: E402
from _numpy_model import NumpyFuzzy, NumpyModel  # noqa: E402

from par4_pino.kinematics import initial_offsets
from par4_pino.robot import Robot
from par4_pino.simulation import ClosedLoop, SimulationSettings, simulate

TARGET_FAST_MS = 20.0
TARGET_RATIO = 50.0
TARGET_COMPLETE_S = 1.0
AGREEMENT_RAD = 1e-6


def check_dynamics(loop: NumpyClosedLoop, robot: Robot, traj, n: int = 20) -> float:
    """Largest relative difference of θ̈ (numpy vs compiled) at ``n`` seeded states."""
    rng = np.random.default_rng(0)
    worst = 0.0
    for k in rng.integers(0, len(traj), n):
        th, chi = traj.theta[k], traj.chi[k]
        dth, tau = rng.normal(size=4) * 5.0, rng.normal(size=4) * 20.0
        a = loop.model.forward_dynamics(th, dth, tau, chi=chi)
        b = robot.forward_dynamics(th, dth, tau, chi)
        worst = max(worst, float(np.max(np.abs(a - b)) / np.max(np.abs(b))))
    return worst


class NumpyClosedLoop:
    """TFFPD on the simplified plant, one sample at a time in numpy (eqs 1–5, 22–25, 31–40, 50).

    The plant and the fuzzy tuner are the benchmarks' numpy port (:mod:`_numpy_model`); the
    control law, saturation and eq (50) are here.

    Args:
        robot: the robot (its parameters).
        kp, kd: base gains of eq (31) (§V: 2·10⁴, 2·10²).
        settings: saturation, initial offset and uncertainty amplitude.
    """

    def __init__(self, robot: Robot, kp=2e4, kd=2e2, settings: SimulationSettings | None = None):
        self.robot = robot
        self.model = NumpyModel(robot.params)
        self.kp, self.kd = float(kp), float(kd)
        self.settings = settings if settings is not None else SimulationSettings()
        self.fuzzy = NumpyFuzzy()

    # ---------------------------------------------------------------- the loop
    def run_theta(self, traj, tau_d) -> np.ndarray:
        """θ(t) of one TFFPD run, (N, 4) [rad]."""
        s, dt, n = self.settings, traj.dt, len(traj)
        peak = np.asarray(self.robot.params.actuators.peak_torque)  # flat: no knee here
        limit = peak if s.torque_limit is None else s.torque_limit
        offsets = initial_offsets(
            self.robot.params, traj.theta[0], s.initial_offset, s.initial_error_convention
        )
        theta = traj.theta[0] - offsets
        dtheta = np.zeros(4)
        chi = self.robot.forward_kinematics(theta, guess=traj.chi[0])
        out = np.empty((n, 4))
        for k in range(n):
            out[k] = theta
            e, de = theta - traj.theta[k], dtheta - traj.dtheta[k]
            dkp, dkd = self.fuzzy.gains(e, de)
            tau = tau_d[k] - ((self.kp + dkp) * e + (self.kd + dkd) * de)
            tau = np.clip(tau, -limit, limit)
            f = s.uncertainty * (np.sin(theta) - np.sin(dtheta))
            if k + 1 < n:
                theta, dtheta, chi = self.model.plant_step(chi, theta, dtheta, tau - f, dt)
        return out


def main() -> None:
    """Check agreement, time and print."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="best of this many runs (fast path)")
    ap.add_argument("--slow-repeat", type=int, default=1, help="timed runs of the slow loops")
    ap.add_argument("--skip-complete", action="store_true", help="leave out the complete plant")
    args = ap.parse_args()

    robot = Robot.default()
    traj = robot.trajectory()
    n = len(traj)
    t0 = time.perf_counter()
    fast = ClosedLoop("tffpd", robot=robot, trajectory=traj).compiled()
    build = time.perf_counter() - t0
    numpy_loop = NumpyClosedLoop(robot)
    tau_d = robot.feedforward(traj)

    # Agreement first (these runs are also the slow loops' warm-up).
    err_dyn = check_dynamics(numpy_loop, robot, traj)
    reference = simulate("tffpd", "simplified", robot=robot, trajectory=traj).theta
    theta_np = numpy_loop.run_theta(traj, tau_d)
    theta_fast = fast.run_theta()
    err_np = float(np.max(np.abs(theta_np - reference)))
    err_fast = float(np.max(np.abs(theta_fast - reference)))
    if not (err_np <= AGREEMENT_RAD and err_fast <= AGREEMENT_RAD and err_dyn < 1e-10):
        raise SystemExit(
            f"loops disagree: numpy {err_np:.2e} rad, fast path {err_fast:.2e} rad, "
            f"forward dynamics {err_dyn:.2e} (relative)"
        )

    slow = {"repeat": args.slow_repeat, "warm_up": False}

    def best(fn, **kw):
        return wall_and_cpu(fn, **kw)[:2]

    times = {"fast path, CompiledLoop.run_theta": best(fast.run_theta, repeat=args.repeat)}
    times["reference loop, simulate(tffpd, simplified)"] = best(
        lambda: simulate("tffpd", "simplified", robot=robot, trajectory=traj), **slow
    )
    times["numpy Python loop (this file)"] = best(lambda: numpy_loop.run_theta(traj, tau_d), **slow)
    if not args.skip_complete:
        times["complete plant, simulate(tfpd, complete)"] = best(
            lambda: simulate("tfpd", "complete", robot=robot, trajectory=traj), **slow
        )

    print(environment())
    print(f"TFFPD closed loop, default cycle: N = {n} samples ({n - 1} steps of {traj.dt:g} s)")
    print(
        f"  agreement: numpy loop vs reference {err_np:.1e} rad, fast path vs reference "
        f"{err_fast:.1e} rad; numpy θ̈ vs compiled at 20 states {err_dyn:.1e} (relative)"
    )
    print(f"  fast path build (compile or cache load): {build:.2f} s")
    print(f"  {'':<46s} {'wall [ms]':>10s} {'CPU [ms]':>10s} {'CPU µs/step':>12s}")
    for label, (wall, cpu) in times.items():
        print(f"  {label:<46s} {wall * 1e3:10.1f} {cpu * 1e3:10.1f} {cpu / (n - 1) * 1e6:12.2f}")
    labels = list(times)
    fast_w, fast_c = times[labels[0]]
    print("  ratios to the fast path (wall, CPU):")
    for label in labels[1:]:
        w, c = times[label]
        print(f"    {label:<44s} {w / fast_w:8.0f}x {c / fast_c:8.0f}x")
    np_w, np_c = times[labels[2]]
    ref_w, ref_c = times[labels[1]]
    label = "numpy loop / reference loop"
    print(f"    {label:<44s} {np_w / ref_w:8.1f}x {np_c / ref_c:8.1f}x")
    ok = lambda good: "meets" if good else "MISSES"  # noqa: E731
    line = (
        f"  targets (CPU): fast ≤ {TARGET_FAST_MS:g} ms {ok(fast_c * 1e3 <= TARGET_FAST_MS)}; "
        f"≥ {TARGET_RATIO:g}x numpy {ok(np_c / fast_c >= TARGET_RATIO)}"
    )
    if not args.skip_complete:
        c = times[labels[3]][1]
        line += f"; complete ≤ {TARGET_COMPLETE_S:g} s {ok(c <= TARGET_COMPLETE_S)}"
    print(line)


if __name__ == "__main__":
    main()
