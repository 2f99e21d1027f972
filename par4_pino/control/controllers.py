r"""The three controllers of §IV–V: TFPD (eq 31), fuzzy-tuned TFFPD (eqs 33–34) and CTC (eq 49).

Each control law is written once and evaluates either on numpy arrays (the reference
simulation loop) or on CasADi expressions (the compiled closed loop), chosen by ``ops``.

Sign conventions (the paper's are inconsistent, see ``docs/paper-notes.md``): the tracking
error is e = θ − θ_d (eq 27) for every controller. TFPD and TFFPD apply
τ = τ_d − (K_p e + K_d ė) (eqs 29, 31): negative feedback, stable. CTC applies
τ = M(θ) u + C(θ, θ̇) θ̇ + G(θ) with u = θ̈_d − K_cd ė − K_cp e (eq 49 with the signs that make
the error dynamics ë + K_cd ė + K_cp e = 0 stable; the paper writes + for both terms).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from ..errors import ParameterError
from .fuzzy import DEFAULT_WIDTHS, FuzzyTuner

#: The controller names understood by :func:`make_controller`.
CONTROLLERS = ("tfpd", "tffpd", "ctc")


class Reference(NamedTuple):
    """One sample of the reference: θ_d, θ̇_d, θ̈_d [rad, /s, /s²] and τ_d [N m] (eq 31)."""

    theta: Any
    dtheta: Any
    ddtheta: Any
    tau: Any


class ControlOutput(NamedTuple):
    """A controller's output: torque command [N m] (before saturation) and the gains used."""

    tau: Any
    kp: Any
    kd: Any


#: Dynamics callback of CTC: (θ, θ̇) → (M, C θ̇, G) of the simplified model.
Dynamics = Callable[[Any, Any], tuple[Any, Any, Any]]


def _gain_vector(name: str, value: Any) -> np.ndarray:
    v = np.broadcast_to(np.asarray(value, dtype=float), (4,)).copy()
    if not np.all(np.isfinite(v)) or np.any(v < 0):
        raise ParameterError(name, f"gains must be finite and non-negative, got {value!r}")
    return v


def _const(v: np.ndarray, symbolic: bool) -> Any:
    return ca.DM(v) if symbolic else v


def _is_symbolic(x: Any) -> bool:
    return isinstance(x, ca.SX | ca.MX)


@dataclass(frozen=True)
class TFPD:
    """PD with offline torque feedforward, eq (31): τ = τ_d − (K_p e + K_d ė).

    Attributes:
        kp: K_p, (4,) or a scalar [N m/rad] (§V: 2·10⁴).
        kd: K_d, (4,) or a scalar [N m s/rad] (§V: 2·10²).
    """

    kp: Any = 2e4
    kd: Any = 2e2
    name: str = field(default="tfpd", init=False)
    needs_model: bool = field(default=False, init=False)

    def __post_init__(self):
        object.__setattr__(self, "kp", _gain_vector("kp", self.kp))
        object.__setattr__(self, "kd", _gain_vector("kd", self.kd))

    def _gains(self, e, de, widths):
        sym = _is_symbolic(e)
        return _const(self.kp, sym), _const(self.kd, sym)

    def control(
        self, theta, dtheta, ref: Reference, *, dynamics=None, widths=None
    ) -> ControlOutput:
        """τ of eq (31) at the measured state (numpy or CasADi)."""
        e, de = theta - ref.theta, dtheta - ref.dtheta
        kp, kd = self._gains(e, de, widths)
        return ControlOutput(ref.tau - (kp * e + kd * de), kp, kd)

    def settings(self) -> dict:
        """Plain-data description (saved with results)."""
        return {"name": self.name, "kp": self.kp.tolist(), "kd": self.kd.tolist()}


