"""Kinematics (paper §III-A, eqs 1–12) as CasADi expressions."""

from .newton import newton_fk
from .symbolic import FK_STEPS_PER_CALL, KinematicModel, LimbPoints, make_function

__all__ = ["FK_STEPS_PER_CALL", "KinematicModel", "LimbPoints", "make_function", "newton_fk"]
