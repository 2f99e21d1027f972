"""The forward-kinematics iteration shared by every caller of ``fk_guess``/``fk_newton``.

Callers pass the two functions however they evaluate them (compiled and batched for the
``Robot``, CasADi's VM for the complete model) and decide what a failure means.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

Step = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def newton_fk(
    fk_newton: Step,
    theta: np.ndarray,
    starts: Iterable[np.ndarray],
    *,
    tol: float,
    max_calls: int,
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
