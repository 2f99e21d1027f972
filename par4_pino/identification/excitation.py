r"""An exciting trajectory: a periodic Fourier joint motion optimised for cond(Y_base).

Every joint follows a finite Fourier series of base frequency ω = 2π/T (Swevers et al.
1997) that starts at θ₀ at rest; its free coefficients are chosen by SLSQP to minimise the
condition number of the base regressor (columns scaled to unit norm) over a grid of the
period, within reach, singularity, torque and speed limits checked with the package's own
kinematics and the complete model. :func:`check_excitation` checks the result again on the
sample time's grid, shrinking the amplitudes where it fails.

The series, the constraints and why the columns are scaled (measured): docs/theory.md,
§Identification (Module notes: ``par4_pino.identification.excitation``).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ForwardKinematicsError, InterferenceError, InvalidInputError, SingularityError
from ..trajectory import MAX_SAMPLES, Trajectory
from ._deps import scipy_module, single_blas_thread
from .errors import ExcitationError

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot
    from .base import BaseParameters
    from .regressor import ParametricDynamics

__all__ = [
    "ExcitationDesign",
    "ExcitationError",
    "ExcitationLimits",
    "ExcitationReport",
    "FourierExcitation",
    "check_excitation",
    "design_excitation",
    "excitation_trajectory",
]


#: The pose the default exciting trajectory starts from and returns to every period: the
#: middle of the pick-and-place cycle's span, at φ = 2π (the cycle's end rotation), where the
#: screw has room on both sides (the sub-platforms' gap is 9 cm; at φ = 0, 5 cm).
DEFAULT_CENTRE = (0.0, 0.0, -0.45, 2.0 * math.pi)
#: log10 cond reported for a motion the kinematics or the model refuse.
_FAILED = 1e3


@dataclass(frozen=True)
class FourierExcitation:
    """A periodic joint motion, a finite Fourier series per joint (see the module docstring).

    Also the ``spec`` of its :class:`~par4_pino.trajectory.Trajectory`: ``dt`` and
    ``duration`` are what the simulation reads.

    Attributes:
        theta0: θ(0) [rad], (n,).
        a: sine amplitudes a_ik [rad], (n, H).
        b: cosine amplitudes b_ik [rad], (n, H).
        period: T [s].
        dt: sample time [s] (divides T).
        periods: whole periods sampled (duration = periods · T).
    """

    theta0: tuple[float, ...]
    a: tuple[tuple[float, ...], ...]
    b: tuple[tuple[float, ...], ...]
    period: float = 2.0
    dt: float = 1e-3
    periods: int = 5

    def __post_init__(self):
        t0 = np.asarray(self.theta0, dtype=float)
        a, b = np.asarray(self.a, dtype=float), np.asarray(self.b, dtype=float)
        if t0.ndim != 1 or a.ndim != 2 or a.shape != b.shape or a.shape[0] != t0.size:
            raise InvalidInputError(
                f"excitation: theta0 (n,), a and b (n, H) expected, got {t0.shape}, {a.shape}, "
                f"{b.shape}"
            )
        if a.shape[1] < 1:
            raise InvalidInputError("excitation: at least one harmonic")
        for name, v in (("theta0", t0), ("a", a), ("b", b)):
            if not np.isfinite(v).all():
                raise InvalidInputError(f"excitation: {name} must be finite")
        object.__setattr__(self, "theta0", tuple(t0.tolist()))
        object.__setattr__(self, "a", tuple(map(tuple, a.tolist())))
        object.__setattr__(self, "b", tuple(map(tuple, b.tolist())))
        for name in ("period", "dt"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0):
                raise InvalidInputError(
                    f"excitation: {name} must be a positive number [s], got {v!r}"
                )
            object.__setattr__(self, name, v)
        if int(self.periods) != self.periods or self.periods < 1:
            raise InvalidInputError(
                f"excitation: periods must be a positive integer, got {self.periods!r}"
            )
        object.__setattr__(self, "periods", int(self.periods))
        steps = self.period / self.dt
        if abs(steps - round(steps)) > 1e-9 * max(1.0, steps) or steps < 2:
            raise InvalidInputError(
                f"excitation: dt = {self.dt!r} s must divide period = {self.period!r} s"
            )
        if self.periods * round(steps) + 1 > MAX_SAMPLES:
            raise InvalidInputError(
                f"excitation: {self.periods} periods at dt = {self.dt!r} s exceed "
                f"{MAX_SAMPLES} samples"
            )

    # ------------------------------------------------------------------ shape
    @property
    def n_joints(self) -> int:
        """n."""
        return len(self.theta0)

    @property
    def harmonics(self) -> int:
        """H."""
        return len(self.a[0])

    @property
    def bandwidth(self) -> float:
        """The highest frequency of the motion, H / T [Hz]."""
        return self.harmonics / self.period

    @property
    def duration(self) -> float:
        """periods · T [s]."""
        return self.periods * self.period

    @property
    def n_samples(self) -> int:
        """Samples of the whole motion, both ends included."""
        return self.periods * int(round(self.period / self.dt)) + 1

    def times(self) -> np.ndarray:
        """t_k = k·dt over the whole motion, (N,) [s]."""
        return np.arange(self.n_samples) * self.dt

    def motion(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """θ, θ̇, θ̈ at times t, each (N, n) [rad, rad/s, rad/s²] (analytic)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w = 2.0 * np.pi / self.period
        k = np.arange(1, self.harmonics + 1)
        a, b = np.asarray(self.a), np.asarray(self.b)
        kw = k * w
        s, c = np.sin(np.outer(t, kw)), np.cos(np.outer(t, kw))  # (N, H)
        theta = np.asarray(self.theta0) + s @ a.T + (c - 1.0) @ b.T
        dtheta = (c * kw) @ a.T - (s * kw) @ b.T
        ddtheta = -(s * kw**2) @ a.T - (c * kw**2) @ b.T
        return theta, dtheta, ddtheta

    # ------------------------------------------------------------------ free coefficients
    def free(self) -> np.ndarray:
        """The free coefficients x = (a_ik, b_ik for k ≥ 2), (n · 2(H − 1),)."""
        a, b = np.asarray(self.a), np.asarray(self.b)
        return np.concatenate([a[:, 1:], b[:, 1:]], axis=1).ravel()

    @classmethod
    def from_free(cls, theta0, x: np.ndarray, harmonics: int, **kwargs: Any) -> FourierExcitation:
        """The motion of free coefficients x (see :meth:`free`), at rest at θ₀ at t = 0."""
        theta0 = np.asarray(theta0, dtype=float)
        n, h = theta0.size, int(harmonics)
        x = np.asarray(x, dtype=float).reshape(n, 2 * (h - 1))
        k = np.arange(2, h + 1)
        a_rest, b_rest = x[:, : h - 1], x[:, h - 1 :]
        a1 = -(a_rest @ k)
        b1 = -(b_rest @ k**2)
        a = np.column_stack([a1, a_rest])
        b = np.column_stack([b1, b_rest])
        return cls(tuple(theta0), tuple(map(tuple, a)), tuple(map(tuple, b)), **kwargs)

    def scaled(self, factor: float) -> FourierExcitation:
        """The same motion with every amplitude times ``factor`` (still at rest at θ₀)."""
        a = (np.asarray(self.a) * factor).tolist()
        b = (np.asarray(self.b) * factor).tolist()
        return replace(self, a=tuple(map(tuple, a)), b=tuple(map(tuple, b)))

    def to_dict(self) -> dict[str, Any]:
        """Plain data (:meth:`from_dict` reads it back)."""
        d = asdict(self)
        d.update(theta0=list(self.theta0), a=[list(r) for r in self.a], b=[list(r) for r in self.b])
        d["bandwidth_hz"] = self.bandwidth
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FourierExcitation:
        """The motion of :meth:`to_dict`.

        Raises:
            InvalidInputError: ``data`` is not a table, or lacks theta0, a or b.
        """
        if not isinstance(data, dict):
            raise InvalidInputError(f"an excitation is a table of its fields, got {data!r:.60}")
        missing = [k for k in ("theta0", "a", "b") if k not in data]
        if missing:
            raise InvalidInputError(f"missing field {missing[0]!r} (theta0, a and b are needed)")
        keys = ("theta0", "a", "b", "period", "dt", "periods")
        return cls(**{k: data[k] for k in keys if k in data})


