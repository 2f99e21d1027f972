"""The benchmarks' baseline: one numpy port of the robot's model ("a numpy Python loop").

Written from the paper's equations, independently of the package's code: numpy only, one
pose or sample at a time, reading nothing from the package but the robot's parameters (and,
for the fuzzy tuner, Table II's rule tables and the default widths and input scales).

* :class:`NumpyModel`: kinematics (eqs 1–5: attachments, elbows, closed-form IK, J_χ, J_θ,
  J = J_χ⁻¹J_θ, J̇θ̇), the simplified dynamics (eqs 18, 22–25 as the package rearranges them:
  M = JᵀWJ + I_b, Cθ̇ = JᵀW J̇θ̇, G = JᵀW_g + G_b, with the lumped platform masses in W and
  W_g), inverse and forward, the Newton step of forward kinematics on eq (1) and one RK4 step
  of the plant under a held torque;
* :class:`NumpyFuzzy`: the fuzzy gain tuner of §IV-B (eqs 35–40, Table II).

Used by ``bench_kinematics.py`` (IK, J), ``bench_feedforward.py`` (inverse dynamics) and
``bench_closed_loop.py`` (forward dynamics, FK, plant step, fuzzy tuner), which check it
against the compiled model before timing anything.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from par4_pino.control.fuzzy import DEFAULT_INPUT_SCALE, DEFAULT_WIDTHS, KD_RULES, KP_RULES

if TYPE_CHECKING:
    from par4_pino.params.robot import RobotParameters


class NumpyModel:
    """The simplified model of the robot for one pose or sample at a time, in numpy.

    Args:
        params: the robot's parameters (``robot.params``).
    """

    def __init__(self, params: RobotParameters):
        p = params
        self.a, self.R, self.u, self.c = p.a, p.R, p.u, p.c
        self.sigma, self.pitch = p.on_upper, p.pitch
        self.dz0 = p.platform.height_offset
        self.b, self.l = p.arms.inner_length, p.arms.rod_length
        self.l2 = self.l**2
        arms, plat = p.arms, p.platform
        n_up = float(np.sum(self.sigma))
        m_up = plat.upper_mass + n_up * arms.rod_mass
        m_low = plat.lower_mass + (4.0 - n_up) * arms.rod_mass
        self.i_b = arms.inner_mass * arms.inner_length**2 / 3 + arms.rod_mass * arms.inner_length**2
        self.m_arm_g = (0.5 * arms.inner_mass + arms.rod_mass) * p.gravity
        # Lumped platform: the lower one moves with (x, y, z), the upper one with
        # (x, y, z + pφ) (T_up); W and W_g are their mass matrix and gravity in χ.
        S = np.diag([1.0, 1.0, 1.0, 0.0])
        T_up = np.eye(4)
        T_up[2, 3], T_up[3, 3] = self.pitch, 0.0
        self.W = m_low * S + m_up * T_up.T @ T_up
        e_z = np.array([0.0, 0.0, 1.0, 0.0])
        self.W_g = p.gravity * (m_low * e_z + m_up * T_up.T @ e_z)

    # ---------------------------------------------------------------- kinematics
    def arm(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """b_i − a_i = R_i R_z(θ_i)(b, 0, 0)ᵀ (elbow B_i less base A_i) and u_i × (b_i − a_i),
        (4, 3) each [m]."""
        local = np.stack([self.b * np.cos(theta), self.b * np.sin(theta), np.zeros(4)], axis=1)
        r = np.einsum("ijk,ik->ij", self.R, local)
        return r, np.cross(self.u, r)

    def attachments(self, chi: np.ndarray) -> np.ndarray:
        """C_i (4, 3) [m]: lower centre, upper centre raised by Δz0 + pφ."""
        cc = chi[:3] + self.c
        cc[:, 2] += self.sigma * (self.dz0 + self.pitch * chi[3])
        return cc

    def rods(self, chi: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """d_i = c_i − b_i (4, 3) for arms ``r`` (:meth:`arm`), and J_χ (eq 3), (4, 4)."""
        d = self.attachments(chi) - (self.a + r)
        return d, np.column_stack([d, self.sigma * self.pitch * d[:, 2]])

    def ik(self, chi: np.ndarray) -> np.ndarray:
        """Closed-form IK, elbow-out root (elbow farther from the z axis), (4,) [rad]."""
        c = self.attachments(chi)
        theta = np.empty(4)
        for i in range(4):
            d = self.R[i].T @ (c[i] - self.a[i])
            k = (d @ d + self.b**2 - self.l2) / (2 * self.b)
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

    def _jacobians(self, chi, theta):
        """(r, t, d, J_χ, J) at (χ, θ): arms, u × arms, rods, eq (3) and J = J_χ⁻¹J_θ."""
        r, t = self.arm(theta)
        d, jac_chi = self.rods(chi, r)
        J = np.linalg.solve(jac_chi, np.diag(np.einsum("ij,ij->i", d, t)))
        return r, t, d, jac_chi, J

    def jacobian(self, chi: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """J = J_χ⁻¹ J_θ (eqs 3–5), (4, 4)."""
        return self._jacobians(chi, theta)[4]

    # ---------------------------------------------------------------- dynamics
    def _terms(self, chi, theta, dtheta):
        """M, Cθ̇ and G of the simplified model at (χ, θ, θ̇), (4, 4), (4,), (4,)."""
        r, t, d, jac_chi, J = self._jacobians(chi, theta)
        dchi = J @ dtheta
        # J̇θ̇: J_χ χ̈ = J_θ θ̈ + q, q_i = −‖ċ_i − ḃ_i‖² − θ̇_i² d_iᵀ(b_i − a_i)
        dc = np.tile(dchi[:3], (4, 1))
        dc[:, 2] += self.sigma * self.pitch * dchi[3]
        dd = dc - dtheta[:, None] * t
        q = -np.einsum("ij,ij->i", dd, dd) - dtheta**2 * np.einsum("ij,ij->i", d, r)
        jdot_dtheta = np.linalg.solve(jac_chi, q)
        M = J.T @ self.W @ J + self.i_b * np.eye(4)
        c_dtheta = J.T @ (self.W @ jdot_dtheta)
        G = J.T @ self.W_g + self.m_arm_g * t[:, 2]
        return M, c_dtheta, G

    def inverse_dynamics(self, chi, theta, dtheta, ddtheta) -> np.ndarray:
        """τ = Mθ̈ + Cθ̇ + G [N m], (4,)."""
        M, c_dtheta, G = self._terms(chi, theta, dtheta)
        return M @ ddtheta + c_dtheta + G

    def forward_dynamics(self, chi, theta, dtheta, tau) -> np.ndarray:
        """θ̈ = M⁻¹(τ − Cθ̇ − G) [rad/s²], (4,)."""
        M, c_dtheta, G = self._terms(chi, theta, dtheta)
        return np.linalg.solve(M, tau - c_dtheta - G)

    # ---------------------------------------------------------------- the plant
    def fk_newton(self, chi, theta, steps: int = 2) -> np.ndarray:
        """Newton on eq (1) from ``chi``: χ ← χ − (2 J_χ)⁻¹ (‖d_i‖² − l²)."""
        r, _ = self.arm(theta)
        x = chi
        for _ in range(steps):
            d, jac = self.rods(x, r)
            x = x - np.linalg.solve(2.0 * jac, np.einsum("ij,ij->i", d, d) - self.l2)
        return x

    def plant_step(self, chi, theta, dtheta, tau, dt):
        """One RK4 step under a held torque; χ re-solved from θ at every stage.

        Returns:
            (θ, θ̇, χ) after the step.
        """

        def rate(th, dth):
            return dth, self.forward_dynamics(self.fk_newton(chi, th), th, dth, tau)

        k1 = rate(theta, dtheta)
        k2 = rate(theta + dt / 2 * k1[0], dtheta + dt / 2 * k1[1])
        k3 = rate(theta + dt / 2 * k2[0], dtheta + dt / 2 * k2[1])
        k4 = rate(theta + dt * k3[0], dtheta + dt * k3[1])
        th = theta + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        dth = dtheta + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        return th, dth, self.fk_newton(chi, th)


class NumpyFuzzy:
    """The fuzzy tuner of §IV-B for all four joints in numpy.

    Seven shouldered triangular terms per input with vertices from the 6 gaps (Z at 0), rule
    strength min(μ_e, μ_ė), centre-average defuzzification, linear output map
    Δk = (range/0.3)·y clipped to ±range.
    """

    def __init__(self, widths=DEFAULT_WIDTHS, input_scale=DEFAULT_INPUT_SCALE):
        g = np.asarray(widths, dtype=float)

        def vertices(gaps):
            ns, nm = gaps[2], gaps[1] + gaps[2]
            nb, pm = gaps[0] + nm, gaps[3] + gaps[4]
            return np.array([-nb, -nm, -ns, 0.0, gaps[3], pm, pm + gaps[5]])

        self.qe, self.qde = vertices(g[0:6]), vertices(g[6:12])
        c_kp = np.array([0.0, g[12], g[12] + g[13], g[12] + g[13] + g[14]])
        c_kd = vertices(g[15:21])
        self.h_kp = c_kp[KP_RULES]  # (7, 7): centre of each rule's Δk_p term
        self.h_kd = c_kd[KD_RULES]
        self.s_e, self.s_de = input_scale
        self.kp_range, self.kd_range = 4000.0, 40.0

    @staticmethod
    def _mu(x: np.ndarray, q: np.ndarray) -> np.ndarray:
        r = np.clip((x[:, None] - q[None, :-1]) / np.diff(q)[None, :], 0.0, 1.0)  # (4, 6)
        return np.concatenate([1.0 - r[:, :1], r[:, :-1] - r[:, 1:], r[:, -1:]], axis=1)

    def gains(self, e: np.ndarray, de: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Δk_p, Δk_d) for the four joints, (4,) each."""
        mu_e, mu_de = self._mu(e * self.s_e, self.qe), self._mu(de * self.s_de, self.qde)
        w = np.minimum(mu_e[:, :, None], mu_de[:, None, :])  # (4, 7, 7)
        den = w.sum(axis=(1, 2))
        y_p = (w * self.h_kp).sum(axis=(1, 2)) / den
        y_d = (w * self.h_kd).sum(axis=(1, 2)) / den
        kp = np.clip(self.kp_range / 0.3 * y_p, -self.kp_range, self.kp_range)
        kd = np.clip(self.kd_range / 0.3 * y_d, -self.kd_range, self.kd_range)
        return kp, kd
