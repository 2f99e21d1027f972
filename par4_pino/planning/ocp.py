r"""Free-path minimum-time optimal control (issue 20, item 4) on the exact closed chain.

Here the curve itself is free between pick and place; only the obstacle (:class:`Gate`) and
the limits constrain it. Per leg, in normalised time on K intervals: the task pose χ and its
σ-derivatives, and the duration T; the joints follow by the closed-form IK (eq 1 holds at
every node). Hermite–Simpson collocation of χ'' = u; the exact model's inverse dynamics at
every node (:mod:`._ocp_model`); torque, speed, torque-speed envelope, workspace and gate
constraints; objective Σ T, or ∫τᵀτ dt at a fixed cycle time (and optionally a bound on the
RMS torque). An infeasible problem is one :class:`OcpInfeasibleError` naming the limit family
and joint that must give.

The transcription and the constraints: docs/cycle-time.md (Module notes:
``par4_pino.planning.ocp``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._checks import positive_number, whole_number
from ..errors import InvalidInputError, InvalidTypeError
from .errors import OcpInfeasibleError
from .limits import Limits
from .paths import GeometricPath
from .result import BINDING_TOLERANCE, GridPiece, PlanResult, RestPiece, TimeLaw, build_result

__all__ = [
    "DEFAULT_NODES",
    "FreePath",
    "Gate",
    "OcpInfeasibleError",
    "solve_ocp",
]

#: Collocation intervals per leg.
DEFAULT_NODES = 40
#: IPOPT's tolerance (scaled NLP error).
IPOPT_TOL = 1e-8
#: Rounds of constraint refinement between the nodes, and the check's fractions of an
#: interval (1/10 … 9/10: the 10x finer grid).
MAX_REFINE = 4
REFINE_FRACTIONS = 10
#: A limit exceeded by more than this (relative) between nodes gets a constraint there.
REFINE_TOLERANCE = 5e-4
#: The gate undercut by more than this between nodes gets a constraint there [m].
GATE_TOLERANCE = 1e-7
#: Clearance under which the gate counts as touched [m].
GATE_TOUCH = 1e-6


# ------------------------------------------------------------------------------------ gate
@dataclass(frozen=True)
class Gate:
    r"""The obstacle between pick and place, a keep-out region (a wall across the stroke):

    .. math::
        z ≥ z_0 + h\,g(ξ),\quad ξ = (p_{xy} − c)·e,\quad
        g = 1 \ (|ξ| ≤ a),\ \tfrac12\bigl(1 + \cos\tfrac{π(|ξ| − a)}{w}\bigr)\ (a < |ξ| < a + w),
        \ 0 \text{ beyond},

    with e the unit stroke direction (pick → place, in xy), c the mid-stroke point: a block
    of height h over the middle span 2a with cosine shoulders of width w (C¹, so IPOPT's
    derivatives exist everywhere).

    Attributes:
        centre: c (x, y) [m]. direction: e (x, y) (unit). z0: base height [m] (the higher
        stop). height: h [m]. half_span: a [m]. shoulder: w [m] (> 0).
    """

    centre: tuple[float, float]
    direction: tuple[float, float]
    z0: float
    height: float
    half_span: float
    shoulder: float

    def __post_init__(self) -> None:
        for name in ("z0", "height", "half_span", "shoulder"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or (name != "z0" and v < 0) or (name == "shoulder" and v <= 0):
                raise InvalidInputError(
                    f"gate {name} must be finite (and >= 0; shoulder > 0), got {v!r}"
                )
            object.__setattr__(self, name, v)
        e = np.asarray(self.direction, dtype=float)
        if e.shape != (2,) or not np.isfinite(e).all() or np.linalg.norm(e) == 0:
            raise InvalidInputError(
                f"gate direction must be a non-zero (x, y), got {self.direction!r}"
            )
        object.__setattr__(self, "direction", tuple(float(v) for v in e / np.linalg.norm(e)))
        object.__setattr__(self, "centre", tuple(float(v) for v in self.centre))

    def _xi(self, x, y):
        return (x - self.centre[0]) * self.direction[0] + (y - self.centre[1]) * self.direction[1]

    def top(self, chi) -> np.ndarray:
        """The obstacle's top z₀ + h g(ξ) under each pose, (N,) [m]."""
        c = np.atleast_2d(np.asarray(chi, dtype=float))
        r = np.abs(self._xi(c[:, 0], c[:, 1])) - self.half_span
        g = np.where(
            r <= 0,
            1.0,
            np.where(
                r >= self.shoulder,
                0.0,
                0.5 * (1 + np.cos(np.pi * np.clip(r, 0, None) / self.shoulder)),
            ),
        )
        return self.z0 + self.height * g

    def clearance(self, chi) -> np.ndarray:
        """z − top: ≥ 0 clears the obstacle, (N,) [m]."""
        c = np.atleast_2d(np.asarray(chi, dtype=float))
        return c[:, 2] - self.top(c)

    def clearance_expr(self, chi: ca.MX) -> ca.MX:
        """:meth:`clearance` of one pose as a CasADi expression."""
        r = ca.fabs(self._xi(chi[0], chi[1])) - self.half_span
        ramp = 0.5 * (1 + ca.cos(np.pi * ca.fmin(ca.fmax(r, 0), self.shoulder) / self.shoulder))
        g = ca.if_else(r <= 0, 1.0, ramp)
        return chi[2] - (self.z0 + self.height * g)

    @classmethod
    def from_path(cls, path: GeometricPath, n: int = 4001) -> Gate | None:
        """The largest gate of this shape that ``path`` clears, of the path's lift height:
        h = max z − z₀ on the first leg, a = the half-span over which the path is at full
        height, w the widest shoulder (bisection) the path still clears. None for a path
        that never rises above its stops. So the fixed path is feasible for the OCP and the
        two answer the same question (same obstacle)."""
        a0, b0 = path.legs[0]
        s = np.linspace(a0, b0, n)
        chi = path(s)
        pick, place = chi[0], chi[-1]
        d = place[:2] - pick[:2]
        length = float(np.linalg.norm(d))
        z0 = float(max(pick[2], place[2]))
        height = float(chi[:, 2].max() - z0)
        if length == 0 or height <= 1e-9:
            return None
        e = d / length
        c = 0.5 * (pick[:2] + place[:2])
        xi = (chi[:, :2] - c) @ e
        full = chi[:, 2] >= z0 + height * (1 - 1e-9)
        a = 0.0
        order = np.argsort(np.abs(xi))
        for k in order:  # widen the plateau while the path stays at full height
            if not full[k]:
                break
            a = float(abs(xi[k]))
        lo, hi = 0.0, max(0.5 * length - a, 1e-9)

        def clears(w: float) -> bool:
            g = cls((c[0], c[1]), (e[0], e[1]), z0, height, a, w)
            return bool((g.clearance(chi) >= -1e-9).all())

        for _ in range(50):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if clears(mid) else (lo, mid)
        if lo <= 0:
            return None
        return cls((c[0], c[1]), (e[0], e[1]), z0, height, a, lo)

    def describe(self) -> dict[str, Any]:
        """Plain data (for summaries) [m]."""
        return {
            "shape": "block with cosine shoulders (keep-out: z >= z0 + height g(xi))",
            "centre": list(self.centre),
            "direction": list(self.direction),
            "z0": self.z0,
            "height": self.height,
            "half_span": self.half_span,
            "shoulder": self.shoulder,
        }


