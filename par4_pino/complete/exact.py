r"""The robot's exact closed-chain dynamics in actuated coordinates, as CasADi expressions.

:class:`ExactModel` is the complete (Pinocchio) model of :mod:`par4_pino.complete.model`
written symbolically: Pinocchio's own RNEA on ``casadi::SX``
(:mod:`~par4_pino.complete.generator`), composed with the analytic closed configuration
q(χ, θ) and reduced to the actuated coordinates (:mod:`~par4_pino.complete.reduction`). It has
the interface of :class:`par4_pino.simplified.SimplifiedModel` — expressions of a known pair
(χ, θ), χ = FK(θ), and :meth:`ExactModel.functions` with the same names and ports — so that a
controller, a feedforward or a compiled plant can take either.

Velocity map. Two exact ways, chosen by ``velocity_map``:

* ``"assembly"`` (default): the tangent of the analytic assembly. With x = (χ, θ) and
  χ̇ = Jθ̇ (eq 5), v = V(x)ẋ with V = ∂q/∂x in tangent coordinates, so

  .. math::
      S = V\begin{bmatrix}J\\ I\end{bmatrix},\qquad
      s = V\begin{bmatrix}\dot J\dotθ\\ 0\end{bmatrix} + \big(∂_x(V w)\big)\,w\big|_{w=\dot x};

  exact because q(χ(θ), θ) closes every loop identically (the lower sub-platform keeps the
  identity orientation, so its linear velocity is ṗ and its angular velocity 0);
* ``"closures"``: S = P[I; −K_p⁻¹K_a] and s from the drift γ of the eight point closures
  through Pinocchio's frame Jacobians, the generic path any closed chain takes.

Both give the same numbers (tests: ≤ 1e-12); the first costs 2.8k instructions for τ
(0.73 µs per sample compiled, batched), the second 6.5k (2.2 µs); the numeric model ~190 µs.

:class:`ExactDynamics` gives numpy entry points (one sample or a batch, time first) through
the compiled functions, or — with one :class:`~par4_pino.codegen.CodegenWarning` where no C++
compiler or no Pinocchio headers exist — through the numeric :class:`CompleteModel`.
"""

from __future__ import annotations

import threading
import warnings
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np

from ..codegen import CodegenWarning, FunctionLibrary, compile_functions, symbolic_library
from ..codegen.errors import ToolchainUnavailableError
from ..kinematics import KinematicModel, make_function, newton_fk
from ..params import RobotParameters
from .model import FK_MAX_CALLS, FK_TOL, AssemblyError, CompleteModel, universal_joint_angles
from .reduction import ClosedChain, ReducedDynamics
from .urdf import SIDES, closure_pairs

__all__ = ["VELOCITY_MAPS", "ExactDynamics", "ExactModel", "library_functions", "library_name"]

#: The two exact ways of forming S and s (see the module docstring).
VELOCITY_MAPS = ("assembly", "closures")
#: Largest rod-length violation [m] accepted for a given χ (as the numeric model's CHI_TOL).
CHI_TOL = 1e-9


