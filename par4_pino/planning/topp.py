r"""Time-optimal parameterisation of a fixed path (TOPP) under joint torque, speed and the
torque-speed envelope, two independent ways.

With x = ṡ² and u = s̈ on a grid of each leg, the torques are linear in (u, x) (eq 22, or
the exact closed chain): τ(s) = a(s) u + b(s) x + c(s), computed in one batched call of the
model's ``terms``. :func:`topp_ra` feeds them to TOPP-RA (``toppra``), the envelope through
a tangent of √x re-solved until the cycle time settles; :func:`topp_nlp` solves the convex
program of Verscheure et al. (2009) by IPOPT, with the torques at the ends and the midpoint
of every interval and the envelope exactly.

The coefficients, both methods and how they differ: docs/cycle-time.md, §Three ways to time
a fixed path (Module notes: ``par4_pino.planning.topp``).
"""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..errors import InvalidInputError
from .errors import InfeasiblePlanError
from .limits import Limits
from .paths import GeometricPath, JointPath, finite_curvature, path_grid
from .result import GridPiece, PlanResult, RestPiece, TimeLaw, build_result, prepare

__all__ = ["PathCoefficients", "path_coefficients", "plan_topp", "topp_nlp", "topp_ra"]


@dataclass(frozen=True)
class PathCoefficients(JointPath):
    """τ = a u + b x + c along a grid of the :class:`~.paths.JointPath` it came from
    (χ_ss 0 where unbounded, only at stops); arrays (N,) or (N, n).

    Attributes:
        a, b, c: [N m] coefficients.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray

    def speed_bound(self, limits: Limits) -> np.ndarray:
        """The largest x = ṡ² the speed limit allows at each grid point (N,) (inf where the
        joints do not move with s)."""
        with np.errstate(divide="ignore"):
            return np.min((limits.speed / np.abs(self.theta_s)) ** 2, axis=1)


def path_coefficients(robot: Any, model: Any, path: GeometricPath, s) -> PathCoefficients:
    """The torque coefficients a, b, c at ``s``: one batched joint-motion call (θ, θ_s,
    θ_ss by the chain rule through J, eqs 5 and 18, with s as time) and one batched call of
    the model's ``terms`` (M, C(θ, θ_s)θ_s, G; every model of the protocol has it)."""
    s = np.asarray(s, dtype=float)
    chi, chi_s = path(s, 0), path(s, 1)
    chi_ss = finite_curvature(path, s, path(s, 2))
    th, th_s, th_ss, _ = robot._eval("joint_motion", chi, chi_s, chi_ss)
    M, cd, g = (np.asarray(v) for v in robot.model(model).terms(th, th_s, chi=chi))
    a = np.einsum("kij,kj->ki", M, th_s)
    b = np.einsum("kij,kj->ki", M, th_ss) + cd
    return PathCoefficients(s, chi, chi_s, chi_ss, th, th_s, th_ss, a, b, g)


