"""The complete multibody model (the paper's Simscape "complete" model): URDF and Pinocchio.

Layering: this package builds on the parameters, the kinematics and the code-generation layer
only; it never imports :mod:`par4_pino.simplified` (the two models meet in tests and
analysis). Names are imported lazily, so ``python -m par4_pino.complete.urdf`` runs without
loading Pinocchio.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

if TYPE_CHECKING:  # pragma: no cover - names for type checkers; loaded lazily below
    from ..errors import DriftError  # noqa: F401
    from .exact import ExactModel, NumericModel  # noqa: F401
    from .generator import TreeFunctions, tree_functions  # noqa: F401
    from .mjcf import generate_mjcf, mujoco_state, write_mjcf  # noqa: F401
    from .model import Assembly, AssemblyError, CompleteModel, build_pinocchio_model  # noqa: F401
    from .plant import CompletePlant  # noqa: F401
    from .reduction import ClosedChain, ReducedDynamics, reduce_closed_chain  # noqa: F401
    from .urdf import closure_pairs, frame_names, generate_closures, generate_urdf, write_urdf  # noqa: F401

#: The modules whose ``__all__`` this package exports, light ones first.
_MODULES = (
    "urdf",
    "model",
    "plant",
    "mjcf",
    "exact",
    "generator",
    "reduction",
)

__getattr__ = lazy_exports(__name__, _MODULES)
