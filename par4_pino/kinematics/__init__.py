"""Kinematics (paper §III-A, eqs 1–12) as CasADi expressions."""

from .symbolic import FK_STEPS_PER_CALL, KinematicModel, LimbPoints, make_function

__all__ = ["FK_STEPS_PER_CALL", "KinematicModel", "LimbPoints", "make_function"]
