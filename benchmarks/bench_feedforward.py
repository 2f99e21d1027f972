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
4. ``numpy loop``: the same maths in numpy, one sample at a time in a Python loop: J from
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
from _common import best_of, environment  # noqa: E402

from par4_pino.robot import Robot

TARGET_MS = 2.0
TARGET_RATIO = 100.0


def bound_buffer(fn, args: list[np.ndarray]):
    """``fn.buffer()`` with every argument and result bound once.

    Returns:
        (trigger, keep): calling ``trigger()`` evaluates ``fn``; ``keep`` holds the bound
        arrays (results last) and the buffer itself, which must stay alive as long as
        ``trigger`` is used.
    """
    buf, trigger = fn.buffer()
    keep = [np.ascontiguousarray(a) for a in args]
    keep += [np.empty(fn.nnz_out(i)) for i in range(fn.n_out())]
    for i in range(fn.n_in()):
        buf.set_arg(i, memoryview(keep[i]))
    for i in range(fn.n_out()):
        buf.set_res(i, memoryview(keep[fn.n_in() + i]))
    return trigger, [*keep, buf]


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


class NumpyDynamics:
    """The simplified model (eqs 3–5, 18, 22–25) for one sample in numpy, written here.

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
        arms, plat = p.arms, p.platform
        n_up = float(np.sum(self.sigma))
        m_up = plat.upper_mass + n_up * arms.rod_mass
        m_low = plat.lower_mass + (4 - n_up) * arms.rod_mass
        self.i_b = arms.inner_mass * arms.inner_length**2 / 3 + arms.rod_mass * arms.inner_length**2
        self.m_arm = 0.5 * arms.inner_mass + arms.rod_mass
        self.g = p.gravity
        S = np.diag([1.0, 1.0, 1.0, 0.0])
        T_up = np.eye(4)
        T_up[2, 3], T_up[3, 3] = self.pitch, 0.0
        self.W = m_low * S + m_up * T_up.T @ T_up
        e_z = np.array([0.0, 0.0, 1.0, 0.0])
        self.W_g = self.g * (m_low * e_z + m_up * T_up.T @ e_z)

    def inverse_dynamics(self, chi, theta, dtheta, ddtheta) -> np.ndarray:
        """τ = Mθ̈ + Cθ̇ + G [N m], (4,)."""
        arm = np.stack([self.b * np.cos(theta), self.b * np.sin(theta), np.zeros(4)], axis=1)
        r = np.einsum("ijk,ik->ij", self.R, arm)  # b_i − a_i
        bb = self.a + r
        cc = np.tile(chi[:3], (4, 1)) + self.c
        cc[:, 2] += self.sigma * (self.dz0 + self.pitch * chi[3])
        d = cc - bb
        t = np.cross(self.u, r)  # u_i × (b_i − a_i)
        jac_chi = np.column_stack([d, self.sigma * self.pitch * d[:, 2]])
        w = np.einsum("ij,ij->i", d, t)
        J = np.linalg.solve(jac_chi, np.diag(w))
        dchi = J @ dtheta
        # J̇θ̇: J_χ χ̈ = J_θ θ̈ + q, q_i = −‖ċ_i − ḃ_i‖² − θ̇_i² d_iᵀ(b_i − a_i)
        dc = np.tile(dchi[:3], (4, 1))
        dc[:, 2] += self.sigma * self.pitch * dchi[3]
        dd = dc - dtheta[:, None] * t
        q = -np.einsum("ij,ij->i", dd, dd) - dtheta**2 * np.einsum("ij,ij->i", d, r)
        jdot_dtheta = np.linalg.solve(jac_chi, q)
        M = J.T @ self.W @ J + self.i_b * np.eye(4)
        c_dtheta = J.T @ (self.W @ jdot_dtheta)
        G = J.T @ self.W_g + self.m_arm * self.g * t[:, 2]
        return M @ ddtheta + c_dtheta + G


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
    ref = NumpyDynamics(robot)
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
