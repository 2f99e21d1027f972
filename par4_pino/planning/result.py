r"""The result of a plan: the time law s(t) on a path, its motion, torques and binding limits.

A plan is a :class:`TimeLaw`, pieces laid end to end in time: the motion along each leg of
the path (between two stops) and the dwell after it. The joint motion follows from the
path by the chain rule:

.. math::
    \dot χ = χ_s \dot s,\quad \ddot χ = χ_s \ddot s + χ_{ss} \dot s^2,\qquad
    \dot θ = θ_s \dot s,\quad \ddot θ = θ_s \ddot s + θ_{ss} \dot s^2,

and τ = M θ̈ + C θ̇ + G (eq 22 or the exact closed chain) = a s̈ + b ṡ² + c with
a = M θ_s, b = M θ_ss + C(θ, θ_s) θ_s, c = G (C is quadratic in the velocity).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._checks import positive_number, real_array, whole_number
from ..errors import InvalidInputError, InvalidTypeError
from ..trajectory import MAX_SAMPLES, Trajectory, poly4567
from .limits import Limits
from .paths import GeometricPath, check_path, finite_curvature

__all__ = ["GridPiece", "PlanResult", "PolynomialPiece", "RestPiece", "TimeLaw"]


@dataclass(frozen=True)
class GridPiece:
    """Motion on a grid s_k with ṡ_k² = x_k and constant s̈ = u_k = (x_{k+1} − x_k)/(2Δs_k)
    on each interval (the TOPP-RA model): Δt_k = 2Δs_k/(ṡ_k + ṡ_{k+1})."""

    s: np.ndarray
    x: np.ndarray

    def __post_init__(self) -> None:
        x = np.maximum(np.asarray(self.x, dtype=float), 0.0)
        object.__setattr__(self, "x", x)
        sd = np.sqrt(x)
        with np.errstate(divide="ignore"):
            dt = 2 * np.diff(self.s) / (sd[1:] + sd[:-1])
        if not np.isfinite(dt).all():
            k = int(np.argmax(~np.isfinite(dt)))
            raise InvalidInputError(f"time law at rest on a whole interval (s = {self.s[k]:.6g})")
        object.__setattr__(self, "_t", np.concatenate([[0.0], np.cumsum(dt)]))

    @property
    def duration(self) -> float:
        return float(self._t[-1])

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, ṡ, s̈) at local times t ∈ [0, duration]."""
        k = np.clip(np.searchsorted(self._t, t, side="right") - 1, 0, self.s.size - 2)
        ds = np.diff(self.s)[k]
        u = (self.x[k + 1] - self.x[k]) / (2 * ds)
        tau = np.clip(t - self._t[k], 0.0, None)
        sd0 = np.sqrt(self.x[k])
        sd = np.maximum(sd0 + u * tau, 0.0)
        s = np.minimum(self.s[k] + sd0 * tau + 0.5 * u * tau**2, self.s[k + 1])
        return s, sd, u

    def knots(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(t, s, ṡ, s̈) at the grid (s̈ of the interval starting there; the last repeats)."""
        u = np.diff(self.x) / (2 * np.diff(self.s))
        return self._t, self.s, np.sqrt(self.x), np.append(u, u[-1])


@dataclass(frozen=True)
class PolynomialPiece:
    """s = s₀ + (s₁ − s₀) p(t/T) with the 4-5-6-7 polynomial p (the paper's law)."""

    s0: float
    s1: float
    T: float
    samples: int = 501

    @property
    def duration(self) -> float:
        return self.T

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p, dp, ddp, _ = poly4567(np.clip(t / self.T, 0, 1))
        d = self.s1 - self.s0
        lo, hi = sorted((self.s0, self.s1))  # p(τ) rounds up to 1.5e-14 past 1 below τ = 1
        return np.clip(self.s0 + d * p, lo, hi), d * dp / self.T, d * ddp / self.T**2

    def knots(self):
        t = np.linspace(0, self.T, self.samples)
        return (t, *self.evaluate(t))


@dataclass(frozen=True)
class RestPiece:
    """At rest at s for ``T`` seconds (a dwell)."""

    s0: float
    T: float

    @property
    def duration(self) -> float:
        return self.T

    def evaluate(self, t):
        z = np.zeros_like(np.asarray(t, dtype=float))
        return z + self.s0, z, z

    def knots(self):
        t = np.array([0.0, self.T])
        return (t, *self.evaluate(t))


@dataclass(frozen=True)
class TimeLaw:
    """Pieces laid end to end in time (legs and dwells)."""

    pieces: tuple

    @property
    def starts(self) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum([p.duration for p in self.pieces])])

    @property
    def duration(self) -> float:
        return float(self.starts[-1])

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, ṡ, s̈) at times t [s] (clipped to the law's span), each (N,)."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        st = self.starts
        k = np.clip(np.searchsorted(st, t, side="right") - 1, 0, len(self.pieces) - 1)
        out = np.zeros((3, t.size))
        for j, p in enumerate(self.pieces):
            m = k == j
            if m.any():
                out[:, m] = np.stack(p.evaluate(t[m] - st[j]))
        return out[0], out[1], out[2]

    def knots(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(t, s, ṡ, s̈) at every piece's knots, end to end (shared ends not repeated)."""
        parts = []
        for j, (p, t0) in enumerate(zip(self.pieces, self.starts)):
            t, s, sd, sdd = p.knots()
            sl = slice(0 if j == 0 else 1, None)
            parts.append(np.stack([t + t0, s, sd, sdd])[:, sl])
        return tuple(np.concatenate(parts, axis=1))


def task_motion(path: GeometricPath, s, sd, sdd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """χ, χ̇ = χ_s ṡ, χ̈ = χ_s s̈ + χ_ss ṡ² at (s, ṡ, s̈), each (N, 4); χ_ss ṡ² is 0 where
    ṡ = 0 (the stops, where the paper's curve has unbounded curvature)."""
    chi, chi_s = path(s, 0), path(s, 1)
    chi_ss = path(s, 2)
    at_rest = (sd == 0)[:, None]
    chi_ss = np.where(at_rest, 0.0, chi_ss)
    chi_ss = finite_curvature(path, s, chi_ss)
    return chi, chi_s * sd[:, None], chi_s * sdd[:, None] + chi_ss * (sd**2)[:, None]


@dataclass
class PlanResult:
    """A time law on a path, its motion and torques, and the limits it meets.

    Arrays are at the plan's knots (the grid points for TOPP, uniform samples of each leg
    for the scaled law, the ends of each dwell), time-first.

    Attributes:
        times: knot times (N,) [s].
        s, sdot, sddot: path parameter and its time derivatives (N,) [-, 1/s, 1/s²].
        chi, dchi, ddchi: task motion (N, 4) [m, rad, /s, /s²].
        theta, dtheta, ddtheta: joint motion (N, 4) [rad, rad/s, rad/s²].
        tau: joint torques (N, 4) [N m] by ``model``.
        cycle_time: duration, dwells included [s].
        method: "scaled", "topp", "topp-ipopt" or "ocp".
        model: the dynamic model's name.
        binding: the limits met (within BINDING_TOLERANCE, 1 %): dicts of joint (1-based),
            limit, sign, s and t spans.
        solve_time: wall time of the solve (coefficients and optimisation) [s].
        settings: what was asked (grid, margin, limits, path).
        law: the time law (to resample).
        path: the path.
        limits: the limits planned against.
    """

    times: np.ndarray
    s: np.ndarray
    sdot: np.ndarray
    sddot: np.ndarray
    chi: np.ndarray
    dchi: np.ndarray
    ddchi: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    tau: np.ndarray
    cycle_time: float
    method: str
    model: str
    binding: list[dict[str, Any]]
    solve_time: float
    settings: dict[str, Any]
    law: TimeLaw = field(repr=False)
    path: GeometricPath = field(repr=False)
    limits: Limits = field(repr=False)
    robot: Any = field(repr=False, default=None)

    @property
    def picks_per_minute(self) -> float:
        """60 / cycle time (one pick per cycle)."""
        return 60.0 / self.cycle_time

    def evaluate(self, t) -> dict[str, np.ndarray]:
        """The motion at times t [s]: s, sdot, sddot (N,), chi, dchi, ddchi, theta, dtheta,
        ddtheta (N, 4), in one batched call of the robot's joint motion (times outside
        [0, cycle_time] clipped: at rest at the ends)."""
        t = real_array("t", t)
        if t.ndim > 1:
            raise InvalidInputError(f"t must be a number or (N,) times [s], got shape {t.shape}")
        s, sd, sdd = self.law.evaluate(t)
        chi, dchi, ddchi = task_motion(self.path, s, sd, sdd)
        th, dth, ddth, _ = self.robot._eval("joint_motion", chi, dchi, ddchi)
        return {
            "s": s,
            "sdot": sd,
            "sddot": sdd,
            "chi": chi,
            "dchi": dchi,
            "ddchi": ddchi,
            "theta": th,
            "dtheta": dth,
            "ddtheta": ddth,
        }

    def sample(self, dt: float = 1e-4) -> Trajectory:
        """The plan at uniform times k·dt, both ends included, as a
        :class:`~par4_pino.trajectory.Trajectory` with ``spec=None``. The last sample is at
        ceil(T/dt)·dt: the robot rests at the end for the remainder (< dt). The jerk is the
        finite difference of χ̈ (the TOPP law's s̈ is piecewise constant)."""
        dt = positive_number("sample dt", dt, "seconds")
        steps = self.cycle_time / dt
        if steps + 1 > MAX_SAMPLES:
            raise InvalidInputError(
                f"sampling {self.cycle_time:.6g} s at dt = {dt!r} s would give {steps + 1:.6g} "
                f"samples, more than MAX_SAMPLES = {MAX_SAMPLES}"
            )
        n = max(1, int(np.ceil(steps - 1e-9)))  # both ends, even for dt > T
        t = np.arange(n + 1) * dt
        m = self.evaluate(t)
        jerk = np.gradient(m["ddchi"], t, axis=0) if t.size > 1 else np.zeros_like(m["chi"])
        return Trajectory(
            t,
            m["chi"],
            m["dchi"],
            m["ddchi"],
            jerk,
            m["theta"],
            m["dtheta"],
            m["ddtheta"],
            spec=None,
        )

    def summary(self) -> dict[str, Any]:
        """Plain-JSON summary: cycle time, picks/min, peaks, binding limits, solve time,
        settings."""
        usage_t, usage_w = self.limits.usage(self.dtheta, self.tau)
        return {
            "cycle_time": self.cycle_time,
            "picks_per_minute": self.picks_per_minute,
            "method": self.method,
            "model": self.model,
            "solve_time": self.solve_time,
            "peak_abs_tau": np.abs(self.tau).max(axis=0).tolist(),
            "peak_abs_dtheta": np.abs(self.dtheta).max(axis=0).tolist(),
            "peak_torque_usage": usage_t.max(axis=0).tolist(),
            "peak_speed_usage": usage_w.max(axis=0).tolist(),
            "binding": self.binding,
            "settings": self.settings,
            "units": {
                "cycle_time": "s",
                "solve_time": "s",
                "peak_abs_tau": "N m",
                "peak_abs_dtheta": "rad/s",
            },
        }


#: A limit counts as binding where its usage is at least 1 − this (1 %: certification may
#: have tightened the torque by a few 1e-3 to hold it between grid points).
BINDING_TOLERANCE = 1e-2


def binding_constraints(
    times, s, dtheta, tau, limits: Limits, *, tol: float = BINDING_TOLERANCE, scale=None
) -> list[dict[str, Any]]:
    """The limits met at the knots: one entry per joint, limit and contiguous run of knots
    where |τ| (or |θ̇|) is within ``tol`` of its limit (the torque limit divided by
    ``scale`` (N,) where the planner tightened it)."""
    usage_t, usage_w = limits.usage(dtheta, tau)
    if scale is not None:
        usage_t = usage_t * np.asarray(scale)[:, None]
    knee = limits.knee_speed
    out = []
    for j in range(tau.shape[1]):
        for kind, use, sign in (
            ("torque", usage_t[:, j], np.sign(tau[:, j])),
            ("speed", usage_w[:, j], np.sign(dtheta[:, j])),
        ):
            active = use >= 1 - tol
            if kind == "torque" and knee is not None:
                on_env = np.abs(dtheta[:, j]) > limits.margin * knee[j]
            else:
                on_env = np.zeros_like(active)
            k = 0
            while k < active.size:
                if not active[k]:
                    k += 1
                    continue
                e = k
                while e + 1 < active.size and active[e + 1] and sign[e + 1] == sign[k]:
                    e += 1
                name = kind
                if kind == "torque":
                    name = "torque-speed envelope" if on_env[k : e + 1].any() else "peak torque"
                out.append(
                    {
                        "joint": j + 1,
                        "limit": name,
                        "sign": "+" if sign[k] >= 0 else "-",
                        "s": [float(s[k]), float(s[e])],
                        "t": [float(times[k]), float(times[e])],
                        "knots": int(e - k + 1),
                        "usage": float(use[k : e + 1].max()),
                    }
                )
                k = e + 1
    out.sort(key=lambda d: (d["t"][0], d["joint"]))
    return out


def model_name(model: Any) -> str:
    """A model's name for results: the name itself, or the object's ``name``."""
    return model if isinstance(model, str) else str(getattr(model, "name", type(model).__name__))


#: Most grid intervals of a plan (the scaled law samples 8 per interval and leg: 8e5).
MAX_GRID = 100_000


def prepare(
    robot: Any, path: GeometricPath, limits: Limits, *, model: Any, grid: Any, check: bool
) -> int:
    """What every planner on a fixed path does before its timed solve: the arguments
    checked, the path too (:func:`~par4_pino.planning.paths.check_path`, unless ``check``
    is False), the model loaded (compiled). Returns the grid.

    Raises:
        InvalidTypeError: ``path`` or ``limits`` of the wrong type.
        InvalidInputError: a grid that is not an integer in [4, :data:`MAX_GRID`].
        LimitError: limits for another number of joints.
        PathError: see :func:`~par4_pino.planning.paths.check_path`.
    """
    if not isinstance(path, GeometricPath):
        raise InvalidTypeError(f"path must be a GeometricPath, got {type(path).__name__}")
    if not isinstance(limits, Limits):
        raise InvalidTypeError(f"limits must be a Limits, got {type(limits).__name__}")
    limits.check_joints(robot.params.n_limbs)
    grid = whole_number("grid", grid, 4)
    if grid > MAX_GRID:
        raise InvalidInputError(f"grid must be at most MAX_GRID = {MAX_GRID}, got {grid!r}")
    if check:
        check_path(robot, path, n=max(2000, 4 * grid))
    robot.model(model)  # load (compile) it outside the timed solve
    return grid


def build_result(
    robot: Any,
    path: GeometricPath,
    law: TimeLaw,
    limits: Limits,
    *,
    model: Any,
    method: str,
    solve_time: float,
    settings: dict[str, Any],
    tightening: list[float] | None = None,
) -> PlanResult:
    """The :class:`PlanResult` of ``law`` on ``path``: the motion at the law's knots and its
    torques by ``model`` (one batched call), and the binding limits (judged against the
    torque limit divided by ``tightening``, one factor per leg, where the planner
    tightened it)."""
    t, s, sd, sdd = law.knots()
    res = PlanResult(
        times=t,
        s=s,
        sdot=sd,
        sddot=sdd,
        chi=np.empty(0),
        dchi=np.empty(0),
        ddchi=np.empty(0),
        theta=np.empty(0),
        dtheta=np.empty(0),
        ddtheta=np.empty(0),
        tau=np.empty(0),
        cycle_time=law.duration,
        method=method,
        model=model_name(model),
        binding=[],
        solve_time=float(solve_time),
        settings=settings,
        law=law,
        path=path,
        limits=limits,
        robot=robot,
    )
    chi, dchi, ddchi = task_motion(path, s, sd, sdd)
    th, dth, ddth, _ = robot._eval("joint_motion", chi, dchi, ddchi)
    tau = robot.model(model).inverse_dynamics(th, dth, ddth, chi=chi)
    res.chi, res.dchi, res.ddchi = chi, dchi, ddchi
    res.theta, res.dtheta, res.ddtheta, res.tau = th, dth, ddth, np.asarray(tau)
    scale = None
    if tightening is not None:
        starts = np.array([a for a, _ in path.legs])
        leg = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(starts) - 1)
        scale = np.asarray(tightening, dtype=float)[leg]
    res.binding = binding_constraints(t, s, dth, res.tau, limits, scale=scale)
    return res
