r"""The paper's 4-5-6-7 law scaled in time to its shortest feasible duration.

On each leg s = s₀ + d p(σ), σ = t/T, with the 4-5-6-7 polynomial p (§III-C). Then
ṡ = d p'/T, s̈ = d p''/T², and the torques τ = a s̈ + b ṡ² + c are

.. math::
    τ(σ) = A(σ)\,w + c(σ),\qquad A = a\,d\,p'' + b\,d^2 p'^2,\quad w = 1/T^2,

linear in w: the torque rows −τ_max ≤ A w + c ≤ τ_max bound w from above exactly, the speed
rows |θ_s| d p' √w ≤ ω_max bound √w, and the envelope rows ±(A w + c) + κ|θ_s| d p' √w ≤ κ
ω_max are quadratics in y = √w. The shortest duration is 1/y* with y* the first positive
root over every sample, joint and row (no bisection: exact on the samples).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..trajectory import poly4567
from .limits import Limits
from .paths import GeometricPath
from .result import PlanResult, PolynomialPiece, RestPiece, TimeLaw, build_result, prepare
from .topp import path_coefficients

__all__ = ["first_root", "plan_scaled"]


def first_root(alpha, beta, gamma) -> np.ndarray:
    """Smallest y > 0 with α y² + β y + γ = 0 where γ < 0 (the row holds at y = 0); inf
    where the row holds for every y ≥ 0. Elementwise."""
    alpha, beta, gamma = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (alpha, beta, gamma))
    )
    out = np.full(alpha.shape, np.inf)
    lin = np.abs(alpha) <= 1e-300
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(beta > 0, -gamma / beta, np.inf)
        out = np.where(lin, r, out)
        disc = beta**2 - 4 * alpha * gamma
        q = np.sqrt(np.maximum(disc, 0.0))
        # roots (-β ± q)/(2α); with γ < 0: α > 0 gives one positive root (-β + q)/(2α);
        # α < 0 gives positive roots only if β > 0 and disc ≥ 0, the smaller (-β + q)/(2α)
        root = (-beta + q) / (2 * alpha)
        ok = ~lin & ((alpha > 0) | ((beta > 0) & (disc >= 0)))
        out = np.where(ok & (root > 0), root, out)
    return out


def plan_scaled(
    robot: Any,
    path: GeometricPath,
    limits: Limits,
    *,
    model: Any = "complete",
    grid: int = 500,
    check: bool = True,
) -> PlanResult:
    """Every leg of ``path`` on the 4-5-6-7 law, each scaled in time to its shortest
    duration within ``limits`` (judged at max(4001, 8·grid + 1) samples per leg).

    Raises:
        PathError, LimitError: as :func:`~par4_pino.planning.topp.plan_topp`.
    """
    grid = prepare(robot, path, limits, model=model, grid=grid, check=check)
    t0 = time.perf_counter()
    n = max(4001, 8 * int(grid) + 1)
    sigma = np.linspace(0.0, 1.0, n)
    p, dp, ddp, _ = poly4567(sigma)
    pieces = []
    for a, b in path.legs:
        d = b - a
        coef = path_coefficients(robot, model, path, np.clip(a + d * p, 0.0, 1.0))
        limits.check_gravity(coef.s, coef.c)
        A = coef.a * (d * ddp)[:, None] + coef.b * ((d * dp) ** 2)[:, None]
        beta_w = np.abs(coef.theta_s) * (d * dp)[:, None]  # |θ̇| = beta_w · y
        tq = limits.torque
        ys = [first_root(A, 0.0, coef.c - tq), first_root(-A, 0.0, -coef.c - tq)]
        ys.append(first_root(0.0, beta_w, -limits.speed))
        if limits.knee_speed is not None:
            kw = limits.slope * beta_w
            top = limits.slope * limits.speed
            ys += [first_root(A, kw, coef.c - top), first_root(-A, kw, -coef.c - top)]
        y = min(float(np.min(v)) for v in ys)
        pieces.append(PolynomialPiece(a, b, 1.0 / y, samples=int(grid) + 1))
        if path.dwell > 0:
            pieces.append(RestPiece(b, path.dwell))
    solve = time.perf_counter() - t0
    settings = {
        "grid": int(grid),
        "samples_per_leg": n,
        "law": "4-5-6-7 polynomial per leg, scaled in time",
        "limits": limits.describe(),
        "path": path.describe(),
    }
    return build_result(
        robot,
        path,
        TimeLaw(tuple(pieces)),
        limits,
        model=model,
        method="scaled",
        solve_time=solve,
        settings=settings,
    )
