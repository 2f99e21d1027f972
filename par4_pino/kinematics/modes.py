r"""The working assembly mode: which solutions of eq (1) are the robot's.

For one θ, eq (1) (four rod lengths) has several solutions χ, the assembly modes; Newton's
method converges to the one nearest its start. Only one family is the robot as built, the
**working mode**, defined on χ = (x, y, z, φ) alone:

1. the platform hangs below the base: the lower sub-platform's centre has z < 0 (else
   ``"platform above the base"``);
2. the upper sub-platform's centre is above the lower's, g = Δz0 + pφ > g_min = Δz0/100
   (else ``"sub-platforms inverted"``: they touch or cross);
3. the screw stays within its documented travel, g < g_max = l, one rod length (else
   ``"screw beyond its travel"``; the paper gives no travel, and φ of tens of radians does
   occur: the paper's 0.2 rad initial error starts the default cycle at φ ≈ 21.8 rad).

Conditions 2–3 are φ_min < φ < φ_max with (φ_min, φ_max) =
:attr:`~par4_pino.params.RobotParameters.phi_limits` (−7.78 to 78.5 rad for the default
robot). Every forward kinematics of the package checks the mode of its result
(:func:`~par4_pino.kinematics.solve_fk`), the :class:`~par4_pino.Robot`'s inverse kinematics
that of the pose it is given, and :func:`~par4_pino.params.load_robot` that of the home pose.
"""

from __future__ import annotations

import numpy as np

from ..params import RobotParameters

#: Assembly modes by code: 0 is the working one, the others say which condition fails.
ASSEMBLY_MODES = (
    "working",
    "platform above the base",
    "sub-platforms inverted",
    "screw beyond its travel",
)
WORKING_MODE = ASSEMBLY_MODES[0]


def mode_codes(params: RobotParameters, chi) -> np.ndarray:
    """Index into :data:`ASSEMBLY_MODES` of every pose, () or (N,) (0: the working mode)."""
    c = np.asarray(chi, dtype=float)
    g_min, g_max = params.gap_limits
    gap = params.platform.height_offset + params.pitch * c[..., 3]
    code = np.where(gap < g_max, 0, 3)
    code = np.where(gap > g_min, code, 2)
    return np.where(c[..., 2] < 0, code, 1)


def assembly_mode(params: RobotParameters, chi) -> str:
    """The assembly mode of one pose χ (4,): a name of :data:`ASSEMBLY_MODES`."""
    return ASSEMBLY_MODES[int(mode_codes(params, np.asarray(chi, dtype=float).reshape(4)))]


def describe_mode(params: RobotParameters, chi) -> str:
    """The numbers behind the mode of one pose: its height and the sub-platforms' gap."""
    c = np.asarray(chi, dtype=float).reshape(4)
    gap = params.platform.height_offset + params.pitch * c[3]
    lo, hi = params.phi_limits
    return (
        f"z = {c[2]:.6g} m (working: < 0), upper sub-platform {gap:.6g} m above the lower "
        f"(phi = {c[3]:.6g} rad; working: {lo:.4g} < phi < {hi:.4g} rad)"
    )


def first_outside(params: RobotParameters, chi) -> tuple[int, str] | None:
    """(sample, mode) of the first pose not in the working mode, or None if all are.

    The sample is 0 for one pose (4,).
    """
    codes = np.atleast_1d(mode_codes(params, chi))
    bad = np.flatnonzero(codes)
    if not bad.size:
        return None
    k = int(bad[0])
    return k, ASSEMBLY_MODES[int(codes[k])]
