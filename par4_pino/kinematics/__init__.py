"""Kinematics (paper §III-A, eqs 1–12) as CasADi expressions, forward kinematics by Newton,
and the RK4 step on the loops shared by every model's plant."""

from .integrate import rk4_step
from .newton import CHI_TOLERANCE, FK_MAX_CALLS, FK_TOLERANCE, newton_fk, solve_fk
from .symbolic import FK_STEPS_PER_CALL, KinematicModel, LimbPoints, make_function

__all__ = [
    "CHI_TOLERANCE",
    "FK_MAX_CALLS",
    "FK_STEPS_PER_CALL",
    "FK_TOLERANCE",
    "KinematicModel",
    "LimbPoints",
    "make_function",
    "newton_fk",
    "rk4_step",
    "solve_fk",
]
