r"""Geometric paths χ(s), s ∈ [0, 1], free of any time law: what the planners time.

A path gives χ = (x, y, z, φ) [m, m, m, rad] and its s-derivatives (``path(s, order)``,
(N, 4)), its ``stops`` (where the tool is at rest) and a ``dwell`` [s] at the end of every
leg. Paths are parameterised geometrically, since a time law's parameter has dχ/ds = 0 at
both ends. :class:`PaperPath` (the paper's cycle, §III-C, by stroke fraction),
:class:`AdeptCycle` (25 mm up, 305 mm across, rounded corners) and :class:`WaypointPath`
(a cubic spline through waypoints); :func:`check_path` names the first bad s.

The parameterisations: docs/cycle-time.md, §Paths (Module notes: ``par4_pino.planning.paths``).
"""

from __future__ import annotations

import csv
import io
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from .._io import read_text_input
from ..errors import InvalidInputError, InvalidTypeError
from ..kinematics.modes import ASSEMBLY_MODES, POSE_CONDITIONS, describe_mode, pose_codes
from ..trajectory import PickAndPlaceSpec, poly4567
from .errors import PathError, WaypointError, WaypointFileError

__all__ = [
    "AdeptCycle",
    "GeometricPath",
    "JointPath",
    "PaperPath",
    "PathCheck",
    "WaypointPath",
    "check_path",
]


def _grid(s) -> np.ndarray:
    s = np.atleast_1d(np.asarray(s, dtype=float))
    if s.ndim != 1:
        raise InvalidInputError(f"path parameter s must be a number or (N,), got shape {s.shape}")
    if not np.isfinite(s).all() or (s < 0).any() or (s > 1).any():
        k = int(np.flatnonzero(~((s >= 0) & (s <= 1)))[0])
        raise InvalidInputError(f"path parameter s must be in [0, 1], got s[{k}] = {s[k]!r}")
    return s


def _order(order: int) -> int:
    if order not in (0, 1, 2):
        raise InvalidInputError(f"path derivative order must be 0, 1 or 2, got {order!r}")
    return int(order)


def _dwell(value: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and v >= 0):
        raise InvalidInputError(
            f"path dwell must be a finite number of seconds >= 0, got {value!r}"
        )
    return v


class GeometricPath(ABC):
    """A path χ(s), s ∈ [0, 1] (abstract): ``path(s, order=0) -> (N, 4)``.

    Attributes:
        stops: parameters where the tool is at rest, 0 and 1 included, increasing.
        breaks: parameters inside legs where χ_ss jumps, increasing.
        dwell: time at rest at the end of every leg [s] (a leg runs from one stop to the next).
        name: a short name for results.
    """

    stops: tuple[float, ...] = (0.0, 1.0)
    dwell: float = 0.0
    name: str = "path"
    #: Parameters where χ_ss jumps (a straight meeting an arc): the planners' grids put a
    #: pair of points BREAK_GAP either side, so no interval straddles a jump.
    breaks: tuple[float, ...] = ()

    @abstractmethod
    def _evaluate(self, s: np.ndarray, order: int) -> np.ndarray: ...

    def __call__(self, s, order: int = 0) -> np.ndarray:
        """χ (order 0) or its s-derivatives χ_s, χ_ss (orders 1, 2) at ``s``, (N, 4)."""
        return self._evaluate(_grid(s), _order(order))

    @property
    def legs(self) -> list[tuple[float, float]]:
        """(s_start, s_end) of every leg between consecutive stops."""
        return list(zip(self.stops[:-1], self.stops[1:]))

    def describe(self) -> dict[str, Any]:
        """Plain data naming the path and its choices (for summaries)."""
        return {"name": self.name, "stops": list(self.stops), "dwell": self.dwell}


# ------------------------------------------------------------------------------ paper's path
def _tau_of_u(u: np.ndarray) -> np.ndarray:
    """τ with s(τ) = u on the 4-5-6-7 polynomial (monotone on [0, 1]): 20 halvings, then
    Newton steps kept in the bracket, to float precision; exact at the ends."""
    lo, hi = np.zeros_like(u), np.ones_like(u)

    def s_of(t):
        return t**4 * (35 + t * (-84 + t * (70 - 20 * t)))

    for _ in range(20):
        mid = 0.5 * (lo + hi)
        below = s_of(mid) < u
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    t = 0.5 * (lo + hi)
    for _ in range(4):
        ds = 140 * t**3 * (1 - t) ** 3
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(ds > 0, (s_of(t) - u) / ds, 0.0)
        t = np.clip(t - step, lo, hi)
    return np.where(u <= 0, 0.0, np.where(u >= 1, 1.0, t))