@dataclass(frozen=True)
class TFFPD(TFPD):
    """TFPD with fuzzy-tuned gains, eqs (33)–(34): K'_p = K_p + diag(Δk_p), K'_d = K_d + diag(Δk_d).

    Attributes:
        tuner: the fuzzy tuner (its widths are the paper's 21 bottom widths, eq 47).
    """

    tuner: FuzzyTuner = field(default_factory=FuzzyTuner)
    name: str = field(default="tffpd", init=False)

    def _gains(self, e, de, widths):
        if _is_symbolic(e):
            g = self.tuner.casadi_gains(e, de, widths)
            return ca.DM(self.kp) + g.dkp, ca.DM(self.kd) + g.dkd
        g = self.tuner.gains(e, de)
        return self.kp + g.dkp, self.kd + g.dkd

    def settings(self) -> dict:
        """Plain-data description (saved with results)."""
        t = self.tuner
        return {
            **super().settings(),
            "widths": np.asarray(t.widths).tolist(),
            "input_scale": [list(s) for s in t.input_scale],
            "kp_range": t.kp_range,
            "kd_range": t.kd_range,
            "output_scale": None if t.output_scale is None else list(t.output_scale),
            "joint_controller": list(t.joint_controller),
        }


@dataclass(frozen=True)
class CTC:
    """Computed-torque control, eq (49), on the simplified model evaluated online.

    τ = M(θ) u + C(θ, θ̇) θ̇ + G(θ), u = θ̈_d − K_cd ė − K_cp e.

    Attributes:
        kp: K_cp [1/s²] (§V: 2·10⁴).
        kd: K_cd [1/s] (§V: 4·10²).
    """

    kp: Any = 2e4
    kd: Any = 4e2
    name: str = field(default="ctc", init=False)
    needs_model: bool = field(default=True, init=False)

    def __post_init__(self):
        object.__setattr__(self, "kp", _gain_vector("kp", self.kp))
        object.__setattr__(self, "kd", _gain_vector("kd", self.kd))

    def control(self, theta, dtheta, ref: Reference, *, dynamics: Dynamics, widths=None):
        """τ of eq (49) at the measured state; ``dynamics`` gives M, Cθ̇, G there."""
        e, de = theta - ref.theta, dtheta - ref.dtheta
        sym = _is_symbolic(e)
        kp, kd = _const(self.kp, sym), _const(self.kd, sym)
        M, c, g = dynamics(theta, dtheta)
        u = ref.ddtheta - kd * de - kp * e
        return ControlOutput(M @ u + c + g, kp, kd)

    def settings(self) -> dict:
        """Plain-data description (saved with results)."""
        return {"name": self.name, "kp": self.kp.tolist(), "kd": self.kd.tolist()}


Controller = TFPD | TFFPD | CTC


def make_controller(name: str, *, widths: Any = None, **kwargs: Any) -> Controller:
    """A controller by name: ``"tfpd"``, ``"tffpd"`` or ``"ctc"``.

    Args:
        name: the controller.
        widths: the 21 fuzzy widths of TFFPD (default: Fig. 9/10's); rejected for others.
        **kwargs: gains (``kp``, ``kd``) or, for TFFPD, ``tuner`` options.

    Raises:
        ValueError: unknown name, or widths given to a controller without fuzzy tuning.
    """
    key = str(name).lower()
    if key not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(CONTROLLERS)}")
    if key == "tffpd":
        tuner_keys = {"input_scale", "kp_range", "kd_range", "output_scale", "joint_controller"}
        tuner_kw = {k: kwargs.pop(k) for k in list(kwargs) if k in tuner_keys}
        w = DEFAULT_WIDTHS if widths is None else widths
        return TFFPD(tuner=FuzzyTuner(widths=w, **tuner_kw), **kwargs)
    if widths is not None:
        raise ValueError(f"controller {name!r} has no fuzzy widths; widths apply to 'tffpd'")
    return TFPD(**kwargs) if key == "tfpd" else CTC(**kwargs)


def saturate(tau: Any, limit: float) -> Any:
    """The saturation block of Fig. 12: clip every torque to ±limit [N m]."""
    if not (math.isfinite(limit) and limit > 0):
        raise ValueError(f"torque limit must be finite and positive [N m], got {limit!r}")
    if _is_symbolic(tau):
        return ca.fmin(ca.fmax(tau, -limit), limit)
    return np.clip(tau, -limit, limit)


def uncertainty(theta: Any, dtheta: Any, amplitude: float = 2.0) -> Any:
    """The un-modelled uncertainty of eq (50): f_i = 2 sin θ_i − 2 sin θ̇_i [N m]."""
    if _is_symbolic(theta):
        return amplitude * (ca.sin(theta) - ca.sin(dtheta))
    return amplitude * (np.sin(theta) - np.sin(dtheta))
