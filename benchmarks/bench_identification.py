"""Benchmark: identification from 10 s of data at 1 kHz (issue 15: ≤ 10 s).

Run:  python benchmarks/bench_identification.py [--repeat 3] [--iterations 20]

1. builds once (not timed as identification): the compiled regressor library, the base
   parameters (QR on 200 random states), an exciting trajectory (``--iterations`` SLSQP
   iterations), and 10 s of data recorded at 1 kHz on the complete plant (TFPD, 10 kHz
   control period, torque noise 0.02 N m, 18-bit encoder);
2. checks first that the identification is right: the estimate lies within its σ of the
   truth (RMS z-score) and its residual is the noise;
3. times, best of ``repeat``, the identification as ``par4 identify`` runs it (the regressor
   and base parameters given, as they are cached in a process): state estimation (filter,
   differences), forward kinematics of the 10 001 samples, the regressor, the two-pass
   weighted least squares, the physical-consistency check; and its parts.

Target: ≤ 10 s for the whole identification. Nothing is asserted about time.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np
from _common import best_of, environment, wall_and_cpu  # noqa: E402

from par4_pino.identification import (
    MeasurementNoise,
    base_parameters,
    design_excitation,
    dynamics_of,
    estimate_states,
    excitation_trajectory,
    identify,
    simulate_measurements,
)
from par4_pino.identification._deps import single_blas_thread
from par4_pino.identification.consistency import physical_consistency
from par4_pino.robot import Robot

TARGET_S = 10.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--iterations", type=int, default=20, help="SLSQP iterations of the design")
    args = ap.parse_args()
    print(environment())
    robot = Robot.default()
    t0 = time.perf_counter()
    dyn = dynamics_of(robot)
    t_lib = time.perf_counter() - t0
    t0 = time.perf_counter()
    base = base_parameters(dyn)
    t_base = time.perf_counter() - t0
    t0 = time.perf_counter()
    design = design_excitation(robot, dynamics=dyn, base=base, iterations=args.iterations)
    t_design = time.perf_counter() - t0
    tr = excitation_trajectory(robot, replace(design.spec, dt=1e-4, periods=5))
    t0 = time.perf_counter()
    noise = MeasurementNoise(tau=0.02, encoder_bits=18)
    data = simulate_measurements(robot, tr, noise=noise).data
    t_sim = time.perf_counter() - t0
    print(
        f"setup: regressor library {t_lib:.2f} s, base parameters ({base.rank}) {t_base:.2f} s, "
        f"design ({args.iterations} iterations, cond {design.cond:.3g}) {t_design:.1f} s, "
        f"simulated {tr.t[-1]:g} s at 10 kHz ({len(data)} samples at 1 kHz) {t_sim:.1f} s"
    )

    ident = identify(data, robot, dynamics=dyn, base=base)
    truth = base.beta(dyn.parameters.values)
    z = (ident.beta - truth) / ident.sigma
    print(
        f"check: RMS z-score {np.sqrt(np.mean(z**2)):.2f} (max {np.max(np.abs(z)):.2f}), "
        f"residual RMS {np.mean(ident.residual_rms):.4f} N m (noise {noise.tau} N m), "
        f"consistent: {ident.physical.consistent}"
    )
    assert np.sqrt(np.mean(z**2)) < 3.0, "the identification is off: not timing it"

    wall, cpu, _ = wall_and_cpu(lambda: identify(data, robot, dynamics=dyn, base=base), args.repeat)
    with single_blas_thread():  # as identify() runs them
        parts = _parts(data, robot, dyn, base, ident, args.repeat)
    print(f"identification of {len(data)} samples (10 s at 1 kHz), best of {args.repeat}:")
    print(
        f"  whole: {wall:.2f} s wall, {cpu:.2f} s CPU (target ≤ {TARGET_S:g} s: "
        f"{'met' if wall <= TARGET_S else 'NOT met'}, {TARGET_S / wall:.1f}× margin)"
    )
    for name, sec in parts.items():
        print(f"  {name:<26} {sec * 1e3:9.1f} ms")


def _parts(data, robot, dyn, base, ident, repeat: int) -> dict[str, float]:
    """Best times of the identification's parts [s]."""
    states = estimate_states(data)
    chi = robot.forward_kinematics(states.theta)
    args4 = (chi, states.theta, states.dtheta, states.ddtheta)
    Y = base.select(dyn.regressor(*args4))
    return {
        "state estimation": best_of(lambda: estimate_states(data), repeat),
        "forward kinematics": best_of(lambda: robot.forward_kinematics(states.theta), repeat),
        "regressor": best_of(lambda: dyn.regressor(*args4), repeat),
        "least squares (one pass)": best_of(
            lambda: np.linalg.lstsq(Y.reshape(-1, base.rank), states.tau.ravel(), rcond=None),
            repeat,
        ),
        "physical consistency": best_of(
            lambda: physical_consistency(
                base, ident.beta, ident.sigma, np.linalg.inv(ident.covariance)
            ),
            1,
        ),
    }


if __name__ == "__main__":
    main()
