"""Kinematics (paper §III-A, eqs 1–12) as CasADi expressions, forward kinematics by Newton,
the working assembly mode, and the RK4 step on the loops shared by every model's plant."""

from .integrate import rk4_step
from .modes import ASSEMBLY_MODES, WORKING_MODE, assembly_mode, describe_mode, mode_codes
from .newton import CHI_TOLERANCE, FK_MAX_CALLS, FK_TOLERANCE, newton_fk, solve_fk
from .symbolic import FK_STEPS_PER_CALL, KinematicModel, LimbPoints, make_function

__all__ = [
    "ASSEMBLY_MODES",
    "CHI_TOLERANCE",
    "FK_MAX_CALLS",
    "FK_STEPS_PER_CALL",
    "FK_TOLERANCE",
    "KinematicModel",
    "LimbPoints",
    "WORKING_MODE",
    "assembly_mode",
    "describe_mode",
    "make_function",
    "mode_codes",
    "newton_fk",
    "rk4_step",
    "solve_fk",
]
