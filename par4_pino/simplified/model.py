r"""The paper's simplified dynamic model (§III-B, eqs 13–25) in CasADi.

Assumptions of the paper, kept exactly:

* each parallelogram rod (mass m_l) is two point masses m_l/2 at its ends (Fig. 3): an elbow
  carries m_l (two rods), a sub-platform carries n_k m_l for its n_k limbs (2 m_l by default);
* the inner arm is a uniform thin rod of mass m_b rotating about u_i: I_b = (m_b b²/3 + m_l b²) I₄
  (eq 16);
* the sub-platforms translate; their masses are m_up + 2m_l and m_low + 2m_l (eqs 15, 17);
  the end-effector's rotational inertia is ignored.

Payload and actuators (``params.payload``, ``params.actuators``; both zero by default, the
paper's model). A payload m_p moves with the end-effector, which translates with the lower
sub-platform: m_low' gains m_p. Its I_zz,p turns with φ: the lower sub-platform's weight
becomes m_low' diag(1, 1, 1, 0) + I_zz,p e₄e₄ᵀ (the robot's own shaft inertia stays ignored,
as in the paper). A rotor of inertia J_r behind a gear N spins about the fixed joint axis at
N θ̇_i: N² J_r adds to the diagonal of M, beside I_b.

Then (eqs 22–25), with M_k = m_k' diag(1, 1, 1, 0) and J_k from eq (11):

.. math::
    τ = M(θ)θ̈ + C(θ, θ̇)θ̇ + G(θ),\quad
    M = J_{low}^T M_{low} J_{low} + J_{up}^T M_{up} J_{up} + I_b,\quad
    C = J_{low}^T M_{low} \dot J_{low} + J_{up}^T M_{up} \dot J_{up}.

G = ∂V/∂θ with V the potential of the platforms and of the arm and elbow masses. Eq (14)
gives the arm term (m_b/2 + m_l) g b cos θ_i for horizontal actuated axes; our axes are tilted,
so it is derived from the potential: G_b,i = (m_b/2 + m_l) g [u_i × (b_i − a_i)]_z.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..kinematics import KinematicModel, make_function, rk4_step
from ..params import RobotParameters


class SimplifiedModel:
    """Symbolic simplified dynamics of one robot, as expressions of a known (χ, θ) pair.

    Args:
        params: the robot.
    """

    def __init__(self, params: RobotParameters):
        self.params = params
        self.kin = KinematicModel(params)
        k = self.kin
        self.chi, self.theta, self.dtheta = k.chi, k.theta, k.dtheta
        n = k.n_limbs
        self.ddtheta = ca.SX.sym("ddtheta", n)
        self.tau = ca.SX.sym("tau", n)
        arms, plat = params.arms, params.platform
        n_up = float(np.sum(params.on_upper))
        #: Lumped sub-platform masses m_k' = m_k + n_k m_l [kg] (eqs 15, 17).
        self.m_up = plat.upper_mass + n_up * arms.rod_mass
        self.m_low = plat.lower_mass + (n - n_up) * arms.rod_mass + params.payload.mass
        #: The payload's I_zz about the φ axis [kg m²] (0: the paper's model).
        self.i_payload = params.payload.inertia_zz
        #: Arm inertia about its axis, elbow masses included [kg m²] (eq 16).
        self.i_b = arms.inner_mass * arms.inner_length**2 / 3 + arms.rod_mass * arms.inner_length**2
        #: Reflected rotor inertias N² J_r per joint [kg m²], or None when all are zero.
        rotor = params.actuators.reflected_inertia
        self.i_rotor = ca.DM(rotor) if np.any(rotor) else None
        #: Mass acting at the arm's potential lever b (eq 14): m_b/2 + m_l [kg].
        self.m_arm = 0.5 * arms.inner_mass + arms.rod_mass
        self.g = params.gravity
        self._sel = ca.diag(ca.DM([1, 1, 1, 0]))

    # -------------------------------------------------------------- pieces
    @property
    def weight(self) -> ca.DM:
        r"""W = m_low' S + m_up' T_upᵀ T_up, so that M = Jᵀ W J + I_b (eq 23 rearranged).

        With S = diag(1, 1, 1, 0): J_low = J (J_χ,low = J_χ, eq 10) and S J_up = T_up J
        (eqs 6, 9, 11: the upper sub-platform's centre is p_low + (0, 0, Δz0 + pφ)); so
        J_lowᵀ M_low J_low + J_upᵀ M_up J_up = Jᵀ W J. The tests check this against eq (23)
        literally, with J_up from eq (11).
        """
        S = self._sel
        T_up = self.kin.t_up()
        W = self.m_low * S + self.m_up * T_up.T @ T_up
        if self.i_payload:
            W = W + ca.diag(ca.DM([0, 0, 0, self.i_payload]))
        return W

    def _arm_inertia(self, ddtheta):
        """(I_b + N² J_r) θ̈ [N m] (eq 16, plus the reflected rotor inertias)."""
        out = self.i_b * ddtheta
        return out if self.i_rotor is None else out + self.i_rotor * ddtheta

    def _arm_inertia_matrix(self) -> ca.DM:
        """I_b I₄ + diag(N² J_r) [kg m²]."""
        eye = self.i_b * ca.DM.eye(self.kin.n_limbs)
        return eye if self.i_rotor is None else eye + ca.diag(self.i_rotor)

    @property
    def weight_gravity(self) -> ca.DM:
        """W_g = g (m_low' S + m_up' T_upᵀ S) e_z, so that the platforms' part of G is Jᵀ W_g."""
        return self.g * (
            self.m_low * ca.DM([0, 0, 1, 0]) + self.m_up * self.kin.t_up().T @ ca.DM([0, 0, 1, 0])
        )

    def _arm_gravity(self, theta) -> ca.SX:
        bb = self.kin.elbows(theta)
        lever = [
            ca.cross(self.kin.u[:, i], bb[:, i] - self.kin.a[:, i])[2]
            for i in range(self.kin.n_limbs)
        ]
        return self.m_arm * self.g * ca.vertcat(*lever)

    def mass_matrix(self, chi: ca.SX, theta: ca.SX) -> ca.SX:
        """M = J_lowᵀ M_low J_low + J_upᵀ M_up J_up + I_b (eq 23), 4×4 [kg m²]
        (+ diag(N² J_r) with rotor inertias)."""
        J = self.kin.jacobian(chi, theta)
        return J.T @ self.weight @ J + self._arm_inertia_matrix()

    def jacobian_rates(self, chi, theta, dtheta) -> tuple[ca.SX, ca.SX]:
        """J̇_low and J̇_up (eq 18): total time derivatives along θ̇ with χ̇ = J θ̇."""
        dchi = self.kin.jacobian(chi, theta) @ dtheta
        out = []
        for which in ("low", "up"):
            v = ca.vec(self.kin.jac_sub(chi, theta, which))
            dv = ca.jtimes(v, ca.vertcat(chi, theta), ca.vertcat(dchi, dtheta))
            out.append(ca.reshape(dv, *self.kin.jac_sub(chi, theta, which).shape))
        return out[0], out[1]

    def coriolis(self, chi, theta, dtheta) -> ca.SX:
        """C(θ, θ̇) = J_lowᵀ M_low J̇_low + J_upᵀ M_up J̇_up (eq 24), 4×4 [kg m²/s]."""
        J_low = self.kin.jac_sub(chi, theta, "low")
        J_up = self.kin.jac_sub(chi, theta, "up")
        dJ_low, dJ_up = self.jacobian_rates(chi, theta, dtheta)
        S = self._sel
        return self.m_low * J_low.T @ S @ dJ_low + self.m_up * J_up.T @ S @ dJ_up

    def coriolis_dtheta(self, chi, theta, dtheta) -> ca.SX:
        r"""C θ̇ = Jᵀ W J̇θ̇ [N m], from the closed form of J̇θ̇ (cheaper than forming C).

        χ̈_k = T_k χ̈ for both sub-platforms (eqs 6–7), so S J̇_k θ̇ = T_k J̇θ̇.
        """
        J = self.kin.jacobian(chi, theta)
        return J.T @ (self.weight @ self.kin.jdot_dtheta(chi, theta, dtheta))

    def gravity(self, chi, theta) -> ca.SX:
        """G = ∂V/∂θ (eq 25; arm term derived for tilted axes), 4×1 [N m]."""
        J = self.kin.jacobian(chi, theta)
        return J.T @ self.weight_gravity + self._arm_gravity(theta)

    def terms(self, chi, theta, dtheta) -> tuple[ca.SX, ca.SX, ca.SX]:
        """(M, C θ̇, G), the online terms of computed-torque control (eq 49)."""
        return (
            self.mass_matrix(chi, theta),
            self.coriolis_dtheta(chi, theta, dtheta),
            self.gravity(chi, theta),
        )

    def potential(self, chi, theta) -> ca.SX:
        """V [J] of the lumped masses (platforms, elbow masses, arm centres), up to a constant."""
        p_low, p_up = self.kin.platform_centres(chi)
        bb = self.kin.elbows(theta)
        return self.g * (
            self.m_low * p_low[2] + self.m_up * p_up[2] + self.m_arm * ca.sum2(bb[2, :])
        )

    def kinetic_energy(self, chi, theta, dtheta) -> ca.SX:
        """T = ½ θ̇ᵀ M θ̇ [J]."""
        return 0.5 * dtheta.T @ self.mass_matrix(chi, theta) @ dtheta

    def inverse_dynamics(self, chi, theta, dtheta, ddtheta) -> ca.SX:
        """τ = M θ̈ + C θ̇ + G (eq 22), evaluated as Jᵀ(W(Jθ̈ + J̇θ̇) + W_g) + I_b θ̈ + G_b [N m]."""
        J = self.kin.jacobian(chi, theta)
        a = self.kin.jdot_dtheta(chi, theta, dtheta)
        plat = J.T @ (self.weight @ (J @ ddtheta + a) + self.weight_gravity)
        return plat + self._arm_inertia(ddtheta) + self._arm_gravity(theta)

    def forward_dynamics(self, chi, theta, dtheta, tau) -> ca.SX:
        """θ̈ = M⁻¹(τ − C θ̇ − G), 4×1 [rad/s²]."""
        rhs = tau - self.coriolis_dtheta(chi, theta, dtheta) - self.gravity(chi, theta)
        return ca.solve(self.mass_matrix(chi, theta), rhs)

    def plant_step(self, chi, theta, dtheta, tau, dt) -> tuple:
        """One RK4 step of the simplified plant under a torque held over ``dt``
        (:func:`~par4_pino.kinematics.rk4_step` on :meth:`forward_dynamics`).

        Returns:
            (θ⁺, θ̇⁺, χ⁺, err): err is the rod-length violation at χ⁺ [m] (see ``fk_newton``).
        """
        return rk4_step(self.kin, self.forward_dynamics, chi, theta, dtheta, tau, dt)

    # -------------------------------------------------------------- Functions
    def functions(self) -> dict[str, ca.Function]:
        """Named single-sample Functions of the simplified model, of a known (χ, θ).

        ``mass_matrix`` (chi, theta) → M; ``coriolis`` (chi, theta, dtheta) → C;
        ``coriolis_dtheta`` → Cθ̇; ``gravity`` (chi, theta) → G; ``potential`` → V;
        ``inverse_dynamics`` (chi, theta, dtheta, ddtheta) → tau;
        ``forward_dynamics`` (chi, theta, dtheta, tau) → ddtheta;
        ``plant_step`` (chi, theta, dtheta, tau, h) → theta_next, dtheta_next, chi_next, err
        (one RK4 step of length h); ``model_terms`` (chi, theta, dtheta) → M, Cθ̇, G.
        """
        x, t, dt, ddt, tau = self.chi, self.theta, self.dtheta, self.ddtheta, self.tau
        h = ca.SX.sym("h")
        ct, ctd = ["chi", "theta"], ["chi", "theta", "dtheta"]
        fns = [
            make_function("mass_matrix", [x, t], [self.mass_matrix(x, t)], ct, ["M"]),
            make_function("coriolis", [x, t, dt], [self.coriolis(x, t, dt)], ctd, ["C"]),
            make_function(
                "coriolis_dtheta", [x, t, dt], [self.coriolis_dtheta(x, t, dt)], ctd, ["C_dtheta"]
            ),
            make_function("gravity", [x, t], [self.gravity(x, t)], ct, ["G"]),
            make_function("potential", [x, t], [self.potential(x, t)], ct, ["V"]),
            make_function(
                "inverse_dynamics",
                [x, t, dt, ddt],
                [self.inverse_dynamics(x, t, dt, ddt)],
                [*ctd, "ddtheta"],
                ["tau"],
            ),
            make_function(
                "forward_dynamics",
                [x, t, dt, tau],
                [self.forward_dynamics(x, t, dt, tau)],
                [*ctd, "tau"],
                ["ddtheta"],
            ),
            make_function(
                "plant_step",
                [x, t, dt, tau, h],
                list(self.plant_step(x, t, dt, tau, h)),
                [*ctd, "tau", "h"],
                ["theta_next", "dtheta_next", "chi_next", "err"],
            ),
            make_function(
                "model_terms",
                [x, t, dt],
                list(self.terms(x, t, dt)),
                ctd,
                ["M", "C_dtheta", "G"],
            ),
        ]
        return {f.name(): f for f in fns}