class ExactModel:
    """Symbolic exact dynamics of the closed chain, as expressions of a known (χ, θ) pair.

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
            headers, ``PAR4_NO_COMPILE``); use :class:`ExactDynamics` for a numeric fallback.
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
            raise ValueError(f"velocity_map must be one of {VELOCITY_MAPS}, got {velocity_map!r}")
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
        self.ddtheta = ca.SX.sym("ddtheta", 4)
        self.tau = ca.SX.sym("tau", 4)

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
        for i in range(4):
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
        chi, theta, dtheta = ca.SX.sym("chi", 4), ca.SX.sym("theta", 4), ca.SX.sym("dtheta", 4)
        x = ca.vertcat(chi, theta)
        q = self.configuration(chi, theta)
        c = self.complete
        quat = q[c.idx_ff_q + 3 : c.idx_ff_q + 7]
        if ca.jacobian(quat, x).nnz():  # pragma: no cover - guards the tangent's assumption
            raise AssertionError("the assembly's free-flyer orientation must be constant")
        V = self._tangent_selector @ ca.jacobian(q, x)
        X = ca.vertcat(self.kin.jacobian(chi, theta), ca.DM.eye(4))
        S = V @ X
        w = ca.SX.sym("w", 8)
        curvature = ca.Function("curvature", [x, w], [ca.jtimes(V @ w, x, w)])
        xdot = X @ dtheta
        jdot = ca.vertcat(self.kin.jdot_dtheta(chi, theta, dtheta), ca.DM.zeros(4))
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
        still = self.reduced(x, t, ca.DM.zeros(4))  # M and G do not depend on θ̇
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
        return {f.name(): f for f in fns}

    def mass_matrix(self, chi, theta) -> ca.SX:
        """M_red = SᵀMS, 4×4 [kg m²]."""
        return self._terms["mass_matrix"](chi, theta)

    def coriolis_dtheta(self, chi, theta, dtheta) -> ca.SX:
        """Velocity-product torques h_red − G_red = Sᵀ(rnea(q, v, s) − g(q)), 4×1 [N m]."""
        return self._terms["coriolis_dtheta"](chi, theta, dtheta)

    def gravity(self, chi, theta) -> ca.SX:
        """G_red = Sᵀ g(q), 4×1 [N m]."""
        return self._terms["gravity"](chi, theta)

    def potential(self, chi, theta) -> ca.SX:
        """Potential energy V(q) [J] of the tree (zero at z = 0, gravity along −z)."""
        return self._terms["potential"](chi, theta)

    def inverse_dynamics(self, chi, theta, dtheta, ddtheta) -> ca.SX:
        """τ = Sᵀ rnea(q, S θ̇, S θ̈ + s), 4×1 [N m]."""
        return self._terms["inverse_dynamics"](chi, theta, dtheta, ddtheta)

    def forward_dynamics(self, chi, theta, dtheta, tau) -> ca.SX:
        """θ̈ = M_red⁻¹(τ − h_red), 4×1 [rad/s²]."""
        return self._terms["forward_dynamics"](chi, theta, dtheta, tau)

    def functions(self) -> dict[str, ca.Function]:
        """Named single-sample Functions, with the names and ports of
        :meth:`par4_pino.simplified.SimplifiedModel.functions`.

        ``mass_matrix`` (chi, theta) → M; ``coriolis_dtheta`` (chi, theta, dtheta) →
        C_dtheta; ``gravity`` (chi, theta) → G; ``potential`` (chi, theta) → V;
        ``inverse_dynamics`` (chi, theta, dtheta, ddtheta) → tau; ``forward_dynamics``
        (chi, theta, dtheta, tau) → ddtheta; ``model_terms`` (chi, theta, dtheta) → M,
        C_dtheta, G. (No ``plant_step``, ``coriolis``: integrate ``forward_dynamics``.)
        """
        return dict(self._terms)


# ---------------------------------------------------------------------------------- numpy
_warn_lock = threading.Lock()
_fallback_warned = False


def _warn_numeric(reason: str) -> None:
    global _fallback_warned
    with _warn_lock:
        first, _fallback_warned = not _fallback_warned, True
    if first:
        warnings.warn(
            f"par4_pino.complete: exact model unavailable ({reason}); using the numeric "
            "Pinocchio model (CompleteModel)",
            CodegenWarning,
            stacklevel=3,
        )


def _batch(name: str, x, n: int | None) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape[-1:] != (4,) or a.ndim > 2 or (n is not None and a.ndim == 2 and len(a) != n):
        raise ValueError(f"{name} must have shape (4,) or (N, 4) like theta, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a


def library_functions(model: ExactModel) -> dict[str, ca.Function]:
    """What :class:`ExactDynamics` compiles: the model's :meth:`~ExactModel.functions` plus
    the kinematics' ``fk_guess``, ``fk_newton`` and ``constraints`` (eq 1)."""
    kin = model.kin.functions()
    return {**model.functions(), **{k: kin[k] for k in ("fk_guess", "fk_newton", "constraints")}}


def library_name(model: ExactModel) -> str:
    """The compiled library's name: robot fingerprint, variant and velocity map."""
    suffix = ("_lumped" if model.lumped else "") + (
        "_closures" if model.velocity_map == "closures" else ""
    )
    return f"par4_exact_{model.params.fingerprint()}{suffix}"


