"""Closed-loop simulation (§V): the reference loop, the compiled fast path, results, metrics."""

from .loop import PLANTS, SimulationSettings, check_plant, simulate
from .metrics import Metrics, compute_metrics, convergence_times
from .result import SimulationResult

__all__ = [
    "PLANTS",
    "Metrics",
    "SimulationResult",
    "SimulationSettings",
    "check_plant",
    "compute_metrics",
    "convergence_times",
    "simulate",
]
