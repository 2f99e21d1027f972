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
4. ``numpy loop``: the same maths written here in numpy, one pose at a time in a Python loop
   (closed-form elbow-out IK, J_χ and J_θ of eqs 3–4, J = J_χ⁻¹J_θ of eq 5).

All are checked to agree before timing. Prints milliseconds per batch and the ratios
measured in the same run; the target is ≤ 5 ms for the batch (``raw``). On a small, loaded
machine with a multi-threaded OpenBLAS, also run with ``OPENBLAS_NUM_THREADS=1`` (see
benchmarks/README.md). Nothing is asserted about time: the figures depend on the machine and
its load.
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import best_of, environment  # noqa: E402

from par4_pino.robot import Robot

TARGET_MS = 5.0


def mapped_kernel(robot: Robot, name: str, n: int):
    """The compiled ``name`` mapped serially over (up to) ``n`` samples, and that count.

    The 64-sample block kernel mapped over ``n // block_size`` blocks when the library has one
    for ``name``; otherwise the single-sample function mapped ``n`` times.
    """
    lib = robot.library
    block = lib.blocks.get(name)
    if block is not None and lib.block_size and n >= lib.block_size:
        chunks = n // lib.block_size
        return block.map(chunks, "serial"), chunks * lib.block_size
    return lib[name].map(n, "serial"), n


def raw_c_call(robot: Robot, name: str, args: list[np.ndarray], repeat: int) -> float:
    """Time of the compiled kernel of ``name`` mapped over the batch [s per sample].

    See :func:`mapped_kernel`; every argument and result is bound once to a
    ``Function.buffer()``, so only the C call is timed.
    """
    fn, count = mapped_kernel(robot, name, len(args[0]))
    buf, trigger = fn.buffer()
    keep = [np.ascontiguousarray(a[:count]) for a in args]
    keep += [np.empty(fn.nnz_out(i)) for i in range(fn.n_out())]
    for i in range(fn.n_in()):
        buf.set_arg(i, memoryview(keep[i]))
    for i in range(fn.n_out()):
        buf.set_res(i, memoryview(keep[fn.n_in() + i]))
    return best_of(trigger, repeat) / count


class NumpyKinematics:
    """Eqs (1)–(5) for one pose at a time in numpy, written independently of the package.

    Args:
        robot: the robot whose parameters to use.
    """

    def __init__(self, robot: Robot):
        p = robot.params
        self.a, self.R, self.u, self.c = p.a, p.R, p.u, p.c
        self.sigma = p.on_upper
        self.pitch = p.pitch
        self.dz0 = p.platform.height_offset
        self.b = p.arms.inner_length
        self.l = p.arms.rod_length

    def attachments(self, chi: np.ndarray) -> np.ndarray:
        """C_i (4, 3) [m]: lower centre, upper centre raised by Δz0 + pφ."""
        lift = self.sigma * (self.dz0 + self.pitch * chi[3])
        centres = np.tile(chi[:3], (4, 1))
        centres[:, 2] += lift
        return centres + self.c

    def elbows(self, theta: np.ndarray) -> np.ndarray:
        """B_i = A_i + R_i R_z(θ_i)(b, 0, 0)ᵀ, (4, 3) [m]."""
        arm = np.stack([self.b * np.cos(theta), self.b * np.sin(theta), np.zeros(4)], axis=1)
        return self.a + np.einsum("ijk,ik->ij", self.R, arm)

    def ik(self, chi: np.ndarray) -> np.ndarray:
        """Closed-form IK, elbow-out root (elbow farther from the z axis), (4,) [rad]."""
        c = self.attachments(chi)
        theta = np.empty(4)
        for i in range(4):
            d = self.R[i].T @ (c[i] - self.a[i])
            k = (d @ d + self.b**2 - self.l**2) / (2 * self.b)
            rho = np.hypot(d[0], d[1])
            psi = np.arctan2(d[1], d[0])
            delta = np.arccos(np.clip(k / rho, -1.0, 1.0))
            best, best_r = 0.0, -1.0
            for t in (psi + delta, psi - delta):
                t = np.arctan2(np.sin(t), np.cos(t))
                e = self.a[i] + self.R[i] @ np.array([self.b * np.cos(t), self.b * np.sin(t), 0.0])
                r = e[0] ** 2 + e[1] ** 2
                if r > best_r:  # the package keeps the first root on ties
                    best, best_r = t, r
            theta[i] = best
        return theta

    def jacobian(self, chi: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """J = J_χ⁻¹ J_θ (eqs 3–5), (4, 4)."""
        bb = self.elbows(theta)
        d = self.attachments(chi) - bb
        jac_chi = np.column_stack([d, self.sigma * self.pitch * d[:, 2]])
        w = np.einsum("ij,ij->i", d, np.cross(self.u, bb - self.a))
        return np.linalg.solve(jac_chi, np.diag(w))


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
    ref = NumpyKinematics(robot)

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