class ExactDynamics:
    """Numpy entry points of the exact complete model, compiled when possible.

    Every method takes θ-like arrays (4,) or (N, 4) (time first, SI units, radians) and
    returns the same layout ((4,)/(N, 4) vectors, (4, 4)/(N, 4, 4) matrices). Without
    ``chi``, the pose is found by the compiled forward kinematics (Newton on eq 1).

    Args:
        params: the robot.
        lumped: the simplified model's mass distribution.
        velocity_map: see :class:`ExactModel`.
        compiled: compile the functions (cached); False evaluates them in CasADi's VM.
        cache_dir: compiled-artefact cache.
        show_progress: progress on stderr while the generator is built (once).

    Attributes:
        backend: ``"compiled"``, ``"symbolic"`` (CasADi VM: no C compiler) or ``"numeric"``
            (no C++ toolchain for the generator: the numeric :class:`CompleteModel`, after one
            :class:`~par4_pino.codegen.CodegenWarning` per process).
        model: the :class:`ExactModel`, or None on the numeric backend.
        library: the :class:`~par4_pino.codegen.FunctionLibrary` (model functions plus
            ``fk_guess``, ``fk_newton``, ``constraints``), or None on the numeric backend.
        reason: why the backend is not ``"compiled"`` ("" if it is).

    Raises:
        CodegenError: building or running the generator, or compiling the library, fails (a
            broken toolchain is an error, not a fallback).
    """

    def __init__(
        self,
        params: RobotParameters,
        *,
        lumped: bool = False,
        velocity_map: str = "assembly",
        compiled: bool = True,
        cache_dir: str | Path | None = None,
        show_progress: bool = True,
    ):
        self.params = params
        self.lumped = bool(lumped)
        self.reason = ""
        self._numeric: CompleteModel | None = None
        try:
            self.model: ExactModel | None = ExactModel(
                params,
                lumped=lumped,
                velocity_map=velocity_map,
                cache_dir=cache_dir,
                show_progress=show_progress,
            )
        except ToolchainUnavailableError as exc:
            self.model, self.library, self.backend = None, None, "numeric"
            self.reason = str(exc)
            self._numeric = CompleteModel(params, lumped=lumped)
            _warn_numeric(self.reason)
            return
        fns = library_functions(self.model)
        name = library_name(self.model)
        if compiled:
            self.library: FunctionLibrary | None = compile_functions(
                fns, name=name, cache_dir=cache_dir
            )
        else:
            self.library = symbolic_library(fns, name)
        self.backend = "compiled" if self.library.compiled else "symbolic"
        if not compiled:
            self.reason = "compiled=False"
        elif not self.library.compiled:
            self.reason = "no C compiler (see the CodegenWarning)"

    def __repr__(self) -> str:
        return f"ExactDynamics({self.params.name!r}, backend={self.backend!r})"

    @property
    def numeric_model(self) -> CompleteModel:
        """The numeric :class:`CompleteModel` (the fallback, and the oracle of the tests)."""
        return self._numeric if self._numeric is not None else self.model.complete

    def _eval(self, name: str, *args):
        return self.library.evaluator(name)(*args)

    # -------------------------------------------------------------- kinematics
    def forward_kinematics(self, theta, guess=None) -> np.ndarray:
        """χ of θ, (4,) or (N, 4), by the compiled Newton iteration on eq (1).

        Raises:
            AssemblyError: no convergence (θ unreachable or singular), naming the worst
                sample's θ and its rod-length error.
        """
        theta = _batch("theta", theta, None)
        if self.library is None:
            cm = self.numeric_model
            if theta.ndim == 1:
                return cm.forward_kinematics(theta, guess)
            return np.array([cm.forward_kinematics(t) for t in theta])
        start = self._eval("fk_guess", theta) if guess is None else _batch("guess", guess, None)
        step = self.library.evaluator("fk_newton")
        chi, worst, ok = newton_fk(step, theta, [start], tol=FK_TOL, max_calls=FK_MAX_CALLS)
        if ok:
            return chi
        err = np.atleast_1d(step(chi, theta)[1])
        k = int(np.argmax(np.where(np.isfinite(err), err, np.inf)))
        raise AssemblyError(
            np.atleast_2d(theta)[k],
            worst,
            None,
            "forward kinematics did not converge (unreachable or singular joint angles)",
        )

    def _pose(self, theta: np.ndarray, chi) -> np.ndarray:
        if chi is None:
            return self.forward_kinematics(theta)
        chi = _batch("chi", chi, None)
        if chi.shape != theta.shape:
            raise ValueError(f"chi must have the shape of theta {theta.shape}, got {chi.shape}")
        miss = np.abs(np.atleast_2d(self._eval("constraints", chi, theta)))
        miss = miss / (2 * self.params.arms.rod_length)  # rod-length error [m]
        bad = ~(miss <= CHI_TOL)
        if bad.any():
            k, limb = np.argwhere(bad)[0]
            raise AssemblyError(
                np.atleast_2d(theta)[k],
                float(miss[k, limb]),
                int(limb) + 1,
                "the given chi does not satisfy eq (1) with theta",
            )
        return chi

    # -------------------------------------------------------------- dynamics
    def _args(self, theta, *rest):
        theta = _batch("theta", theta, None)
        n = len(theta) if theta.ndim == 2 else None
        others = [_batch(name, x, n) for name, x in rest]
        return theta, others

    def inverse_dynamics(self, theta, dtheta, ddtheta, *, chi=None) -> np.ndarray:
        """τ = M_red θ̈ + h_red [N m], (4,) or (N, 4)."""
        theta, (dtheta, ddtheta) = self._args(theta, ("dtheta", dtheta), ("ddtheta", ddtheta))
        if self.library is None:
            return self.numeric_model.inverse_dynamics(theta, dtheta, ddtheta, chi=chi)
        return self._eval("inverse_dynamics", self._pose(theta, chi), theta, dtheta, ddtheta)

    def forward_dynamics(self, theta, dtheta, tau, *, chi=None) -> np.ndarray:
        """θ̈ = M_red⁻¹(τ − h_red) [rad/s²], (4,) or (N, 4)."""
        theta, (dtheta, tau) = self._args(theta, ("dtheta", dtheta), ("tau", tau))
        if self.library is None:
            M, h = self._numeric_terms(theta, dtheta, chi)
            return np.linalg.solve(M, (tau - h)[..., None])[..., 0]
        return self._eval("forward_dynamics", self._pose(theta, chi), theta, dtheta, tau)

    def mass_matrix(self, theta, *, chi=None) -> np.ndarray:
        """M_red [kg m²], (4, 4) or (N, 4, 4)."""
        theta, _ = self._args(theta)
        if self.library is None:
            return self._numeric_terms(theta, np.zeros_like(theta), chi)[0]
        return self._eval("mass_matrix", self._pose(theta, chi), theta)

    def gravity(self, theta, *, chi=None) -> np.ndarray:
        """G_red [N m], (4,) or (N, 4)."""
        theta, _ = self._args(theta)
        if self.library is None:
            return self._numeric_terms(theta, np.zeros_like(theta), chi)[1]
        return self._eval("gravity", self._pose(theta, chi), theta)

    def _numeric_terms(self, theta, dtheta, chi) -> tuple[np.ndarray, np.ndarray]:
        """(M_red, h_red) of the numeric model, per sample: (4, 4), (4,) or batched."""
        cm = self.numeric_model
        th, dth = np.atleast_2d(theta), np.atleast_2d(dtheta)
        chis = None if chi is None else np.atleast_2d(_batch("chi", chi, None))
        Ms, hs, guess = [], [], None
        for k in range(len(th)):
            asm = cm.assemble(
                th[k], dtheta=dth[k], chi=None if chis is None else chis[k], chi_guess=guess
            )
            guess = asm.chi
            M, h = cm.reduced_dynamics(asm)
            Ms.append(M)
            hs.append(h)
        if theta.ndim == 1:
            return Ms[0], hs[0]
        return np.array(Ms), np.array(hs)
