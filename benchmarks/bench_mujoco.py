"""Benchmark: one 1e-4 s step of MuJoCo (the MJCF of ``par4 mjcf``) against our complete plant.

Run:  python benchmarks/bench_mujoco.py [--steps 1000] [--repeat 5]

Both start from one :meth:`CompleteModel.assemble` state at mid-cycle (t = 0.2 s of the
paper's cycle) and step under the same feedforward torques, each row held for 1e-4 s:

1. ``CompletePlant.step``: velocity Verlet on Pinocchio's Baumgarte-stabilised
   ``constraintDynamics`` (one constrained solve per step), drift monitored every step;
2. ``mujoco.mj_step`` with the file's options: RK4 (four constrained solves per step),
   Newton solver at tolerance 1e-12, stiff equalities;
3. ``mujoco.mj_step`` with semi-implicit Euler at the same step and MuJoCo's default soft
   equalities (solref 0.02, solimp 0.9): MuJoCo's usual set-up, for scale, not accurate here.

First the accuracy is checked (max |Δθ| between 1 and 2 over the run, the figure of
``tests/complete/test_mujoco.py``), then each is timed, best of ``repeat``, in this one process,
and the ratios are printed. Nothing is asserted about time.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import mujoco
import numpy as np
from _common import best_of, environment  # noqa: E402

from par4_pino.complete.mjcf import mujoco_state, mujoco_theta, write_mjcf
from par4_pino.complete.model import CompleteModel
from par4_pino.robot import Robot

DT = 1e-4
K0 = 2000


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=1000, help="steps per run (default 1000)")
    ap.add_argument("--repeat", type=int, default=5, help="best of this many runs")
    args = ap.parse_args()
    print(environment() + f", mujoco {mujoco.__version__}")
    robot = Robot.default()
    cm = CompleteModel(robot.params)
    traj = robot.trajectory()
    n = args.steps
    tau = robot.feedforward(traj)[K0 : K0 + n]
    asm = cm.assemble(traj.theta[K0], dtheta=traj.dtheta[K0])
    with tempfile.TemporaryDirectory() as tmp:
        path = write_mjcf(Path(tmp) / "par4_pino.xml", robot.params)
        accurate = mujoco.MjModel.from_xml_path(str(path))
        usual = mujoco.MjModel.from_xml_path(str(path))
    usual.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    usual.eq_solref[:] = (0.02, 1.0)
    usual.eq_solimp[:] = (0.9, 0.95, 0.001, 0.5, 2.0)
    qpos, qvel = mujoco_state(accurate, cm, asm.q, asm.v)

    def run_plant() -> np.ndarray:
        plant = cm.plant(traj.theta[K0], traj.dtheta[K0], chi0=asm.chi)
        return plant.run(tau, DT)

    def runner(model):
        data = mujoco.MjData(model)

        def run() -> np.ndarray:
            data.qpos[:], data.qvel[:] = qpos, qvel
            mujoco.mj_forward(model, data)
            out = np.empty((n, 4))
            for k in range(n):
                data.ctrl[:] = tau[k]
                mujoco.mj_step(model, data)
                out[k] = mujoco_theta(model, data.qpos)
            return out

        return run

    ours, theirs, rough = run_plant(), runner(accurate)(), runner(usual)()
    print(f"{n} steps of {DT:g} s from t = {traj.t[K0]:g} s:")
    print(f"  max |theta_mujoco(RK4, stiff) - theta_plant| = {np.abs(theirs - ours).max():.2e} rad")
    print(f"  max |theta_mujoco(Euler, soft) - theta_plant| = {np.abs(rough - ours).max():.2e} rad")
    t_plant = best_of(run_plant, args.repeat) / n
    t_mj = best_of(runner(accurate), args.repeat) / n
    t_rough = best_of(runner(usual), args.repeat) / n
    print(f"cost per 1e-4 s step (best of {args.repeat}, same process):")
    print(f"  CompletePlant.step               {t_plant * 1e6:8.1f} us")
    print(
        f"  mj_step, file options (RK4)      {t_mj * 1e6:8.1f} us   {t_mj / t_plant:5.2f} x plant"
    )
    print(
        f"  mj_step, Euler + soft equalities {t_rough * 1e6:8.1f} us   "
        f"{t_rough / t_plant:5.2f} x plant"
    )


if __name__ == "__main__":
    main()
