r"""The pick-and-place test cycle of the paper (§III-C, Figs 4–5), in task space.

The 4-5-6-7 polynomial s(τ) = 35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷ (τ = t/T) has zero velocity,
acceleration and jerk at both ends. The cycle moves the lower sub-platform's centre from
``start`` to ``end`` along s(τ), lifts it by ``lift`` with the bump s(2τ) for τ ≤ ½ and
s(2 − 2τ) after, and turns the end-effector by ``rotation`` along s(τ):

.. math::
    p(t) = p_0 + (p_1 − p_0) s(τ) + \text{lift}\, b(τ) e_z,\qquad φ(t) = φ_0 + Δφ\, s(τ).

Times are sampled at ``t_k = k·dt``, k = 0 … round(T/dt), both ends included. Arrays are
time-first: ``(N, 4)`` for χ = (x, y, z, φ) and its derivatives.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .._checks import check_finite
from ..errors import InvalidInputError
from ._limits import MAX_SAMPLES


def _number(v: Any) -> float:
    """float(v) for a real number; TypeError for a bool or a string (not numbers here)."""
    if isinstance(v, bool | str | bytes):
        raise TypeError(f"not a number: {v!r}")
    return float(v)


def poly4567(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """s(τ) and its first three derivatives with respect to τ."""
    t = np.asarray(tau, dtype=float)
    s = t**4 * (35 - 84 * t + 70 * t**2 - 20 * t**3)
    ds = t**3 * (140 - 420 * t + 420 * t**2 - 140 * t**3)
    dds = t**2 * (420 - 1680 * t + 2100 * t**2 - 840 * t**3)
    ddds = t * (840 - 5040 * t + 8400 * t**2 - 4200 * t**3)
    return s, ds, dds, ddds


@dataclass(frozen=True)
class PickAndPlaceSpec:
    """Parameters of a pick-and-place cycle (defaults: the paper's cycle, Figs 4–5).

    Attributes:
        start: (x, y, z) of the lower sub-platform's centre at t = 0 [m].
        end: (x, y, z) at t = T [m].
        lift: height of the vertical bump at mid-cycle [m].
        rotation: end-effector rotation Δφ over the cycle [rad].
        phi0: end-effector angle at t = 0 [rad].
        duration: T [s].
        dt: sample time [s]; dt divides T, and the cycle has at most :data:`MAX_SAMPLES`
            samples T/dt + 1.
    """

    start: tuple[float, float, float] = (-0.1525, 0.0, -0.45)
    end: tuple[float, float, float] = (0.1525, 0.0, -0.45)
    lift: float = 0.025
    rotation: float = 2.0 * math.pi
    phi0: float = 0.0
    duration: float = 0.5
    dt: float = 1e-4

    def __post_init__(self):
        for name in ("start", "end"):
            v = getattr(self, name)
            try:
                ok = not isinstance(v, str) and len(v) == 3
                ok = ok and all(math.isfinite(_number(x)) for x in v)
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise InvalidInputError(
                    f"trajectory {name} must be 3 finite numbers (x, y, z) [m], got {v!r}"
                )
            object.__setattr__(self, name, tuple(float(x) for x in v))
        for name in ("lift", "rotation", "phi0", "duration", "dt"):
            v = getattr(self, name)
            try:
                x = _number(v)
            except (TypeError, ValueError):
                x = math.nan
            if not math.isfinite(x):
                raise InvalidInputError(f"trajectory {name} must be a finite number, got {v!r}")
            object.__setattr__(self, name, x)
        if self.duration <= 0:
            raise InvalidInputError(
                f"trajectory duration must be positive [s], got {self.duration!r}"
            )
        if self.dt <= 0 or self.dt > self.duration:
            raise InvalidInputError(
                f"trajectory dt must be in (0, duration = {self.duration}] [s], got {self.dt!r}"
            )
        steps = self.duration / self.dt
        if not steps + 1 < MAX_SAMPLES + 0.5:  # round(steps) + 1 > MAX_SAMPLES, inf too
            raise InvalidInputError(
                f"trajectory duration = {self.duration!r} s at dt = {self.dt!r} s would have "
                f"{steps + 1:.6g} samples, more than the limit of {MAX_SAMPLES} (MAX_SAMPLES): "
                "use a larger dt or a shorter duration"
            )
        if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
            raise InvalidInputError(
                f"trajectory dt = {self.dt!r} s must divide duration = {self.duration!r} s "
                "(the samples include both ends)"
            )

    def with_fields(self, **changes: Any) -> PickAndPlaceSpec:
        """This spec with ``changes`` to its fields.

        Raises:
            InvalidInputError: a name that is not a field, or a bad value.
        """
        unknown = sorted(set(changes) - set(self.__dataclass_fields__))
        if unknown:
            raise InvalidInputError(
                f"unknown trajectory field {unknown[0]!r}: choose "
                f"{', '.join(self.__dataclass_fields__)}"
            )
        return replace(self, **changes)

    @property
    def n_samples(self) -> int:
        """N = round(T / dt) + 1 samples, both ends included."""
        return int(round(self.duration / self.dt)) + 1

    def times(self) -> np.ndarray:
        """Sample times t_k = k·dt, (N,) [s]."""
        return np.arange(self.n_samples) * self.dt

    def task_motion(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """χ, χ̇, χ̈ and the jerk at times ``t`` [s], each (N, 4); analytic."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        T = self.duration
        tau = np.clip(t / T, 0.0, 1.0)
        s = np.stack(poly4567(tau))  # (4, N): s, s', s'', s''' w.r.t. tau
        first = tau <= 0.5
        arg = np.where(first, 2 * tau, 2 - 2 * tau)
        bs = np.stack(poly4567(arg))
        sign = np.where(first, 1.0, -1.0)
        with np.errstate(all="ignore"):  # a T so short that T³ underflows: inf, refused later
            inv = 1.0 / np.float64(T) ** np.arange(4)  # 1, 1/T, 1/T², 1/T³
            s_t = s * inv[:, None]  # derivatives w.r.t. time
            b_t = bs * np.stack([np.ones_like(tau), 2 * sign, 4 * np.ones_like(tau), 8 * sign])
            b_t = b_t * inv[:, None]
        p0, p1 = np.array(self.start), np.array(self.end)
        out = []
        for k in range(4):
            chi = np.empty((t.size, 4))
            chi[:, 0:3] = (p0 if k == 0 else 0.0) + np.outer(s_t[k], p1 - p0)
            chi[:, 2] += self.lift * b_t[k]
            chi[:, 3] = (self.phi0 if k == 0 else 0.0) + self.rotation * s_t[k]
            out.append(chi)
        return out[0], out[1], out[2], out[3]


@dataclass(frozen=True)
class Trajectory:
    """A sampled motion in task and joint space; every array time-first.

    Attributes:
        t: sample times (N,) [s].
        chi, dchi, ddchi, jerk: χ and its derivatives (N, 4) [m, rad, /s, /s², /s³].
        theta, dtheta, ddtheta: joint angles and derivatives (N, 4) [rad, rad/s, rad/s²].
        spec: the :class:`PickAndPlaceSpec` (or excitation) that produced it, whose times
            ``t`` must be; None (the default) for a trajectory read from a file, planned, or
            built by hand.

    Raises:
        NonFiniteError: a joint motion that is not finite.
        TrajectoryError: times that are not (N,) and strictly increasing (or not the
            spec's), or arrays of another length.
    """

    t: np.ndarray
    chi: np.ndarray
    dchi: np.ndarray
    ddchi: np.ndarray
    jerk: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    spec: Any = None

    def __post_init__(self) -> None:
        from ..errors import TrajectoryError

        t = np.asarray(self.t)
        if t.ndim != 1 or t.size < 1:
            raise TrajectoryError(f"trajectory t must be (N,) sample times [s], got {t.shape}")
        if t.dtype.kind not in "iuf":
            raise TrajectoryError(f"trajectory t must be numbers, got dtype {t.dtype}")
        n = np.shape(self.theta)[-1] if np.ndim(self.theta) == 2 else -1
        for name in ("chi", "dchi", "ddchi", "jerk", "theta", "dtheta", "ddtheta"):
            a = np.asarray(getattr(self, name))
            k = 4 if name in ("chi", "dchi", "ddchi", "jerk") else n  # χ = (x, y, z, φ)
            if a.shape != (t.size, k) or k < 1:
                raise TrajectoryError(
                    f"trajectory {name} must be time-first ({t.size}, {k if k > 0 else 'n'}), "
                    f"got {a.shape}"
                )
            if a.dtype.kind not in "iuf":
                raise TrajectoryError(f"trajectory {name} must be numbers, got dtype {a.dtype}")
        for name in ("theta", "dtheta", "ddtheta"):  # the finiteness gate of the joint motion
            check_finite(f"trajectory {name}", getattr(self, name), inputs={"chi": self.chi})
        for name in ("chi", "dchi", "ddchi"):
            check_finite(f"trajectory {name}", getattr(self, name))
        check_finite("trajectory t", t)
        if t.size > 1 and not np.all(np.diff(t) > 0):
            k = int(np.flatnonzero(~(np.diff(t) > 0))[0])
            raise TrajectoryError(
                f"trajectory times must increase strictly: t[{k + 1}] = {t[k + 1]!r} s after "
                f"t[{k}] = {t[k]!r} s"
            )
        if self.spec is not None:
            self._check_spec(t)

    def _check_spec(self, t: np.ndarray) -> None:
        """The times must be the spec's: N = T/dt + 1 samples k·dt (its dt and duration are
        the trajectory's)."""
        from ..errors import TrajectoryError

        times = getattr(self.spec, "times", None)
        if not callable(times):
            raise TrajectoryError(
                f"trajectory spec must be the PickAndPlaceSpec (or excitation) that produced "
                f"it, or None, got {type(self.spec).__name__}"
            )
        want = times()
        tol = 1e-9 * max(1.0, float(self.spec.duration))
        if t.shape != want.shape or np.max(np.abs(t - want)) > tol:
            raise TrajectoryError(
                f"trajectory times are not its spec's ({want.size} samples k·dt, dt = "
                f"{self.spec.dt!r} s; got {t.size} from {float(t[0])!r} to "
                f"{float(t[-1])!r} s): pass spec=None for a trajectory built by hand"
            )

    def __len__(self) -> int:
        return self.t.size

    @property
    def dt(self) -> float:
        """The sample time [s]: the spec's, or that of the uniformly sampled times.

        Raises:
            TrajectoryError: fewer than two samples, or times not uniformly sampled (within
                :data:`~par4_pino.trajectory.files.UNIFORM_TOLERANCE` of the mean step).
        """
        if self.spec is not None:
            return float(self.spec.dt)
        from ..errors import TrajectoryError
        from .files import uniform_step

        if self.t.size < 2:
            raise TrajectoryError("a trajectory of one sample has no sample time")
        step = uniform_step(self.t)
        if isinstance(step, int):
            raise TrajectoryError(
                f"trajectory times are not uniformly sampled: t[{step + 1}] − t[{step}] = "
                f"{self.t[step + 1] - self.t[step]!r} s, the mean step "
                f"{(self.t[-1] - self.t[0]) / (self.t.size - 1)!r} s"
            )
        return step

    @property
    def duration(self) -> float:
        """The time it spans [s]: the spec's T, or t[-1] − t[0]."""
        if self.spec is not None:
            return float(self.spec.duration)
        return float(self.t[-1] - self.t[0])

    @classmethod
    def from_csv(cls, path: str | Path) -> Trajectory:
        """A trajectory read from a CSV in the columns of ``par4 trajectory`` (``spec`` None;
        see :func:`par4_pino.trajectory.files.read_csv` for the checks and their errors)."""
        from .files import read_csv

        return cls(**read_csv(path), spec=None)

    def repeated(self, cycles: int, *, dwell: float = 0.0) -> Trajectory:
        """This trajectory traversed ``cycles`` times, back and forth unless it returns to
        its start, with ``dwell`` seconds at rest between legs
        (:func:`par4_pino.trajectory.compose.repeat`)."""
        from .compose import repeat

        return repeat(self, cycles, dwell=dwell)

    def held(self, until: float) -> Trajectory:
        """This trajectory, then at rest at its last pose until ``until`` [s]
        (:func:`par4_pino.trajectory.compose.hold`)."""
        from .compose import hold

        return hold(self, until)

    def to_csv(self, path: str | Path) -> Path:
        """Write the trajectory as CSV in the columns of ``par4 trajectory`` (atomically)."""
        from .files import write_csv

        return write_csv(self, path)

    def to_dict(self) -> dict:
        """Plain data (lists), for JSON."""
        d = {
            k: getattr(self, k).tolist()
            for k in ("t", "chi", "dchi", "ddchi", "jerk", "theta", "dtheta", "ddtheta")
        }
        d["spec"] = None if self.spec is None else asdict(self.spec)
        return d