# ------------------------------------------------------------------------------- free path
class FreePath(GeometricPath):
    """The OCP's path: per leg, the collocation's piecewise-cubic χ(σ) (σ = normalised leg
    time), laid on s ∈ [0, 1] with the base path's stops. χ_s = (dχ/dσ)/Δs, χ_ss =
    (d²χ/dσ²)/Δs² (Δs the leg's share of s), so a law with ṡ = Δs/T_leg reproduces the
    optimum's motion exactly."""

    name = "ocp"

    def __init__(self, base: GeometricPath, legs: list[tuple[np.ndarray, np.ndarray, np.ndarray]]):
        self.stops = tuple(base.stops)
        self.dwell = float(base.dwell)
        self.base_name = base.name
        self._legs = [tuple(np.asarray(a, dtype=float) for a in leg) for leg in legs]

    def _evaluate(self, s: np.ndarray, order: int) -> np.ndarray:
        out = np.zeros((s.size, 4))
        bounds = self.stops
        j_all = np.clip(np.searchsorted(bounds, s, side="right") - 1, 0, len(self._legs) - 1)
        for j, (X, Xp, Xpp) in enumerate(self._legs):
            m = j_all == j
            if not m.any():
                continue
            a, b = bounds[j], bounds[j + 1]
            K = X.shape[0] - 1
            sig = np.clip((s[m] - a) / (b - a), 0.0, 1.0)
            k = np.minimum((sig * K).astype(int), K - 1)
            d = 1.0 / K
            tau = (sig - k * d)[:, None]
            jerk = (Xpp[k + 1] - Xpp[k]) / d
            if order == 0:
                v = X[k] + Xp[k] * tau + Xpp[k] * tau**2 / 2 + jerk * tau**3 / 6
            elif order == 1:
                v = (Xp[k] + Xpp[k] * tau + jerk * tau**2 / 2) / (b - a)
            else:
                v = (Xpp[k] + jerk * tau) / (b - a) ** 2
            out[m] = v
        return out

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "base": self.base_name,
            "stops": list(self.stops),
            "dwell": self.dwell,
            "nodes": [leg[0].shape[0] - 1 for leg in self._legs],
        }


# ------------------------------------------------------------------------------- problem
@dataclass
class _Leg:
    X: Any
    Xp: Any
    Xpp: Any
    T: Any
    tau: Any
    dtheta: Any
    g_tau: list
    g_env: list
    g_gate: Any
    gate_sigma: Any = None


def _pose_at_stops(path: GeometricPath) -> np.ndarray:
    return path(np.asarray(path.stops, dtype=float))


def _limits_vectors(limits: Limits) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    tau_lim = np.asarray(limits.torque, dtype=float)
    w_lim = np.asarray(limits.speed, dtype=float)
    slope = None if limits.knee_speed is None else np.asarray(limits.slope, dtype=float)
    return tau_lim, w_lim, slope


