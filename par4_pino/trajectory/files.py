"""Trajectories as CSV files, in the columns and units of ``par4 trajectory``.

One header row (units in brackets), then one row per sample: t [s], χ = (x, y, z, φ)
[m, rad], χ̇, χ̈, θ [rad], θ̇, θ̈ (the jerk is not written; read back it is the centred
difference of χ̈). Reading checks every column is there, every number finite, and the times
strictly increasing and uniformly sampled (the closed loop samples at the trajectory's dt).
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_open, check_path_type, read_text_input
from ..errors import InputFileNotFoundError, TrajectoryFileError
from ._limits import MAX_SAMPLES

#: A :class:`~par4_pino.trajectory.Trajectory` (not imported: it imports this module).
Trajectory = Any

__all__ = ["CSV_HEADER", "UNIFORM_TOLERANCE", "read_csv", "write_csv"]

_TASK = (("x", "m"), ("y", "m"), ("z", "m"), ("phi", "rad"))
_JOINTS = tuple(f"theta{k}" for k in range(1, 5))


def _header() -> list[str]:
    head = ["t [s]"]
    for prefix, per in (("", ""), ("d", "/s"), ("dd", "/s^2")):
        head += [f"{prefix}{n} [{u}{per}]" for n, u in _TASK]
    for prefix, per in (("", ""), ("d", "/s"), ("dd", "/s^2")):
        head += [f"{prefix}{n} [rad{per}]" for n in _JOINTS]
    return head


#: The columns of a trajectory CSV, each with its unit.
CSV_HEADER: tuple[str, ...] = tuple(_header())
#: Largest departure of a time step from the mean step, relative to it, of a uniform sampling
#: (times written with the decimals of dt round to ~1e-16 s; 1e-6 flags a real gap).
UNIFORM_TOLERANCE = 1e-6
_BLOCKS = ("chi", "dchi", "ddchi", "theta", "dtheta", "ddtheta")


def uniform_step(t: np.ndarray) -> float | int:
    """The sample time of strictly increasing, uniformly sampled times ``t`` (N ≥ 2) [s]
    (the mean step to 12 significant digits), or
    the index k of the first step t[k+1] − t[k] that is not positive (as a negative −k−1)
    or not uniform (k)."""
    steps = np.diff(t)
    bad = np.flatnonzero(~(steps > 0))
    if bad.size:
        return -int(bad[0]) - 1
    dt = (t[-1] - t[0]) / (t.size - 1)
    off = np.flatnonzero(np.abs(steps - dt) > UNIFORM_TOLERANCE * dt)
    # 12 significant digits: the dt the samples were made with (1e-4, not 1e-4 + 1 ulp)
    return int(off[0]) if off.size else float(f"{dt:.12g}")


def write_csv(tr: Trajectory, path: str | Path) -> Path:
    """Write ``tr`` to ``path`` (atomically); numbers round-trip (``repr``)."""
    check_path_type(path, "trajectory CSV")
    data = np.column_stack([tr.t, *(getattr(tr, k) for k in _BLOCKS)]) + 0.0
    path = Path(path)
    with atomic_open(path, "w", newline="") as fh:
        fh.write(",".join(CSV_HEADER) + "\n")
        fh.writelines(",".join(map(repr, row)) + "\n" for row in data.tolist())
    return path


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a trajectory CSV file, by :class:`Trajectory` field (``t``, ``chi``, ...,
    ``jerk``; see ``Trajectory.from_csv``).

    Raises:
        InputFileNotFoundError: no such file.
        TrajectoryFileError: naming the line and column: a missing or unknown column, a
            value that is not a finite number, fewer than two samples, times not strictly
            increasing or not uniformly sampled.
    """
    check_path_type(path, "trajectory CSV")
    p = Path(path)
    if not p.is_file():
        why = "a directory, not a file" if p.is_dir() else "no such file"
        raise InputFileNotFoundError(p, "trajectory CSV", why)
    text = read_text_input(p, field="trajectory CSV")  # UTF-8 (its BOM dropped), or named
    rows = list(csv.reader(io.StringIO(text, newline="")))
    if not rows:
        raise TrajectoryFileError(p, "the file is empty (expected a header row and samples)")
    header = [h.strip() for h in rows[0]]
    missing = [h for h in CSV_HEADER if h not in header]
    if missing and len(header) == 1 and (";" in header[0] or "\t" in header[0]):
        sep = "semicolons" if ";" in header[0] else "tabs"
        raise TrajectoryFileError(p, f"the columns are separated by {sep}: use commas", row=1)
    if missing:
        raise TrajectoryFileError(
            p, f"missing column (the columns of par4 trajectory: {', '.join(CSV_HEADER)})",
            row=1, column=missing[0],
        )  # fmt: skip
    extra = [h for h in header if h not in CSV_HEADER]
    if extra or len(header) != len(set(header)):
        what = extra[0] if extra else next(h for h in header if header.count(h) > 1)
        raise TrajectoryFileError(p, "unknown or repeated column", row=1, column=what)
    body = rows[1:]
    if len(body) < 2:
        raise TrajectoryFileError(p, f"{len(body)} sample(s): a trajectory needs at least 2")
    if len(body) > MAX_SAMPLES:
        raise TrajectoryFileError(p, f"{len(body)} samples, more than MAX_SAMPLES {MAX_SAMPLES}")
    data = np.empty((len(body), len(CSV_HEADER)))
    order = [header.index(h) for h in CSV_HEADER]
    for i, row in enumerate(body):
        line = i + 2
        if len(row) != len(header):
            raise TrajectoryFileError(
                p, f"{len(row)} values, the header has {len(header)}", row=line
            )
        for j, col in enumerate(order):
            text = row[col].strip()
            try:
                v = float(text)
            except ValueError:
                raise TrajectoryFileError(
                    p, f"not a number: {text!r}", row=line, column=CSV_HEADER[j]
                ) from None
            if not math.isfinite(v):
                raise TrajectoryFileError(
                    p, f"not finite: {text!r}", row=line, column=CSV_HEADER[j]
                )
            data[i, j] = v
    t = data[:, 0]
    step = uniform_step(t)
    if isinstance(step, int):
        k = -step - 1 if step < 0 else step
        why = "not strictly increasing" if step < 0 else "not uniformly sampled"
        raise TrajectoryFileError(
            p,
            f"time {why}: t = {float(t[k + 1])!r} s after t = {float(t[k])!r} s "
            f"(the mean step is {(t[-1] - t[0]) / (t.size - 1):.6g} s)",
            row=k + 3,
            column=CSV_HEADER[0],
        )
    blocks = {name: data[:, 1 + 4 * b : 5 + 4 * b] for b, name in enumerate(_BLOCKS)}
    jerk = np.gradient(blocks["ddchi"], step, axis=0)
    return {"t": t.copy(), "jerk": jerk, **{k: v.copy() for k, v in blocks.items()}}