@dataclass(frozen=True)
class PaperPath(GeometricPath):
    """The paper's pick-and-place cycle one way (Figs 4–5), or any spec's, as geometry.

    Parameter: the stroke fraction u = s(τ) ∈ [0, 1] (τ = t/T of the spec's 4-5-6-7 law), so
    the lower centre is p₀ + (p₁ − p₀) u, φ = φ₀ + Δφ u and z carries lift · b(τ(u)) with the
    bump b of :mod:`par4_pino.trajectory.pick_and_place`: exactly the curve the paper's
    cycle draws, without its time law (the spec's duration and dt are ignored). With
    s'(τ) = 140τ³(1−τ)³ and b = s(2τ) (τ ≤ ½), db/du = 16((1−2τ)/(1−τ))³ and
    d²b/du² = −48(1−2τ)²/((1−τ)⁴ s'(τ)) (mirrored for τ > ½): finite slope, unbounded
    curvature at u = 0 and 1 (±inf there).

    Args:
        spec: the cycle (default: the paper's).
        dwell: rest at place [s].
    """

    spec: PickAndPlaceSpec = field(default_factory=PickAndPlaceSpec)
    dwell: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.spec, PickAndPlaceSpec):
            raise InvalidTypeError(f"PaperPath spec must be a PickAndPlaceSpec, got {self.spec!r}")
        object.__setattr__(self, "dwell", _dwell(self.dwell))

    name = "paper"

    def _evaluate(self, u: np.ndarray, order: int) -> np.ndarray:
        sp = self.spec
        p0, p1 = np.array(sp.start), np.array(sp.end)
        tau = _tau_of_u(u)
        first = tau <= 0.5
        out = np.zeros((u.size, 4))
        if order == 0:
            bump = np.where(first, poly4567(2 * tau)[0], poly4567(2 - 2 * tau)[0])
            out[:, :3] = p0 + np.outer(u, p1 - p0)
            out[:, 2] += sp.lift * bump
            out[:, 3] = sp.phi0 + sp.rotation * u
            return out
        with np.errstate(divide="ignore", invalid="ignore"):
            a = np.where(first, (1 - 2 * tau) / (1 - tau), (2 * tau - 1) / tau)
            if order == 1:
                out[:, :3] = p1 - p0
                out[:, 2] += sp.lift * 16 * np.where(first, a**3, -(a**3))
                out[:, 3] = sp.rotation
                return out
            sdot = 140 * tau**3 * (1 - tau) ** 3
            den = np.where(first, (1 - tau) ** 2, tau**2) * sdot
            curv = -48 * a**2 / den  # the same sign on both halves
        if sp.lift != 0:
            out[:, 2] = sp.lift * np.where(sdot > 0, curv, -np.inf)
        return out

    def describe(self) -> dict[str, Any]:
        sp = self.spec
        return {
            **super().describe(),
            "parameter": "stroke fraction u = s(t/T) of the 4-5-6-7 law",
            "start": list(sp.start),
            "end": list(sp.end),
            "lift": sp.lift,
            "rotation": sp.rotation,
            "phi0": sp.phi0,
        }


