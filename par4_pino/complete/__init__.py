"""The complete multibody model (the paper's Simscape "complete" model): URDF and Pinocchio.

Layering: this package builds on the parameters and the kinematics only; it never imports
:mod:`par4_pino.simplified` (the two models meet in tests and analysis). Names are imported
lazily, so ``python -m par4_pino.complete.urdf`` runs without loading Pinocchio.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from .mjcf import generate_mjcf, mujoco_state, write_mjcf
    from .model import Assembly, AssemblyError, CompleteModel, build_pinocchio_model
    from .plant import CompletePlant, DriftError
    from .urdf import closure_pairs, frame_names, generate_closures, generate_urdf, write_urdf

_WHERE = {
    "Assembly": "model",
    "AssemblyError": "model",
    "CompleteModel": "model",
    "build_pinocchio_model": "model",
    "CompletePlant": "plant",
    "DriftError": "plant",
    "generate_mjcf": "mjcf",
    "mujoco_state": "mjcf",
    "write_mjcf": "mjcf",
    "closure_pairs": "urdf",
    "frame_names": "urdf",
    "generate_closures": "urdf",
    "generate_urdf": "urdf",
    "write_urdf": "urdf",
}

__all__ = [
    "Assembly",
    "AssemblyError",
    "CompleteModel",
    "CompletePlant",
    "DriftError",
    "build_pinocchio_model",
    "closure_pairs",
    "frame_names",
    "generate_closures",
    "generate_mjcf",
    "generate_urdf",
    "mujoco_state",
    "write_mjcf",
    "write_urdf",
]


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