class _Problem:
    """One NLP over every leg (objective time or energy), with optional elastic slacks."""

    def __init__(
        self,
        robot: Any,
        path: GeometricPath,
        limits: Limits,
        gate: Gate | None,
        nodes: int,
        model: str,
        *,
        objective: str = "time",
        fixed_time: float | None = None,
        rms_limit: np.ndarray | None = None,
        elastic: bool = False,
    ):
        self.robot, self.path, self.limits, self.gate = robot, path, limits, gate
        self.K = K = int(nodes)
        self.elastic = elastic
        from ._ocp_model import margin_function, node_function

        node = node_function(robot, model).map(K + 1)
        margin = margin_function(robot).map(K + 1)
        tau_lim, w_lim, slope = _limits_vectors(limits)
        self.tau_lim, self.w_lim, self.slope = tau_lim, w_lim, slope
        phi_lo, phi_hi = robot.params.phi_limits
        opti = self.opti = ca.Opti()
        stops = _pose_at_stops(path)
        d = 1.0 / K
        self.legs: list[_Leg] = []
        self.slack: dict[str, Any] = {}
        if elastic:
            for name in ("peak torque", "speed", "torque-speed envelope", "gate"):
                v = opti.variable(4 if name != "gate" else 1)
                opti.subject_to(v >= 0)
                self.slack[name] = v
        for j in range(len(path.legs)):
            X, Xp, Xpp = opti.variable(4, K + 1), opti.variable(4, K + 1), opti.variable(4, K + 1)
            T = opti.variable()
            opti.subject_to(
                X[:, 1:] == X[:, :-1] + d * Xp[:, :-1] + d**2 / 6 * (2 * Xpp[:, :-1] + Xpp[:, 1:])
            )
            opti.subject_to(Xp[:, 1:] == Xp[:, :-1] + d / 2 * (Xpp[:, :-1] + Xpp[:, 1:]))
            opti.subject_to(X[:, 0] == stops[j])
            opti.subject_to(X[:, K] == stops[j + 1])
            opti.subject_to(Xp[:, 0] == 0)
            opti.subject_to(Xp[:, K] == 0)
            opti.subject_to(opti.bounded(phi_lo, X[3, :], phi_hi))
            opti.subject_to(X[2, :] <= 0)
            opti.subject_to(ca.vec(margin(X)) >= 0)
            opti.subject_to(T >= 1e-3)
            out = node(X, Xp / T, Xpp / T**2)
            tau, dth = out[0:4, :], out[4:8, :]
            g_tau = self._limit_constraints(tau, dth)
            g_env: list = []
            g_gate = gate_sigma = None
            if gate is not None:
                Xm = _interpolate(X, Xp, Xpp, list(range(K)), np.full(K, 0.5), d)[0]
                pts = ca.horzcat(X, Xm)
                gate_sigma = np.concatenate([np.arange(K + 1), np.arange(K) + 0.5]) / K
                g_gate = ca.horzcat(*[gate.clearance_expr(pts[:, k]) for k in range(pts.shape[1])])
                low = -self.slack["gate"] if elastic else 0
                opti.subject_to(g_gate >= low)
            self.legs.append(_Leg(X, Xp, Xpp, T, tau, dth, g_tau, g_env, g_gate, gate_sigma))
        total = sum(leg.T for leg in self.legs)
        self.total = total
        dwell_total = path.dwell * len(path.legs)
        if fixed_time is not None:
            opti.subject_to(total + dwell_total == fixed_time)
        if rms_limit is not None:
            G = robot.model(model).gravity(robot.inverse_kinematics(stops), chi=stops)
            rest = path.dwell * np.sum(np.asarray(G)[1:] ** 2, axis=0)  # dwell after each leg
            for i in range(4):
                integral = sum(self._integral(leg, leg.tau[i, :] ** 2) for leg in self.legs)
                opti.subject_to((integral + rest[i]) / rms_limit[i] ** 2 <= total + dwell_total)
        if elastic:
            opti.minimize(sum(ca.sum1(v) for v in self.slack.values()) + 1e-3 * total)
        elif objective == "time":
            opti.minimize(total)
        else:
            energy = sum(self._integral(leg, ca.sum1(leg.tau**2)) for leg in self.legs)
            self.energy = energy
            opti.minimize(energy / float(np.sum(tau_lim**2)))
        for leg in self.legs:
            opti.set_initial(leg.T, 0.2)
        self._node = node_function(robot, model)

    def add_points(self, limits: dict, gate: dict) -> None:
        """Path constraints at fractions ν of intervals k between the nodes, per leg j
        ({j: [(k, ν), ...]}): the limits (``limits``) and the gate's clearance (``gate``).
        Appended after every other constraint, so earlier multipliers keep their places."""
        d = 1.0 / self.K
        for j, leg in enumerate(self.legs):
            pts = limits.get(j, [])
            if pts:
                ks, nu = [k for k, _ in pts], np.array([v for _, v in pts])
                Xe, Xpe, Xppe = _interpolate(leg.X, leg.Xp, leg.Xpp, ks, nu, d)
                out = self._node.map(len(pts))(Xe, Xpe / leg.T, Xppe / leg.T**2)
                self._limit_constraints(out[0:4, :], out[4:8, :])
            pts = gate.get(j, [])
            if pts and self.gate is not None:
                ks, nu = [k for k, _ in pts], np.array([v for _, v in pts])
                Xe = _interpolate(leg.X, leg.Xp, leg.Xpp, ks, nu, d)[0]
                cl = ca.horzcat(*[self.gate.clearance_expr(Xe[:, k]) for k in range(len(pts))])
                self.opti.subject_to(cl >= (-self.slack["gate"] if self.elastic else 0))

    def _limit_constraints(self, tau, dth) -> list:
        """|τ|/τ_lim ≤ 1, |θ̇|/ω_lim ≤ 1 and the envelope on columns of (τ, θ̇); returns the
        torque constraints (for their multipliers)."""
        opti, el, slope = self.opti, self.elastic, self.slope
        cons = []
        for i in range(4):
            hi = 1 + (self.slack["peak torque"][i] if el else 0)
            con = opti.bounded(-hi, tau[i, :] / self.tau_lim[i], hi)
            opti.subject_to(con)
            cons.append(con)
            whi = 1 + (self.slack["speed"][i] if el else 0)
            opti.subject_to(opti.bounded(-whi, dth[i, :] / self.w_lim[i], whi))
            if slope is not None:
                ehi = 1 + (self.slack["torque-speed envelope"][i] if el else 0)
                for sg in (1.0, -1.0):
                    for sw in (1.0, -1.0):
                        e = (sg * tau[i, :] + sw * slope[i] * dth[i, :]) / (
                            slope[i] * self.w_lim[i]
                        )
                        opti.subject_to(e <= ehi)
        return cons

    def _integral(self, leg: _Leg, f):
        """Trapezoidal ∫ f dt on the leg's nodes."""
        K = self.K
        w = np.full(K + 1, 1.0 / K)
        w[[0, -1]] = 0.5 / K
        return leg.T * ca.mtimes(f, ca.DM(w))

    def values(self, sol) -> list:
        """The solution as guesses: per leg X, X', X'' (K + 1, 4) and T."""
        out = []
        for leg in self.legs:
            X, Xp, Xpp = (np.atleast_2d(sol.value(v)).T for v in (leg.X, leg.Xp, leg.Xpp))
            out.append((X, Xp, Xpp, float(sol.value(leg.T))))
        return out

    def initialise(self, guesses: list[tuple[np.ndarray, np.ndarray, np.ndarray, float]]) -> None:
        for leg, (X, Xp, Xpp, T) in zip(self.legs, guesses):
            self.opti.set_initial(leg.X, X.T)
            self.opti.set_initial(leg.Xp, Xp.T)
            self.opti.set_initial(leg.Xpp, Xpp.T)
            self.opti.set_initial(leg.T, T)

    def solve(self, *, max_iter: int = 1000, warm: bool = False, duals=None):
        opts = {"print_time": False, "error_on_fail": False, "show_eval_warnings": False}
        ip = {
            "print_level": 0,
            "sb": "yes",
            "tol": IPOPT_TOL,
            "max_iter": max_iter,
            "mu_strategy": "adaptive",
        }
        if warm:
            ip["mu_init"] = 1e-3
        if duals is not None:  # a re-solve from a solution: primal and dual warm start
            ng = self.opti.ng
            lam = np.zeros(ng)
            lam[: min(ng, duals.size)] = duals[:ng]
            self.opti.set_initial(self.opti.lam_g, lam)
            ip.update(
                warm_start_init_point="yes",
                mu_init=1e-6,
                warm_start_bound_push=1e-9,
                warm_start_mult_bound_push=1e-9,
                warm_start_slack_bound_push=1e-9,
            )
        self.opti.solver("ipopt", opts, ip)
        try:
            sol = self.opti.solve()
        except RuntimeError:  # Opti raises on some failures despite error_on_fail=False
            sol = self.opti.debug
        stats = dict(self.opti.stats())
        stats["success"] = bool(stats.get("success", False))
        return sol, stats


