r"""The working assembly mode and the interference limits: which poses are the robot's.

A solution χ of eq (1) is the robot's motion when it is on the working branch (the lower
sub-platform's centre below the base, z < 0, else
:class:`~par4_pino.errors.AssemblyModeError`) and within the interference limits
g_min < Δz0 + pφ < g_max (the robot file's ``[interference]``: else
:class:`~par4_pino.errors.InterferenceError`), i.e. φ within
:attr:`~par4_pino.params.RobotParameters.phi_limits`. Every forward kinematics, the robot's
inverse kinematics, the home pose and a simulation's samples are checked.

The two conditions and where they are checked: docs/theory.md, §Eq (1) (Module notes:
``par4_pino.kinematics.modes``); the limits: docs/parameters.md.
"""

from __future__ import annotations

import numpy as np

from .._checks import real_array
from ..errors import AssemblyModeError, InterferenceError, InvalidInputError
from ..params import RobotParameters

__all__ = [
    "ASSEMBLY_MODES",
    "INTERFERENCES",
    "POSE_CONDITIONS",
    "WORKING_MODE",
    "assembly_mode",
    "describe_mode",
    "first_outside",
    "gaps",
    "mode_codes",
    "pose_codes",
    "pose_error",
]

#: Assembly modes (branches of eq 1) by code: 0 is the working one.
ASSEMBLY_MODES = ("working", "platform above the base")
WORKING_MODE = ASSEMBLY_MODES[0]
#: Interferences by code (2, 3: after the assembly modes in :data:`POSE_CONDITIONS`).
INTERFERENCES = ("sub-platforms too close", "screw beyond its travel")
#: Every condition of a pose by code (:func:`pose_codes`): 0 is the robot's, 1 another
#: assembly mode, 2–3 an interference.
POSE_CONDITIONS = ASSEMBLY_MODES + INTERFERENCES


def gaps(params: RobotParameters, chi) -> np.ndarray:
    """g = Δz0 + pφ, the upper sub-platform's centre above the lower's [m], () or (N,)."""
    c = np.asarray(chi, dtype=float)
    return params.platform.height_offset + params.pitch * c[..., 3]


def pose_codes(params: RobotParameters, chi) -> np.ndarray:
    """Index into :data:`POSE_CONDITIONS` of every pose, () or (N,): 0 the working mode
    within the interference limits, 1 another assembly mode, 2–3 an interference."""
    c = np.asarray(chi, dtype=float)
    g_min, g_max = params.gap_limits
    gap = gaps(params, c)
    code = np.where(gap < g_max, 0, 3)
    code = np.where(gap > g_min, code, 2)
    return np.where(c[..., 2] < 0, code, 1)


#: The name before interference was told apart (kept: other modules and users call it).
mode_codes = pose_codes


def assembly_mode(params: RobotParameters, chi) -> str:
    """The condition of one pose χ (4,): a name of :data:`POSE_CONDITIONS` (``"working"``:
    the working assembly mode within the interference limits)."""
    c = real_array("chi", chi, (4,))
    if c.shape != (4,):
        raise InvalidInputError(f"chi must be one pose (4,), got shape {c.shape}")
    return POSE_CONDITIONS[int(pose_codes(params, c))]


def describe_mode(params: RobotParameters, chi) -> str:
    """The numbers behind the condition of one pose: its height and the sub-platforms' gap
    against the interference limits."""
    c = np.asarray(chi, dtype=float).reshape(4)
    gap = float(gaps(params, c))
    g_min, g_max = params.gap_limits
    lo, hi = params.phi_limits
    return (
        f"z = {c[2]:.6g} m (working: < 0), upper sub-platform {gap:.6g} m above the lower "
        f"(interference limits: {g_min:.4g} < gap < {g_max:.4g} m, interference.min_gap and "
        f"interference.screw_travel; phi = {c[3]:.6g} rad, {lo:.4g} < phi < {hi:.4g} rad)"
    )


def first_outside(params: RobotParameters, chi) -> tuple[int, str] | None:
    """(sample, condition) of the first pose not the robot's (another assembly mode or an
    interference, a name of :data:`POSE_CONDITIONS`), or None if all are. Sample 0 for one
    pose (4,)."""
    codes = np.atleast_1d(pose_codes(params, chi))
    bad = np.flatnonzero(codes)
    if not bad.size:
        return None
    k = int(bad[0])
    return k, POSE_CONDITIONS[int(codes[k])]


def pose_error(
    params: RobotParameters,
    condition: str,
    chi,
    theta,
    residual: float = float("nan"),
    *,
    detail: str = "",
    sample: int | None = None,
    time: float | None = None,
) -> AssemblyModeError | InterferenceError:
    """The error of a pose in ``condition`` (not ``"working"``): :class:`AssemblyModeError`
    for another assembly mode, :class:`InterferenceError` for an interference."""
    extra = detail or describe_mode(params, chi)
    if condition in INTERFERENCES:
        g_min, g_max = params.gap_limits
        return InterferenceError(
            condition,
            chi,
            theta,
            float(gaps(params, np.asarray(chi, dtype=float).reshape(4))),
            (g_min, g_max),
            detail=extra,
            sample=sample,
            time=time,
        )
    return AssemblyModeError(condition, chi, theta, residual, detail=extra, sample=sample)
