"""Benchmark: the feedforward torques of the default cycle, compiled vs CasADi VM vs numpy.

Run:  python benchmarks/bench_feedforward.py [--repeat 7] [--cache-dir DIR]

The default cycle (``Robot.default().trajectory()``: T = 0.5 s at dt = 1e-4 s, 5001 samples)
is built once; then τ_d = M(θ)θ̈ + C(θ, θ̇)θ̇ + G(θ) (eq 31) over all samples is timed, best
of ``repeat`` after a warm-up:

1. ``compiled``: ``robot.feedforward(traj)``, one batched call of the compiled inverse
   dynamics from Python (numpy in, numpy out);
2. ``raw C``: the compiled 64-sample block kernel of ``inverse_dynamics`` mapped over the
   first 64·⌊N/64⌋ samples, called through a pre-bound ``Function.buffer()`` (no numpy
   conversion), reported in ns per sample; and the single-sample function through its buffer;
3. ``VM``: the same call on ``Robot.default(compiled=False)``, CasADi's SX virtual machine;
4. ``numpy loop``: the same maths in numpy (the benchmarks' one port of the model,
   ``benchmarks/_numpy_model.py``), one sample at a time in a Python loop: J from
   eqs (3)–(5), J̇θ̇ in closed form, M = JᵀWJ + I_b, Cθ̇ = JᵀW J̇θ̇, G = JᵀW_g + G_b
   (eqs 22–25 as the package rearranges them), τ = Mθ̈ + Cθ̇ + G.

All are checked to agree before timing. Targets: the whole feedforward ≤ 2 ms from Python and
≥ 100× the numpy loop. On a small, loaded machine with a multi-threaded OpenBLAS, also run
with ``OPENBLAS_NUM_THREADS=1`` (see benchmarks/README.md). Nothing is asserted about time:
the figures depend on the machine and its load.
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import best_of, bound_buffer, environment, mapped_kernel  # noqa: E402
from _numpy_model import NumpyModel  # noqa: E402

from par4_pino.robot import Robot

TARGET_MS = 2.0
TARGET_RATIO = 100.0


def main() -> None:
    """Parse arguments, check agreement, time and print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="best of this many runs")
    parser.add_argument("--cache-dir", default=None, help="compiled-artefact cache directory")
    args = parser.parse_args()

    robot = Robot.default(cache_dir=args.cache_dir)
    vm = Robot.default(compiled=False)
    traj = robot.trajectory()
    n = len(traj)
    ref = NumpyModel(robot.params)
    state = (traj.chi, traj.theta, traj.dtheta, traj.ddtheta)

    def numpy_loop():
        out = np.empty((n, 4))
        for k in range(n):
            out[k] = ref.inverse_dynamics(*(a[k] for a in state))
        return out

    tau = robot.feedforward(traj)
    np.testing.assert_allclose(vm.feedforward(traj), tau, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(numpy_loop(), tau, rtol=1e-9, atol=1e-9)

    lib = robot.library
    kernel, count = mapped_kernel(robot, "inverse_dynamics", n)
    block_trigger, keep = bound_buffer(kernel, [a[:count] for a in state])
    block_trigger()
    np.testing.assert_allclose(keep[-2].reshape(-1, 4), tau[:count], rtol=0, atol=0)
    # keep_single holds the buffer alive while single_trigger is timed
    single_trigger, keep_single = bound_buffer(lib["inverse_dynamics"], [a[0] for a in state])

    t_comp = best_of(lambda: robot.feedforward(traj), args.repeat, number=5)
    t_raw = best_of(block_trigger, args.repeat, number=5) / count
    t_single = best_of(single_trigger, args.repeat, number=5000)
    t_vm = best_of(lambda: vm.feedforward(traj), args.repeat)
    t_np = best_of(numpy_loop, max(1, args.repeat // 3))

    print(environment())
    print(f"feedforward over the default cycle, N = {n} samples (best of {args.repeat})")
    print(
        f"  compiled, robot.feedforward : {t_comp * 1e3:8.3f} ms  "
        f"({t_comp / n * 1e9:5.0f} ns/sample)"
    )
    print(
        f"  raw C, block kernel         : {t_raw * 1e9:8.0f} ns/sample  "
        f"({t_raw * n * 1e3:.3f} ms per N)"
    )
    print(f"  raw C, single-sample buffer : {t_single * 1e9:8.0f} ns/call")
    print(f"  CasADi SX VM                : {t_vm * 1e3:8.3f} ms")
    print(
        f"  numpy Python loop           : {t_np * 1e3:8.1f} ms  ({t_np / n * 1e6:5.1f} µs/sample)"
    )
    print(f"  ratio VM / compiled         : {t_vm / t_comp:8.1f}x")
    print(f"  ratio numpy loop / compiled : {t_np / t_comp:8.0f}x")
    print(
        f"  ratio compiled / raw C      : {t_comp / (t_raw * n):8.2f}x  (numpy conversion, checks)"
    )
    ok_t = "meets" if t_comp * 1e3 <= TARGET_MS else "MISSES"
    ok_r = "meets" if t_np / t_comp >= TARGET_RATIO else "MISSES"
    print(
        f"  target ≤ {TARGET_MS:g} ms from Python: {ok_t}; ≥ {TARGET_RATIO:g}x numpy loop: {ok_r}"
    )


if __name__ == "__main__":
    main()