def _interpolate(X, Xp, Xpp, ks, nu, d):
    """χ, dχ/dσ, d²χ/dσ² at fraction ν of intervals k (the collocation's cubic), linear in
    the node variables; each (4, len(ks))."""
    ks = list(ks)
    k1 = [k + 1 for k in ks]
    tau = ca.DM(nu * d).T
    one = ca.DM.ones(4, 1)
    t1, t2, t3 = one @ tau, one @ tau**2, one @ tau**3
    jerk = (Xpp[:, k1] - Xpp[:, ks]) / d
    x = X[:, ks] + Xp[:, ks] * t1 + Xpp[:, ks] * t2 / 2 + jerk * t3 / 6
    xp = Xp[:, ks] + Xpp[:, ks] * t1 + jerk * t2 / 2
    xpp = Xpp[:, ks] + jerk * t1
    return x, xp, xpp


# ------------------------------------------------------------------------------ guesses
def _leg_spans(result: PlanResult) -> list[tuple[float, float]]:
    """(start time, duration) of every moving piece of a plan's time law."""
    spans = []
    for piece, t0 in zip(result.law.pieces, result.law.starts):
        if not isinstance(piece, RestPiece):
            spans.append((float(t0), float(piece.duration)))
    return spans


def _guess_from_plan(result: PlanResult, K: int) -> list:
    """Each leg of a plan resampled at the K + 1 nodes (σ uniform): X, X', X'', T."""
    out = []
    sig = np.linspace(0, 1, K + 1)
    for t0, T in _leg_spans(result):
        m = result.evaluate(t0 + sig * T)
        out.append((m["chi"], m["dchi"] * T, m["ddchi"] * T**2, T))
    return out


