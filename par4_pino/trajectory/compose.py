"""Longer references from one trajectory: a cycle repeated, with dwells, and a hold at the end.

A *leg* is the trajectory given (the paper's cycle is one leg, pick to place). ``repeat``
traverses it ``cycles`` times: as it is when it returns to its start (θ and χ at the end equal
those at the start: a round trip such as the Adept cycle), otherwise alternately forward and
time-reversed (pick → place → pick ...; χ_r(t) = χ(T − t), χ̇_r(t) = −χ̇(T − t),
χ̈_r(t) = χ̈(T − t), the jerk's sign flipped, and the same in θ), with an optional dwell at rest
between legs. ``hold`` extends the reference at rest at its last pose (θ̇ = θ̈ = 0) up to a
given time. The pieces share their junction sample, so the samples stay uniform at the leg's dt.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import TrajectoryError
from ._limits import MAX_SAMPLES

#: A :class:`~par4_pino.trajectory.Trajectory` (not imported: it imports this module).
Trajectory = Any

__all__ = ["REST_TOLERANCE", "hold", "repeat"]

#: Largest |θ̇| [rad/s], |θ̈| [rad/s²] (and the same in χ) at the ends of a leg that is "at
#: rest": the 4-5-6-7 profile gives exact zeros, a planned trajectory round-off.
REST_TOLERANCE = 1e-6
_FIELDS = ("chi", "dchi", "ddchi", "jerk", "theta", "dtheta", "ddtheta")
_ODD = ("dchi", "jerk", "dtheta")  # the derivatives whose sign a time reversal flips


def _seconds(value: Any, what: str) -> float:
    try:
        x = float("nan") if isinstance(value, bool) else float(value)
    except (TypeError, ValueError):
        x = float("nan")
    if not np.isfinite(x):
        raise TrajectoryError(f"{what} must be a finite number of seconds, got {value!r}")
    return x


def _samples(seconds: float, dt: float, what: str) -> int:
    if seconds / dt + 1 > MAX_SAMPLES:
        _too_long(seconds / dt + 1)
    k = round(seconds / dt)
    if seconds < 0 or abs(k * dt - seconds) > 1e-9 * max(dt, seconds):
        raise TrajectoryError(
            f"{what} = {seconds!r} s must be a non-negative multiple of the sample time "
            f"dt = {dt!r} s"
        )
    return int(k)


def _too_long(n: float) -> None:
    raise TrajectoryError(
        f"the longer reference would have {n:.6g} samples, more than MAX_SAMPLES {MAX_SAMPLES}"
    )


def _at_rest(tr: Trajectory, k: int) -> bool:
    return all(
        np.max(np.abs(getattr(tr, f)[k])) <= REST_TOLERANCE
        for f in ("dchi", "ddchi", "dtheta", "ddtheta")
    )


def _build(tr: Trajectory, blocks: dict[str, list[np.ndarray]]) -> Trajectory:
    n = sum(a.shape[0] for a in blocks["theta"])
    if n > MAX_SAMPLES:  # before any copy of the pieces
        _too_long(n)
    arrays = {k: np.concatenate(v) for k, v in blocks.items()}
    t = tr.t[0] + np.arange(n) * tr.dt
    return type(tr)(t=t, spec=None, **arrays)


def _rest(tr: Trajectory, k: int, count: int) -> dict[str, np.ndarray]:
    """``count`` samples at rest at sample ``k``'s pose."""
    out = {}
    for f in _FIELDS:
        row = getattr(tr, f)[k]
        out[f] = np.repeat(row[None, :] if f in ("chi", "theta") else 0 * row[None, :], count, 0)
    return out


def repeat(tr: Trajectory, cycles: int, *, dwell: float = 0.0) -> Trajectory:
    """``tr`` traversed ``cycles`` times (see the module docstring), a dwell of ``dwell``
    seconds at rest between legs (``spec`` None).

    Raises:
        TrajectoryError: ``cycles`` not a positive integer, a dwell that is not a multiple
            of the sample time, or a leg that does not start and end at rest (within
            :data:`REST_TOLERANCE`) when it is repeated or dwelt on.
    """
    if isinstance(cycles, bool) or not isinstance(cycles, int | np.integer) or cycles < 1:
        raise TrajectoryError(f"cycles must be a positive integer, got {cycles!r}")
    dt = tr.dt
    wait = _samples(_seconds(dwell, "dwell"), dt, "dwell")
    if cycles == 1 and wait == 0:
        return tr
    if len(tr) + (cycles - 1) * (len(tr) - 1 + wait) > MAX_SAMPLES:  # before any copy
        _too_long(len(tr) + (cycles - 1) * (len(tr) - 1 + wait))
    if not (_at_rest(tr, 0) and _at_rest(tr, -1)):
        raise TrajectoryError(
            "a repeated cycle must start and end at rest (|θ̇|, |θ̈| ≤ "
            f"{REST_TOLERANCE:g}); this one does not"
        )
    returns = bool(
        np.max(np.abs(tr.theta[-1] - tr.theta[0])) <= 1e-9
        and np.max(np.abs(tr.chi[-1] - tr.chi[0])) <= 1e-9
    )
    blocks: dict[str, list[np.ndarray]] = {f: [getattr(tr, f)] for f in _FIELDS}
    for leg in range(1, cycles):
        backward = not returns and leg % 2 == 1
        if wait:
            at = 0 if (not returns and leg % 2 == 0) else -1  # where the last leg ended
            for f, a in _rest(tr, at, wait).items():
                blocks[f].append(a)
        for f in _FIELDS:
            a = getattr(tr, f)
            if backward:
                a = -a[::-1] if f in _ODD else a[::-1]
            blocks[f].append(a[1:])  # the junction sample is the last one's
    return _build(tr, blocks)


def hold(tr: Trajectory, until: float) -> Trajectory:
    """``tr`` extended at rest at its last pose until time ``until`` [s] (``spec`` None; the
    trajectory itself if it already ends there).

    Raises:
        TrajectoryError: ``until`` before the trajectory's end, or not on its sample grid.
    """
    end = float(tr.t[-1])
    dt = tr.dt
    until = _seconds(until, "the time held")
    if not until >= end - 1e-9 * dt:
        raise TrajectoryError(
            f"the simulated time {until!r} s must be at least the reference's end {end!r} s"
        )
    extra = _samples(until - end if until > end else 0.0, dt, "the time held")
    if extra == 0:
        return tr
    blocks = {f: [getattr(tr, f), a] for f, a in _rest(tr, -1, extra).items()}
    return _build(tr, blocks)
