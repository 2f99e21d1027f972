"""Closed-loop simulation (§V): one spine (:class:`ClosedLoop`), two engines (a Python
reference loop and one compiled C function), plants, results and metrics."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .compiled import CompiledLoop, PopulationRuns
from .metrics import Metrics, compute_metrics, convergence_times
from .plants import FK_DRIFT_TOLERANCE, PLANTS, Plant, PlantKind, check_plant
from .reference import ReferenceEngine
from .result import SimulationResult
from .spine import (
    DIVERGENCE_BOUND,
    ENGINES,
    ClosedLoop,
    Engine,
    Layout,
    LoopLayout,
    LoopState,
    SimulationSettings,
    register_engine,
)
from .variations import PlantVariation

if TYPE_CHECKING:  # pragma: no cover
    from ..control import Controller
    from ..robot import Robot
    from ..trajectory import PickAndPlaceSpec, Trajectory


def simulate(
    controller: str | Controller = "tffpd",
    plant: str = "simplified",
    *,
    widths: Any = None,
    robot: Robot | None = None,
    trajectory: Trajectory | PickAndPlaceSpec | None = None,
    settings: SimulationSettings | None = None,
    engine: str = "auto",
    variation: PlantVariation | dict | None = None,
    **controller_options: Any,
) -> SimulationResult:
    """Run one closed-loop simulation by names, in the paper's setting (§V).

    Args:
        controller: a name of :data:`~par4_pino.control.CONTROLLERS` (``"ctc"``, ``"tfpd"``,
            ``"tffpd"``) or a controller object.
        plant: a name of :data:`PLANTS` (``"simplified"``, ``"complete"``, ``"pinocchio"``).
        widths: the 21 fuzzy widths (eq 47) for ``"tffpd"`` (default: Fig. 9/10's).
        robot: a :class:`~par4_pino.robot.Robot` (default: the default robot).
        trajectory: the reference (default: the paper's pick-and-place cycle).
        settings: saturation, initial offset and uncertainty.
        engine: ``"reference"`` (Python loop, measures the controller's online cost),
            ``"compiled"`` (one C function; same numbers to 1e-9 rad), or ``"auto"``
            (default): the compiled loop when it is ready without compiling, else the
            reference (:meth:`ClosedLoop.auto_engine`).
        variation: how the plant departs from the nominal robot (:class:`PlantVariation`).
        **controller_options: gains ``kp``, ``kd``, ``model``, or fuzzy tuner options.

    Returns:
        The :class:`SimulationResult`.
    """
    loop = ClosedLoop(
        controller,
        plant,
        robot=robot,
        trajectory=trajectory,
        settings=settings,
        widths=widths,
        variation=variation,
        **controller_options,
    )
    return loop.run(engine)


__all__ = [
    "DIVERGENCE_BOUND",
    "ENGINES",
    "FK_DRIFT_TOLERANCE",
    "PLANTS",
    "ClosedLoop",
    "CompiledLoop",
    "Engine",
    "Layout",
    "LoopLayout",
    "LoopState",
    "Metrics",
    "Plant",
    "PlantKind",
    "PlantVariation",
    "PopulationRuns",
    "ReferenceEngine",
    "SimulationResult",
    "SimulationSettings",
    "check_plant",
    "compute_metrics",
    "convergence_times",
    "register_engine",
    "simulate",
]
