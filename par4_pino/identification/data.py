r"""Measured motion: the CSV format, its checks, and the states estimated from it.

Format: a CSV file with the header ``t,theta1,theta2,theta3,theta4,tau1,tau2,tau3,tau4``
(optional SI units in brackets), one row per uniform sample: t [s], θ [rad], τ [N m].
Other units, non-uniform steps and values beyond any drive's (:data:`TORQUE_LIMIT`,
:data:`ANGLE_LIMIT`) are refused. :func:`estimate_states` filters θ with a zero-phase
Butterworth filter (order 4, forwards and backwards; cut-off :data:`DEFAULT_CUTOFF`) and
differentiates it by central differences; the torques are used as measured, and the first
and last :data:`TRIM_PERIODS` cut-off periods are dropped.

The format, the filter and the choice of its cut-off: docs/theory.md, §Exciting trajectory,
data, fit (Module notes: ``par4_pino.identification.data``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._checks import real_array
from .._io import atomic_open, read_text_input
from ..errors import InvalidTypeError
from ._deps import scipy_module
from .errors import DataError

__all__ = [
    "DATA_HEADER",
    "DEFAULT_CUTOFF",
    "DataError",
    "MotionData",
    "check_arm_angles",
    "check_cutoff",
    "check_magnitudes",
    "StateEstimate",
    "estimate_states",
    "read_motion",
]

#: Column names of a data file, in order.
DATA_HEADER = ("t", *(f"theta{i}" for i in range(1, 5)), *(f"tau{i}" for i in range(1, 5)))
#: Largest relative deviation of a time step from the median step.
UNIFORM_TOLERANCE = 1e-3
#: Fewest samples a data file may hold.
MIN_SAMPLES = 50
#: Default cut-off of the zero-phase Butterworth filter on θ [Hz].
DEFAULT_CUTOFF = 20.0
#: Order of the Butterworth filter (doubled by the forward-backward pass).
FILTER_ORDER = 4
#: Cut-off periods dropped at both ends (the filter's start-up transient).
TRIM_PERIODS = 2.0
#: Torques [N m] and angles [rad] beyond these are no drive's: refused (they overflow the
#: least squares' normal equations long before float64 does).
TORQUE_LIMIT = 1e6
ANGLE_LIMIT = 1e3
#: The units a column may name in brackets (``t [s]``); any other is refused.
UNITS = {"t": ("s",), "theta": ("rad",), "tau": ("N m", "Nm", "N.m", "N*m", "N·m")}
#: Columns of the motion ``par4 excite`` writes (no torques).
EXCITATION_COLUMNS = ("t", *(f"{p}theta{i}" for p in ("", "d", "dd") for i in range(1, 5)))

_UNIT = re.compile(r"\s*\[([^\]]*)\]\s*$")


@dataclass(frozen=True)
class MotionData:
    """Sampled joint angles and torques of the robot (measured, or simulated).

    Attributes:
        t: sample times (N,) [s], uniform.
        theta: actuated angles (N, n) [rad].
        tau: actuator torques (N, n) [N m].
        source: where it came from (a file name, ``"simulated ..."``).

    Raises:
        DataError: shapes disagree, a value is not finite, the sampling is not uniform, or
            there are fewer than :data:`MIN_SAMPLES` samples.
    """

    t: np.ndarray
    theta: np.ndarray
    tau: np.ndarray
    source: str | None = None

    def __post_init__(self):
        src = self.source
        t = real_array("motion data t", self.t, finite=False)
        th, tau = (
            np.atleast_2d(real_array(f"motion data {k}", a, finite=False))
            for k, a in (("theta", self.theta), ("tau", self.tau))
        )
        if t.ndim != 1 or th.shape != tau.shape or th.shape[0] != t.size:
            raise DataError(
                src,
                f"t (N,), theta and tau (N, n) expected, got {t.shape}, {th.shape}, {tau.shape}",
            )
        for name, a in (("t", t), ("theta", th), ("tau", tau)):
            if not np.isfinite(a).all():
                k = int(np.argwhere(~np.isfinite(a.reshape(len(t), -1)))[0][0])
                raise DataError(src, f"{name} is not finite at sample {k}")
        if t.size < MIN_SAMPLES:
            raise DataError(src, f"too few samples: {t.size}, need at least {MIN_SAMPLES}")
        check_magnitudes(src, t, th, tau)
        _check_uniform(t, src)
        for name, a in (("t", t), ("theta", th), ("tau", tau)):
            object.__setattr__(self, name, a)

    def __len__(self) -> int:
        return self.t.size

    @property
    def dt(self) -> float:
        """The sample time [s] (the median step)."""
        return float(np.median(np.diff(self.t)))

    @property
    def n_joints(self) -> int:
        """n."""
        return self.theta.shape[1]

    def write(self, path: str | Path) -> Path:
        """Write the data as CSV (:data:`DATA_HEADER`, numbers round-trip exactly), atomically."""
        data = np.column_stack([self.t, self.theta, self.tau]) + 0.0
        header = (
            DATA_HEADER[:1]
            + DATA_HEADER[1 : 1 + self.n_joints]
            + DATA_HEADER[5 : 5 + self.n_joints]
        )
        with atomic_open(path, "w", newline="") as fh:
            fh.write(",".join(header) + "\n")
            for row in data.tolist():
                fh.write(",".join(map(repr, row)) + "\n")
        return Path(path)


def check_magnitudes(source: str | None, t: np.ndarray, theta: np.ndarray, tau: np.ndarray) -> None:
    """Refuse torques and angles beyond :data:`TORQUE_LIMIT` and :data:`ANGLE_LIMIT`.

    Raises:
        DataError: naming the column, the sample and the value.
    """
    for what, a, limit, unit in (
        ("tau", tau, TORQUE_LIMIT, "N m"),
        ("theta", theta, ANGLE_LIMIT, "rad"),
    ):
        _refuse_beyond(
            source, t, what, a, limit, unit, f"{limit:g} {unit}, no drive's (are the units {unit}?)"
        )


def _refuse_beyond(
    source: str | None, t: np.ndarray, what: str, a: np.ndarray, limit: float, unit: str, why: str
) -> None:
    """Raise :class:`DataError` at the first sample (row-major) where ``|a| > limit``, as
    ``{what}{j} = value unit at t = ... s is beyond {why}``."""
    big = np.abs(a) > limit
    if big.any():
        k, j = (int(i) for i in np.argwhere(big)[0])
        raise DataError(
            source, f"{what}{j + 1} = {a[k, j]:.4g} {unit} at t = {t[k]:.6g} s is beyond {why}"
        )


#: The largest |θ| [rad] of an arm of this robot family: less than a turn (the limbs would
#: collide first). Larger angles are refused by the identification, as degrees.
ARM_ANGLE_LIMIT = 2.0 * math.pi


def check_arm_angles(source: str | None, t: np.ndarray, theta: np.ndarray) -> None:
    """Refuse arm angles beyond :data:`ARM_ANGLE_LIMIT` (a turn): data in degrees, say.

    Raises:
        DataError: naming the joint, the sample and the value.
    """
    why = "a turn, which no arm reaches: are the angles in degrees? (radians expected)"
    _refuse_beyond(source, t, "theta", theta, ARM_ANGLE_LIMIT, "rad", why)


def check_cutoff(source: str | None, cutoff: float, dt: float) -> None:
    """Refuse a filter cut-off that is not positive and below 0.9 × the Nyquist frequency.

    Raises:
        DataError: naming the cut-off and the sample time (with a hint when the sample time
            reads like milliseconds).
    """
    nyquist = 0.5 / dt
    ok = isinstance(cutoff, int | float | np.integer | np.floating) and not isinstance(cutoff, bool)
    if not (ok and math.isfinite(cutoff) and 0 < cutoff < 0.9 * nyquist):
        hint = " (is t in seconds? the step reads like milliseconds)" if dt >= 0.5 else ""
        raise DataError(
            source,
            f"filter cut-off {cutoff!r} Hz must be positive and below 0.9 x the Nyquist "
            f"frequency {nyquist:.4g} Hz of the sample time {dt:.4g} s{hint}",
        )


def _check_uniform(t: np.ndarray, src: str | None) -> None:
    step = np.diff(t)
    dt = float(np.median(step))
    if not dt > 0:
        raise DataError(src, f"time does not increase (median step {dt!r} s)")
    off = np.abs(step - dt) > UNIFORM_TOLERANCE * dt
    if off.any():
        k = int(np.argmax(off))
        raise DataError(
            src,
            f"not uniformly sampled: step {step[k]:.6g} s from t = {t[k]:.6g} s, the median "
            f"step is {dt:.6g} s (tolerance {UNIFORM_TOLERANCE:g} relative)",
            line=k + 3,  # header is line 1, sample k is line k + 2, its successor k + 3
        )


def read_motion(path: str | Path, *, field: str = "data") -> MotionData:
    """Read a motion data file (see the module docstring); ``field`` is what errors about
    reading it name (``"data"``, ``"--validate"``).

    Raises:
        ParameterError: the file cannot be read or is not UTF-8 text (naming the file).
        DataError: wrong header, a bad row (naming the line), non-finite values,
            non-uniform sampling, too few samples.
    """
    src = str(path)
    text = read_text_input(path, field=field)
    lines = text.splitlines()
    if not lines or not lines[0].strip():
        raise DataError(src, f"empty: expected the header {','.join(DATA_HEADER)}", line=1)
    cells = lines[0].split(",")
    names = tuple(_UNIT.sub("", c).strip().lower() for c in cells)
    if names == EXCITATION_COLUMNS:
        sidecar = Path(src).with_suffix(".json")
        raise DataError(
            src,
            "holds a motion without torques (t, theta, dtheta, ddtheta, as 'par4 excite' "
            "writes it): identification needs the torques tau1..tau4 [N m] measured along "
            "the motion; record them on the robot, or simulate them with 'par4 identify "
            f"--simulate --excitation {sidecar}'",
            line=1,
        )
    if names != DATA_HEADER:
        raise DataError(
            src, f"header is {lines[0].strip()!r}, expected {','.join(DATA_HEADER)!r}", line=1
        )
    for cell, name in zip(cells, names):
        m = _UNIT.search(cell)
        kind = name.rstrip("0123456789")
        if m is not None and m.group(1).strip() not in UNITS[kind]:
            raise DataError(
                src,
                f"column {name} is in [{m.group(1).strip()}], expected "
                f"[{UNITS[kind][0]}] (convert the data to SI units)",
                line=1,
            )
    rows = []
    for i, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cells = line.split(",")
        if len(cells) != len(DATA_HEADER):
            raise DataError(src, f"{len(cells)} values, expected {len(DATA_HEADER)}", line=i)
        try:
            row = [float(c) for c in cells]
        except ValueError:
            bad = next(c for c in cells if not _is_float(c))
            raise DataError(src, f"not a number: {bad.strip()!r}", line=i) from None
        for name, v in zip(DATA_HEADER, row):
            if not math.isfinite(v):
                raise DataError(src, f"{name} is not a finite number ({v!r})", line=i)
        rows.append(row)
    if len(rows) < MIN_SAMPLES:
        raise DataError(src, f"too few samples: {len(rows)}, need at least {MIN_SAMPLES}")
    a = np.array(rows)
    return MotionData(a[:, 0], a[:, 1:5], a[:, 5:9], source=src)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


@dataclass(frozen=True)
class StateEstimate:
    """States estimated from motion data (after trimming the filter's ends).

    Attributes:
        t: times (M,) [s].
        theta, dtheta, ddtheta: filtered θ and its central differences (M, n).
        tau: the measured torques at those samples (M, n) [N m].
        cutoff: the filter's cut-off [Hz]; order: its order (per pass); trim: samples
            dropped at each end; dt: the sample time [s]; source: the data's source.
    """

    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    tau: np.ndarray
    cutoff: float
    order: int
    trim: int
    dt: float
    source: str | None = None

    def __len__(self) -> int:
        return self.t.size

    @classmethod
    def given(cls, t, theta, dtheta, ddtheta, tau, source: str | None = None) -> StateEstimate:
        """Exact states (of a simulation), in this form: nothing filtered or trimmed."""
        t = np.asarray(t, dtype=float)
        dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
        arrs = (np.asarray(a, dtype=float) for a in (theta, dtheta, ddtheta, tau))
        return cls(t, *arrs, cutoff=math.inf, order=0, trim=0, dt=dt, source=source)

    def settings(self) -> dict:
        """How the states were estimated, for results."""
        if self.order == 0:
            return {"states": "given (exact)", "sample_time_s": self.dt}
        return {
            "filter": f"Butterworth order {self.order}, zero-phase (sosfiltfilt), on theta",
            "cutoff_hz": self.cutoff,
            "derivatives": "central differences of the filtered theta",
            "trim_samples": self.trim,
            "parallel_filter": "tau and the regressor's columns through the same filter, "
            "trimmed again",
            "covariance_lag_samples": self.correlation_lag,
            "sample_time_s": self.dt,
        }

    @property
    def correlation_lag(self) -> int:
        """Samples over which the filter correlates its outputs: one cut-off period,
        ⌈1/(f_c Δt)⌉ (0 for given states)."""
        return 0 if self.order == 0 else int(math.ceil(1.0 / (self.cutoff * self.dt)))

    @property
    def independent_fraction(self) -> float:
        """The share of the samples that the filter leaves independent: a record
        band-limited to f_c holds 2 f_c T independent values (Nyquist), min(1, 2 f_c Δt)
        of its samples (1 for given states)."""
        return 1.0 if self.order == 0 else min(1.0, 2.0 * self.cutoff * self.dt)

    def parallel_filter(self, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
        """``arrays`` (time first, M samples) through the filter that estimated the states,
        then trimmed by :attr:`trim` at each end again: Gautier's parallel filtering of both
        sides of τ = Y β, so that the torques lose the same bands as the states. Given
        states pass unchanged.

        Raises:
            DataError: fewer than :data:`MIN_SAMPLES` samples left after the second trim.
        """
        if self.order == 0:
            return arrays
        if len(self) - 2 * self.trim < MIN_SAMPLES:
            raise DataError(
                self.source,
                f"too few samples: {len(self)} states, of which {2 * self.trim} are dropped "
                f"again at the ends by the parallel filter; need at least "
                f"{MIN_SAMPLES + 2 * self.trim}",
            )
        signal = scipy_module("signal", "the parallel filtering")
        sos = signal.butter(self.order, self.cutoff, fs=1.0 / self.dt, output="sos")
        keep = slice(self.trim, len(self) - self.trim)
        return tuple(signal.sosfiltfilt(sos, a, axis=0)[keep] for a in arrays)


def estimate_states(
    data: MotionData, *, cutoff: float = DEFAULT_CUTOFF, order: int = FILTER_ORDER
) -> StateEstimate:
    """θ, θ̇, θ̈ from sampled θ: zero-phase Butterworth low-pass, then central differences.

    Args:
        data: the motion.
        cutoff: the filter's cut-off [Hz], below the Nyquist frequency 1/(2Δt).
        order: the filter's order (per pass), a positive integer.

    Raises:
        DataError: the cut-off is not below the Nyquist frequency, an order that is not a
            positive integer, or too few samples are left after dropping
            :data:`TRIM_PERIODS` cut-off periods at each end.
    """
    if not isinstance(data, MotionData):
        raise InvalidTypeError(f"data must be a MotionData, got {type(data).__name__}")
    if isinstance(order, bool) or not isinstance(order, int | np.integer) or order < 1:
        raise DataError(data.source, f"filter order must be a positive integer, got {order!r}")
    signal = scipy_module("signal", "the state estimation (zero-phase filtering)")
    dt = data.dt
    check_cutoff(data.source, cutoff, dt)
    span = len(data) * dt
    if TRIM_PERIODS / cutoff >= span / 2:
        raise DataError(
            data.source,
            f"filter cut-off {cutoff:g} Hz too low for {span:.6g} s of data: two of its "
            f"periods ({TRIM_PERIODS / cutoff:.6g} s) are dropped at each end; use a cut-off "
            f"above {2 * TRIM_PERIODS / span:.3g} Hz or longer data",
        )
    trim = max(1, int(math.ceil(TRIM_PERIODS / (cutoff * dt))))
    if len(data) - 2 * trim < MIN_SAMPLES:
        raise DataError(
            data.source,
            f"too few samples: {len(data)}, of which {2 * trim} are dropped at the ends (two "
            f"periods of the {cutoff:g} Hz filter); need at least {MIN_SAMPLES + 2 * trim}",
        )
    sos = signal.butter(order, cutoff, fs=1.0 / dt, output="sos")
    theta = signal.sosfiltfilt(sos, data.theta, axis=0)
    dtheta = np.empty_like(theta)
    ddtheta = np.empty_like(theta)
    dtheta[1:-1] = (theta[2:] - theta[:-2]) / (2.0 * dt)
    ddtheta[1:-1] = (theta[2:] - 2.0 * theta[1:-1] + theta[:-2]) / dt**2
    keep = slice(trim, len(data) - trim)
    return StateEstimate(
        t=data.t[keep],
        theta=theta[keep],
        dtheta=dtheta[keep],
        ddtheta=ddtheta[keep],
        tau=data.tau[keep],
        cutoff=float(cutoff),
        order=int(order),
        trim=trim,
        dt=dt,
        source=data.source,
    )
