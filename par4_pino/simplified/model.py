r"""The paper's simplified dynamic model (§III-B, eqs 13–25) in CasADi.

The paper's assumptions are kept exactly (rods as two point masses, Fig. 3; thin inner arms,
eq 16; translating sub-platforms of masses m + 2m_l, eqs 15, 17); a payload and reflected
rotor inertias (``params.payload``, ``params.actuators``, zero by default) add to them. Then
(eqs 22–25), with M_k = m_k' diag(1, 1, 1, 0) and J_k from eq (11):

.. math::
    τ = M(θ)θ̈ + C(θ, θ̇)θ̇ + G(θ),\quad
    M = J_{low}^T M_{low} J_{low} + J_{up}^T M_{up} J_{up} + I_b,

with G = ∂V/∂θ derived from the potential (our actuated axes are tilted, eq 14's are not).
The assumptions, the payload and the gravity term: docs/theory.md, §Eqs (22)–(25) (Module
notes: ``par4_pino.simplified.model``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .._model import chi_keyword, require_chi
from ..kinematics import KinematicModel, make_function, rk4_step
from ..params import RobotParameters


@chi_keyword
class SimplifiedModel:
    """Symbolic simplified dynamics of one robot: the :class:`~par4_pino.control.Model`
    protocol on CasADi expressions, the pose given (``chi=``, χ = FK(θ)).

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

    def mass_matrix(self, theta: ca.SX, *, chi: ca.SX = None) -> ca.SX:
        """M = J_lowᵀ M_low J_low + J_upᵀ M_up J_up + I_b (eq 23), 4×4 [kg m²]
        (+ diag(N² J_r) with rotor inertias)."""
        J = self.kin.jacobian(require_chi(self, chi), theta)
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

    def coriolis(self, theta, dtheta, *, chi=None) -> ca.SX:
        """C(θ, θ̇) = J_lowᵀ M_low J̇_low + J_upᵀ M_up J̇_up (eq 24), 4×4 [kg m²/s]."""
        chi = require_chi(self, chi)
        J_low = self.kin.jac_sub(chi, theta, "low")
        J_up = self.kin.jac_sub(chi, theta, "up")
        dJ_low, dJ_up = self.jacobian_rates(chi, theta, dtheta)
        S = self._sel
        return self.m_low * J_low.T @ S @ dJ_low + self.m_up * J_up.T @ S @ dJ_up

    def coriolis_dtheta(self, theta, dtheta, *, chi=None) -> ca.SX:
        r"""C θ̇ = Jᵀ W J̇θ̇ [N m], from the closed form of J̇θ̇ (cheaper than forming C).

        χ̈_k = T_k χ̈ for both sub-platforms (eqs 6–7), so S J̇_k θ̇ = T_k J̇θ̇.
        """
        chi = require_chi(self, chi)
        J = self.kin.jacobian(chi, theta)
        return J.T @ (self.weight @ self.kin.jdot_dtheta(chi, theta, dtheta))

    def gravity(self, theta, *, chi=None) -> ca.SX:
        """G = ∂V/∂θ (eq 25; arm term derived for tilted axes), 4×1 [N m]."""
        J = self.kin.jacobian(require_chi(self, chi), theta)
        return J.T @ self.weight_gravity + self._arm_gravity(theta)

    def terms(self, theta, dtheta, *, chi=None) -> tuple[ca.SX, ca.SX, ca.SX]:
        """(M, C θ̇, G), the online terms of computed-torque control (eq 49)."""
        return (
            self.mass_matrix(theta, chi=chi),
            self.coriolis_dtheta(theta, dtheta, chi=chi),
            self.gravity(theta, chi=chi),
        )

    def potential(self, theta, *, chi=None) -> ca.SX:
        """V [J] of the lumped masses (platforms, elbow masses, arm centres), up to a constant."""
        p_low, p_up = self.kin.platform_centres(require_chi(self, chi))
        bb = self.kin.elbows(theta)
        return self.g * (
            self.m_low * p_low[2] + self.m_up * p_up[2] + self.m_arm * ca.sum2(bb[2, :])
        )

    def kinetic_energy(self, theta, dtheta, *, chi=None) -> ca.SX:
        """T = ½ θ̇ᵀ M θ̇ [J]."""
        return 0.5 * dtheta.T @ self.mass_matrix(theta, chi=chi) @ dtheta

    def inverse_dynamics(self, theta, dtheta, ddtheta, *, chi=None) -> ca.SX:
        """τ = M θ̈ + C θ̇ + G (eq 22), evaluated as Jᵀ(W(Jθ̈ + J̇θ̇) + W_g) + I_b θ̈ + G_b [N m]."""
        chi = require_chi(self, chi)
        J = self.kin.jacobian(chi, theta)
        a = self.kin.jdot_dtheta(chi, theta, dtheta)
        plat = J.T @ (self.weight @ (J @ ddtheta + a) + self.weight_gravity)
        return plat + self._arm_inertia(ddtheta) + self._arm_gravity(theta)

    def forward_dynamics(self, theta, dtheta, tau, *, chi=None) -> ca.SX:
        """θ̈ = M⁻¹(τ − C θ̇ − G), 4×1 [rad/s²]."""
        rhs = tau - self.coriolis_dtheta(theta, dtheta, chi=chi) - self.gravity(theta, chi=chi)
        return ca.solve(self.mass_matrix(theta, chi=chi), rhs)

    def plant_step(self, chi, theta, dtheta, tau, dt) -> tuple:
        """One RK4 step of the simplified plant under a torque held over ``dt``
        (:func:`~par4_pino.kinematics.rk4_step` on :meth:`forward_dynamics`).

        Returns:
            (θ⁺, θ̇⁺, χ⁺, err): err is the rod-length violation at χ⁺ [m] (see ``fk_newton``).
        """

        def fd(x, t, dt, u):
            return self.forward_dynamics(t, dt, u, chi=x)

        return rk4_step(self.kin, fd, chi, theta, dtheta, tau, dt)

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
        ct, ctd, xt, xd = ["chi", "theta"], ["chi", "theta", "dtheta"], [x, t], [x, t, dt]
        tau_id = self.inverse_dynamics(t, dt, ddt, chi=x)
        acc = self.forward_dynamics(t, dt, tau, chi=x)
        step = list(self.plant_step(x, t, dt, tau, h))
        step_out = ["theta_next", "dtheta_next", "chi_next", "err"]
        rows = (  # name, inputs, outputs, input names, output names
            ("mass_matrix", xt, [self.mass_matrix(t, chi=x)], ct, ["M"]),
            ("coriolis", xd, [self.coriolis(t, dt, chi=x)], ctd, ["C"]),
            ("coriolis_dtheta", xd, [self.coriolis_dtheta(t, dt, chi=x)], ctd, ["C_dtheta"]),
            ("gravity", xt, [self.gravity(t, chi=x)], ct, ["G"]),
            ("potential", xt, [self.potential(t, chi=x)], ct, ["V"]),
            ("inverse_dynamics", [*xd, ddt], [tau_id], [*ctd, "ddtheta"], ["tau"]),
            ("forward_dynamics", [*xd, tau], [acc], [*ctd, "tau"], ["ddtheta"]),
            ("plant_step", [*xd, tau, h], step, [*ctd, "tau", "h"], step_out),
            ("model_terms", xd, list(self.terms(t, dt, chi=x)), ctd, ["M", "C_dtheta", "G"]),
        )
        fns = [make_function(*row) for row in rows]
        return {f.name(): f for f in fns}