@dataclass(frozen=True)
class ExcitationLimits:
    """What an exciting trajectory must respect, at every sample.

    Attributes:
        torque: peak |τ| of the complete model per joint [N m] (default: half the saturation
            of the §V setting, 100 N m, leaving the PD that records the data its headroom).
        singularity: largest condition number of the normalised J_χ and J_θ (the default
            cycle stays below 3; 10 is well away from any singularity).
        speed: peak |θ̇| per joint [rad/s] (about twice the pick-and-place cycle's).
        joint_range: largest |θ − θ₀| per joint [rad] (the cycle spans ±0.37 rad).
        clearance: margin [m] kept from the screw's ends, the sub-platforms' gap g = Δz0 + pφ
            within (g_min + clearance, g_max − clearance) (the working assembly mode's
            condition with room to spare; :mod:`par4_pino.kinematics.modes`).
    """

    torque: float = 50.0
    singularity: float = 10.0
    speed: float = 8.0
    joint_range: float = 0.6
    clearance: float = 0.01

    def __post_init__(self):
        for k, v in asdict(self).items():
            if not (math.isfinite(v) and v > 0):
                raise InvalidInputError(
                    f"excitation limit {k} must be a positive number, got {v!r}"
                )
        if self.singularity <= 1:
            raise InvalidInputError(
                f"excitation limit singularity must be > 1, got {self.singularity!r}"
            )


