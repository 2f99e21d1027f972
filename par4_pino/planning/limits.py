r"""Actuator limits as the planners use them: peak torque, joint speed, torque-speed envelope.

The envelope (``[actuators]`` of the parameter file, issue 20): |τ_i| ≤ τ_peak,i up to the
knee speed ω_k,i, then falling linearly to 0 at the maximum speed ω_max,i:

.. math::
    |τ_i| ≤ \min\Bigl(τ_{p,i},\ τ_{p,i}\frac{ω_{max,i} − |\dot θ_i|}{ω_{max,i} − ω_{k,i}}\Bigr),
    \qquad |\dot θ_i| ≤ ω_{max,i}.

``margin`` ∈ (0, 1] scales every limit (plan at 90 %: ``margin=0.9``), torques and speeds
alike, so a controller keeps the rest.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import LimitError

__all__ = ["FALLBACK_MAX_SPEED", "FALLBACK_PEAK_TORQUE", "Limits"]

#: Peak torque when the parameters carry no ``actuators`` [N m]: the paper's saturation
#: (Fig. 12).
FALLBACK_PEAK_TORQUE = 100.0
#: Joint speed limit when the parameters carry no ``actuators`` [rad/s] (the default of the
#: ``[actuators]`` section: an assumption, well above the paper's cycle).
FALLBACK_MAX_SPEED = 30.0


def _positive(name: str, value: Any, n: int, *, finite: bool = False) -> np.ndarray:
    try:
        v = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    except (TypeError, ValueError):
        raise LimitError(name, f"must be one number or {n}, got {value!r}") from None
    for k, x in enumerate(v):
        if not (x > 0) or (finite and not np.isfinite(x)):  # NaN too
            what = "positive finite" if finite else "positive"
            raise LimitError(name, f"must be a {what} number, got {float(x)!r}", joint=k + 1)
    return v


@dataclass(frozen=True)
class Limits:
    """Per-joint actuator limits, at the joint.

    Attributes:
        peak_torque: τ_peak [N m], (n,).
        max_speed: ω_max [rad/s], (n,) (inf: none).
        knee_speed: ω_k [rad/s], (n,) with ω_k < ω_max, or None (flat peak torque up to
            ω_max).
        margin: the fraction of every limit used, in (0, 1].
    """

    peak_torque: np.ndarray
    max_speed: np.ndarray
    knee_speed: np.ndarray | None = None
    margin: float = 1.0

    def __post_init__(self) -> None:
        n = np.size(self.peak_torque)
        try:
            m = float(self.margin) if np.ndim(self.margin) == 0 else float("nan")
        except (TypeError, ValueError):
            m = float("nan")
        if isinstance(self.margin, bool) or not (0 < m <= 1):
            raise LimitError("margin", f"must be in (0, 1], got {self.margin!r}")
        object.__setattr__(self, "margin", m)
        tau = _positive("peak_torque", self.peak_torque, n, finite=True)
        object.__setattr__(self, "peak_torque", tau)
        object.__setattr__(self, "max_speed", _positive("max_speed", self.max_speed, n))
        if self.knee_speed is not None:
            knee = _positive("knee_speed", self.knee_speed, n)
            for k in range(n):
                if not knee[k] < self.max_speed[k]:
                    raise LimitError(
                        "knee_speed",
                        f"must be below max_speed ({self.max_speed[k]:g} rad/s), got {knee[k]:g}",
                        joint=k + 1,
                    )
            object.__setattr__(self, "knee_speed", knee)

    @classmethod
    def from_robot(cls, robot: Any, margin: float = 1.0) -> Limits:
        """The limits of ``robot.params.actuators`` (peak torque, max speed, knee speed),
        or, for parameters without actuators, the paper's 100 N m and
        :data:`FALLBACK_MAX_SPEED` on every joint."""
        act = getattr(robot.params, "actuators", None)
        n = robot.params.n_limbs
        if act is None:
            return cls(
                np.full(n, FALLBACK_PEAK_TORQUE), np.full(n, FALLBACK_MAX_SPEED), None, margin
            )
        knee = getattr(act, "knee_speed", None)
        return cls(
            np.asarray(act.peak_torque, dtype=float),
            np.asarray(act.max_speed, dtype=float),
            None if knee is None else np.asarray(knee, dtype=float),
            margin,
        )

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.peak_torque.size)

    @property
    def torque(self) -> np.ndarray:
        """The usable peak torque, margin · τ_peak [N m], (n,)."""
        return self.margin * self.peak_torque

    @property
    def speed(self) -> np.ndarray:
        """The usable speed, margin · ω_max [rad/s], (n,)."""
        return self.margin * self.max_speed

    @property
    def slope(self) -> np.ndarray:
        """κ = τ_peak/(ω_max − ω_k) of the falling envelope, margin applied to torque and
        speed alike [N m s/rad], (n,); zeros without a knee."""
        if self.knee_speed is None:
            return np.zeros(self.n)
        return self.torque / (self.speed - self.margin * self.knee_speed)

    def torque_limit(self, dtheta) -> np.ndarray:
        """The usable |τ| at joint speeds θ̇ [rad/s], (..., n) [N m] (0 beyond the speed
        limit)."""
        w = np.abs(np.asarray(dtheta, dtype=float))
        lim = np.broadcast_to(self.torque, w.shape).copy()
        if self.knee_speed is not None:
            lim = np.minimum(lim, self.slope * (self.speed - w))
        return np.where(w <= self.speed, np.maximum(lim, 0.0), 0.0)

    def usage(self, dtheta, tau) -> tuple[np.ndarray, np.ndarray]:
        """(|τ| / torque limit at θ̇, |θ̇| / speed limit), each (..., n): ≤ 1 within limits."""
        with np.errstate(divide="ignore", invalid="ignore"):
            lim = self.torque_limit(dtheta)
            t = np.where(lim > 0, np.abs(tau) / lim, np.inf)
        return t, np.abs(np.asarray(dtheta)) / self.speed

    def check_joints(self, n: int) -> None:
        """Raise LimitError unless these are the limits of ``n`` joints (the robot's)."""
        if self.n != n:
            raise LimitError("peak_torque", f"has {self.n} joints, the robot has {n}")

    def check_gravity(self, s: np.ndarray, gravity: np.ndarray) -> None:
        """Raise LimitError if gravity alone, |G_i(s)|, reaches the usable torque somewhere
        (naming the joint and the first such s): no motion at all would respect the limit."""
        self.check_joints(np.shape(gravity)[-1])
        bad = ~(np.abs(gravity) < self.torque)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise LimitError(
                "peak_torque",
                f"gravity alone needs |G| = {abs(gravity[k, j]):.6g} N m at s = {s[k]:.6g}, "
                f"at or above the usable {self.torque[j]:.6g} N m "
                f"(margin {self.margin:g})",
                joint=int(j) + 1,
                s=s[k],
            )

    def describe(self) -> dict[str, Any]:
        """Plain data, for summaries."""
        return {
            "peak_torque": self.peak_torque.tolist(),
            "max_speed": self.max_speed.tolist(),
            "knee_speed": None if self.knee_speed is None else self.knee_speed.tolist(),
            "margin": self.margin,
        }
