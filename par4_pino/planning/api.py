"""``plan(robot, cycle, method, ...)``: one entry point for every planner of the package."""

from __future__ import annotations

import importlib
import importlib.util
from pathlib import Path
from typing import Any

from ..errors import InvalidInputError
from ..trajectory import PickAndPlaceSpec
from .errors import MethodUnavailableError
from .limits import Limits
from .paths import AdeptCycle, GeometricPath, PaperPath, WaypointPath
from .result import PlanResult

__all__ = ["CYCLES", "METHODS", "make_path", "plan"]

#: Named cycles of :func:`make_path`.
CYCLES = ("paper", "adept")
#: Planners of :func:`plan`: the paper's law scaled in time; TOPP-RA; our convex program
#: (the independent TOPP); the free-path optimal control (``planning/ocp.py``).
METHODS = ("scaled", "topp", "topp-ipopt", "ocp")


def make_path(cycle: Any = "paper", *, dwell: float = 0.0) -> GeometricPath:
    """A path from a name (:data:`CYCLES`), a :class:`PickAndPlaceSpec`, a waypoint CSV
    file (str or Path naming an existing file) or a path object (returned as it is).

    Raises:
        ValueError: an unknown name. WaypointFileError / WaypointError: a bad CSV.
    """
    if isinstance(cycle, GeometricPath):
        return cycle
    if isinstance(cycle, PickAndPlaceSpec):
        return PaperPath(cycle, dwell=dwell)
    if isinstance(cycle, str) and cycle.lower() in CYCLES:
        return PaperPath(dwell=dwell) if cycle.lower() == "paper" else AdeptCycle(dwell=dwell)
    if isinstance(cycle, str | Path):
        if isinstance(cycle, Path) or str(cycle).lower().endswith(".csv") or Path(cycle).exists():
            return WaypointPath.from_csv(cycle, dwell=dwell)
    raise InvalidInputError(
        f"unknown cycle {cycle!r}: choose {', '.join(CYCLES)}, a waypoint CSV file, a "
        "PickAndPlaceSpec or a path object"
    )


def plan(
    robot: Any,
    cycle: Any = "paper",
    method: str = "topp",
    *,
    model: Any = "complete",
    margin: float = 1.0,
    grid: int = 500,
    limits: Limits | None = None,
    dwell: float = 0.0,
    **options: Any,
) -> PlanResult:
    """Plan ``cycle`` on ``robot`` by ``method`` within its actuator limits.

    Args:
        robot: the :class:`~par4_pino.Robot`.
        cycle: see :func:`make_path`.
        method: one of :data:`METHODS`.
        model: the dynamic model (a name of the robot's models, default the exact
            compiled closed chain, or a model object).
        margin: the fraction of every limit used, (0, 1].
        grid: grid intervals (TOPP) or samples per leg (scaled).
        limits: the limits (default: ``Limits.from_robot(robot, margin)``).
        dwell: rest at pick and place [s] (ignored for a path object, which has its own).
        options: passed to the OCP (``method="ocp"``).

    Raises:
        ValueError: an unknown method or cycle, a bad grid.
        PathError, LimitError, InfeasiblePlanError: see the planners.
        MethodUnavailableError: ``method="ocp"`` where ``planning/ocp.py`` is not installed.
    """
    key = str(method).lower()
    if key not in METHODS:
        raise InvalidInputError(
            f"unknown planning method {method!r}; choose one of {', '.join(METHODS)}"
        )
    if options and key != "ocp":
        raise InvalidInputError(
            f"options {', '.join(sorted(options))} apply to method 'ocp' only, not {key!r}"
        )
    lim = Limits.from_robot(robot, margin) if limits is None else limits
    path = make_path(cycle, dwell=dwell)
    if key == "scaled":
        from .scaled import plan_scaled

        return plan_scaled(robot, path, lim, model=model, grid=grid)
    from .topp import plan_topp

    if key in ("topp", "topp-ipopt"):
        solver = "toppra" if key == "topp" else "ipopt"
        return plan_topp(robot, path, lim, model=model, grid=grid, solver=solver)
    if importlib.util.find_spec(f"{__package__}.ocp") is None:
        raise MethodUnavailableError(
            "method 'ocp' needs par4_pino/planning/ocp.py, which is not installed"
        )
    ocp = importlib.import_module(f"{__package__}.ocp")
    warm = plan_topp(robot, path, lim, model=model, grid=grid)
    return ocp.solve_ocp(robot, path, lim, warm_start=warm, model=model, **options)