# ------------------------------------------------------------------------------ Adept cycle
@dataclass(frozen=True)
class AdeptCycle(GeometricPath):
    """The Adept cycle: ``height`` up, ``width`` across, ``height`` down, and back.

    One leg (pick to place) is a vertical segment of height − r, a quarter circle of radius
    r, a horizontal segment of width − 2r, a quarter circle and a vertical segment down; the
    return leg retraces it. The parameter is the arc-length fraction of each leg: s ∈
    [0, ½] goes out, [½, 1] back (a stop at ½, where the path turns back). φ turns by
    ``rotation`` along the out leg (linearly in arc length) and back along the return.

    Args:
        start: pick point, the lower sub-platform's centre [m] (default: the paper's start).
        height: lift [m] (25 mm).
        width: stroke along +x [m] (305 mm).
        radius: corner radius [m] (10 mm; 0 < r ≤ height, 2r ≤ width).
        rotation: end-effector turn out and back [rad] (default 0).
        phi0: φ at pick [rad].
        dwell: rest at place and at pick [s].
    """

    start: tuple[float, float, float] = (-0.1525, 0.0, -0.45)
    height: float = 0.025
    width: float = 0.305
    radius: float = 0.010
    rotation: float = 0.0
    phi0: float = 0.0
    dwell: float = 0.0

    name = "adept"
    stops = (0.0, 0.5, 1.0)

    def __post_init__(self) -> None:
        st = tuple(float(v) for v in self.start)
        if len(st) != 3 or not all(map(math.isfinite, st)):
            raise InvalidInputError(
                f"AdeptCycle start must be 3 finite numbers [m], got {self.start!r}"
            )
        object.__setattr__(self, "start", st)
        for name in ("height", "width", "radius"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0):
                raise InvalidInputError(
                    f"AdeptCycle {name} must be a positive length [m], got {v!r}"
                )
            object.__setattr__(self, name, v)
        if self.radius > self.height or 2 * self.radius > self.width:
            raise InvalidInputError(
                f"AdeptCycle radius = {self.radius!r} m must be <= height ({self.height!r} m) "
                f"and <= width / 2 ({self.width / 2!r} m)"
            )
        for name in ("rotation", "phi0"):
            v = float(getattr(self, name))
            if not math.isfinite(v):
                raise InvalidInputError(f"AdeptCycle {name} must be finite [rad], got {v!r}")
            object.__setattr__(self, name, v)
        object.__setattr__(self, "dwell", _dwell(self.dwell))

    @property
    def breaks(self) -> tuple[float, ...]:
        """Where a straight meets a corner, on both legs (χ_ss jumps by L²/r there)."""
        h, w, r, L = self.height, self.width, self.radius, self.leg_length
        cum = np.cumsum([h - r, math.pi * r / 2, w - 2 * r, math.pi * r / 2]) / L
        out = sorted({*(cum / 2), *(1 - cum / 2)})
        return tuple(b for b in out if min(abs(b - t) for t in self.stops) > 4 * BREAK_GAP)

    @property
    def leg_length(self) -> float:
        """Arc length of one leg [m]: 2(h − r) + (w − 2r) + πr."""
        h, w, r = self.height, self.width, self.radius
        return 2 * (h - r) + (w - 2 * r) + math.pi * r

    def _leg(self, sigma: np.ndarray, order: int) -> np.ndarray:
        """(x, z) offsets of the out leg or their σ-derivatives at arc fraction σ, (N, 2)."""
        h, w, r, L = self.height, self.width, self.radius, self.leg_length
        ell = sigma * L  # arc length
        b1, b2 = h - r, h - r + math.pi * r / 2  # straight up, first corner
        b3 = b2 + w - 2 * r  # across
        b4 = b3 + math.pi * r / 2  # second corner, then down
        out = np.zeros((sigma.size, 2))
        seg = np.searchsorted([b1, b2, b3, b4], ell, side="right")
        for k in range(5):
            m = seg == k
            if not m.any():
                continue
            e = ell[m]
            if k in (1, 3):  # quarter circles: centre (r, h - r) and (w - r, h - r)
                if k == 1:
                    ang = (e - b1) / r  # from pointing -x (at (0, h-r)) turning to +z
                    cx, a0 = r, math.pi
                    sgn = -1.0
                else:
                    ang = (e - b3) / r
                    cx, a0 = w - r, math.pi / 2
                    sgn = -1.0
                th = a0 + sgn * ang
                cz = h - r
                if order == 0:
                    out[m] = np.column_stack([cx + r * np.cos(th), cz + r * np.sin(th)])
                elif order == 1:
                    out[m] = sgn * L * np.column_stack([-np.sin(th), np.cos(th)])
                else:
                    out[m] = -(L**2) / r * np.column_stack([np.cos(th), np.sin(th)])
                continue
            if k == 0:
                p, d = np.column_stack([0 * e, e]), (0.0, 1.0)
            elif k == 2:
                p, d = np.column_stack([r + (e - b2), 0 * e + h]), (1.0, 0.0)
            else:
                p, d = np.column_stack([0 * e + w, h - r - (e - b4)]), (0.0, -1.0)
            if order == 0:
                out[m] = p
            elif order == 1:
                out[m] = L * np.asarray(d)
        return out

    def _evaluate(self, s: np.ndarray, order: int) -> np.ndarray:
        back = s > 0.5
        sigma = np.where(back, 2 - 2 * s, 2 * s)
        sign = np.where(back, -1.0, 1.0)[:, None]
        xz = self._leg(sigma, order) * ((2 * sign) ** order if order else 1.0)
        out = np.zeros((s.size, 4))
        out[:, 0], out[:, 2] = xz[:, 0], xz[:, 1]
        if order == 0:
            out[:, :3] += self.start
            out[:, 3] = self.phi0 + self.rotation * sigma
        elif order == 1:
            out[:, 3] = 2 * self.rotation * sign[:, 0]
        return out

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "parameter": "arc-length fraction of each leg (out s in [0, 0.5], back [0.5, 1])",
            "start": list(self.start),
            "height": self.height,
            "width": self.width,
            "corner_radius": self.radius,
            "rotation": self.rotation,
            "phi0": self.phi0,
        }


