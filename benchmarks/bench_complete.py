"""Benchmark: the complete (Pinocchio closed-chain) model's inverse dynamics and plant.

Run:  python benchmarks/bench_complete.py [--n 5000] [--repeat 3]

On the paper's pick-and-place cycle (§III-C: 305 mm across, 25 mm lift, 360° turn, 0.5 s,
4-5-6-7 polynomial) sampled at 1e-4 s, it times, best of ``repeat``:

1. ``ID, FK``: ``CompleteModel.inverse_dynamics(θ, θ̇, θ̈)`` over ``n`` samples, forward
   kinematics warm-started along the batch (the call a user makes from joint data);
2. ``ID, chi``: the same with the poses given (``chi=``), skipping forward kinematics;
3. ``plant``: ``n`` steps of 1e-4 s (0.5 s for n = 5000) of constrained forward dynamics
   (velocity Verlet, Baumgarte-stabilised ``constraintDynamics``, drift monitored every step)
   under a PD law with the complete-model feedforward from (1), τ = τ_d + K_p e + K_d ė,
   starting 1 mrad off the reference;
4. ``constraintDynamics``: one bare Pinocchio call, the floor of a plant step.

Prints wall times, per-sample costs and the ratios between them, the tracking error and the
loop drift of the simulation. Target: the 5000-step simulation in ≤ 0.5 s wall. Nothing is
asserted about time: the figures depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import os

import numpy as np
from _common import wall_and_cpu  # noqa: E402

from par4_pino.complete import CompleteModel
from par4_pino.kinematics import KinematicModel
from par4_pino.params import load_robot
from par4_pino.trajectory import PickAndPlaceSpec

TARGET_S = 0.5
DT = 1e-4
KP, KD = 2000.0, 40.0  # PD gains [N m/rad], [N m s/rad]


def joint_trajectory(params, n: int):
    """χ (n, 4) and θ, θ̇, θ̈ (n, 4) of the paper's cycle sampled at ``DT``."""
    spec = PickAndPlaceSpec(dt=DT, duration=max(0.5, (n - 1) * DT))
    t = spec.times()[:n]
    chi, dchi, ddchi, _ = spec.task_motion(t)
    fn = KinematicModel(params).functions()["joint_motion"].map(n)
    th, dth, ddth, margin = (np.array(x).T for x in fn(chi.T, dchi.T, ddchi.T))
    if margin.min() <= 0:
        raise SystemExit("the benchmark trajectory leaves the workspace")
    return t, chi, th, dth, ddth


def simulate(cm: CompleteModel, th, dth, tau_d, n: int):
    """n plant steps under PD + feedforward.

    Returns:
        (max |e| after the first 10 % of the run [rad], max loop drift [m]).
    """
    plant = cm.plant(th[0] - 1e-3, dth[0])
    err, drift, settle = 0.0, 0.0, n // 10
    for k in range(n):
        theta, dtheta = plant.theta, plant.dtheta
        if k >= settle:
            err = max(err, float(np.abs(th[k] - theta).max()))
        plant.step(tau_d[k] + KP * (th[k] - theta) + KD * (dth[k] - dtheta), DT)
        drift = max(drift, plant.last_drift)
    return err, drift


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=5000, help="samples / steps (default 5000)")
    ap.add_argument("--repeat", type=int, default=3, help="best of this many runs")
    args = ap.parse_args()
    params = load_robot()
    cm = CompleteModel(params)
    n = args.n
    t, chi, th, dth, ddth = joint_trajectory(params, n)

    t_fk, c_fk, tau_fk = wall_and_cpu(
        lambda: cm.inverse_dynamics(th, dth, ddth), args.repeat, warm_up=False
    )
    t_chi, c_chi, tau_d = wall_and_cpu(
        lambda: cm.inverse_dynamics(th, dth, ddth, chi=chi), args.repeat, warm_up=False
    )
    assert np.abs(tau_fk - tau_d).max() <= 1e-9 * np.abs(tau_d).max()
    t_sim, c_sim, (err, drift) = wall_and_cpu(
        lambda: simulate(cm, th, dth, tau_d, n), args.repeat, warm_up=False
    )

    asm = cm.assemble(th[n // 2], dtheta=dth[n // 2], chi=chi[n // 2])
    zero = np.zeros(cm.n_tree_dofs)
    reps = 2000
    t_cd, c_cd, _ = wall_and_cpu(
        lambda: [cm.closures.dynamics(cm.data, asm.q, asm.v, zero) for _ in range(reps)],
        args.repeat,
        warm_up=False,
    )
    t_cd, c_cd = t_cd / reps, c_cd / reps

    us = 1e6
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"complete model, {n} samples of the pick-and-place cycle at dt = {DT:g} s "
        f"(best of {args.repeat}; load average {load:.2f} on {os.cpu_count()} cores); "
        f"peak |tau| = {np.abs(tau_d).max():.2f} N m"
    )
    print("                 wall [s]  CPU [s]   wall per sample")
    print(f"  ID, FK      : {t_fk:8.3f} {c_fk:8.3f}   {t_fk / n * us:7.1f} us")
    print(
        f"  ID, chi     : {t_chi:8.3f} {c_chi:8.3f}   {t_chi / n * us:7.1f} us   "
        f"(FK share {1 - t_chi / t_fk:5.1%})"
    )
    print(
        f"  plant       : {t_sim:8.3f} {c_sim:8.3f}   {t_sim / n * us:7.1f} us/step "
        f"({n * DT:g} s simulated: {t_sim / (n * DT):5.2f} x real time)"
    )
    print(f"  constraintDynamics alone: {t_cd * us:6.1f} us/call wall, {c_cd * us:6.1f} CPU")
    print(
        f"  ratios: ID(FK) sample / plant step {t_fk / t_sim:5.2f}, "
        f"ID(chi) / ID(FK) {t_chi / t_fk:5.2f}, "
        f"plant step / constraintDynamics {t_sim / n / t_cd:5.2f}"
    )
    print(
        f"  tracking: max |theta_d - theta| = {err:.2e} rad after {n // 10 * DT:g} s (PD + "
        f"complete feedforward, 1 mrad initial offset); max loop drift = {drift:.2e} m"
    )
    target = TARGET_S * n / 5000
    verdict = ["met" if x <= target else "NOT met" for x in (t_sim, c_sim)]
    print(
        f"  target: {n}-step simulation <= {target:g} s wall: {verdict[0]} "
        f"(in CPU time: {verdict[1]})"
    )


if __name__ == "__main__":
    main()