@dataclass(frozen=True)
class ExcitationReport:
    """The check of one exciting trajectory on a grid of one period.

    Attributes:
        samples: grid samples checked.
        peak_torque: max |τ| of the complete model per joint [N m], (n,).
        peak_speed: max |θ̇| per joint [rad/s], (n,).
        max_cond_chi, max_cond_theta: largest singularity measures.
        violations: the limits broken (empty: the trajectory is admissible).
    """

    samples: int
    peak_torque: np.ndarray
    peak_speed: np.ndarray
    max_cond_chi: float
    max_cond_theta: float
    violations: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """True if no limit is broken."""
        return not self.violations

    def require(self) -> ExcitationReport:
        """Itself if admissible; else raise :class:`ExcitationError` with the violations."""
        if self.violations:
            raise ExcitationError(self.violations)
        return self

    def to_dict(self) -> dict[str, Any]:
        """Plain data, for JSON."""
        return {
            "samples": self.samples,
            "peak_torque": self.peak_torque.tolist(),
            "peak_speed": self.peak_speed.tolist(),
            "max_cond_chi": self.max_cond_chi,
            "max_cond_theta": self.max_cond_theta,
            "ok": self.ok,
            "violations": list(self.violations),
        }


def _period_grid(spec: FourierExcitation, samples: int | None) -> np.ndarray:
    """Times over one period: ``samples`` equidistant ones, or every dt (end excluded)."""
    if samples is None:
        return np.arange(int(round(spec.period / spec.dt))) * spec.dt
    return np.arange(int(samples)) * (spec.period / int(samples))


def check_excitation(
    robot: Robot,
    spec: FourierExcitation,
    limits: ExcitationLimits | None = None,
    *,
    samples: int | None = None,
) -> ExcitationReport:
    """Check a motion against the limits on a grid of one period (it repeats).

    Args:
        robot: the robot (its forward kinematics, singularity measures, complete model).
        spec: the motion.
        limits: what to respect (default :class:`ExcitationLimits`).
        samples: grid points over the period (default: every ``spec.dt``, the fine grid).

    Returns:
        The :class:`ExcitationReport`; ``.require()`` raises if a limit is broken.
    """
    limits = limits if limits is not None else ExcitationLimits()
    t = _period_grid(spec, samples)
    theta, dtheta, ddtheta = spec.motion(t)
    try:
        chi = robot.forward_kinematics(theta)
    except (ForwardKinematicsError, InterferenceError) as exc:  # unreachable, interference
        nan = np.full(spec.n_joints, np.nan)
        peak_speed = np.max(np.abs(dtheta), axis=0)
        return ExcitationReport(len(t), nan, peak_speed, np.inf, np.inf, (f"reach: {exc}",))
    return _report(robot, limits, t, chi, theta, dtheta, ddtheta, np.asarray(spec.theta0))


