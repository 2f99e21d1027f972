r"""Every call into Pinocchio's constraint API, in one place (it is moving between releases).

Pinocchio 4.1's legacy ``RigidConstraintModel`` API is used (the generic 4.x constraints have
no ``constraintDynamics``). Facts this module relies on (see the project notes):

* a joint id that does not exist crashes the interpreter: ids are checked here first;
* ``getConstraintsJacobian`` is stale unless each constraint's ``calc`` ran after the
  kinematics: :meth:`LoopClosures.jacobian` always runs both;
* Python lists of constraints cost ~25 µs per call: the ``StdVec`` containers are built once;
* Baumgarte gains are per-constraint scalars (``setBaumgarteCorrectorParameters``).

Every closure is a ``CONTACT_3D`` constraint between a rod tip (frame 1) and its point on a
sub-platform (frame 2), in the ``LOCAL`` frame of the rod tip: its position residual is
−``c1Mc2.translation`` = R_1ᵀ(p_1 − p_2) [m] (3 rows per closure), the sign for which
d(residual) = K dq with K from ``getConstraintsJacobian``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..errors import InvalidInputError

#: Default proximal settings of ``constraintDynamics``: the Jacobian has full row rank here,
#: so a tiny ``mu`` only regularises; the accuracy is that of the constraint solve.
DEFAULT_MU = 1e-12
DEFAULT_ACCURACY = 1e-14
DEFAULT_MAX_ITER = 10


def frame_index(model: pin.Model, name: str) -> int:
    """Index of the frame ``name``, checked (``getFrameId`` returns ``nframes`` if absent)."""
    if not model.existFrame(name):
        raise KeyError(f"no frame named {name!r} in model {model.name!r}")
    fid = model.getFrameId(name)
    if not 0 <= fid < model.nframes:  # pragma: no cover - guarded by existFrame
        raise KeyError(f"frame {name!r} has an invalid index {fid}")
    return fid


def _checked_joint(model: pin.Model, jid: int, what: str) -> int:
    jid = int(jid)
    if not 0 <= jid < model.njoints:
        raise InvalidInputError(f"{what}: joint id {jid} is not in [0, {model.njoints})")
    return jid


class LoopClosures:
    """The loop closures of a tree model as Pinocchio 3-D point constraints.

    Args:
        model: the tree model (kept by reference; do not mutate it afterwards).
        pairs: frame name pairs (frame1, frame2) that must coincide.
        baumgarte: (K_p [1/s²], K_d [1/s]) of the Baumgarte stabilisation of the constraint
            accelerations, a_c* = −K_p e − K_d ė; (0, 0) for exact constraint accelerations.
        mu, accuracy, max_iter: proximal settings of ``constraintDynamics``.

    Attributes:
        models, datas: ``StdVec_RigidConstraintModel`` / ``StdVec_RigidConstraintData``.
        names: the pairs, in row order; each closure owns 3 consecutive rows.
        size: number of constraint rows (3 per closure).
    """

    def __init__(
        self,
        model: pin.Model,
        pairs: Sequence[tuple[str, str]],
        *,
        baumgarte: tuple[float, float] = (0.0, 0.0),
        mu: float = DEFAULT_MU,
        accuracy: float = DEFAULT_ACCURACY,
        max_iter: int = DEFAULT_MAX_ITER,
    ):
        self.model = model
        self.names = tuple((str(a), str(b)) for a, b in pairs)
        self.models = pin.StdVec_RigidConstraintModel()
        for f1, f2 in self.names:
            fr1 = model.frames[frame_index(model, f1)]
            fr2 = model.frames[frame_index(model, f2)]
            j1 = _checked_joint(model, fr1.parentJoint, f"frame {f1}")
            j2 = _checked_joint(model, fr2.parentJoint, f"frame {f2}")
            cm = pin.RigidConstraintModel(
                pin.ContactType.CONTACT_3D,
                model,
                j1,
                fr1.placement,
                j2,
                fr2.placement,
                pin.ReferenceFrame.LOCAL,
            )
            cm.name = f"{f1}={f2}"
            self.models.append(cm)
        self.set_baumgarte(*baumgarte)
        self.datas = pin.StdVec_RigidConstraintData()
        for cm in self.models:
            self.datas.append(cm.createData())
        self.size = int(sum(cm.residualSize() for cm in self.models))
        self.settings = pin.ProximalSettings(accuracy, mu, max_iter)
        self._datas_list = list(self.datas)  # live references: cheaper to iterate than StdVec
        self._rhs = np.zeros(self.size + model.nv)

    def set_baumgarte(self, kp: float, kd: float) -> None:
        """Set the Baumgarte gains K_p [1/s²], K_d [1/s] of every closure."""
        if not (np.isfinite(kp) and np.isfinite(kd) and kp >= 0 and kd >= 0):
            raise InvalidInputError(f"Baumgarte gains must be finite and >= 0, got ({kp}, {kd})")
        for cm in self.models:
            cm.setBaumgarteCorrectorParameters(pin.BaumgarteCorrectorParameters(kp, kd))

    def init(self, data: pin.Data) -> None:
        """Allocate ``data``'s constraint-dynamics memory (once per Data)."""
        pin.initConstraintDynamics(self.model, data, self.models, self.datas)

    # ------------------------------------------------------------------ kinematics
    def _calc(self, data: pin.Data) -> None:
        for cm, cd in zip(self.models, self.datas):
            cm.calc(self.model, data, cd)

    def residual(self, data: pin.Data, q: np.ndarray) -> np.ndarray:
        """Position residuals R_1ᵀ(p_1 − p_2) of every closure, (size,) [m] (rod tip frame)."""
        pin.forwardKinematics(self.model, data, q)
        self._calc(data)
        return self.residual_from_datas()

    def residual_from_datas(self) -> np.ndarray:
        """Residuals R_1ᵀ(p_1 − p_2) of the last ``calc``/``constraintDynamics``, (size,) [m]."""
        return -np.concatenate([cd.c1Mc2.translation for cd in self._datas_list])

    def max_residual_after_dynamics(self) -> float:
        """max_k ‖p_2 − p_1‖ over the closures at the q of the last ``dynamics`` call [m].

        Reads ``contact_placement_error``, which ``constraintDynamics`` fills (``calc`` does
        not); ~2× cheaper than ``c1Mc2.translation``. This is the plant's drift monitor.
        """
        r = np.array([cd.contact_placement_error.linear for cd in self._datas_list])
        return math.sqrt(float((r * r).sum(1).max()))

    def worst_closure(self) -> str:
        """Name (``frame1=frame2``) of the closure with the largest residual after the last
        ``calc`` or ``dynamics`` call."""
        r = self.residual_from_datas().reshape(-1, 3)
        k = int(np.argmax(np.sum(r * r, axis=1)))
        return f"{self.names[k][0]}={self.names[k][1]}"

    def jacobian(self, data: pin.Data, q: np.ndarray) -> np.ndarray:
        """Constraint Jacobian K(q), (size, nv), such that d(residual) = K dq (LOCAL rows).

        Runs the joint Jacobians and every constraint's ``calc`` first (a bare
        ``getConstraintsJacobian`` returns stale values).
        """
        pin.computeJointJacobians(self.model, data, q)
        self._calc(data)
        return pin.getConstraintsJacobian(self.model, data, self.models, self.datas)

    # ------------------------------------------------------------------ dynamics
    def dynamics(self, data: pin.Data, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Constrained forward dynamics: tree acceleration a (nv,) [SI] with K a = a_c*.

        Solves M a + b = τ + Kᵀλ, K a = −γ(q, v) − K_p e − K_d ė (Baumgarte terms only if set).
        """
        return pin.constraintDynamics(
            self.model, data, q, v, tau, self.models, self.datas, self.settings
        )

    def acceleration_response(self, data: pin.Data, dtau: np.ndarray) -> np.ndarray:
        """Change of the constrained acceleration for a change ``dtau`` (nv,) of the torques.

        The constrained dynamics are affine in τ with a q-dependent operator; this solves the
        KKT system factorised by the last ``constraintDynamics`` call (same q) with the
        right-hand side (0, Δτ): M Δa = Δτ + KᵀΔλ, K Δa = 0. About 3 µs instead of a solve.
        """
        rhs = self._rhs
        rhs[self.size :] = dtau
        return data.constraint_chol.solve(rhs)[self.size :]
