r"""Kinematics of the robot (paper §III-A, eqs 1–12) written once as CasADi expressions.

Conventions (stated once, used everywhere):

* χ = (x, y, z, φ): centre of the lower sub-platform [m] and end-effector rotation about z
  [rad]. The upper sub-platform's centre is p_up = p_low + (0, 0, Δz0 + pφ) with the screw
  pitch p = h / 2π [m/rad].
* θ = (θ_1, …, θ_4) [rad]; B_i = A_i + R_i R_z(θ_i) (b, 0, 0)ᵀ; u_i = R_i e_z.
* C_i = p_{k(i)} + c_i, where k(i) is limb i's sub-platform; σ_i = 1 for a limb on the upper
  sub-platform (limbs 1 and 3 by default), 0 on the lower.

All functions here are single-sample ``casadi.Function`` objects with column-vector inputs;
batching and numpy conversion are done by the callers (see :mod:`par4_pino.codegen`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import InvalidInputError
from ..params import POSE_DOF, RobotParameters

#: Newton steps unrolled inside one call of ``fk_newton``.
FK_STEPS_PER_CALL = 4


def make_function(name: str, inputs: list, outputs: list, names_in: list, names_out: list):
    """A named ``casadi.Function`` with common-subexpression elimination.

    The model's terms rebuild the same Jacobians many times; CSE shares them (inverse dynamics
    drops from ~3600 to ~1000 instructions).
    """
    return ca.Function(name, inputs, outputs, names_in, names_out, {"cse": True})


@dataclass(frozen=True)
class LimbPoints:
    """Joint points of every limb as 3×4 CasADi matrices (column i is limb i+1)."""

    a: ca.SX
    b: ca.SX
    c: ca.SX


class KinematicModel:
    """Symbolic kinematics of one robot: expressions of (χ, θ, θ̇) and named Functions.

    Args:
        params: the robot.

    The expressions are built from the symbols ``chi``, ``theta`` and ``dtheta`` (4×1 SX).
    Use :meth:`functions` for the named, single-sample ``casadi.Function`` objects.
    """

    def __init__(self, params: RobotParameters):
        self.params = params
        #: Limbs (= actuated joints, the length of θ) and pose coordinates (of χ).
        self.n_limbs, self.n_pose = params.n_limbs, POSE_DOF
        self.chi = ca.SX.sym("chi", self.n_pose)
        self.theta = ca.SX.sym("theta", self.n_limbs)
        self.dtheta = ca.SX.sym("dtheta", self.n_limbs)
        self.a = ca.DM(params.a.T)  # 3 x n_limbs
        self.u = ca.DM(params.u.T)
        self.c_local = ca.DM(params.c.T)
        self.sigma = params.on_upper  # numpy (4,), 1 upper / 0 lower
        self.pitch = params.pitch
        self.dz0 = params.platform.height_offset
        self.b_len = params.arms.inner_length
        self.l_len = params.arms.rod_length

    # ------------------------------------------------------------------ points
    def elbows(self, theta: ca.SX) -> ca.SX:
        """B_i = A_i + R_i R_z(θ_i)(b, 0, 0)ᵀ, 3×4."""
        R = self.params.R
        cols = []
        for i in range(self.n_limbs):
            arm = ca.vertcat(self.b_len * ca.cos(theta[i]), self.b_len * ca.sin(theta[i]), 0)
            cols.append(self.a[:, i] + ca.DM(R[i]) @ arm)
        return ca.horzcat(*cols)

    def platform_centres(self, chi: ca.SX) -> tuple[ca.SX, ca.SX]:
        """Centres (p_low, p_up) of the two sub-platforms, each 3×1 (eqs 6–7 integrated)."""
        p_low = chi[0:3]
        p_up = p_low + ca.vertcat(0, 0, self.dz0 + self.pitch * chi[3])
        return p_low, p_up

    def attachments(self, chi: ca.SX) -> ca.SX:
        """C_i = p_{k(i)} + c_i, 3×4."""
        p_low, p_up = self.platform_centres(chi)
        return ca.horzcat(
            *[(p_up if self.sigma[i] else p_low) + self.c_local[:, i] for i in range(self.n_limbs)]
        )

    def points(self, chi: ca.SX, theta: ca.SX) -> LimbPoints:
        """A_i, B_i, C_i of all limbs."""
        return LimbPoints(a=ca.SX(self.a), b=self.elbows(theta), c=self.attachments(chi))

    # ------------------------------------------------------------------ eq (1)
    def constraints(self, chi: ca.SX, theta: ca.SX) -> ca.SX:
        """Loop-closure residuals ‖c_i − b_i‖² − l² (eq 1), 4×1 [m²]."""
        d = self.attachments(chi) - self.elbows(theta)
        return (ca.sum1(d * d) - self.l_len**2).T

    # ------------------------------------------------------------------ IK
    def inverse_kinematics(self, chi: ca.SX) -> tuple[ca.SX, ca.SX]:
        r"""Closed-form inverse kinematics, elbow-out branch.

        In the frame of R_i, with d = R_iᵀ(C_i − A_i), eq (1) reads
        d_x cos θ + d_y sin θ = K, K = (‖d‖² + b² − l²)/(2b); so θ = ψ ± acos(K/ρ) with
        ψ = atan2(d_y, d_x), ρ = √(d_x² + d_y²). Of the two, the one whose elbow lies
        farther from the base's vertical axis is taken, wrapped to (−π, π].

        Returns:
            (θ, margin): θ 4×1 [rad]; margin_i = 1 − (K/ρ)² ≥ 0 iff limb i reaches the pose
            (a value < 0 means unreachable: θ is then meaningless).
        """
        R = self.params.R
        c = self.attachments(chi)
        theta, margin = [], []
        for i in range(self.n_limbs):
            d = ca.DM(R[i].T) @ (c[:, i] - self.a[:, i])
            K = (ca.sumsqr(d) + self.b_len**2 - self.l_len**2) / (2 * self.b_len)
            rho2 = d[0] ** 2 + d[1] ** 2
            m = 1 - K**2 / rho2
            margin.append(m)
            # cos/sin of θ = ψ ± δ without trigonometry: cos ψ = d_x/ρ, sin ψ = d_y/ρ,
            # cos δ = K/ρ, sin δ = √m; the elbow direction is (cos θ, sin θ, 0) in R_i.
            root = ca.sqrt(ca.fmax(m, 0)) * ca.sqrt(rho2)
            best = None
            for s in (1.0, -1.0):
                cos_t = (d[0] * K - s * d[1] * root) / rho2
                sin_t = (d[1] * K + s * d[0] * root) / rho2
                elbow = self.a[:, i] + ca.DM(R[i]) @ ca.vertcat(
                    self.b_len * cos_t, self.b_len * sin_t, 0
                )
                cand = (cos_t, sin_t, elbow[0] ** 2 + elbow[1] ** 2)
                if best is None:
                    best = cand
                else:
                    keep = best[2] >= cand[2]
                    best = tuple(ca.if_else(keep, a, b) for a, b in zip(best, cand))
            theta.append(ca.atan2(best[1], best[0]))
        return ca.vertcat(*theta), ca.vertcat(*margin)

    # ------------------------------------------------------------------ Jacobians
    def jac_chi(self, chi: ca.SX, theta: ca.SX) -> ca.SX:
        r"""J_χ (eq 3): row i = [(c_i − b_i)ᵀ, σ_i (c_i − b_i)ᵀ k · h/2π]."""
        d = self.attachments(chi) - self.elbows(theta)
        rows = [
            ca.horzcat(d[:, i].T, self.sigma[i] * self.pitch * d[2, i]) for i in range(self.n_limbs)
        ]
        return ca.vertcat(*rows)

    def jac_theta(self, chi: ca.SX, theta: ca.SX) -> ca.SX:
        r"""J_θ = diag(w_i), w_i = (c_i − b_i)ᵀ (u_i × (b_i − a_i)) (eq 4)."""
        d = self.attachments(chi) - self.elbows(theta)
        bb = self.elbows(theta)
        w = [
            ca.dot(d[:, i], ca.cross(self.u[:, i], bb[:, i] - self.a[:, i]))
            for i in range(self.n_limbs)
        ]
        return ca.diag(ca.vertcat(*w))

    def jacobian(self, chi: ca.SX, theta: ca.SX) -> ca.SX:
        """J = J_χ⁻¹ J_θ (eq 5), so that χ̇ = J θ̇."""
        return ca.solve(self.jac_chi(chi, theta), self.jac_theta(chi, theta))

    def jac_chi_sub(self, chi: ca.SX, theta: ca.SX, which: str) -> ca.SX:
        r"""J_χ,up (eq 9) or J_χ,low (eq 10), for χ_up/low = (x, y, z, φ) of that sub-platform.

        Row i: [(c_i − b_i)ᵀ, s_i (c_i − b_i)ᵀ k · h/2π] with s_i = −(1 − σ_i) for the upper
        sub-platform's coordinates (eq 9) and s_i = σ_i for the lower's (eq 10).
        """
        d = self.attachments(chi) - self.elbows(theta)
        if which not in ("up", "low"):
            raise InvalidInputError(f"which must be 'up' or 'low', got {which!r}")
        s = -(1 - self.sigma) if which == "up" else self.sigma
        rows = [ca.horzcat(d[:, i].T, s[i] * self.pitch * d[2, i]) for i in range(self.n_limbs)]
        return ca.vertcat(*rows)

    def jac_sub(self, chi: ca.SX, theta: ca.SX, which: str) -> ca.SX:
        """J_up or J_low = J_χ,up/low⁻¹ J_θ (eq 11), so that χ̇_up/low = J_up/low θ̇ (eq 12)."""
        return ca.solve(self.jac_chi_sub(chi, theta, which), self.jac_theta(chi, theta))

    def t_up(self) -> ca.DM:
        """T_up (eq 6): maps χ̇ to the upper sub-platform's translational velocity (row 4 zero)."""
        T = ca.DM.eye(self.n_pose)
        T[2, 3] = self.pitch
        T[3, 3] = 0
        return T

    def t_low(self) -> ca.DM:
        """T_low = diag(1, 1, 1, 0) (eq 7)."""
        return ca.diag(ca.DM([1, 1, 1, 0]))

    def jdot_dtheta(self, chi: ca.SX, theta: ca.SX, dtheta: ca.SX) -> ca.SX:
        r"""J̇ θ̇, the velocity-product acceleration of χ (needed by eq 18).

        Differentiating eq (1) twice: with d_i = c_i − b_i and ḋ_i = ċ_i − ḃ_i,
        ‖ḋ_i‖² + d_iᵀ(c̈_i − b̈_i) = 0 and b̈_i = θ̈_i u_i×(b_i − a_i) − θ̇_i² (b_i − a_i)
        (u_i ⊥ b_i − a_i), so J_χ χ̈ = J_θ θ̈ + q with q_i = −‖ḋ_i‖² − θ̇_i² d_iᵀ(b_i − a_i)
        and J̇θ̇ = J_χ⁻¹ q, where χ̇ = J θ̇.
        """
        bb = self.elbows(theta)
        d = self.attachments(chi) - bb
        dchi = self.jacobian(chi, theta) @ dtheta
        q = []
        for i in range(self.n_limbs):
            dc = dchi[0:3] + ca.vertcat(0, 0, self.sigma[i] * self.pitch * dchi[3])
            db = dtheta[i] * ca.cross(self.u[:, i], bb[:, i] - self.a[:, i])
            dd = dc - db
            q.append(-ca.sumsqr(dd) - dtheta[i] ** 2 * ca.dot(d[:, i], bb[:, i] - self.a[:, i]))
        return ca.solve(self.jac_chi(chi, theta), ca.vertcat(*q))

    # ------------------------------------------------------------------ singularity measures
    def normalized_jacobians(self, chi: ca.SX, theta: ca.SX) -> tuple[ca.SX, ca.SX]:
        r"""Dimensionless J_χ and J_θ used for the singularity measures.

        J̃_χ = J_χ diag(1, 1, 1, 1/p) / l uses χ̃ = (x, y, z, pφ) in metres, so its rows are the
        unit rod directions n_i = (c_i − b_i)/l extended by σ_i n_iz; J̃_θ = J_θ / (l b) holds
        the cosines between each rod and its elbow's velocity direction.
        """
        Jc = self.jac_chi(chi, theta) / self.l_len
        Jc = ca.horzcat(Jc[:, 0:3], Jc[:, 3] / self.pitch)
        Jt = ca.diag(self.jac_theta(chi, theta)) / (self.l_len * self.b_len)
        return Jc, Jt

    # ------------------------------------------------------------------ FK
    def fk_guess(self, theta: ca.SX) -> ca.SX:
        """A starting point for Newton's method on eq (1), in the working assembly mode.

        Each C_i is placed straight below its elbow's horizontal offset by the rod length,
        the sub-platform heights are averaged over their limbs, and φ is read from their
        difference, z_up − z_low = Δz0 + pφ.
        """
        bb = self.elbows(theta)
        n = self.n_limbs
        lift = self.dz0 * ca.DM(self.sigma).T  # 1 x n
        anchor = bb - self.c_local - ca.vertcat(ca.DM.zeros(2, n), lift)
        pxy = ca.sum2(anchor[0:2, :]) / n
        gap = anchor[0:2, :] - ca.repmat(pxy, 1, n)
        drop = ca.sqrt(ca.fmax(self.l_len**2 - ca.sum1(gap * gap), (0.5 * self.l_len) ** 2))
        zc = anchor[2, :] - drop  # height of the owning sub-platform's centre, less Δz0 if upper
        up = ca.DM(self.sigma).T
        z_up = ca.sum2(zc * up) / float(np.sum(self.sigma))
        z_low = ca.sum2(zc * (1 - up)) / float(np.sum(1 - self.sigma))
        phi = (z_up - z_low) / self.pitch  # dz0 already removed in anchor
        return ca.vertcat(pxy, z_low, phi)

    def fk_newton(self, chi: ca.SX, theta: ca.SX, steps: int = FK_STEPS_PER_CALL) -> tuple:
        """``steps`` Newton iterations on eq (1) in χ: χ ← χ − (2 J_χ)⁻¹ r(χ, θ).

        Returns:
            (χ_next, error): error = max_i |r_i| / (2l) [m], an estimate of the distance
            violation of the rods at χ_next.
        """
        x = chi
        for _ in range(steps):
            r = self.constraints(x, theta)
            x = x - ca.solve(2 * self.jac_chi(x, theta), r)
        err = ca.mmax(ca.fabs(self.constraints(x, theta))) / (2 * self.l_len)
        return x, err

    def joint_motion(self, chi, dchi, ddchi) -> tuple:
        """Joint-space motion of a task-space motion: θ = IK(χ), θ̇ = J⁻¹χ̇, θ̈ = J⁻¹(χ̈ − J̇θ̇).

        Returns:
            (θ, θ̇, θ̈, margin) with margin from :meth:`inverse_kinematics`.
        """
        theta, margin = self.inverse_kinematics(chi)
        Jc, Jt = self.jac_chi(chi, theta), self.jac_theta(chi, theta)
        dtheta = ca.solve(Jt, Jc @ dchi)
        ddtheta = ca.solve(Jt, Jc @ (ddchi - self.jdot_dtheta(chi, theta, dtheta)))
        return theta, dtheta, ddtheta, margin

    # ------------------------------------------------------------------ Functions
    def functions(self) -> dict[str, ca.Function]:
        """The named single-sample kinematic Functions.

        ========================  =====================================  =====================
        name                      inputs                                 outputs
        ========================  =====================================  =====================
        ``ik``                    chi (4)                                theta (4), margin (4)
        ``points``                chi (4), theta (4)                     a, b, c (4×3, row = limb)
        ``constraints``           chi, theta                             r (4) [m²]
        ``jac_chi``/``jac_theta`` chi, theta                             4×4
        ``jacobian``              chi, theta                             J (4×4)
        ``jac_up``/``jac_low``    chi, theta                             4×4 (eq 11)
        ``jdot_dtheta``           chi, theta, dtheta                     J̇θ̇ (4)
        ``normalized_jac``        chi, theta                             J̃_χ (4×4), w̃ (4)
        ``fk_guess``              theta                                  chi0 (4)
        ``fk_newton``             chi, theta                             chi_next (4), err (1)
        ``joint_motion``          chi, dchi, ddchi                       theta, dtheta, ddtheta,
                                                                         margin (4 each)
        ========================  =====================================  =====================
        """
        x, t, dt = self.chi, self.theta, self.dtheta
        ik_theta, margin = self.inverse_kinematics(x)
        pts = self.points(x, t)
        jc, jt = self.normalized_jacobians(x, t)
        x_next, err = self.fk_newton(x, t)
        dx, ddx = ca.SX.sym("dchi", self.n_pose), ca.SX.sym("ddchi", self.n_pose)
        motion = self.joint_motion(x, dx, ddx)
        ct = ["chi", "theta"]
        fns = [
            make_function("ik", [x], [ik_theta, margin], ["chi"], ["theta", "margin"]),
            make_function("points", [x, t], [pts.a.T, pts.b.T, pts.c.T], ct, ["a", "b", "c"]),
            make_function("constraints", [x, t], [self.constraints(x, t)], ct, ["r"]),
            make_function("jac_chi", [x, t], [self.jac_chi(x, t)], ct, ["J_chi"]),
            make_function("jac_theta", [x, t], [self.jac_theta(x, t)], ct, ["J_theta"]),
            make_function("jacobian", [x, t], [self.jacobian(x, t)], ct, ["J"]),
            make_function("jac_up", [x, t], [self.jac_sub(x, t, "up")], ct, ["J_up"]),
            make_function("jac_low", [x, t], [self.jac_sub(x, t, "low")], ct, ["J_low"]),
            make_function(
                "jdot_dtheta",
                [x, t, dt],
                [self.jdot_dtheta(x, t, dt)],
                [*ct, "dtheta"],
                ["Jdot_dtheta"],
            ),
            make_function("normalized_jac", [x, t], [jc, jt], ct, ["J_chi_n", "w_n"]),
            make_function("fk_guess", [t], [self.fk_guess(t)], ["theta"], ["chi0"]),
            make_function("fk_newton", [x, t], [x_next, err], ct, ["chi_next", "err"]),
            make_function(
                "joint_motion",
                [x, dx, ddx],
                list(motion),
                ["chi", "dchi", "ddchi"],
                ["theta", "dtheta", "ddtheta", "margin"],
            ),
        ]
        return {f.name(): f for f in fns}