def _margins(robot, limits, theta0, chi, theta, dtheta, tau, s) -> dict[str, np.ndarray]:
    """Every limit as a margin (≥ 0: respected; relative to the limit), per sample."""
    g_min, g_max = robot.params.gap_limits
    gap = robot.params.platform.height_offset + robot.params.pitch * chi[:, 3]
    scale = g_max - g_min
    return {
        "cond(J_chi)": 1.0 - s.cond_chi / limits.singularity,
        "cond(J_theta)": 1.0 - s.cond_theta / limits.singularity,
        "torque": 1.0 - np.abs(tau) / limits.torque,
        "speed": 1.0 - np.abs(dtheta) / limits.speed,
        "range": 1.0 - np.abs(theta - theta0) / limits.joint_range,
        "gap_low": (gap - g_min - limits.clearance) / scale,
        "gap_high": (g_max - limits.clearance - gap) / scale,
    }


def _report(robot, limits, t, chi, theta, dtheta, ddtheta, theta0) -> ExcitationReport:
    s = robot.singularity(theta, chi)
    tau = robot.model("complete").inverse_dynamics(theta, dtheta, ddtheta, chi=chi)
    peak_tau = np.max(np.abs(tau), axis=0)
    peak_speed = np.max(np.abs(dtheta), axis=0)
    m = _margins(robot, limits, theta0, chi, theta, dtheta, tau, s)
    out = []
    for what, values in (("cond(J_chi)", s.cond_chi), ("cond(J_theta)", s.cond_theta)):
        k = int(np.argmax(values))
        if not values[k] <= limits.singularity:
            out.append(
                f"singularity: {what} = {values[k]:.3g} > {limits.singularity:g} at t = "
                f"{t[k]:.4g} s"
            )
    for what in ("gap_low", "gap_high"):
        k = int(np.argmin(m[what]))
        if not m[what][k] >= 0:
            out.append(
                f"screw: the sub-platforms' gap leaves the clearance {limits.clearance:g} m to "
                f"the screw's travel at t = {t[k]:.4g} s (phi = {chi[k, 3]:.4g} rad)"
            )
    for what, peak, limit, unit, series in (
        ("torque", peak_tau, limits.torque, "N m", tau),
        ("speed", peak_speed, limits.speed, "rad/s", dtheta),
        (
            "range",
            np.max(np.abs(theta - theta0), axis=0),
            limits.joint_range,
            "rad",
            theta - theta0,
        ),
    ):
        for j in np.flatnonzero(~(peak <= limit)):
            k = int(np.argmax(np.abs(series[:, j])))
            out.append(
                f"{what}: joint {j + 1} reaches {peak[j]:.4g} {unit} > {limit:g} at t = "
                f"{t[k]:.4g} s"
            )
    return ExcitationReport(
        len(t),
        peak_tau,
        peak_speed,
        float(np.max(s.cond_chi)),
        float(np.max(s.cond_theta)),
        tuple(out),
    )


def check_harmonics(harmonics: Any, period: Any, dt: Any) -> int:
    """H, an integer ≥ 2 whose top frequency H/T is below the Nyquist frequency 1/(2Δt).

    Raises:
        InvalidInputError: naming H, and the frequencies when they are the reason.
    """
    if isinstance(harmonics, bool) or not isinstance(harmonics, int | np.integer):
        raise InvalidInputError(f"harmonics must be an integer, got {harmonics!r}")
    h = int(harmonics)
    if h < 2:
        raise InvalidInputError(
            f"harmonics must be at least 2 (one is fixed by the rest start), got {h}"
        )
    try:
        top = h / float(period)  # [Hz]; a bad period or dt: FourierExcitation names it
        nyquist = 0.5 / float(dt)
    except (TypeError, ValueError, ZeroDivisionError):
        return h
    if not top < nyquist:
        raise InvalidInputError(
            f"harmonics = {h} put the top frequency H/T = {top:.6g} Hz at or above the "
            f"Nyquist frequency 1/(2 dt) = {nyquist:.6g} Hz of the samples"
        )
    return h


