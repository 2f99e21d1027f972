r"""The robot's exact closed-chain dynamics in actuated coordinates, as CasADi expressions.

:class:`ExactModel` is the complete model of :mod:`par4_pino.complete.model` written
symbolically: Pinocchio's RNEA on ``casadi::SX`` (:mod:`~par4_pino.complete.generator`),
composed with the analytic closed configuration q(χ, θ) and reduced to the actuated
coordinates (:mod:`~par4_pino.complete.reduction`). It has the interface of
:class:`par4_pino.simplified.SimplifiedModel`. Two exact velocity maps (``velocity_map``):
``"assembly"`` (default, the tangent of the analytic assembly, with eq 5) and ``"closures"``
(the point closures' Jacobians). Without a C++ compiler ``Robot.model("complete")`` is a
:class:`NumericModel` instead, after one :class:`~par4_pino.codegen.CodegenWarning`.

The velocity maps and their costs: docs/theory.md, §The robot: q(χ, θ) and the tangent of
the assembly (Module notes: ``par4_pino.complete.exact``).
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np

from .._model import FunctionModel, chi_keyword, require_chi
from ..errors import InvalidInputError
from ..kinematics import KinematicModel, make_function, rk4_step
from ..params import RobotParameters
from .model import CompleteModel, universal_joint_angles
from .reduction import ClosedChain, ReducedDynamics
from .urdf import SIDES, closure_pairs

__all__ = ["VELOCITY_MAPS", "ExactModel", "NumericModel", "exact_library_name", "library_name"]

#: The two exact ways of forming S and s (see the module docstring).
VELOCITY_MAPS = ("assembly", "closures")


@chi_keyword
class ExactModel(FunctionModel):
    """Symbolic exact dynamics of the closed chain, as expressions of θ and its rates at a
    given pose (``chi=``): M_red = SᵀMS, C θ̇ = Sᵀ(rnea(q, v, s) − g(q)), G_red = Sᵀ g(q),
    τ = Sᵀ rnea(q, S θ̇, S θ̈ + s) and θ̈ = M_red⁻¹(τ − h_red) (the protocol's methods).

    Args:
        params: the robot.
        lumped: the simplified model's mass distribution (:func:`generate_urdf`'s ``lumped``):
            then the result is the paper's simplified model, to round-off.
        velocity_map: ``"assembly"`` or ``"closures"`` (see the module docstring).
        cache_dir: compiled-artefact cache of the generator and the tree functions.
        show_progress: show progress on stderr while the generator is built (once).

    Attributes:
        complete: the numeric :class:`CompleteModel` (tree model and coordinate indices).
        tree: the tree functions (:class:`~par4_pino.complete.generator.TreeFunctions`).
        chain: the :class:`~par4_pino.complete.reduction.ClosedChain` of the eight closures.
        chi, theta, dtheta, ddtheta, tau: the symbols of :meth:`functions`.

    Raises:
        ToolchainUnavailableError: the generator cannot be built here (no C++ compiler, no
            headers, ``PAR4_NO_COMPILE``); :class:`NumericModel` is the numeric fallback
            (``Robot.model`` takes it, after one warning).
        CodegenError: building or running the generator fails.
    """

    def __init__(
        self,
        params: RobotParameters,
        *,
        lumped: bool = False,
        velocity_map: str = "assembly",
        cache_dir: str | Path | None = None,
        show_progress: bool = True,
    ):
        if velocity_map not in VELOCITY_MAPS:
            raise InvalidInputError(
                f"velocity_map must be one of {VELOCITY_MAPS}, got {velocity_map!r}"
            )
        from .generator import tree_functions

        self.params = params
        self.lumped = bool(lumped)
        self.velocity_map = velocity_map
        self.complete = CompleteModel(params, lumped=lumped)
        pairs = closure_pairs()
        frames = [f for pair in pairs for f in pair]
        self.tree = tree_functions(
            self.complete.model, frames, cache_dir=cache_dir, show_progress=show_progress
        )
        self.chain = ClosedChain(self.tree, pairs, self.complete.idx_theta_v)
        self.kin = KinematicModel(params)
        self.chi, self.theta, self.dtheta = self.kin.chi, self.kin.theta, self.kin.dtheta
        n = self.kin.n_limbs
        self.ddtheta = ca.SX.sym("ddtheta", n)
        self.tau = ca.SX.sym("tau", n)

    def __repr__(self) -> str:
        kind = ", lumped" if self.lumped else ""
        return f"ExactModel({self.params.name!r}{kind}, velocity_map={self.velocity_map!r})"

    # -------------------------------------------------------------- assembly
    def configuration(self, chi, theta) -> ca.SX:
        """The closed configuration q(χ, θ) (nq), the analytic assembly of
        :class:`CompleteModel` (universal joints from the rod directions, free-flyer at the
        lower centre with identity orientation, shaft φ, helix −φ)."""
        c = self.complete
        chi, theta = ca.SX(chi), ca.SX(theta)
        B = self.kin.elbows(theta)
        C = self.kin.attachments(chi)
        l = self.params.arms.rod_length
        q = ca.SX.zeros(c.model.nq)
        for i in range(self.kin.n_limbs):
            n = ca.DM(self.params.R[i]).T @ (C[:, i] - B[:, i]) / l
            a1, a2 = universal_joint_angles(
                n, ca.cos(theta[i]), ca.sin(theta[i]), ca.atan2, ca.asin
            )
            q[int(c.idx_theta_q[i])] = theta[i]
            for k in range(len(SIDES)):
                q[int(c._idx_u1_q[len(SIDES) * i + k])] = a1
                q[int(c._idx_u2_q[len(SIDES) * i + k])] = a2
        f = c.idx_ff_q
        q[f : f + 3] = chi[0:3]
        q[f + 6] = 1.0  # identity orientation (x, y, z, w)
        q[c.idx_phi_q] = chi[3]
        q[c.idx_helix_q] = -chi[3]
        return q

    @cached_property
    def _tangent_selector(self) -> ca.DM:
        """T (nv, nq) with v = T q̇ along the assembly: identity on every 1-DoF joint and on
        the free-flyer's position (its orientation is the identity, so v_lin = Rᵀṗ = ṗ);
        zero on its quaternion (constant, ω = 0)."""
        m = self.complete.model
        T = ca.DM.zeros(m.nv, m.nq)
        for j in range(1, m.njoints):
            iq, iv, nq, nv = m.idx_qs[j], m.idx_vs[j], m.nqs[j], m.nvs[j]
            for k in range(nv if nq == nv else 3):
                T[iv + k, iq + k] = 1.0
        return T

    @cached_property
    def _assembly(self) -> ca.Function:
        """(chi, theta, dtheta) -> (q, S, s) by the tangent of the assembly."""
        k = self.kin
        chi, theta, dtheta = (
            ca.SX.sym(a, n)
            for a, n in (("chi", k.n_pose), ("theta", k.n_limbs), ("dtheta", k.n_limbs))
        )
        x = ca.vertcat(chi, theta)
        q = self.configuration(chi, theta)
        c = self.complete
        quat = q[c.idx_ff_q + 3 : c.idx_ff_q + 7]
        if ca.jacobian(quat, x).nnz():  # pragma: no cover - guards the tangent's assumption
            raise AssertionError("the assembly's free-flyer orientation must be constant")
        V = self._tangent_selector @ ca.jacobian(q, x)
        X = ca.vertcat(self.kin.jacobian(chi, theta), ca.DM.eye(k.n_limbs))
        S = V @ X
        w = ca.SX.sym("w", k.n_pose + k.n_limbs)
        curvature = ca.Function("curvature", [x, w], [ca.jtimes(V @ w, x, w)])
        xdot = X @ dtheta
        jdot = ca.vertcat(self.kin.jdot_dtheta(chi, theta, dtheta), ca.DM.zeros(k.n_limbs))
        s = V @ jdot + curvature(x, xdot)
        return ca.Function("assembly", [chi, theta, dtheta], [q, S, s])

    def reduced(self, chi, theta, dtheta) -> ReducedDynamics:
        """The reduced dynamics at (χ, θ, θ̇) (see :mod:`~par4_pino.complete.reduction`)."""
        if self.velocity_map == "assembly":
            q, S, s = self._assembly(chi, theta, dtheta)
            return self.chain.reduce(q, dtheta, S=S, s=s)
        return self.chain.reduce(self.configuration(chi, theta), dtheta)

    # -------------------------------------------------------------- terms
    @cached_property
    def _terms(self) -> dict[str, ca.Function]:
        x, t, dt, ddt, tau = self.chi, self.theta, self.dtheta, self.ddtheta, self.tau
        red = self.reduced(x, t, dt)
        still = self.reduced(x, t, ca.DM.zeros(self.kin.n_limbs))  # M, G do not depend on θ̇
        M, Cd, G = still.mass_matrix, red.coriolis_dtheta, still.gravity
        V = still.potential_energy()
        ct, ctd = ["chi", "theta"], ["chi", "theta", "dtheta"]
        fns = [
            make_function("mass_matrix", [x, t], [M], ct, ["M"]),
            make_function("coriolis_dtheta", [x, t, dt], [Cd], ctd, ["C_dtheta"]),
            make_function("gravity", [x, t], [G], ct, ["G"]),
            make_function("potential", [x, t], [V], ct, ["V"]),
            make_function(
                "inverse_dynamics",
                [x, t, dt, ddt],
                [red.inverse_dynamics(ddt)],
                [*ctd, "ddtheta"],
                ["tau"],
            ),
            make_function(
                "forward_dynamics",
                [x, t, dt, tau],
                [ca.solve(red.mass_matrix, tau - red.bias)],
                [*ctd, "tau"],
                ["ddtheta"],
            ),
            make_function("model_terms", [x, t, dt], [M, Cd, G], ctd, ["M", "C_dtheta", "G"]),
        ]
        out = {f.name(): f for f in fns}
        h = ca.SX.sym("h")
        step = rk4_step(self.kin, out["forward_dynamics"], x, t, dt, tau, h)
        out["plant_step"] = make_function(
            "plant_step",
            [x, t, dt, tau, h],
            list(step),
            [*ctd, "tau", "h"],
            ["theta_next", "dtheta_next", "chi_next", "err"],
        )
        return out

    def _function(self, name: str, chi, theta, *rest):
        return self._terms[name](chi, theta, *rest)

    def potential(self, theta, *, chi=None) -> ca.SX:
        """Potential energy V(q) [J] of the tree (zero at z = 0, gravity along −z)."""
        return self._call("potential", theta, chi)

    def plant_step(self, chi, theta, dtheta, tau, dt) -> tuple:
        """One RK4 step of the exact closed chain under a torque held over ``dt``
        (:func:`~par4_pino.kinematics.rk4_step` on :meth:`forward_dynamics`).

        Returns:
            (θ⁺, θ̇⁺, χ⁺, err): err is the rod-length violation at χ⁺ [m].
        """
        return self._terms["plant_step"](chi, theta, dtheta, tau, dt)

    def regressor(self, theta, dtheta, ddtheta, *, chi=None) -> ca.SX:
        """The closed chain's joint-torque regressor Y = Sᵀ Y_tree(q, Sθ̇, Sθ̈ + s),
        n × 10(njoints − 1), τ = Y π: Pinocchio's ``computeJointTorqueRegressor`` of the tree
        (generated like the RNEA) reduced by Sᵀ. π stacks the tree joints' inertial
        parameters (``model.inertias[j].toDynamicParameters()``, j = 1 … njoints − 1)."""
        return self.reduced(require_chi(self, chi), theta, dtheta).regressor(ca.SX(ddtheta))

    def regressor_function(self) -> ca.Function:
        """``regressor`` (chi, theta, dtheta, ddtheta) → Y as a named Function (compiled
        apart from :meth:`functions`: its 4 × 10(njoints − 1) output is bigger than the
        whole model's)."""
        x, t, dt, ddt = self.chi, self.theta, self.dtheta, self.ddtheta
        Y = self.regressor(t, dt, ddt, chi=x)
        return make_function(
            "regressor", [x, t, dt, ddt], [Y], ["chi", "theta", "dtheta", "ddtheta"], ["Y"]
        )

    def functions(self) -> dict[str, ca.Function]:
        """Named single-sample Functions, with the names and ports of
        :meth:`par4_pino.simplified.SimplifiedModel.functions`.

        ``mass_matrix`` (chi, theta) → M; ``coriolis_dtheta`` (chi, theta, dtheta) →
        C_dtheta; ``gravity`` (chi, theta) → G; ``potential`` (chi, theta) → V;
        ``inverse_dynamics`` (chi, theta, dtheta, ddtheta) → tau; ``forward_dynamics``
        (chi, theta, dtheta, tau) → ddtheta; ``model_terms`` (chi, theta, dtheta) → M,
        C_dtheta, G; ``plant_step`` (chi, theta, dtheta, tau, h) → theta_next, dtheta_next,
        chi_next, err (one RK4 step of the exact closed chain). (No ``coriolis``.)
        """
        return dict(self._terms)


# ---------------------------------------------------------------------------------- numpy
def library_name(model: ExactModel) -> str:
    """The compiled library's name: robot fingerprint, variant and velocity map."""
    return exact_library_name(model.params, lumped=model.lumped, velocity_map=model.velocity_map)


def exact_library_name(
    params: RobotParameters, *, lumped: bool = False, velocity_map: str = "assembly"
) -> str:
    """:func:`library_name` of the exact model of ``params``, without building it."""
    suffix = ("_lumped" if lumped else "") + ("_closures" if velocity_map == "closures" else "")
    return f"par4_exact_{params.fingerprint()}{suffix}"


@chi_keyword
class NumericModel:
    """The exact closed-chain model on numpy arrays through the numeric Pinocchio model:
    the :class:`~par4_pino.control.Model` protocol where the generator cannot be built.

    Same numbers as the compiled :class:`ExactModel` (to the accuracy of
    ``constraintDynamics``, ~1e-12), ~200 µs per sample instead of ~1 µs. Every method takes
    one sample or a batch (time first) of θ (and its rates); χ = FK(θ) is solved by the
    numeric model unless given (``chi=``).

    Args:
        complete: the numeric :class:`CompleteModel`.
        name: the model's name (``"complete"`` or ``"lumped"``).
    """

    def __init__(self, complete: CompleteModel, name: str = "complete"):
        self.complete = complete
        self.name = name

    def __repr__(self) -> str:
        return f"NumericModel({self.name!r})"

    def _each(self, fn, chi, theta, *rest):
        theta = np.asarray(theta, dtype=float)
        if chi is None:
            chi = self.complete.forward_kinematics(theta)
        if theta.ndim == 1:
            return fn(np.asarray(chi, float), theta, *(np.asarray(r, float) for r in rest))
        cols = [np.asarray(a, dtype=float) for a in (chi, *rest)]
        return np.array(
            [
                fn(*(c[k] for c in cols[:1]), theta[k], *(c[k] for c in cols[1:]))
                for k in range(len(theta))
            ]
        )

    def _reduced(self, chi, theta, dtheta):
        asm = self.complete.assemble(theta, dtheta=dtheta, chi=chi)
        return self.complete.reduced_dynamics(asm)  # (M_red, h_red)

    def terms(self, theta, dtheta, *, chi=None):
        """(M, C θ̇, G) in one pass (computed-torque control, eq 49)."""

        def one(x, t, dt):
            M, h = self._reduced(x, t, dt)
            G = self._reduced(x, t, np.zeros_like(t))[1]
            return M, h - G, G

        out = self._each(
            lambda x, t, dt: np.concatenate([a.ravel() for a in one(x, t, dt)]), chi, theta, dtheta
        )
        n = np.asarray(theta).shape[-1]
        M, c, g = out[..., : n * n], out[..., n * n : n * n + n], out[..., n * n + n :]
        return M.reshape(M.shape[:-1] + (n, n)), c, g

    def mass_matrix(self, theta, *, chi=None) -> np.ndarray:
        """M_red [kg m²], (n, n) or (N, n, n)."""
        return self._each(lambda x, t: self._reduced(x, t, np.zeros_like(t))[0], chi, theta)

    def gravity(self, theta, *, chi=None) -> np.ndarray:
        """G_red [N m], (n,) or (N, n)."""
        return self._each(lambda x, t: self._reduced(x, t, np.zeros_like(t))[1], chi, theta)

    def coriolis_dtheta(self, theta, dtheta, *, chi=None) -> np.ndarray:
        """h_red − G_red [N m], (n,) or (N, n)."""
        return self.terms(theta, dtheta, chi=chi)[1]

    def inverse_dynamics(self, theta, dtheta, ddtheta, *, chi=None) -> np.ndarray:
        """τ = Sᵀ(M a + b) [N m], (n,) or (N, n) (:meth:`CompleteModel.inverse_dynamics`)."""
        return self.complete.inverse_dynamics(theta, dtheta, ddtheta, chi=chi)

    def regressor(self, theta, dtheta, ddtheta, *, chi=None) -> np.ndarray:
        """Y with τ = Y π, (n, p) or (N, n, p) (:meth:`CompleteModel.regressor`)."""
        return self.complete.regressor(theta, dtheta, ddtheta, chi=chi)

    def forward_dynamics(self, theta, dtheta, tau, *, chi=None) -> np.ndarray:
        """θ̈ = M_red⁻¹(τ − h_red) [rad/s²], (n,) or (N, n)."""

        def one(x, t, dt, u):
            M, h = self._reduced(x, t, dt)
            return np.linalg.solve(M, u - h)

        return self._each(one, chi, theta, dtheta, tau)