def _cold_guess(robot: Any, path: GeometricPath, limits: Limits, model: str, K: int) -> list:
    """The path itself under the 4-5-6-7 law, each leg's duration set so that its peak
    dynamic torque fits in what gravity leaves of the limit (a rough time scale)."""
    from ..trajectory import poly4567

    sig = np.linspace(0, 1, K + 1)
    p, dp, ddp, _ = poly4567(sig)
    out = []
    for a, b in path.legs:
        s = a + (b - a) * p
        chi, cs, css = path(s, 0), path(s, 1), path(s, 2)
        css = np.where(np.isfinite(css), css, 0.0)
        sd, sdd = (b - a) * dp, (b - a) * ddp  # per unit σ
        Xp = cs * sd[:, None]
        Xpp = cs * sdd[:, None] + css * (sd**2)[:, None]
        th, dth, ddth, _ = robot._eval("joint_motion", chi, Xp, Xpp)
        mdl = robot.model(model)
        G = np.asarray(mdl.gravity(th, chi=chi))
        dyn = np.asarray(mdl.inverse_dynamics(th, dth, ddth, chi=chi)) - G  # at T = 1 (≈ 1/T²)
        room = np.min(limits.torque - np.abs(G).max(axis=0))
        T = float(np.sqrt(np.abs(dyn).max() / max(room, 1e-6 * limits.torque.min())))
        out.append((chi, Xp, Xpp, T))
    return out


# ------------------------------------------------------------------------------ checks
def _check_gate(robot: Any, path: GeometricPath, gate: Gate) -> None:
    """The tool must pass over the obstacle's top at mid-stroke: refuse a gate whose top is
    outside the workspace there (above the base plane, or no limb-reachable pose at any φ
    between the stops')."""
    top = gate.z0 + gate.height
    phis = np.linspace(*np.sort(_pose_at_stops(path)[[0, 1], 3]), 9)
    poses = np.array([[gate.centre[0], gate.centre[1], top, p] for p in phis])
    why = None
    if top >= 0:
        why = "above the base plane (the working mode has z < 0)"
    else:
        _, margin = robot._eval("ik", poses)
        if not (np.asarray(margin) >= 0).all(axis=1).any():
            why = "out of the limbs' reach at every rotation between the stops'"
    if why:
        raise OcpInfeasibleError(
            "gate",
            f"the obstacle's top z = {top:.6g} m at mid-stroke "
            f"({gate.centre[0]:.6g}, {gate.centre[1]:.6g}) m is {why}",
        )


def _check_known_culprits(robot: Any, path: GeometricPath, limits: Limits, model: str) -> None:
    """Reasons no motion can exist, checked before IPOPT: a stop outside the workspace or
    the rotation out of the working mode's range, gravity alone above the limit at a stop."""
    stops = _pose_at_stops(path)
    lo, hi = robot.params.phi_limits
    for k, chi in enumerate(stops):
        if not (lo < chi[3] < hi):
            raise OcpInfeasibleError(
                "rotation",
                f"phi = {chi[3]:.6g} rad at stop s = {path.stops[k]:g} is outside the working "
                f"assembly mode's range ({lo:.4g}, {hi:.4g}) rad",
            )
    _, margin = robot._eval("ik", stops)
    bad = np.argwhere(~(np.asarray(margin) >= 0))
    if bad.size:
        k, limb = bad[0]
        raise OcpInfeasibleError(
            "workspace",
            f"limb {limb + 1} cannot reach the stop chi = {tuple(np.round(stops[k], 6))}",
        )
    theta = robot.inverse_kinematics(stops)
    G = np.abs(np.asarray(robot.model(model).gravity(theta, chi=stops)))
    over = np.argwhere(~(G < limits.torque))
    if over.size:
        k, j = over[0]
        raise OcpInfeasibleError(
            "peak torque",
            f"gravity alone needs {G[k, j]:.6g} N m at rest at s = {path.stops[k]:g}, at or "
            f"above the usable {limits.torque[j]:.6g} N m (margin {limits.margin:g})",
            joint=int(j) + 1,
        )


def _diagnose(robot, path, limits, gate, nodes, model, guesses, **kw) -> OcpInfeasibleError:
    """Solve the elastic problem; name the family (and joint) whose slack is largest."""
    prob = _Problem(robot, path, limits, gate, nodes, model, elastic=True, **kw)
    prob.initialise(guesses)
    sol, stats = prob.solve(max_iter=300)
    if not stats.get("success", False):
        return OcpInfeasibleError(
            "solver",
            f"IPOPT did not converge ({stats.get('return_status')}), nor its elastic "
            "relaxation: no limit can be blamed",
        )
    worst, who, amount = 1e-6, None, 0.0
    for name, v in prob.slack.items():
        val = np.atleast_1d(sol.value(v))
        k = int(np.argmax(val))
        if val[k] > worst:
            worst, who, amount = val[k], (name, None if name == "gate" else k + 1), val[k]
    if who is None:
        if "fixed_time" in kw and kw["fixed_time"] is not None:
            return OcpInfeasibleError(
                "cycle time", f"no motion within the limits takes {kw['fixed_time']:.6g} s"
            )
        return OcpInfeasibleError(
            "solver",
            f"IPOPT failed although a relaxation needs no slack ({stats.get('return_status')})",
        )
    name, joint = who
    unit = "m below the gate" if name == "gate" else "times the usable limit"
    amount_txt = f"{amount:.3g} {unit}" if name == "gate" else f"{1 + amount:.4g} {unit}"
    at = ""
    if kw.get("fixed_time") is not None:
        at = f" at the fixed cycle time {kw['fixed_time']:.6g} s"
    return OcpInfeasibleError(name, f"the closest motion{at} needs {amount_txt}", joint=joint)


