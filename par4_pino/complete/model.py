r"""The complete multibody model (the paper's Simscape "complete" model) in Pinocchio.

The URDF tree of :mod:`par4_pino.complete.urdf` is parsed, its mimic pair ``helix`` /
``helix_lift`` is merged into one ``JointModelHZ`` of pitch −h/2π, and the eight rod tips are
closed on the sub-platforms by 3-D point constraints (:mod:`par4_pino.complete.constraints`):
nv = 28 tree coordinates, 24 closure rows, four degrees of freedom. The reduced dynamics in
actuated coordinates are exact:

.. math::
    v = S\dot θ,\quad S = P\begin{bmatrix} I_4 \\ -K_p^{-1} K_a \end{bmatrix},\qquad
    τ = S^T\,(M a + b)\quad\text{with}\quad K a = -γ(q, v),\ a_θ = \ddot θ.

The coordinates and the reduction: docs/theory.md, §The complete model (Module notes:
``par4_pino.complete.model``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._checks import check_finite, real_array
from ..errors import InvalidInputError, Par4Error
from ..kinematics import CHI_TOLERANCE, KinematicModel, solve_fk
from ..params import RobotParameters
from .constraints import LoopClosures, frame_index
from .urdf import (
    ACTUATED_JOINTS,
    FREE_FLYER_JOINT,
    HELIX_JOINT,
    HELIX_LIFT_JOINT,
    HELIX_NUT_LINK,
    LIMBS,
    PHI_JOINT,
    SIDES,
    closure_pairs,
    generate_urdf,
    rod_joint_names,
)

__all__ = [
    "Assembly",
    "AssemblyError",
    "CompleteModel",
    "build_pinocchio_model",
    "universal_joint_angles",
]

#: Target of the Newton polish on the closure residual [m] (max over closures of ‖p₂ − p₁‖):
#: tighter than forward kinematics' rod-length tolerance, since the 24 closure rows are what
#: the plant's drift monitor and the reduced dynamics see.
POLISH_TOL = 1e-13
#: Largest closure residual accepted from an assembly [m].
ASSEMBLY_TOL = 1e-10
POLISH_MAX_ITER = 6


class AssemblyError(Par4Error, ValueError):
    """The loops cannot be closed at the requested joint angles.

    Attributes:
        theta: the actuated angles θ [rad] that were asked for, (4,).
        limb: 1-based limb with the largest violation, if known.
        residual: the remaining violation [m].
    """

    def __init__(self, theta, residual: float, limb: int | None = None, detail: str = ""):
        self.theta = tuple(float(t) for t in np.ravel(theta))
        self.residual = float(residual)
        self.limb = limb
        where = f", limb {limb}" if limb is not None else ""
        extra = f": {detail}" if detail else ""
        txt = "(" + ", ".join(f"{t:.6g}" for t in self.theta) + ")"
        super().__init__(
            f"cannot close the loops at theta = {txt} rad{where}: residual "
            f"{self.residual:.3g} m{extra}"
        )


@dataclass(frozen=True)
class Assembly:
    """A closed configuration of the tree and its consistent velocity and acceleration.

    Attributes:
        theta, dtheta: actuated angles [rad] and rates [rad/s], (4,).
        ddtheta: actuated accelerations [rad/s²], (4,), or None if not asked.
        chi: pose (x, y, z, φ) read from ``q`` (lower centre [m], shaft angle [rad]), (4,).
        q: tree configuration, (nq,); v: tree velocity S θ̇, (nv,) [SI].
        a: tree acceleration consistent with the loops (K a = −γ, a_θ = θ̈), (nv,) or None.
        S: the velocity map v = S θ̇, (nv, 4).
        residual: max over closures of ‖p₂ − p₁‖ at q [m].
    """

    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray | None
    chi: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray | None
    S: np.ndarray = field(repr=False)
    residual: float


def _merge_helix(raw: pin.Model, pitch: float, gravity: float) -> pin.Model:
    """Rebuild ``raw`` with the mimic pair (helix, helix_lift) as one ``JointModelHZ``.

    The pair is revolute ψ about z then prismatic −(h/2π) ψ along z with an identity placement
    between them, which is exactly a helical joint of pitch −h/2π.
    """
    for name in (HELIX_JOINT, HELIX_LIFT_JOINT):
        if not raw.existJointName(name):
            raise InvalidInputError(f"URDF model has no joint {name!r}")
    lift = raw.getJointId(HELIX_LIFT_JOINT)
    helix = raw.getJointId(HELIX_JOINT)
    if raw.parents[lift] != helix or not raw.jointPlacements[lift].isIdentity():
        raise InvalidInputError("helix_lift must be the identity-placed child of helix")
    new = pin.Model()
    new.name = raw.name
    new.gravity = pin.Motion(np.array([0.0, 0.0, -gravity]), np.zeros(3))
    jmap = {0: 0}
    for j in range(1, raw.njoints):
        if j == lift:
            jmap[j] = jmap[helix]
            new.appendBodyToJoint(jmap[j], raw.inertias[j], pin.SE3.Identity())
            continue
        jm = pin.JointModelHZ(pitch) if j == helix else raw.joints[j]
        jid = new.addJoint(jmap[raw.parents[j]], jm, raw.jointPlacements[j], raw.names[j])
        jmap[j] = jid
        new.appendBodyToJoint(jid, raw.inertias[j], pin.SE3.Identity())
    fmap = {0: 0}
    for k in range(1, raw.nframes):
        f = raw.frames[k]
        if f.name in (HELIX_LIFT_JOINT, HELIX_NUT_LINK):  # frames of the merged pair
            fmap[k] = fmap[f.parentFrame]
            continue
        g = pin.Frame(
            f.name, jmap[f.parentJoint], fmap[f.parentFrame], f.placement, f.type, f.inertia
        )
        fmap[k] = new.addFrame(g, False)
    return new


def universal_joint_angles(
    n: Any, cos_theta: Any, sin_theta: Any, atan2: Any, asin: Any
) -> tuple[Any, Any]:
    r"""Angles (α₁, α₂) of a rod's universal joint from the rod's unit direction.

    With n = R_iᵀ(C_i − B_i)/l the rod direction in the frame R_i of limb i (before the arm's
    rotation θ_i), the joint's two revolutes (α₁ about u_i, then α₂ about the rotated y) give
    R_z(α₁) R_y(α₂) e_x = (cα₁cα₂, sα₁cα₂, −sα₂) = R_z(θ_i)ᵀ n, hence α₁ = atan2(n'_y, n'_x),
    α₂ = −asin(n_z). Elementwise: the same code serves numpy arrays (the numeric assembly) and
    CasADi expressions (:class:`par4_pino.complete.exact.ExactModel`).

    Args:
        n: (n_x, n_y, n_z), each a number, array or expression.
        cos_theta: cos θ_i, of the same kind.
        sin_theta: sin θ_i.
        atan2: the backend's two-argument arctangent.
        asin: the backend's arcsine.

    Returns:
        (α₁, α₂) [rad], of the kind of the inputs.
    """
    nx = cos_theta * n[0] + sin_theta * n[1]
    ny = -sin_theta * n[0] + cos_theta * n[1]
    return atan2(ny, nx), -asin(n[2])


def build_pinocchio_model(params: RobotParameters, *, lumped: bool = False) -> pin.Model:
    """The tree model: the generated URDF, helical pair merged, gravity g along −z.

    Args:
        params: the robot.
        lumped: use the simplified model's mass distribution (see :func:`generate_urdf`).
    """
    raw = pin.buildModelFromXML(generate_urdf(params, lumped=lumped))
    return _merge_helix(raw, -params.pitch, params.gravity)


def _joint_id(model: pin.Model, name: str) -> int:
    if not model.existJointName(name):
        raise KeyError(f"no joint named {name!r} in model {model.name!r}")
    jid = model.getJointId(name)
    if not 0 < jid < model.njoints:  # pragma: no cover - guarded above
        raise KeyError(f"joint {name!r} has an invalid id {jid}")
    return jid


def _as_angles(x, name: str, n: int = 4) -> np.ndarray:
    a = real_array(name, x, finite=False)
    if a.shape != (n,):
        raise InvalidInputError(f"{name} must have shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InvalidInputError(f"{name} must be finite, got {a}")
    return a


class CompleteModel:
    """Pinocchio model of the closed chain, its assembly and its exact reduced dynamics.

    Args:
        params: the robot.
        lumped: use the simplified model's mass distribution (for the equivalence tests).

    Attributes:
        params, lumped: as given.
        model, data: the Pinocchio tree model and a scratch Data (used by this object only).
        closures: the eight point closures (no Baumgarte terms: exact accelerations).
        n_tree_dofs: tree velocity dimension nv (28).
        idx_theta_q, idx_theta_v: configuration / velocity indices of θ_1..θ_4, (4,).
        idx_passive_v: velocity indices of the passive coordinates, (nv − 4,), tree order.
    """

    def __init__(self, params: RobotParameters, *, lumped: bool = False):
        self.params = params
        self.lumped = bool(lumped)
        self.model = build_pinocchio_model(params, lumped=lumped)
        self.data = self.model.createData()
        m = self.model
        self.closures = LoopClosures(m, closure_pairs())
        self.closures.init(self.data)
        self.n_tree_dofs = int(m.nv)
        th = [_joint_id(m, n) for n in ACTUATED_JOINTS]
        self.idx_theta_q = np.array([m.idx_qs[j] for j in th])
        self.idx_theta_v = np.array([m.idx_vs[j] for j in th])
        self.idx_passive_v = np.setdiff1d(np.arange(m.nv), self.idx_theta_v)
        u1, u2 = [], []
        for i in LIMBS:
            for s in SIDES:
                j1, j2 = (_joint_id(m, n) for n in rod_joint_names(i, s))
                u1.append(m.idx_qs[j1])
                u2.append(m.idx_qs[j2])
        self._idx_u1_q, self._idx_u2_q = np.array(u1), np.array(u2)  # limb-major, SIDES order
        ff = _joint_id(m, FREE_FLYER_JOINT)
        if m.nqs[ff] != 7:
            raise InvalidInputError(f"{FREE_FLYER_JOINT} is not a free-flyer")
        self.idx_ff_q = int(m.idx_qs[ff])
        self.idx_phi_q = int(m.idx_qs[_joint_id(m, PHI_JOINT)])
        self.idx_helix_q = int(m.idx_qs[_joint_id(m, HELIX_JOINT)])
        self._R, self._A, self._c, self._sigma = params.R, params.a, params.c, params.on_upper
        self._kin = KinematicModel(params).functions()
        self._zero_tau = np.zeros(m.nv)

    # ------------------------------------------------------------------ frames
    def frame_positions(self, q: np.ndarray, names) -> np.ndarray:
        """World positions [m] of the named frames at q, (len(names), 3).

        Raises:
            KeyError: for a name that is not a frame of the model.
        """
        m, d = self.model, self.data
        ids = [frame_index(m, n) for n in names]
        pin.forwardKinematics(m, d, np.asarray(q, dtype=float))
        out = np.empty((len(ids), 3))
        for k, fid in enumerate(ids):
            out[k] = pin.updateFramePlacement(m, d, fid).translation
        return out

    def energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """Total mechanical energy T + V [J] (V = 0 at z = 0, gravity g along −z)."""
        m, d = self.model, self.data
        return float(pin.computeKineticEnergy(m, d, q, v) + pin.computePotentialEnergy(m, d, q))

    # ------------------------------------------------------------------ kinematics
    def forward_kinematics(self, theta: np.ndarray, chi0: np.ndarray | None = None) -> np.ndarray:
        """χ from θ by Newton on eq (1): the package's ``fk_guess`` and ``fk_newton``.

        ``fk_newton`` (4 Newton steps per call) is repeated until its rod-length error is below
        :data:`~par4_pino.kinematics.FK_TOLERANCE`; a warm start ``chi0`` is tried first, then
        ``fk_guess(θ)``.

        Args:
            theta: actuated angles [rad], (4,).
            chi0: starting pose (a warm start, e.g. the previous sample's χ), or None.

        Raises:
            ForwardKinematicsError: if Newton does not converge (θ unreachable or singular),
                naming θ, the limb whose rod misses most and by how much; its subclass
                AssemblyModeError if it converges outside the working assembly mode
                (InterferenceError: in it, outside the interference limits).
        """
        theta = _as_angles(theta, "theta")
        return self._fk(theta, chi0)

    def _fk(self, theta: np.ndarray, chi0) -> np.ndarray:
        F = self._kin

        def step(chi, th):
            chi_dm, err_dm = F["fk_newton"](chi, th)
            return np.array(chi_dm).ravel(), float(err_dm)

        def starts():
            if chi0 is not None:
                yield np.asarray(chi0, dtype=float)
            yield np.array(F["fk_guess"](theta)).ravel()  # then the default start

        return solve_fk(
            step, theta, starts(), rod_violation=self._rod_violation, params=self.params
        )

    def _rod_violation(self, chi: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """| ‖C_i − B_i‖ − l | per limb [m], (4,) (eq 1)."""
        B, C = self._points(chi, theta)
        return np.abs(np.linalg.norm(C - B, axis=1) - self.params.arms.rod_length)

    def _points(self, chi: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Elbows B_i and attachments C_i, each (4, 3) [m] (the kinematics' conventions).

        In numpy on purpose: it runs once per assembled sample, where a CasADi VM call of
        ``points`` would cost about half of the whole inverse dynamics."""
        b = self.params.arms.inner_length
        arm = np.stack([b * np.cos(theta), b * np.sin(theta), np.zeros_like(theta)], axis=1)
        B = self._A + np.einsum("kij,kj->ki", self._R, arm)
        lift = self.params.platform.height_offset + self.params.pitch * chi[3]
        C = chi[:3] + self._c + np.outer(self._sigma * lift, (0.0, 0.0, 1.0))
        return B, C

    def _configuration(self, chi: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """The analytic closed configuration q (nq,) of a pose χ and angles θ.

        Universal joints: see :func:`universal_joint_angles` (both rods of a parallelogram are
        parallel, so they share the angles).
        """
        B, C = self._points(chi, theta)
        n = np.einsum("kji,kj->ki", self._R, C - B) / self.params.arms.rod_length
        a1, a2 = universal_joint_angles(
            n.T, np.cos(theta), np.sin(theta), np.arctan2, lambda x: np.arcsin(np.clip(x, -1, 1))
        )
        q = np.zeros(self.model.nq)
        q[self.idx_theta_q] = theta
        q[self._idx_u1_q] = np.repeat(a1, len(SIDES))
        q[self._idx_u2_q] = np.repeat(a2, len(SIDES))
        f = self.idx_ff_q
        q[f : f + 3] = chi[:3]
        q[f + 6] = 1.0  # identity orientation (x, y, z, w)
        q[self.idx_phi_q] = chi[3]
        q[self.idx_helix_q] = -chi[3]  # upper sub-platform does not rotate: ψ = −φ
        return q

    def _closure_limb(self, r: np.ndarray) -> int:
        per = np.linalg.norm(r.reshape(-1, 3), axis=1)
        return LIMBS[int(np.argmax(per)) // len(SIDES)]

    def _chi_of_q(self, q: np.ndarray) -> np.ndarray:
        f = self.idx_ff_q
        return np.array([q[f], q[f + 1], q[f + 2], q[self.idx_phi_q]])

    def assemble(
        self,
        theta: ArrayLike,
        *,
        dtheta: ArrayLike | None = None,
        ddtheta: ArrayLike | None = None,
        chi: ArrayLike | None = None,
        chi_guess: ArrayLike | None = None,
    ) -> Assembly:
        r"""Close every loop at θ, and map θ̇, θ̈ to consistent tree velocity and acceleration.

        Steps: χ by forward kinematics (or the given ``chi``); analytic joint angles (arm
        angles θ, universal joints from the rod direction (C_i − B_i)/l, free-flyer at the
        lower centre with identity orientation, shaft φ, helix −φ); Newton polish of the
        passive coordinates on the closure residual; v = S θ̇; a = a₀ + S(θ̈ − a₀,θ).

        Args:
            theta: actuated angles [rad], (4,).
            dtheta: actuated rates [rad/s], (4,); zeros if None.
            ddtheta: actuated accelerations [rad/s²], (4,); ``a`` is None if not given.
            chi: a pose (x, y, z, φ) consistent with θ (eq 1), skipping forward kinematics.
            chi_guess: a warm start for forward kinematics (e.g. the previous sample's χ).

        Raises:
            ForwardKinematicsError: θ unreachable (forward kinematics did not converge).
            AssemblyError: χ inconsistent with θ, or residual > ``ASSEMBLY_TOL``.
            ValueError: wrong shapes or non-finite inputs.
        """
        theta = _as_angles(theta, "theta")
        dtheta = np.zeros(4) if dtheta is None else _as_angles(dtheta, "dtheta")
        if ddtheta is not None:
            ddtheta = _as_angles(ddtheta, "ddtheta")
        if chi is not None:
            chi = _as_angles(chi, "chi")
        if chi_guess is not None:
            chi_guess = _as_angles(chi_guess, "chi_guess")
        return self._assemble(theta, dtheta, ddtheta, chi, chi_guess)

    def _assemble(self, theta, dtheta, ddtheta, chi, chi_guess) -> Assembly:
        if chi is None:
            chi = self._fk(theta, chi_guess)
        else:
            miss = self._rod_violation(chi, theta)
            if not np.max(miss) <= CHI_TOLERANCE:
                raise AssemblyError(
                    theta,
                    float(np.max(miss)),
                    int(np.argmax(miss)) + 1,
                    "the given chi does not satisfy eq (1) with theta",
                )
        m, d, cl = self.model, self.data, self.closures
        q = self._configuration(chi, theta)
        pas = self.idx_passive_v
        res, r = np.inf, None
        for _ in range(POLISH_MAX_ITER + 1):
            K = cl.jacobian(d, q)  # also refreshes the residuals
            r = cl.residual_from_datas()
            res = float(np.max(np.linalg.norm(r.reshape(-1, 3), axis=1)))
            if not np.isfinite(res) or res <= POLISH_TOL:
                break
            dq = np.zeros(m.nv)
            dq[pas] = -np.linalg.lstsq(K[:, pas], r, rcond=None)[0]  # r + K dq = 0
            q = pin.integrate(m, q, dq)
        if not res <= ASSEMBLY_TOL:
            limb = self._closure_limb(r) if np.isfinite(res) else None
            raise AssemblyError(theta, res, limb, "Newton polish of the closures failed")
        S = self.velocity_map(K, theta)
        v = S @ dtheta
        a = None
        if ddtheta is not None:
            a0 = cl.dynamics(d, q, v, self._zero_tau)
            a = a0 + S @ (ddtheta - a0[self.idx_theta_v])
        return Assembly(
            theta=theta,
            dtheta=dtheta,
            ddtheta=ddtheta,
            chi=self._chi_of_q(q),
            q=q,
            v=v,
            a=a,
            S=S,
            residual=res,
        )

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Closure Jacobian K(q), (24, nv): d(residual) = K dq (rows in each rod tip's frame)."""
        return self.closures.jacobian(self.data, np.asarray(q, dtype=float))

    def velocity_map(self, K: np.ndarray, theta: np.ndarray | None = None) -> np.ndarray:
        """S = P [I; −K_p⁻¹ K_a], (nv, 4), from the closure Jacobian K (24, nv).

        Args:
            K: the closure Jacobian at the configuration.
            theta: the actuated angles (only to name them in an error).

        Raises:
            AssemblyError: if K_p is singular (a serial or parallel singularity).
        """
        S = np.zeros((self.model.nv, len(self.idx_theta_v)))
        S[self.idx_theta_v] = np.eye(len(self.idx_theta_v))
        Kp = K[:, self.idx_passive_v]
        try:
            S[self.idx_passive_v] = -np.linalg.solve(Kp, K[:, self.idx_theta_v])
        except np.linalg.LinAlgError as exc:
            th = np.full(len(self.idx_theta_v), np.nan) if theta is None else theta
            raise AssemblyError(
                th, np.nan, None, f"passive closure Jacobian is singular ({exc})"
            ) from None
        return S

    # ------------------------------------------------------------------ dynamics
    def reduced_dynamics(self, asm: Assembly) -> tuple[np.ndarray, np.ndarray]:
        """(M_red, h) with τ = M_red θ̈ + h at an assembly: M_red = SᵀMS, h = −M_red a₀,θ.

        Returns:
            M_red (4, 4) [kg m²] and h (4,) [N m] (velocity-product and gravity torques).
        """
        m, d, cl = self.model, self.data, self.closures
        a0 = cl.dynamics(d, asm.q, asm.v, self._zero_tau)
        M = pin.crba(m, d, asm.q)
        M = np.triu(M) + np.triu(M, 1).T
        Mr = asm.S.T @ M @ asm.S
        return Mr, -Mr @ a0[self.idx_theta_v]

    def _tau(self, asm: Assembly) -> np.ndarray:
        return asm.S.T @ pin.rnea(self.model, self.data, asm.q, asm.v, asm.a)

    def inverse_dynamics(
        self,
        theta: ArrayLike,
        dtheta: ArrayLike,
        ddtheta: ArrayLike,
        *,
        chi: ArrayLike | None = None,
    ) -> np.ndarray:
        r"""Actuator torques τ = Sᵀ(M a + b) of the closed chain [N m] (exact).

        Args:
            theta: θ [rad], (4,) or (N, 4).
            dtheta: θ̇ [rad/s], the shape of ``theta``.
            ddtheta: θ̈ [rad/s²], the shape of ``theta``.
            chi: poses consistent with θ, (4,) or (N, 4); forward kinematics if None
                (warm-started along a batch).

        Returns:
            τ, (4,) or (N, 4).

        Raises:
            NonFiniteError: τ overflows float64 (huge rates or accelerations).
        """
        return self._along("inverse_dynamics", self._tau, theta, dtheta, ddtheta, chi)

    def regressor(
        self,
        theta: ArrayLike,
        dtheta: ArrayLike,
        ddtheta: ArrayLike,
        *,
        chi: ArrayLike | None = None,
    ) -> np.ndarray:
        r"""The closed chain's joint-torque regressor Y = Sᵀ Y_tree(q, v, a), τ = Y π.

        Y_tree is ``pinocchio.computeJointTorqueRegressor`` at the assembly (q, v = Sθ̇,
        a = a₀ + S(θ̈ − a₀,θ)); π stacks ``model.inertias[j].toDynamicParameters()`` of the
        tree's joints j = 1 … njoints − 1 (m, m c, I about the joint frame's origin). The
        arguments are those of :meth:`inverse_dynamics`.

        Returns:
            Y, (4, p) or (N, 4, p) with p = 10 (njoints − 1).
        """
        return self._along("regressor", self._regressor, theta, dtheta, ddtheta, chi)

    def _along(self, what: str, fn, theta, dtheta, ddtheta, chi) -> np.ndarray:
        """``fn(assembly)`` at every sample of a batch (or one sample), inputs checked."""
        th = np.asarray(theta, dtype=float)
        single = th.ndim == 1
        if th.ndim not in (1, 2) or th.shape[-1] != 4:
            raise InvalidInputError(f"theta must have shape (4,) or (N, 4), got {th.shape}")
        th = np.atleast_2d(th)
        n = th.shape[0]
        arrs = []
        for name, x in (("dtheta", dtheta), ("ddtheta", ddtheta), ("chi", chi)):
            if x is None:
                arrs.append(None)
                continue
            x = np.asarray(x, dtype=float)
            if x.shape != th.shape and not (single and x.shape == (4,)):
                raise InvalidInputError(
                    f"{name} must have the shape of theta, {np.shape(theta)}, got {x.shape}"
                )
            arrs.append(np.atleast_2d(x))
        if arrs[0] is None or arrs[1] is None:
            raise InvalidInputError("dtheta and ddtheta are required")
        for name, x in zip(("theta", "dtheta", "ddtheta", "chi"), (th, *arrs)):
            if x is not None and not np.all(np.isfinite(x)):
                raise InvalidInputError(f"{name} must be finite")
        chis = arrs[2]
        out = []
        guess = None
        for k in range(n):
            asm = self._assemble(
                th[k], arrs[0][k], arrs[1][k], None if chis is None else chis[k], guess
            )
            guess = asm.chi
            out.append(fn(asm))
        out = np.array(out)
        check_finite(f"complete {what}", out, inputs={"theta": th, "dtheta": arrs[0]})
        return out[0] if single else out

    def _regressor(self, asm: Assembly) -> np.ndarray:
        Y = pin.computeJointTorqueRegressor(self.model, self.data, asm.q, asm.v, asm.a)
        return asm.S.T @ Y

    def plant(self, theta0, dtheta0=None, **kwargs):
        """A constrained forward-dynamics simulator started at (θ₀, θ̇₀).

        Keyword arguments go to :class:`~par4_pino.complete.plant.CompletePlant`.
        """
        from .plant import CompletePlant

        return CompletePlant(self, theta0, dtheta0, **kwargs)
