r"""Energy and heat (issue 20, item 5): the least ∫τᵀτ at a given cycle time, and the
sustained rate under the actuators' continuous (RMS) torque.

:func:`min_energy` is the free-path problem of :mod:`.ocp` with the cycle time fixed and the
objective ∫τᵀτ dt (``solve_ocp(objective="energy")``); :func:`sustained_rate` the shortest
repeated cycle (dwells included, at rest the motor holds G) whose per-joint RMS torque is
within the continuous torque (``rms_limit``), a one-way path repeated out and back
(:class:`RoundTrip`); :class:`Throughput` gives picks per minute. The RMS bound:
docs/cycle-time.md (Module notes: ``par4_pino.planning.energy``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InvalidInputError
from .limits import Limits
from .ocp import DEFAULT_NODES, Gate, solve_ocp
from .paths import GeometricPath
from .result import PlanResult

__all__ = ["RoundTrip", "Throughput", "min_energy", "motion_energy", "rms_torque", "sustained_rate"]


class RoundTrip(GeometricPath):
    """A one-way path out (s ∈ [0, ½]) and back along itself (s ∈ [½, 1]), at rest at ½."""

    stops = (0.0, 0.5, 1.0)

    def __init__(self, path: GeometricPath):
        if len(path.legs) != 1:
            raise InvalidInputError(
                f"RoundTrip takes a one-way path (one leg), got {len(path.legs)} legs"
            )
        self.base = path
        self.dwell = float(path.dwell)
        self.name = f"{path.name} out and back"

    def _evaluate(self, s: np.ndarray, order: int) -> np.ndarray:
        back = s > 0.5
        u = np.where(back, 2 - 2 * s, 2 * s)
        v = self.base(u, order)
        scale = 2.0**order * np.where(back, (-1.0) ** order, 1.0)
        return v * scale[:, None]


def _fine(robot: Any, plan: PlanResult, model: str, samples: int, duration: float | None):
    """τ on ``samples`` uniform times of ``plan``, time-scaled to ``duration`` (χ̇ ∝ r,
    χ̈ ∝ r², r = T_plan / duration): (t, τ (N, 4))."""
    T = plan.cycle_time
    r = 1.0 if duration is None else T / float(duration)
    t = np.linspace(0.0, T, int(samples))
    m = plan.evaluate(t)
    chi, dchi, ddchi = m["chi"], m["dchi"] * r, m["ddchi"] * r**2
    th, dth, ddth, _ = robot._eval("joint_motion", chi, dchi, ddchi)
    tau = np.asarray(robot.model(model).inverse_dynamics(th, dth, ddth, chi=chi))
    return t / r, tau


def motion_energy(
    robot: Any,
    plan: PlanResult,
    *,
    duration: float | None = None,
    model: str = "complete",
    samples: int = 4001,
) -> float:
    """∫τᵀτ dt [N² m² s] over ``plan`` (dwells included), by the trapezoidal rule on
    ``samples`` uniform times, τ from ``model``; with ``duration``, of the plan scaled in
    time to that duration (the same curve, every speed times r = T/duration)."""
    if duration is not None and plan.path.dwell > 0:
        raise InvalidInputError("time-scaling a plan with dwells is not defined here (dwell > 0)")
    t, tau = _fine(robot, plan, model, samples, duration)
    return float(np.trapezoid(np.sum(tau**2, axis=1), t))


def rms_torque(
    robot: Any, plan: PlanResult, *, model: str = "complete", samples: int = 4001
) -> np.ndarray:
    """Per-joint RMS torque over the whole plan, dwells included, (4,) [N m]."""
    t, tau = _fine(robot, plan, model, samples, None)
    return np.sqrt(np.trapezoid(tau**2, t, axis=0) / plan.cycle_time)


def min_energy(
    robot: Any, cycle: GeometricPath, limits: Limits, cycle_time: float, **options: Any
) -> PlanResult:
    """The free-path motion of least ∫τᵀτ dt taking ``cycle_time`` [s] (dwells included):
    :func:`~par4_pino.planning.ocp.solve_ocp` with ``objective="energy"``, whose keyword
    options it takes; method "ocp-energy", ``settings["energy"]`` = ∫τᵀτ dt [N² m² s].
    """
    return solve_ocp(robot, cycle, limits, objective="energy", cycle_time=cycle_time, **options)


#: An RMS within this fraction of its bound counts as binding (quadrature difference).
THERMAL_TOLERANCE = 0.03


@dataclass(frozen=True)
class Throughput:
    """Peak-limited and sustained (thermal) rates of one repeated cycle.

    Attributes:
        peak: the minimum-time plan under the peak limits.
        sustained: the minimum-time plan under the peak limits and the RMS bounds.
        continuous_torque: τ_cont (4,) [N m].
        rms_peak, rms_sustained: per-joint RMS torque over each plan's cycle (4,) [N m].
    """

    peak: PlanResult
    sustained: PlanResult
    continuous_torque: np.ndarray
    rms_peak: np.ndarray
    rms_sustained: np.ndarray

    @property
    def peak_cycle_time(self) -> float:
        """[s]"""
        return self.peak.cycle_time

    @property
    def sustained_cycle_time(self) -> float:
        """[s]"""
        return self.sustained.cycle_time

    @property
    def picks_per_minute_peak(self) -> float:
        return 60.0 / self.peak.cycle_time

    @property
    def picks_per_minute_sustained(self) -> float:
        return 60.0 / self.sustained.cycle_time

    @property
    def thermal_joints(self) -> tuple[int, ...]:
        """1-based joints whose RMS bound binds in the sustained plan, within
        :data:`THERMAL_TOLERANCE` (the bound is on the nodes' trapezoidal rule, the RMS here
        on 4001 samples: they differ by ~1.3 % at 20 nodes per leg, ~0.4 % at 40); () when
        the peak-limited cycle is sustainable already."""
        if (self.rms_peak <= self.continuous_torque).all():
            return ()
        use = self.rms_sustained / self.continuous_torque
        return tuple(int(j) + 1 for j in np.flatnonzero(use >= 1 - THERMAL_TOLERANCE))

    def summary(self) -> dict[str, Any]:
        """Plain JSON: the headline figures."""
        return {
            "peak_cycle_time": self.peak_cycle_time,
            "sustained_cycle_time": self.sustained_cycle_time,
            "picks_per_minute_peak": self.picks_per_minute_peak,
            "picks_per_minute_sustained": self.picks_per_minute_sustained,
            "continuous_torque": self.continuous_torque.tolist(),
            "rms_peak": self.rms_peak.tolist(),
            "rms_sustained": self.rms_sustained.tolist(),
            "thermal_joints": list(self.thermal_joints),
            "units": {"cycle_time": "s", "torque": "N m"},
        }


def _continuous(robot: Any, value) -> np.ndarray:
    if value is None:
        act = getattr(robot.params, "actuators", None)
        value = getattr(act, "continuous_torque", None)
        if value is None:
            raise InvalidInputError(
                "continuous_torque: the robot's parameters have no [actuators] continuous "
                "torque; pass continuous_torque= [N m]"
            )
    v = np.broadcast_to(np.asarray(value, dtype=float), (4,)).copy()
    if not (v > 0).all():
        raise InvalidInputError(f"continuous_torque must be positive numbers [N m], got {value!r}")
    return v


def sustained_rate(
    robot: Any,
    cycle: GeometricPath,
    limits: Limits,
    *,
    continuous_torque=None,
    warm_start: PlanResult | None = None,
    nodes: int = DEFAULT_NODES,
    model: str = "complete",
    gate: Gate | None | str = "auto",
) -> Throughput:
    """The peak-limited and the sustained minimum cycle of ``cycle`` repeated (a one-way
    path runs out and back), and their picks per minute (one pick per cycle).

    Args:
        continuous_torque: τ_cont [N m], one number or (4,) (default: the robot's
            ``[actuators]``).
        warm_start: a plan of the repeated cycle (a :class:`RoundTrip` for a one-way path).
        gate: as in :func:`~par4_pino.planning.ocp.solve_ocp` ("auto" uses ``cycle``'s
            first leg).

    Raises:
        OcpInfeasibleError: no repeated motion meets the limits.
        ValueError: no continuous torque known.
    """
    cont = _continuous(robot, continuous_torque)
    if isinstance(gate, str) and gate == "auto":
        gate = Gate.from_path(cycle)
    path = RoundTrip(cycle) if len(cycle.legs) == 1 else cycle
    kw = {"nodes": nodes, "model": model, "gate": gate}
    peak = solve_ocp(robot, path, limits, warm_start=warm_start, **kw)
    sustained = solve_ocp(robot, path, limits, warm_start=peak, rms_limit=cont, **kw)
    return Throughput(
        peak,
        sustained,
        cont,
        rms_torque(robot, peak, model=model),
        rms_torque(robot, sustained, model=model),
    )