# ------------------------------------------------------------------------------ waypoints
#: Columns a waypoint CSV must have (names before any " [unit]"); others are ignored, so
#: the CSV of ``par4 trajectory`` and ``par4 plan`` reads as waypoints.
WAYPOINT_COLUMNS = ("t", "x", "y", "z", "phi")


@dataclass(frozen=True, eq=False)
class WaypointPath(GeometricPath):
    """A path through waypoints χ_k at times t_k: a not-a-knot cubic spline in the
    normalised time s = (t − t₀)/(t_N − t₀) (the times order the waypoints and space them
    along s; the planner chooses the timing).

    Args:
        times: t_k, (K,) strictly increasing [s], K ≥ 2.
        waypoints: χ_k, (K, 4) [m, m, m, rad].
        dwell: rest at the last waypoint [s].
        source: where they came from (for errors).
    """

    times: np.ndarray
    waypoints: np.ndarray
    dwell: float = 0.0
    source: str = "<waypoints>"

    name = "waypoints"

    def __post_init__(self) -> None:
        src = self.source
        t = np.asarray(self.times, dtype=float)
        w = np.asarray(self.waypoints, dtype=float)
        if t.ndim != 1 or w.shape != (t.size, 4):
            raise WaypointError(
                src, f"need (K,) times and (K, 4) waypoints, got {t.shape}, {w.shape}"
            )
        if t.size < 2:
            raise WaypointError(src, f"need at least 2 waypoints, got {t.size}")
        bad = ~np.isfinite(np.column_stack([t, w])).all(axis=1)
        if bad.any():
            raise WaypointError(src, "non-finite value (NaN or inf)", row=int(np.argmax(bad)) + 1)
        step = np.diff(t)
        if (step <= 0).any():
            k = int(np.argmax(step <= 0)) + 1
            raise WaypointError(
                src,
                f"time {float(t[k])!r} s is not after the previous row's {float(t[k - 1])!r} s "
                "(times must increase strictly)",
                row=k + 1,
            )
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "waypoints", w)
        object.__setattr__(self, "dwell", _dwell(self.dwell))
        from scipy.interpolate import CubicSpline

        knots = (t - t[0]) / (t[-1] - t[0])
        knots[-1] = 1.0
        bc = "not-a-knot" if t.size > 3 else "natural"
        object.__setattr__(self, "_spline", CubicSpline(knots, w, axis=0, bc_type=bc))

    @classmethod
    def from_csv(cls, path: str | FilePath, *, dwell: float = 0.0) -> WaypointPath:
        """Waypoints from a CSV with a header naming columns t, x, y, z, phi (units in
        brackets allowed, other columns ignored: a ``par4 trajectory`` CSV reads).

        Raises:
            WaypointFileError: no such file.
            WaypointError: naming the file (and row): unreadable, no header or a missing
                column, no data rows, a row that is not numbers, non-finite values, times
                not strictly increasing.
        """
        src = str(path)
        if not FilePath(path).is_file():
            raise WaypointFileError(f"waypoints {src}: no such file")
        try:
            text = read_text_input(path, field="waypoints")
        except ValueError as exc:
            raise WaypointError(src, str(exc)) from None
        rows = [r for r in csv.reader(io.StringIO(text)) if any(c.strip() for c in r)]
        if not rows:
            raise WaypointError(src, "empty file (need a header t, x, y, z, phi and rows)")
        names = [c.split("[")[0].strip().lower() for c in rows[0]]
        missing = [c for c in WAYPOINT_COLUMNS if c not in names]
        if missing:
            raise WaypointError(
                src,
                f"header {rows[0]!r} lacks column(s) {', '.join(missing)}: need t, x, y, z, phi",
            )
        idx = [names.index(c) for c in WAYPOINT_COLUMNS]
        if len(rows) == 1:
            raise WaypointError(src, "no waypoints after the header")
        data = np.empty((len(rows) - 1, 5))
        for k, row in enumerate(rows[1:], start=1):
            try:
                data[k - 1] = [float(row[j]) for j in idx]
            except (ValueError, IndexError):
                raise WaypointError(src, f"not 5 numbers t, x, y, z, phi: {row!r}", row=k) from None
        return cls(data[:, 0], data[:, 1:], dwell=dwell, source=src)

    def _evaluate(self, s: np.ndarray, order: int) -> np.ndarray:
        return np.asarray(self._spline(s, order), dtype=float).reshape(s.size, 4)

    def row_of(self, s: float) -> int:
        """The 1-based data row of the waypoint at or just before ``s``."""
        knots = self._spline.x
        return int(np.searchsorted(knots, s, side="right"))

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "parameter": "normalised waypoint time (not-a-knot cubic spline)",
            "source": self.source,
            "waypoints": int(self.times.size),
        }