# ------------------------------------------------------------------------------ solve
def _result(prob: _Problem, sol, stats, robot, path, limits, model, method, solve_time, settings):
    legs, pieces = [], []
    for j, leg in enumerate(prob.legs):
        X, Xp, Xpp = (np.atleast_2d(sol.value(v)).T for v in (leg.X, leg.Xp, leg.Xpp))
        T = float(sol.value(leg.T))
        legs.append((X, Xp, Xpp))
        a, b = path.legs[j]
        sd = (b - a) / T
        pieces.append(GridPiece(np.linspace(a, b, prob.K + 1), np.full(prob.K + 1, sd**2)))
        if path.dwell > 0:
            pieces.append(RestPiece(b, path.dwell))
    free = FreePath(path, legs)
    law = TimeLaw(tuple(pieces))
    res = build_result(
        robot,
        free,
        law,
        limits,
        model=model,
        method=method,
        solve_time=solve_time,
        settings=settings,
    )
    # multipliers of the torque constraints at the nodes: > 0 confirms the limit binds
    mult = []
    for leg in prob.legs:
        m = [np.abs(np.atleast_1d(sol.value(prob.opti.dual(c)))) for c in leg.g_tau]
        # a two-sided constraint may come back as its two one-sided halves: add them
        mult.append(np.stack([v.reshape(-1, prob.K + 1).sum(axis=0) for v in m], axis=1))
    res.settings["ipopt"] = {
        "iterations": int(stats.get("iter_count", -1)),
        "status": stats.get("return_status"),
    }
    _attach_multipliers(res, mult, path)
    if prob.gate is not None:
        res.binding.extend(_gate_binding(prob, sol, res))
        res.binding.sort(key=lambda d: (d["t"][0], d["joint"] or 0))
    return res


def _attach_multipliers(res: PlanResult, mult: list[np.ndarray], path) -> None:
    """Add to every binding torque entry the largest multiplier over its run (s per unit of
    relative torque: the cycle time saved per unit of extra torque, summed over its knots)."""
    times = res.times
    lam = np.concatenate([m if k == 0 else m[1:] for k, m in enumerate(mult)], axis=0)
    if lam.shape[0] != times.size:  # dwells add knots: map by leg instead
        return
    for b in res.binding:
        if b["limit"] in ("peak torque", "torque-speed envelope"):
            k0 = int(np.searchsorted(times, b["t"][0] - 1e-12))
            k1 = int(np.searchsorted(times, b["t"][1] + 1e-12))
            b["multiplier"] = float(np.abs(lam[k0:k1, b["joint"] - 1]).max(initial=0.0))


def _gate_binding(prob: _Problem, sol, res: PlanResult) -> list[dict]:
    out = []
    t0 = 0.0
    for j, leg in enumerate(prob.legs):
        T = float(sol.value(leg.T))
        cl = np.atleast_1d(sol.value(leg.g_gate))
        order = np.argsort(leg.gate_sigma)
        cl, sig_all = cl[order], leg.gate_sigma[order]
        a, b = prob.path.legs[j]
        chi = res.path(np.clip(a + (b - a) * sig_all, 0.0, 1.0))
        over = prob.gate.top(chi) > prob.gate.z0 + 1e-12  # on the obstacle's footprint
        touch = np.flatnonzero((cl <= GATE_TOUCH) & over)
        if touch.size:
            sig = sig_all[touch]
            out.append(
                {
                    "joint": None,
                    "limit": "gate",
                    "sign": "+",
                    "s": [float(a + (b - a) * sig[0]), float(a + (b - a) * sig[-1])],
                    "t": [float(t0 + T * sig[0]), float(t0 + T * sig[-1])],
                    "knots": int(touch.size),
                    "clearance": float(cl.min()),
                }
            )
        t0 += T + prob.path.dwell
    return out