def excitation_trajectory(robot: Robot, spec: FourierExcitation) -> Trajectory:
    """The sampled motion as a :class:`~par4_pino.trajectory.Trajectory` (spec = ``spec``).

    χ by forward kinematics, χ̇ = Jθ̇ and χ̈ = Jθ̈ + J̇θ̇ (eq 5), the jerk of χ by central
    differences of χ̈.

    Raises:
        ForwardKinematicsError: a sample is unreachable (check the motion first).
        SingularityError: a sample is near a singularity.
    """
    t = spec.times()
    theta, dtheta, ddtheta = spec.motion(t)
    chi = robot.forward_kinematics(theta)
    J = robot.jacobian(theta, chi)
    dchi = np.einsum("kij,kj->ki", J, dtheta)
    ddchi = np.einsum("kij,kj->ki", J, ddtheta) + robot.jdot_dtheta(theta, dtheta, chi)
    jerk = np.gradient(ddchi, spec.dt, axis=0) if len(t) > 1 else np.zeros_like(ddchi)
    return Trajectory(t, chi, dchi, ddchi, jerk, theta, dtheta, ddtheta, spec)


@dataclass(frozen=True)
class ExcitationDesign:
    """The result of :func:`design_excitation`.

    Attributes:
        spec: the optimised motion.
        cond: cond(Y_base) with unit columns over the optimisation grid at the optimum (the
            objective); cond_raw: the raw regressor's (SI units).
        cond_start: the objective at the (random, small) start.
        report: the check on the fine grid (every ``spec.dt`` over a period).
        shrink: the factor the amplitudes were scaled by to pass the fine check (1: none).
        iterations, evaluations: SLSQP iterations and objective evaluations.
        seconds: wall time.
        seed, grid: the start's seed and the optimisation grid's samples per period.
        limits: the limits respected.
    """

    spec: FourierExcitation
    cond: float
    cond_raw: float
    cond_start: float
    report: ExcitationReport
    shrink: float
    iterations: int
    evaluations: int
    seconds: float
    seed: int
    grid: int
    limits: ExcitationLimits = field(default_factory=ExcitationLimits)

    def to_dict(self) -> dict[str, Any]:
        """Plain data, for JSON: the Fourier coefficients and how they were found."""
        return {
            "excitation": self.spec.to_dict(),
            "cond": self.cond,
            "cond_raw": self.cond_raw,
            "cond_start": self.cond_start,
            "check": self.report.to_dict(),
            "limits": asdict(self.limits),
            "shrink": self.shrink,
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "seconds": self.seconds,
            "seed": self.seed,
            "grid": self.grid,
        }


def regressor_condition(
    dynamics: ParametricDynamics,
    base: BaseParameters,
    chi,
    theta,
    dtheta,
    ddtheta,
    *,
    scaled: bool = True,
) -> float:
    """cond(Y_base) of the base regressor stacked over the samples (2-norm).

    ``scaled``: of the regressor with unit columns (what the design minimises; free of the
    parameters' units), else of the raw regressor (SI units).
    """
    Y = base.select(dynamics.regressor(chi, theta, dtheta, ddtheta))
    W = Y.reshape(-1, Y.shape[-1])
    if scaled:
        norms = np.linalg.norm(W, axis=0)
        W = W / np.where(norms > 0, norms, 1.0)
    sv = np.linalg.svd(W, compute_uv=False)
    return float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf


def design_excitation(
    robot: Robot,
    *,
    dynamics: ParametricDynamics | None = None,
    base: BaseParameters | None = None,
    harmonics: int = 5,
    period: float = 2.0,
    dt: float = 1e-3,
    periods: int = 5,
    theta0: Any = None,
    limits: ExcitationLimits | None = None,
    iterations: int = 60,
    grid: int = 100,
    amplitude: float = 0.5,
    seed: int = 0,
) -> ExcitationDesign:
    """An exciting trajectory: Fourier coefficients minimising cond(Y_base) under the limits.

    Args:
        robot: the robot.
        dynamics: its regressor (built if None).
        base: its base parameters (found if None).
        harmonics: H, the number of harmonics (bandwidth H / T).
        period: T [s].
        dt: the sample time of the result [s].
        periods: the periods of the result (its duration).
        theta0: the start (and, every period, the rest pose) [rad], (n,); default the IK of
            :data:`DEFAULT_CENTRE`.
        limits: see :class:`ExcitationLimits`.
        iterations: SLSQP's iteration budget.
        grid: samples per period of the optimisation's objective and constraints.
        amplitude: bound of each free coefficient, amplitude / k [rad] for harmonic k.
        seed: the random start's seed.

    Raises:
        ExcitationError: no admissible motion was found (not even the shrunk optimum).
    """
    from .base import base_parameters
    from .regressor import dynamics_of

    optimize = scipy_module("optimize", "the exciting trajectory (SLSQP)")
    limits = limits if limits is not None else ExcitationLimits()
    start = time.perf_counter()
    dynamics = dynamics if dynamics is not None else dynamics_of(robot)
    base = base if base is not None else base_parameters(dynamics)
    if theta0 is None:
        theta0 = robot.inverse_kinematics(np.asarray(DEFAULT_CENTRE))
    theta0 = np.asarray(theta0, dtype=float)
    n, h = theta0.size, check_harmonics(harmonics, period, dt)
    kw = {"period": period, "dt": dt, "periods": periods}
    rest = FourierExcitation.from_free(theta0, np.zeros(2 * n * (h - 1)), h, **kw)  # checks kw
    t = _period_grid(rest, grid)
    kk = np.tile(np.arange(2, h + 1), 2 * n).astype(float)
    bound = amplitude / kk
    rng = np.random.default_rng(seed)
    x0 = rng.uniform(-0.05, 0.05, bound.size) * bound
    n_con = grid * (4 + 3 * n)
    cache: dict[bytes, tuple[float, np.ndarray]] = {}

    def evaluate(x: np.ndarray) -> tuple[float, np.ndarray]:
        key = np.asarray(x, float).tobytes()
        if key in cache:
            return cache[key]
        spec = FourierExcitation.from_free(theta0, x, h, **kw)
        theta, dtheta, ddtheta = spec.motion(t)
        try:
            chi = robot.forward_kinematics(theta)
            s = robot.singularity(theta, chi)
            tau = robot.model("complete").inverse_dynamics(theta, dtheta, ddtheta, chi=chi)
            cond = regressor_condition(dynamics, base, chi, theta, dtheta, ddtheta)
        except (ForwardKinematicsError, SingularityError, ValueError):
            out = (_FAILED, -np.ones(n_con))
        else:
            m = _margins(robot, limits, theta0, chi, theta, dtheta, tau, s)
            c = np.concatenate([v.ravel() for v in m.values()])
            out = (float(np.log10(cond)) if np.isfinite(cond) else _FAILED, c)
        cache[key] = out
        if len(cache) > 512:
            cache.pop(next(iter(cache)))
        if out[0] < best["f"] and np.all(out[1] >= 0):  # the best admissible point seen
            best["f"], best["x"] = out[0], np.array(x, dtype=float)
        return out

    counter = {"n": 0}
    best: dict[str, Any] = {"f": np.inf, "x": None}

    def objective(x):
        counter["n"] += 1
        return evaluate(x)[0]

    f0, c0 = evaluate(x0)
    if f0 >= _FAILED or not np.all(c0 >= 0):
        raise ExcitationError(("the start (small random amplitudes about theta0) breaks a limit",))
    cond_start = 10.0**f0  # x0 is admissible: best["x"] is set
    with single_blas_thread():
        res = optimize.minimize(
            objective,
            x0,
            method="SLSQP",
            bounds=list(zip(-bound, bound)),
            constraints=[{"type": "ineq", "fun": lambda x: evaluate(x)[1]}],
            options={"maxiter": int(iterations), "ftol": 1e-6},
        )
    evaluate(res.x)
    x = best["x"]  # SLSQP may stop at an infeasible iterate: keep the best admissible one
    spec = FourierExcitation.from_free(theta0, x, h, **kw)
    shrink = 1.0
    report = check_excitation(robot, spec, limits)
    while not report.ok and shrink > 0.3:
        shrink *= 0.95
        report = check_excitation(robot, spec.scaled(shrink), limits)
    spec = spec.scaled(shrink) if shrink != 1.0 else spec
    report.require()
    th, dth, ddth = spec.motion(t)
    grid_states = (robot.forward_kinematics(th), th, dth, ddth)
    return ExcitationDesign(
        spec=spec,
        cond=regressor_condition(dynamics, base, *grid_states),
        cond_raw=regressor_condition(dynamics, base, *grid_states, scaled=False),
        cond_start=float(cond_start),
        report=report,
        shrink=shrink,
        iterations=int(getattr(res, "nit", 0)),
        evaluations=counter["n"],
        seconds=time.perf_counter() - start,
        seed=int(seed),
        grid=int(grid),
        limits=limits,
    )
