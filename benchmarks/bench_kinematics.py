"""Benchmark: batched inverse kinematics + Jacobian, compiled CasADi vs a numpy Python loop.

Run:  python benchmarks/bench_kinematics.py [--n 5000] [--repeat 7] [--cache-dir DIR]

For ``n`` seeded random poses of the working box (|x|, |y| ≤ 0.15 m, z ∈ [−0.5, −0.4] m,
φ ∈ [−2π, 2π]) it times, best of ``repeat`` after a warm-up:

1. ``raw``: the compiled functions through the robot's evaluators, one batched call each,
   ``robot._eval("ik", chi)`` then ``robot._eval("jacobian", chi, theta)`` (numpy in, numpy
   out; no reach or singularity checks);
2. ``public``: ``robot.inverse_kinematics(chi)`` then ``robot.jacobian(theta, chi)``: the same
   plus the reach check and the singularity measures (normalised Jacobians, condition
   numbers) that guard every public call;
3. ``raw C``: the compiled 64-sample block kernels alone, mapped over the batch and called
   through a pre-bound ``Function.buffer()`` (no numpy conversion, no checks), for the first
   ``64·⌊n/64⌋`` poses, reported per pose;
4. ``numpy loop``: the same maths in numpy (the benchmarks' one port of the model,
   ``benchmarks/_numpy_model.py``), one pose at a time in a Python loop (closed-form
   elbow-out IK, J_χ and J_θ of eqs 3–4, J = J_χ⁻¹J_θ of eq 5).

All are checked to agree before timing. Prints milliseconds per batch and the ratios
measured in the same run; the target is ≤ 5 ms for the batch (``raw``). On a small, loaded
machine with a multi-threaded OpenBLAS, also run with ``OPENBLAS_NUM_THREADS=1`` (see
benchmarks/README.md). Nothing is asserted about time: the figures depend on the machine and
its load.
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import best_of, bound_buffer, environment, mapped_kernel  # noqa: E402
from _numpy_model import NumpyModel  # noqa: E402

from par4_pino.robot import Robot

TARGET_MS = 5.0


def raw_c_call(robot: Robot, name: str, args: list[np.ndarray], repeat: int) -> float:
    """Time of the compiled kernel of ``name`` mapped over the batch [s per sample].

    See :func:`_common.mapped_kernel`; every argument and result is bound once to a
    ``Function.buffer()`` (:func:`_common.bound_buffer`), so only the C call is timed.
    """
    fn, count = mapped_kernel(robot, name, len(args[0]))
    trigger, _keep = bound_buffer(fn, [a[:count] for a in args])
    return best_of(trigger, repeat) / count


def main() -> None:
    """Parse arguments, check agreement, time and print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=5000, help="number of poses (default 5000)")
    parser.add_argument("--repeat", type=int, default=7, help="best of this many runs")
    parser.add_argument("--cache-dir", default=None, help="compiled-artefact cache directory")
    args = parser.parse_args()

    robot = Robot.default(cache_dir=args.cache_dir)
    rng = np.random.default_rng(0)
    lo = np.array([-0.15, -0.15, -0.50, -2 * np.pi])
    hi = np.array([0.15, 0.15, -0.40, 2 * np.pi])
    chi = lo + (hi - lo) * rng.random((args.n, 4))
    ref = NumpyModel(robot.params)

    def raw():
        theta, _margin = robot._eval("ik", chi)
        return theta, robot._eval("jacobian", chi, theta)

    def public():
        theta = robot.inverse_kinematics(chi)
        return theta, robot.jacobian(theta, chi)

    def numpy_loop():
        theta = np.empty((len(chi), 4))
        jac = np.empty((len(chi), 4, 4))
        for k, x in enumerate(chi):
            theta[k] = ref.ik(x)
            jac[k] = ref.jacobian(x, theta[k])
        return theta, jac

    th_raw, j_raw = raw()
    th_pub, j_pub = public()
    th_np, j_np = numpy_loop()
    np.testing.assert_allclose(th_pub, th_raw, rtol=0, atol=0)
    np.testing.assert_allclose(th_np, th_raw, rtol=0, atol=1e-12)
    np.testing.assert_allclose(j_np, j_raw, rtol=1e-10, atol=1e-12)

    t_raw = best_of(raw, args.repeat)
    t_pub = best_of(public, args.repeat)
    t_np = best_of(numpy_loop, max(1, args.repeat // 3))
    c_ik = raw_c_call(robot, "ik", [chi], args.repeat)
    c_jac = raw_c_call(robot, "jacobian", [chi, th_raw], args.repeat)

    n = args.n
    print(environment())
    print(f"IK + Jacobian over {n} poses ({robot!r}; best of {args.repeat})")
    print(f"  compiled, raw evaluators : {t_raw * 1e3:8.3f} ms  ({t_raw / n * 1e9:6.0f} ns/pose)")
    print(f"  compiled, public methods : {t_pub * 1e3:8.3f} ms  (+ reach and singularity checks)")
    print(
        f"  raw C call (block kernels): ik {c_ik * 1e9:5.0f} ns/pose + jacobian "
        f"{c_jac * 1e9:4.0f} ns/pose = {(c_ik + c_jac) * n * 1e3:6.3f} ms per {n}"
    )
    print(f"  numpy Python loop        : {t_np * 1e3:8.1f} ms  ({t_np / n * 1e6:6.1f} µs/pose)")
    print(f"  ratio numpy loop / raw   : {t_np / t_raw:8.0f}x")
    print(f"  ratio numpy loop / public: {t_np / t_pub:8.0f}x")
    verdict = "meets" if t_raw * 1e3 <= TARGET_MS else "MISSES"
    print(f"  target ≤ {TARGET_MS:g} ms for the batch (raw): {verdict}")


if __name__ == "__main__":
    main()
