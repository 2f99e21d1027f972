"""Planning (issue 20): the shortest cycle on a fixed path under actuator limits.

Geometric paths (:mod:`.paths`), actuator limits (:mod:`.limits`), time-optimal
parameterisation two ways (:mod:`.topp`), the paper's law scaled in time (:mod:`.scaled`),
and the result object (:mod:`.result`); :func:`plan` is the entry point
(``Robot.plan`` calls it).
"""

from .api import CYCLES, METHODS, make_path, plan
from .errors import (
    InfeasiblePlanError,
    LimitError,
    OcpInfeasibleError,
    PathError,
    WaypointError,
    WaypointFileError,
)
from .limits import Limits
from .paths import AdeptCycle, GeometricPath, PaperPath, WaypointPath, check_path
from .result import PlanResult
from .scaled import plan_scaled
from .topp import path_coefficients, plan_topp

__all__ = [
    "CYCLES",
    "METHODS",
    "AdeptCycle",
    "GeometricPath",
    "InfeasiblePlanError",
    "LimitError",
    "Limits",
    "OcpInfeasibleError",
    "PaperPath",
    "PathError",
    "PlanResult",
    "WaypointError",
    "WaypointFileError",
    "WaypointPath",
    "check_path",
    "make_path",
    "path_coefficients",
    "plan",
    "plan_scaled",
    "plan_topp",
]
