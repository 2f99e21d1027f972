"""Kinematics (paper §III-A, eqs 1–12) as CasADi expressions, forward kinematics by Newton,
the working assembly mode and the interference limits, the joints' physical senses, and the
RK4 step on the loops shared by every model's plant."""

from .integrate import rk4_step
from .modes import (
    ASSEMBLY_MODES,
    INTERFERENCES,
    POSE_CONDITIONS,
    WORKING_MODE,
    assembly_mode,
    describe_mode,
    gaps,
    mode_codes,
    pose_codes,
)
from .newton import CHI_TOLERANCE, FK_MAX_CALLS, FK_TOLERANCE, newton_fk, solve_fk
from .senses import INITIAL_ERROR_CONVENTIONS, SenseError, initial_offsets, joint_senses
from .symbolic import FK_STEPS_PER_CALL, KinematicModel, LimbPoints, make_function

__all__ = [
    "ASSEMBLY_MODES",
    "CHI_TOLERANCE",
    "FK_MAX_CALLS",
    "FK_STEPS_PER_CALL",
    "FK_TOLERANCE",
    "INITIAL_ERROR_CONVENTIONS",
    "INTERFERENCES",
    "KinematicModel",
    "LimbPoints",
    "POSE_CONDITIONS",
    "SenseError",
    "WORKING_MODE",
    "assembly_mode",
    "describe_mode",
    "gaps",
    "initial_offsets",
    "joint_senses",
    "make_function",
    "mode_codes",
    "newton_fk",
    "pose_codes",
    "rk4_step",
    "solve_fk",
]
