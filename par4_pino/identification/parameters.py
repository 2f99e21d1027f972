r"""The robot's inertial parameters π, as the closed-chain regressor sees them, by body name.

Ten parameters per joint (``model.inertias[j].toDynamicParameters()``):

.. math::
    π_j = (m,\ m c_x,\ m c_y,\ m c_z,\ I_{xx},\ I_{xy},\ I_{yy},\ I_{xz},\ I_{yz},\ I_{zz})

about the joint frame's origin, in the joint frame [kg, kg m, kg m²], named by the
physical bodies fixed to the joint (``arm1.Izz``, ``rod2_plus.mx``, ``upper_platform.m``):
15 joints, the massless cross pieces left out. Details: docs/theory.md, §The closed-chain
regressor (Module notes: ``par4_pino.identification.parameters``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..complete.model import build_pinocchio_model
from ..complete.urdf import body_inertias
from ..params import RobotParameters

__all__ = ["PARAMETER_KINDS", "InertialParameters", "pseudo_inertia", "from_pseudo_inertia"]

#: The ten parameters of one body, in Pinocchio's order (``toDynamicParameters``).
PARAMETER_KINDS = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
#: Units of each kind.
UNITS = {"m": "kg", "mx": "kg m", "my": "kg m", "mz": "kg m"} | {
    k: "kg m^2" for k in PARAMETER_KINDS[4:]
}


@dataclass(frozen=True)
class InertialParameters:
    """The inertial parameters π of a robot's closed chain, by body.

    Attributes:
        bodies: the body (or ``+``-joined bodies) of each parameter block, tree joint order.
        joints: the tree joint (1-based Pinocchio id) of each block.
        names: ``"<body>.<kind>"`` of every parameter, (p,) with p = 10 · len(bodies).
        values: the robot's own parameters π, (p,) [kg, kg m, kg m²] (from its parameter file).
        columns: the columns of the tree regressor (10 (njoints − 1) wide) that hold them.
        n_tree: the tree regressor's width, 10 (njoints − 1).
        groups: per block, 0 for a body on an actuated joint (a 1-DoF joint on the base:
            the arms), 1 for a body off the limbs (the sub-platforms, the shaft), 2 for a
            limb's passive body (the rods): the order in which the base parameters pick
            their representatives (:mod:`~par4_pino.identification.base`).
    """

    bodies: tuple[str, ...]
    joints: tuple[int, ...]
    names: tuple[str, ...]
    values: np.ndarray
    columns: np.ndarray
    n_tree: int
    groups: tuple[int, ...] = ()

    @classmethod
    def of(cls, params: RobotParameters, *, lumped: bool = False) -> InertialParameters:
        """The parameters of a robot (``lumped``: the simplified model's mass distribution)."""
        model = build_pinocchio_model(params, lumped=lumped)
        return cls.of_model(model, body_inertias(params, lumped=lumped))

    @classmethod
    def of_model(cls, model: pin.Model, bodies: dict) -> InertialParameters:
        """The parameters of a tree model whose physical bodies are the links ``bodies``
        (names of its ``BODY`` frames; joints without one are left out)."""
        per_joint: dict[int, list[str]] = {}
        for f in model.frames:
            if f.type == pin.FrameType.BODY and f.name in bodies:
                per_joint.setdefault(int(f.parentJoint), []).append(f.name)
        joints = tuple(sorted(j for j in per_joint if j > 0))
        names_b = tuple("+".join(per_joint[j]) for j in joints)
        names = tuple(f"{b}.{k}" for b in names_b for k in PARAMETER_KINDS)
        cols = np.array([10 * (j - 1) + k for j in joints for k in range(10)], dtype=int)
        values = np.concatenate(
            [np.asarray(model.inertias[j].toDynamicParameters(), float) for j in joints]
        )
        return cls(
            names_b, joints, names, values, cols, 10 * (model.njoints - 1), _groups(model, joints)
        )

    def priority(self) -> np.ndarray:
        """Parameter indices by group, then in π order (see ``groups``)."""
        groups = np.repeat(np.asarray(self.groups or (0,) * len(self.bodies)), 10)
        return np.lexsort((np.arange(len(self.names)), groups))

    def __len__(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Position of parameter ``name`` (``"shaft.Izz"``) in π.

        Raises:
            KeyError: no such parameter (the message lists the bodies).
        """
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(
                f"no inertial parameter {name!r}; bodies: {', '.join(self.bodies)}; kinds: "
                f"{', '.join(PARAMETER_KINDS)}"
            ) from None

    def body_blocks(self, values: np.ndarray) -> np.ndarray:
        """π as one row of ten per body, (n_bodies, 10)."""
        return np.asarray(values, float).reshape(len(self.bodies), 10)


def _groups(model: pin.Model, joints: tuple[int, ...]) -> tuple[int, ...]:
    actuated = {j for j in range(1, model.njoints) if model.parents[j] == 0 and model.nvs[j] == 1}

    def group(j: int) -> int:
        if j in actuated:
            return 0
        while j:
            j = model.parents[j]
            if j in actuated:
                return 2
        return 1

    return tuple(group(j) for j in joints)


def pseudo_inertia(block: np.ndarray) -> np.ndarray:
    r"""The 4×4 pseudo-inertia J = [[Σ, h], [hᵀ, m]] of one body's ten parameters.

    Σ = ½ tr(I) 𝟙 − I is the second moment of the mass distribution ∫ r rᵀ dm and h = m c:
    the body is physically consistent (some non-negative density realises it) exactly when
    J is positive semidefinite (Wensing, Kim, Slotine 2017).
    """
    m, mx, my, mz, ixx, ixy, iyy, ixz, iyz, izz = np.asarray(block, float)
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    out = np.empty((4, 4))
    out[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    out[:3, 3] = out[3, :3] = (mx, my, mz)
    out[3, 3] = m
    return out


def from_pseudo_inertia(J: np.ndarray) -> np.ndarray:
    """The ten parameters (Pinocchio's order) of a pseudo-inertia J (inverse of
    :func:`pseudo_inertia`)."""
    J = np.asarray(J, float)
    sigma = 0.5 * (J[:3, :3] + J[:3, :3].T)
    inertia = np.trace(sigma) * np.eye(3) - sigma
    return np.array(
        [
            J[3, 3],
            J[0, 3],
            J[1, 3],
            J[2, 3],
            inertia[0, 0],
            inertia[0, 1],
            inertia[1, 1],
            inertia[0, 2],
            inertia[1, 2],
            inertia[2, 2],
        ]
    )