# ------------------------------------------------------------------------------ TOPP-RA
def _rows(coef: PathCoefficients, limits: Limits, xbar: np.ndarray | None):
    """(A, B, C, F, g): v = A u + B x + C, F v ≤ g: the torque rows ±τ ≤ τ_peak and, with
    a knee, the envelope rows ±τ + κ|θ_s|√x ≤ κ ω_max with √x replaced by its tangent at x̄
    (√x ≤ (x + x̄)/(2√x̄): conservative, exact at x = x̄)."""
    n = limits.n
    a, b, c = coef.a, coef.b, coef.c
    F = [np.eye(n), -np.eye(n)]
    g = [limits.torque, limits.torque]
    A, B, C = [a], [b], [c]
    if limits.knee_speed is not None and xbar is not None:
        root = np.sqrt(np.maximum(xbar, 0.0))[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            e = np.where(root > 0, limits.slope * np.abs(coef.theta_s) / (2 * root), 0.0)
        f = limits.slope * np.abs(coef.theta_s) * root / 2
        A += [a, -a]
        B += [b + e, -b + e]
        C += [c + f, -c + f]
        z = np.zeros((n, n))
        F = [np.block([[f_, z, z]]) for f_ in F] + [
            np.block([[z, np.eye(n), z]]),
            np.block([[z, z, np.eye(n)]]),
        ]
        g += [limits.slope * limits.speed] * 2
    return np.hstack(A), np.hstack(B), np.hstack(C), np.vstack(F), np.concatenate(g)


def _toppra_constraint(
    coef: PathCoefficients,
    mid: PathCoefficients | None,
    limits: Limits,
    xbar: np.ndarray | None,
):
    """A toppra canonical linear constraint holding our coefficients: the rows at both ends
    of every interval (toppra's interpolation scheme) and, given ``mid``, at its midpoint
    (x_mid = x_k + Δs_k u_k, so the rows stay linear in the stage's (u_k, x_k)); x within
    the speed bound at the grid and the midpoints."""
    from toppra.constraint import DiscretizationType, LinearConstraint
    from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

    A, B, C, F, g = _rows(coef, limits, xbar)
    A, B, C, F, g, _, _ = canlinear_colloc_to_interpolate(
        A, B, C, F, g, None, None, coef.s, identical=True
    )
    xmax = np.minimum(coef.speed_bound(limits), 1e12)
    if mid is not None:
        xm = None if xbar is None else 0.5 * (xbar[1:] + xbar[:-1])
        Am, Bm, Cm, Fm, gm = _rows(mid, limits, xm)
        ds = np.diff(coef.s)[:, None]
        Am, Bm, Cm = (np.vstack([v, v[-1:]]) for v in (Am + ds * Bm, Bm, Cm))
        Am[-1], Bm[-1], Cm[-1] = A[-1, : Am.shape[1]], B[-1, : Am.shape[1]], C[-1, : Am.shape[1]]
        A, B, C = np.hstack([A, Am]), np.hstack([B, Bm]), np.hstack([C, Cm])
        F = np.block(
            [[F, np.zeros((F.shape[0], Fm.shape[1]))], [np.zeros((Fm.shape[0], F.shape[1])), Fm]]
        )
        g = np.concatenate([g, gm])
        # the speed at the midpoint, (x_k + Δs_k u_k)/x_max ≤ 1: one more row of the stage
        xm_max = np.append(np.minimum(mid.speed_bound(limits), 1e12), 1e12)[:, None]
        A = np.hstack([A, np.append(ds[:, 0], 0.0)[:, None] / xm_max])
        B = np.hstack([B, 1.0 / xm_max])
        C = np.hstack([C, np.zeros_like(xm_max)])
        F = np.block([[F, np.zeros((F.shape[0], 1))], [np.zeros((1, F.shape[1])), np.ones((1, 1))]])
        g = np.append(g, 1.0)
    xb = np.column_stack([np.zeros(coef.s.size), xmax])

    class _Torque(LinearConstraint):
        def __init__(self):
            super().__init__()
            self.identical = True
            self.discretization_type = DiscretizationType.Interpolation

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            return A, B, C, F, g, None, xb  # toppra's order: ..., ubound, xbound

    return [_Torque()]


def _toppra_path(s0: float, s1: float):
    from toppra.interpolator import AbstractGeometricPath

    class _Grid(AbstractGeometricPath):  # the coefficients are precomputed: no evaluation
        def __call__(self, path_positions, order=0):  # pragma: no cover - never called
            raise NotImplementedError("par4_pino precomputes the constraint coefficients")

        @property
        def dof(self):
            return 4

        @property
        def path_interval(self):
            return np.array([s0, s1])

    return _Grid()


def _duration(s: np.ndarray, x: np.ndarray) -> float:
    sd = np.sqrt(np.maximum(x, 0))
    with np.errstate(divide="ignore"):
        return float(np.sum(2 * np.diff(s) / (sd[1:] + sd[:-1])))


def topp_ra(
    coef: PathCoefficients,
    limits: Limits,
    mid: PathCoefficients | None = None,
    *,
    max_iter: int = 30,
) -> np.ndarray:
    """x = ṡ² at the grid, time-optimal by TOPP-RA (ṡ = 0 at both ends); the limits at
    both ends of every interval, and at its midpoint given ``mid`` (the coefficients at the
    midpoints).

    Raises:
        InfeasiblePlanError: TOPP-RA finds no controllable set (the limits cannot hold the
            path), or the envelope iteration does not settle.
    """
    import toppra.algorithm as algo

    xbar = None
    prev = np.inf
    rounds = max_iter if limits.knee_speed is not None else 1
    for _ in range(rounds):
        inst = algo.TOPPRA(
            _toppra_constraint(coef, mid, limits, xbar),
            _toppra_path(coef.s[0], coef.s[-1]),
            gridpoints=coef.s,
            solver_wrapper="seidel",
        )
        _, sd, _ = inst.compute_parameterization(0.0, 0.0)
        if sd is None or not np.isfinite(sd).all() or not (sd[1:-1] > 0).all():
            raise InfeasiblePlanError(
                f"TOPP-RA finds no time law on s in [{coef.s[0]:g}, {coef.s[-1]:g}] within the "
                f"limits ({inst.problem_data.return_code})"
            )
        x = sd**2
        T = _duration(coef.s, x)
        if rounds == 1 or abs(prev - T) <= 1e-9 * T:
            return x
        prev, xbar = T, x
    raise InfeasiblePlanError(f"the envelope iteration did not settle ({max_iter} rounds)")


# ------------------------------------------------------------------------------ NLP (ours)
def topp_nlp(
    coef: PathCoefficients,
    mid: PathCoefficients,
    limits: Limits,
    *,
    x0: np.ndarray | None = None,
    tol: float = 1e-9,
) -> np.ndarray:
    """x = ṡ² at the grid, time-optimal by the convex program in x (IPOPT), torques at both
    ends and the midpoint of each interval (``mid``: the coefficients at the midpoints).

    Raises:
        InfeasiblePlanError: IPOPT does not converge (its status named).
    """
    import casadi as ca

    s = coef.s
    N = s.size - 1
    ds = np.diff(s)
    X = ca.SX.sym("x", N - 1)
    xf = ca.vertcat(0, X, 0)
    xl, xr = xf[:-1], xf[1:]
    u = (xr - xl) / (2 * ds)
    xm = 0.5 * (xl + xr)
    rows, lo, hi = [], [], []
    slope = limits.slope
    for cf, k, xx in ((coef, slice(0, N), xl), (coef, slice(1, N + 1), xr), (mid, slice(0, N), xm)):
        for j in range(limits.n):
            tau = cf.a[k, j] * u + cf.b[k, j] * xx + cf.c[k, j]
            rows.append(tau)
            lo.append(np.full(N, -limits.torque[j]))
            hi.append(np.full(N, limits.torque[j]))
            if limits.knee_speed is not None:
                w = slope[j] * np.abs(cf.theta_s[k, j]) * ca.sqrt(xx + 1e-300)
                for sign in (1, -1):
                    rows.append(sign * tau + w)
                    lo.append(np.full(N, -np.inf))
                    hi.append(np.full(N, slope[j] * limits.speed[j]))
    # speeds at the midpoints: x_mid ≤ bound_mid, linear
    rows.append(xm)
    lo.append(np.zeros(N))
    hi.append(np.minimum(mid.speed_bound(limits), 1e12))
    f = ca.sum1(2 * ds / (ca.sqrt(xl + 1e-300) + ca.sqrt(xr + 1e-300)))
    solver = ca.nlpsol(
        "topp_nlp",
        "ipopt",
        {"x": X, "f": f, "g": ca.vertcat(*rows)},
        {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.tol": tol,
            "ipopt.max_iter": 3000,
        },
    )
    start = np.full(N - 1, 1.0) if x0 is None else np.asarray(x0, dtype=float)[1:-1]
    sol = solver(
        x0=np.minimum(start, 0.5 * np.minimum(coef.speed_bound(limits)[1:-1], 1e12)),
        lbx=np.zeros(N - 1),
        ubx=np.minimum(coef.speed_bound(limits)[1:-1], 1e12),
        lbg=np.concatenate(lo),
        ubg=np.concatenate(hi),
    )
    stats = solver.stats()
    if not stats["success"]:
        raise InfeasiblePlanError(
            f"IPOPT found no time law on s in [{s[0]:g}, {s[-1]:g}] within the limits "
            f"({stats['return_status']})"
        )
    return np.concatenate([[0.0], np.asarray(sol["x"]).ravel(), [0.0]])


# ------------------------------------------------------------------------------ planner
def plan_topp(
    robot: Any,
    path: GeometricPath,
    limits: Limits,
    *,
    model: Any = "complete",
    grid: int = 500,
    solver: str = "toppra",
    midpoints: bool = True,
    certify: bool = True,
    check: bool = True,
) -> PlanResult:
    """The time-optimal law on ``path`` (each leg from rest to rest, then its dwell).

    Args:
        robot: the robot (its joint motion and ``model(model)``).
        path: the path (checked first by :func:`check_path` unless ``check`` is False).
        limits: the limits.
        model: a name of the robot's models (the exact closed chain by default) or a model
            object.
        grid: intervals over the whole path (shared among legs by their length in s).
        solver: "toppra" (TOPP-RA) or "ipopt" (our convex program).
        midpoints: TOPP-RA also holds the limits at the midpoint of every interval (as
            the IPOPT program always does); False: toppra's own interpolation scheme (both
            ends only).
        certify: check the law at CHECK_REFINE − 1 points inside every interval (x linear
            in s there, as the law has it) and, where |τ| exceeds its limit by more than
            CERTIFY_TOLERANCE, re-solve the leg with the peak torque divided by the excess
            (at most CERTIFY_ROUNDS times; the factors go to ``settings``).

    Raises:
        PathError: the path cannot be followed (see :func:`check_path`).
        LimitError: gravity alone exceeds the usable torque on the path.
        InfeasiblePlanError: no law within the limits.
    """
    if solver not in ("toppra", "ipopt"):
        raise InvalidInputError(f"TOPP solver must be 'toppra' or 'ipopt', got {solver!r}")
    grid = prepare(robot, path, limits, model=model, grid=grid, check=check)
    importlib.import_module("toppra.algorithm" if solver == "toppra" else "casadi")
    t0 = time.perf_counter()
    s_all = path_grid(path, grid)
    coef_all = path_coefficients(robot, model, path, s_all)
    limits.check_gravity(s_all, coef_all.c)
    mids = path_coefficients(robot, model, path, 0.5 * (s_all[1:] + s_all[:-1]))
    sub = np.arange(1, CHECK_REFINE) / CHECK_REFINE  # interior points of every interval
    fine = None
    if certify:
        s_fine = (s_all[:-1, None] + np.diff(s_all)[:, None] * sub[None, :]).ravel()
        fine = path_coefficients(robot, model, path, s_fine)
    pieces, tightened = [], []
    for a, b in path.legs:
        k = np.flatnonzero((s_all >= a - 1e-15) & (s_all <= b + 1e-15))
        coef = _subset(coef_all, k)
        lim, factor = limits, 1.0
        for _ in range(CERTIFY_ROUNDS):
            if solver == "toppra":
                x = topp_ra(coef, lim, _subset(mids, k[:-1]) if midpoints else None)
            else:
                x = topp_nlp(coef, _subset(mids, k[:-1]), lim)
            if fine is None:
                break
            rows = (k[:-1, None] * (CHECK_REFINE - 1) + np.arange(CHECK_REFINE - 1)).ravel()
            worst = _fine_usage(coef, x, _subset(fine, rows), sub, limits)
            if worst <= 1 + CERTIFY_TOLERANCE:
                break
            factor *= worst * (1 + CERTIFY_TOLERANCE)
            lim = replace(limits, peak_torque=limits.peak_torque / factor)
        else:
            raise InfeasiblePlanError(
                f"the plan on s in [{a:g}, {b:g}] still exceeds its torque limit between grid "
                f"points by {worst - 1:.2g} after {CERTIFY_ROUNDS} rounds: use a finer grid"
            )
        tightened.append(factor)
        pieces.append(GridPiece(coef.s, x))
        if path.dwell > 0:
            pieces.append(RestPiece(b, path.dwell))
    solve = time.perf_counter() - t0
    settings = {
        "grid": int(grid),
        "solver": solver,
        "discretisation": "limits at both ends of each interval"
        + (" and its midpoint" if solver == "ipopt" or midpoints else " (toppra interpolation)"),
        "limits": limits.describe(),
        "path": path.describe(),
        "certified": bool(certify),
        "torque_tightening": tightened,
    }
    method = "topp" if solver == "toppra" else "topp-ipopt"
    return build_result(
        robot,
        path,
        TimeLaw(tuple(pieces)),
        limits,
        model=model,
        method=method,
        solve_time=solve,
        settings=settings,
        tightening=tightened,
    )


#: Points per interval at which ``certify`` checks a law (10: the issue's 10x resampling).
CHECK_REFINE = 10
#: Relative excess of |τ| over its limit that ``certify`` accepts between grid points.
CERTIFY_TOLERANCE = 1e-4
CERTIFY_ROUNDS = 4


def _fine_usage(coef, x, fine, sub, limits: Limits) -> float:
    """Largest |τ|/limit inside the intervals of the law x on grid ``coef``: at the points
    s_k + j Δs_k/R (``sub`` = j/R) where the law has x = x_k + 2 u_k (s − s_k)."""
    ds = np.diff(coef.s)
    u = np.diff(x) / (2 * ds)
    xs = (x[:-1, None] + 2 * u[:, None] * ds[:, None] * sub[None, :]).ravel()
    us = np.repeat(u, sub.size)
    tau = fine.a * us[:, None] + fine.b * xs[:, None] + fine.c
    dth = fine.theta_s * np.sqrt(np.maximum(xs, 0.0))[:, None]
    dth = np.minimum(np.abs(dth), limits.speed)  # the torque rows (speeds are rows of their own)
    return float(limits.usage(dth, tau)[0].max())


def _subset(coef: PathCoefficients, k: np.ndarray) -> PathCoefficients:
    return PathCoefficients(*(getattr(coef, f)[k] for f in PathCoefficients.__dataclass_fields__))
