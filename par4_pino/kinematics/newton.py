"""Forward kinematics by Newton's method on eq (1), shared by every model of the package.

Callers pass ``fk_newton`` however they evaluate it (compiled and batched for the
:class:`~par4_pino.Robot`, CasADi's VM for the complete model); failures are reported the
same way everywhere, as :class:`~par4_pino.errors.ForwardKinematicsError`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

from ..errors import ForwardKinematicsError, InvalidInputError
from ..params import RobotParameters
from .modes import first_outside, pose_error
from .symbolic import FK_STEPS_PER_CALL

Step = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]

#: Forward kinematics has converged when every rod length is within this of l [m] (eq 1):
#: four orders above round-off on ~0.5 m lengths, and far below anything the models resolve.
FK_TOLERANCE = 1e-12
#: Calls of ``fk_newton`` (each :data:`FK_STEPS_PER_CALL` Newton steps) before a start is
#: abandoned; Newton from ``fk_guess`` converges in about 8 steps on the workspace.
FK_MAX_CALLS = 12
#: A pose χ given together with θ must satisfy eq (1) to within this rod-length error [m].
#: Looser than :data:`FK_TOLERANCE` so that poses written with ~9 significant digits pass.
CHI_TOLERANCE = 1e-8


def newton_fk(
    fk_newton: Step,
    theta: np.ndarray,
    starts: Iterable[np.ndarray],
    *,
    tol: float = FK_TOLERANCE,
    max_calls: int = FK_MAX_CALLS,
) -> tuple[np.ndarray | None, float, bool]:
    """Iterate ``fk_newton`` (a few Newton steps on eq 1 per call) from each start in turn.

    Args:
        fk_newton: ``(chi, theta) -> (chi_next, err)``, err the rod-length error [m].
        theta: joint angles, (4,) or a batch (N, 4).
        starts: the poses to start from, tried in order until one converges (an iterable,
            so a costly fallback start is computed only when needed).
        tol: convergence when every err ≤ tol [m].
        max_calls: calls of ``fk_newton`` per start.

    Returns:
        (chi, worst err, converged): the last iterate (None if no start was given) and its
        largest error (inf when not finite).
    """
    chi, worst = None, np.inf
    for start in starts:
        chi = start
        for _ in range(max_calls):
            chi, err = fk_newton(chi, theta)
            if not (np.all(np.isfinite(err)) and np.all(np.isfinite(chi))):
                worst = np.inf
                break
            worst = float(np.max(err))
            if worst <= tol:
                return chi, worst, True
    return chi, worst, False


def solve_fk(
    fk_newton: Step,
    theta: np.ndarray,
    starts: Iterable[np.ndarray],
    *,
    rod_violation: Callable[[np.ndarray, np.ndarray], np.ndarray],
    params: RobotParameters | None = None,
    tol: float = FK_TOLERANCE,
    max_calls: int = FK_MAX_CALLS,
) -> np.ndarray:
    """χ of θ (one sample (n,) or a batch (N, n)) by :func:`newton_fk`, or an error.

    Each start is iterated in turn; a start that converges to an assembly other than the
    working one (:mod:`~par4_pino.kinematics.modes`) is abandoned for the next.

    Args:
        fk_newton, theta, starts, tol, max_calls: see :func:`newton_fk`.
        rod_violation: ``(chi, theta) -> |‖C_i − B_i‖ − l|`` per limb [m], (n,) or (N, n),
            to name the worst sample and limb of a failure.
        params: the robot, whose working assembly mode the result must be in (None: not
            checked).

    Raises:
        AssemblyModeError: a start converged, but every converged one outside the working
            mode; names the mode found, the sample, θ and χ.
        InterferenceError: the same, the last converged one in the working mode but outside
            the interference limits (the sub-platforms' gap, the screw's travel).
        ForwardKinematicsError: no start converged; names θ of the worst sample, its
            residual, the limb that misses most and, for a batch, the sample.
        ValueError: an empty batch.
    """
    theta = np.asarray(theta, dtype=float)
    if theta.ndim == 2 and theta.shape[0] == 0:
        raise InvalidInputError(
            f"theta is an empty batch, shape {theta.shape}: give one sample (n,) or a batch "
            "(N, n) with N >= 1"
        )
    wrong = None
    chi, worst, ok = None, np.inf, False
    for start in starts:
        chi, worst, ok = newton_fk(fk_newton, theta, [start], tol=tol, max_calls=max_calls)
        if not ok:
            continue
        outside = None if params is None else first_outside(params, chi)
        if outside is None:
            return chi
        wrong = (chi, worst, outside)
    th = np.atleast_2d(theta)
    if wrong is not None:
        chi, worst, (k, mode) = wrong
        found = np.atleast_2d(chi)[k]
        raise pose_error(params, mode, found, th[k], worst, sample=k if theta.ndim == 2 else None)
    k, limb = 0, None
    if chi is not None and np.all(np.isfinite(chi)):
        with np.errstate(invalid="ignore", over="ignore"):
            miss = np.atleast_2d(rod_violation(chi, theta))
        per = np.where(np.isfinite(miss), miss, np.inf)
        k = int(np.argmax(np.max(per, axis=1)))
        limb = int(np.argmax(per[k])) + 1
        worst = float(per[k, limb - 1])
    raise ForwardKinematicsError(
        th[k],
        worst,
        max_calls * FK_STEPS_PER_CALL,
        limb=limb,
        sample=k if theta.ndim == 2 else None,
    )
