"""Tracking metrics of §V (Table III and beyond).

Convergence time (the paper does not define it): the first time after which the tracking
error of a joint stays within ``band`` for the rest of the run; ``band`` defaults to 1 % of
the paper's initial error 0.2 rad, i.e. 2·10⁻³ rad. "After the transient" figures use the
samples from ``settle_time`` (0.1 s, a fifth of the cycle) on: right after the convergence
time the error sits at the band by construction, so that window would say nothing.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Protocol

import numpy as np

DEFAULT_BAND = 2e-3
DEFAULT_SETTLE_TIME = 0.1


@dataclass(frozen=True)
class Metrics:
    """Per-joint metrics of one run; every array is (n,), one entry per joint.

    Attributes:
        mean_error: signed mean of e over the run (Table III) [rad].
        mean_abs_error: mean |e| [rad].
        rms_error: root mean square of e [rad].
        max_abs_error_after: max |e| for t ≥ settle_time [rad]; NaN for a run that ends
            before settle_time (None in :meth:`to_dict`, "n/a" in the CLI's text).
        convergence_time: see the module docstring [s]; NaN for a joint that never
            converged (None in :meth:`to_dict`, "not converged" in the CLI's text).
        peak_torque: max |τ| applied [N m].
        saturation_time: time spent at the torque limit [s]: the periods whose held torque
            is at the limit in effect (per joint, at the envelope), at most the run's duration.
        controller_us_per_step: the controller's online computing cost per step [µs], or
            None where it was not measured (the compiled engine times the whole loop only).
        band: the band used for convergence [rad].
        settle_time: start of the window of ``max_abs_error_after`` [s].
        ee_rms_position_mm, ee_max_position_mm_after: RMS over the run, and max for
            t ≥ settle_time, of the end-effector's position error |p − p_d| [mm] (the plant's
            FK(θ) against χ_d); None for a result without poses.
        ee_rms_rotation_mrad, ee_max_rotation_mrad_after: the same of |φ − φ_d| [mrad].
    """

    mean_error: np.ndarray
    mean_abs_error: np.ndarray
    rms_error: np.ndarray
    max_abs_error_after: np.ndarray
    convergence_time: np.ndarray
    peak_torque: np.ndarray
    saturation_time: np.ndarray
    controller_us_per_step: float | None
    band: float
    settle_time: float
    ee_rms_position_mm: float | None = None
    ee_max_position_mm_after: float | None = None
    ee_rms_rotation_mrad: float | None = None
    ee_max_rotation_mrad_after: float | None = None

    def to_dict(self) -> dict:
        """Plain data (lists), for JSON; a figure that does not exist (a joint that never
        converged, an unmeasured cost) is None."""

        def plain(v):
            if isinstance(v, np.ndarray):
                return [None if not np.isfinite(x) else float(x) for x in v.tolist()]
            if isinstance(v, float) and not np.isfinite(v):
                return None
            return v

        return {k: plain(v) for k, v in asdict(self).items()}


class Run(Protocol):
    """What the metrics read of a run (a :class:`~par4_pino.simulation.SimulationResult`)."""

    t: np.ndarray
    tau: np.ndarray
    dtheta: np.ndarray
    settings: dict[str, Any]
    timing: dict[str, float]

    @property
    def error(self) -> np.ndarray: ...


def convergence_times(t: np.ndarray, error: np.ndarray, band: float = DEFAULT_BAND) -> np.ndarray:
    """First time after which |e_i| ≤ band for good, per joint, (n,) [s]; NaN if never."""
    outside = np.abs(error) > band
    out = np.full(error.shape[1], np.nan)
    for j in range(error.shape[1]):
        idx = np.flatnonzero(outside[:, j])
        if idx.size == 0:
            out[j] = t[0]
        elif idx[-1] + 1 < t.size:
            out[j] = t[idx[-1] + 1]
    return out


def compute_metrics(
    result: Run, band: float = DEFAULT_BAND, settle_time: float = DEFAULT_SETTLE_TIME
) -> Metrics:
    """The metrics of one run (see :class:`Metrics`)."""
    e, t = result.error, result.t
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    tc = convergence_times(t, e, band)
    window = t >= settle_time
    after = np.max(np.abs(e[window]), axis=0) if window.any() else np.full(e.shape[1], np.nan)
    from .period import TorqueLimits

    limits = TorqueLimits.from_settings(result.settings, e.shape[1])
    # the torque of a sample is held over the period that follows it: the last sample's is
    # never applied (N samples span N − 1 periods, the run's duration)
    held = result.tau[:-1]
    saturated = np.abs(held) >= limits(result.dtheta[:-1]) * (1 - 1e-12)
    cost = result.timing.get("controller_s_per_step")
    ee = {}
    dp = getattr(result, "ee_position_error", None)
    dphi = getattr(result, "ee_rotation_error", None)
    if dp is not None and dphi is not None:
        for key, err, scale in (("position_mm", dp, 1e3), ("rotation_mrad", dphi, 1e3)):
            ee[f"ee_rms_{key}"] = float(np.sqrt(np.mean(err**2)) * scale)
            late = np.abs(err[window])
            ee[f"ee_max_{key}_after"] = float(late.max() * scale) if late.size else None
    return Metrics(
        **ee,
        mean_error=e.mean(axis=0),
        mean_abs_error=np.abs(e).mean(axis=0),
        rms_error=np.sqrt(np.mean(e**2, axis=0)),
        max_abs_error_after=after,
        convergence_time=tc,
        peak_torque=np.max(np.abs(result.tau), axis=0),
        saturation_time=saturated.sum(axis=0) * dt,
        controller_us_per_step=(
            None if cost is None or not np.isfinite(cost) else float(cost) * 1e6
        ),
        band=band,
        settle_time=settle_time,
    )