def solve_ocp(
    robot: Any,
    cycle: GeometricPath,
    limits: Limits,
    *,
    objective: str = "time",
    cycle_time: float | None = None,
    rms_limit: ArrayLike | None = None,
    warm_start: PlanResult | None = None,
    nodes: int = DEFAULT_NODES,
    model: str = "complete",
    gate: Gate | None | str = "auto",
    max_iter: int = 1000,
) -> PlanResult:
    """The optimal motion from stop to stop of ``cycle`` on a free path (module docstring),
    under ``limits``, clearing ``gate``: the shortest, or the least ∫τᵀτ dt in a given time.

    Args:
        robot: the :class:`~par4_pino.Robot`.
        cycle: the path whose stops (pick, place, ...), dwell and lift are kept; its curve
            between stops is only the cold initial guess.
        limits: the actuator limits (margin applied).
        objective: "time" (Σ T, the cycle time free) or "energy" (∫τᵀτ dt over the
            moving time, ``cycle_time`` fixed).
        cycle_time: the fixed cycle time, dwells included [s]; only with "energy".
        rms_limit: the bound on each joint's RMS torque over the cycle repeated, dwells
            included (the motor holds G at rest) [N m], one number or (4,): the actuators'
            continuous torque (see :func:`~par4_pino.planning.energy.sustained_rate`).
        warm_start: a plan of the same cycle (TOPP's) to start from, resampled at the nodes.
        nodes: collocation intervals per leg (K).
        model: the dynamic model's name (the exact closed chain by default).
        gate: the keep-out region; "auto": :meth:`Gate.from_path` of ``cycle``; None: none.
        max_iter: IPOPT's iteration limit.

    Returns:
        A :class:`PlanResult` whose ``path`` is the optimum's :class:`FreePath` and whose
        method is "ocp", "ocp-energy" or, with ``rms_limit``, "ocp-sustained"; ``binding``
        adds the torque multipliers and the gate's contact; ``settings`` records nodes,
        scheme, gate, tolerances and IPOPT's iterations (and ``energy``, ∫τᵀτ dt on the
        nodes [N² m² s], for "energy").

    Raises:
        OcpInfeasibleError: naming the constraint (and joint) that makes the problem
            infeasible; constraint "cycle time" where ``cycle_time`` is below the shortest
            feasible one.
        InvalidInputError: bad ``objective``, ``cycle_time``, ``rms_limit``, ``nodes``,
            ``model`` or ``gate``.
    """
    fixed_time, rms_limit = _check_objective(objective, cycle_time, rms_limit)
    if objective == "energy":
        method = "ocp-energy"
    else:
        method = "ocp" if rms_limit is None else "ocp-sustained"
    nodes = whole_number("nodes", nodes, 4)
    if not isinstance(model, str):
        raise InvalidInputError(f"the OCP needs a model name with a CasADi form, got {model!r}")
    if not isinstance(limits, Limits):
        raise InvalidTypeError(f"limits must be a Limits, got {type(limits).__name__}")
    limits.check_joints(robot.params.n_limbs)
    if isinstance(gate, str):
        if gate != "auto":
            raise InvalidInputError(f"gate must be a Gate, None or 'auto', got {gate!r}")
        gate = Gate.from_path(cycle)
    elif gate is not None and not isinstance(gate, Gate):
        raise InvalidTypeError(f"gate must be a Gate, None or 'auto', got {type(gate).__name__}")
    _check_known_culprits(robot, cycle, limits, model)
    if gate is not None:
        _check_gate(robot, cycle, gate)
    from ._ocp_model import node_function

    node_function(robot, model)  # compile (once) outside the timed solve
    t0 = time.perf_counter()
    if warm_start is not None:
        guesses = _guess_from_plan(warm_start, nodes)
    else:
        guesses = _cold_guess(robot, cycle, limits, model, nodes)
    if fixed_time is not None:
        moving = fixed_time - cycle.dwell * len(cycle.legs)
        if moving <= 0:
            raise OcpInfeasibleError(
                "cycle time", f"{fixed_time:.6g} s leaves no time to move after the dwells"
            )
        total = sum(g[3] for g in guesses)
        guesses = [_rescale(g, g[3] * moving / total) for g in guesses]
    kw = {"objective": objective, "fixed_time": fixed_time, "rms_limit": rms_limit}
    refine: dict = {}
    refine_gate: dict = {}
    iterations = []
    prob = _Problem(robot, cycle, limits, gate, nodes, model, **kw)
    prob.initialise(guesses)
    duals = None
    state = getattr(warm_start, "_ocp_state", None)
    shape = (
        nodes,
        len(cycle.legs),
        objective,
        fixed_time is not None,
        rms_limit is not None,
        limits.knee_speed is None,
        gate is None,
    )
    if state is not None and state["shape"] == shape:
        # a previous optimum of this problem's shape: its refinement points, primal and dual
        refine, refine_gate = dict(state["refine"]), dict(state["refine_gate"])
        prob.add_points(refine, refine_gate)
        if state["x"].size == prob.opti.nx:
            prob.opti.set_initial(prob.opti.x, state["x"])
            duals = state["lam_g"]
    for _round in range(MAX_REFINE + 1):
        sol, stats = prob.solve(max_iter=max_iter, warm=warm_start is not None, duals=duals)
        iterations.append(int(stats.get("iter_count", -1)))
        if not stats.get("success", False):
            if _round:  # a refinement round failed: start it afresh from the last guess
                raise OcpInfeasibleError(
                    "solver",
                    f"IPOPT failed refining the constraints between nodes "
                    f"({stats.get('return_status')})",
                )
            raise _diagnose(robot, cycle, limits, gate, nodes, model, guesses, **kw)
        guesses = prob.values(sol)
        new, new_gate = _violations(robot, prob, guesses, model)
        converged = not new and not new_gate
        if converged or _round == MAX_REFINE:
            break
        for j, pts in new.items():
            refine[j] = sorted(set(refine.get(j, [])) | set(pts))
        for j, pts in new_gate.items():
            refine_gate[j] = sorted(set(refine_gate.get(j, [])) | set(pts))
        duals = np.asarray(sol.value(prob.opti.lam_g)).ravel()
        prob.opti.set_initial(sol.value_variables())
        prob.add_points(new, new_gate)
    solve_time = time.perf_counter() - t0
    settings = {
        "nodes": nodes,
        "scheme": "Hermite-Simpson, linear control (exact for chi'' = u)",
        "decision": "chi, dchi/dsigma, d2chi/dsigma2 per node; theta = IK(chi)",
        "objective": objective,
        "gate": None if gate is None else gate.describe(),
        "ipopt_tol": IPOPT_TOL,
        "warm_start": None if warm_start is None else warm_start.method,
        "margin": limits.margin,
        "cycle": cycle.describe(),
        "binding_tolerance": BINDING_TOLERANCE,
        "refined_points": {
            "limits": sum(len(v) for v in refine.values()),
            "gate": sum(len(v) for v in refine_gate.values()),
        },
        "ipopt_iterations": iterations,
        # False: after MAX_REFINE rounds some point between nodes still exceeds a limit by
        # more than REFINE_TOLERANCE (or undercuts the gate by GATE_TOLERANCE)
        "refinement_converged": converged,
    }
    if fixed_time is not None:
        settings["fixed_time"] = fixed_time
    res = _result(prob, sol, stats, robot, cycle, limits, model, method, solve_time, settings)
    res._ocp_state = {  # lets a later solve of the same shape start from this optimum
        "shape": shape,
        "refine": refine,
        "refine_gate": refine_gate,
        "x": np.asarray(sol.value(prob.opti.x)).ravel(),
        "lam_g": np.asarray(sol.value(prob.opti.lam_g)).ravel(),
    }
    if objective == "energy":
        res.settings["energy"] = float(np.trapezoid(np.sum(res.tau**2, axis=1), res.times))
    return res