# ------------------------------------------------------------------------------ checks
@dataclass(frozen=True)
class JointPath:
    """A path sampled in task and joint space; arrays path-parameter first.

    Attributes:
        s: samples (N,); chi, chi_s, chi_ss: (N, 4) [m, rad] (χ_ss ±inf where the curve is
            unbounded, only at stops); theta, theta_s, theta_ss: the joint path and its
            s-derivatives (θ_ss set to 0 where χ_ss is not finite) [rad].
    """

    s: np.ndarray
    chi: np.ndarray
    chi_s: np.ndarray
    chi_ss: np.ndarray
    theta: np.ndarray
    theta_s: np.ndarray
    theta_ss: np.ndarray


@dataclass(frozen=True)
class PathCheck(JointPath):
    """The path sampled and judged followable by :func:`check_path`.

    Attributes:
        cond: worst condition number of the normalised Jacobians per sample (N,).
    """

    cond: np.ndarray


def finite_curvature(path: GeometricPath, s: np.ndarray, chi_ss: np.ndarray) -> np.ndarray:
    """χ_ss with its non-finite entries (unbounded curvature) set to 0, after checking they
    sit on stops (where ṡ = 0 makes χ_ss ṡ² vanish); else PathError naming s."""
    bad = ~np.isfinite(chi_ss).all(axis=1)
    if bad.any():
        on_stop = np.isclose(s[bad][:, None], np.asarray(path.stops)[None, :], atol=1e-12)
        if not on_stop.any(axis=1).all():
            k = int(np.flatnonzero(bad)[np.argmin(on_stop.any(axis=1))])
            raise PathError("unbounded curvature (chi_ss not finite) away from a stop", s[k])
    return np.where(np.isfinite(chi_ss), chi_ss, 0.0)


#: Half the gap of the grid points placed either side of a break of χ_ss.
BREAK_GAP = 1e-7


def path_grid(path: GeometricPath, n: int) -> np.ndarray:
    """About n + 1 samples of [0, 1], uniform on every leg, every stop on the grid: each leg
    gets a share of the n intervals proportional to its length in s (at least 2); every
    break b of χ_ss replaced by the pair b ± BREAK_GAP (no interval straddles a jump)."""
    n = int(n)
    if n < 2 * len(path.legs):
        raise InvalidInputError(f"grid must have at least {2 * len(path.legs)} intervals, got {n}")
    parts = []
    for a, b in path.legs:
        k = max(2, int(round(n * (b - a))))
        parts.append(np.linspace(a, b, k + 1)[:-1])
    parts.append(np.array([1.0]))
    grid = np.concatenate(parts)
    br = np.asarray(path.breaks, dtype=float)
    if br.size:
        near = (np.abs(grid[:, None] - br[None, :]) < 2 * BREAK_GAP).any(axis=1)
        grid = np.unique(np.concatenate([grid[~near], br - BREAK_GAP, br + BREAK_GAP]))
    return grid


def _joint_path(robot, chi, chi_s, chi_ss):
    """(θ, θ_s, θ_ss, reach margins) by the robot's compiled joint motion (eqs 5, 18),
    with s in the role of time."""
    return robot._eval("joint_motion", chi, chi_s, chi_ss)


#: A leg whose |θ_s| stays at or below this everywhere [rad per unit s] does not move.
STILL_LEG = 1e-12


def check_path(robot: Any, path: GeometricPath, n: int = 2000) -> PathCheck:
    """Sample ``path`` at n + 1 points (stops included) and refuse it before any planning
    if any sample leaves the workspace (a limb cannot reach), the working assembly mode or the
    sub-platforms' interference limits (:mod:`par4_pino.kinematics.modes`), or comes within
    ``robot.singularity_limit`` of a singular pose (condition numbers of the normalised
    J_χ, J_θ), if the elbow-out IK branch switches between samples, or if a leg does not
    move the joints (:data:`STILL_LEG`: no time law to plan).

    Raises:
        PathError: naming the first bad s and why (``WaypointError`` naming the row for a
            :class:`WaypointPath`).
    """
    s = path_grid(path, n)
    chi, chi_s = path(s, 0), path(s, 1)
    chi_ss = finite_curvature(path, s, path(s, 2))
    problems: list[tuple[float, str]] = []
    codes = np.atleast_1d(pose_codes(robot.params, chi))
    if codes.any():
        k = int(np.argmax(codes != 0))
        code = int(codes[k])
        what = (
            "crosses the interference limits"
            if code >= len(ASSEMBLY_MODES)
            else "leaves the working assembly mode"
        )
        detail = f"{POSE_CONDITIONS[code]}: {describe_mode(robot.params, chi[k])}"
        problems.append((s[k], f"{what} ({detail})"))
    theta, th_s, th_ss, margin = _joint_path(robot, chi, chi_s, chi_ss)
    reach = ~(np.asarray(margin) >= 0)
    if reach.any():
        k, limb = np.argwhere(reach)[0]
        problems.append(
            (s[k], f"leaves the workspace: limb {limb + 1} cannot reach chi = {_fmt(chi[k])}")
        )
    cond = np.full(s.size, np.inf)
    ok = ~reach.any(axis=1) & (codes == 0)
    if ok.any():
        meas = robot.singularity(theta[ok], chi[ok])
        cond[ok] = np.maximum(np.atleast_1d(meas.cond_chi), np.atleast_1d(meas.cond_theta))
        near = ok & ~(cond <= robot.singularity_limit)
        if near.any():
            k = int(np.argmax(near))
            problems.append(
                (
                    s[k],
                    f"near a singular pose: condition number {cond[k]:.3g} > "
                    f"singularity limit {robot.singularity_limit:g} at chi = {_fmt(chi[k])}",
                )
            )
        step = np.diff(theta, axis=0)
        step = (step + np.pi) % (2 * np.pi) - np.pi
        pred = 0.5 * (th_s[1:] + th_s[:-1]) * np.diff(s)[:, None]
        jump = (np.abs(step - pred) > 0.5).any(axis=1) & ok[1:] & ok[:-1]
        if jump.any():
            k = int(np.argmax(jump)) + 1
            problems.append((s[k], "the elbow-out IK branch switches (theta jumps)"))
    for j, (a, b) in enumerate(path.legs):  # raised before the problems above: no motion
        leg = (s >= a) & (s <= b)
        if np.all(np.abs(th_s[leg]) <= STILL_LEG):
            why = f"leg {j + 1} (s in [{a:.6g}, {b:.6g}]) does not move the joints"
            if isinstance(path, WaypointPath):
                raise WaypointError(path.source, why, row=path.row_of(a))
            raise PathError(why, a)
    if problems:
        where, why = min(problems, key=lambda p: p[0])
        if isinstance(path, WaypointPath):
            raise WaypointError(
                path.source, f"unreachable: {why} (s = {where:.6g})", row=path.row_of(where)
            )
        raise PathError(why, where)
    return PathCheck(s, chi, chi_s, chi_ss, theta, th_s, th_ss, cond)


def _fmt(v) -> str:
    return "(" + ", ".join(f"{x:.6g}" for x in v) + ")"