def _check_objective(objective, cycle_time, rms_limit) -> tuple[float | None, np.ndarray | None]:
    """The fixed time [s] and the RMS bound (4,) [N m] of :func:`solve_ocp`, checked."""
    if objective not in ("time", "energy"):
        raise InvalidInputError(f"objective must be 'time' or 'energy', got {objective!r}")
    if cycle_time is None:
        if objective == "energy":
            raise InvalidInputError("objective 'energy' needs cycle_time= [s]")
        fixed = None
    else:
        if objective == "time":
            raise InvalidInputError(
                "cycle_time fixes the time that objective 'time' minimises: use objective='energy'"
            )
        fixed = positive_number("cycle_time", cycle_time, "seconds")
    if rms_limit is None:
        return fixed, None
    try:
        rms = np.broadcast_to(np.asarray(rms_limit, dtype=float), (4,)).copy()
    except (TypeError, ValueError):
        rms = np.full(4, np.nan)
    if not (np.isfinite(rms) & (rms > 0)).all():
        raise InvalidInputError(
            f"rms_limit must be one or 4 positive numbers [N m], got {rms_limit!r}"
        )
    return fixed, rms


def _violations(robot, prob: _Problem, legs: list, model: str) -> tuple[dict, dict]:
    """Points (k, ν), ν = 1/10 … 9/10 of each interval, where the limits are exceeded by more
    than :data:`REFINE_TOLERANCE` or the gate by more than :data:`GATE_TOLERANCE` [m]: the
    path constraints are then added there (constraint refinement between the nodes)."""
    K = prob.K
    nu = np.arange(1, REFINE_FRACTIONS) / REFINE_FRACTIONS
    ks = np.repeat(np.arange(K), nu.size)
    nus = np.tile(nu, K)
    d = 1.0 / K
    new, new_gate = {}, {}
    mdl = robot.model(model)
    for j, (X, Xp, Xpp, T) in enumerate(legs):
        tau_ = (nus * d)[:, None]
        jerk = (Xpp[ks + 1] - Xpp[ks]) / d
        x = X[ks] + Xp[ks] * tau_ + Xpp[ks] * tau_**2 / 2 + jerk * tau_**3 / 6
        xp = (Xp[ks] + Xpp[ks] * tau_ + jerk * tau_**2 / 2) / T
        xpp = (Xpp[ks] + jerk * tau_) / T**2
        th, dth, ddth, _ = robot._eval("joint_motion", x, xp, xpp)
        tau = np.asarray(mdl.inverse_dynamics(th, dth, ddth, chi=x))
        use_t, use_w = prob.limits.usage(dth, tau)
        excess = (np.maximum(use_t, use_w) - 1).max(axis=1).reshape(K, nu.size)
        worst = np.argmax(excess, axis=1)  # the worst point of each interval only
        bad = np.flatnonzero(excess[np.arange(K), worst] > REFINE_TOLERANCE)
        if bad.size:
            new[j] = [(int(k), float(nu[worst[k]])) for k in bad]
        if prob.gate is not None:
            under = -prob.gate.clearance(x).reshape(K, nu.size)
            worst = np.argmax(under, axis=1)
            badg = np.flatnonzero(under[np.arange(K), worst] > GATE_TOLERANCE)
            if badg.size:
                new_gate[j] = [(int(k), float(nu[worst[k]])) for k in badg]
    return new, new_gate


def _rescale(g, T_new):
    X, Xp, Xpp, _ = g
    return X, Xp, Xpp, T_new
