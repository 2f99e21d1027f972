"""Errors of the planning layer: bad paths, bad limits, plans that cannot exist."""

from __future__ import annotations

from ..errors import Par4Error

__all__ = [
    "InfeasiblePlanError",
    "LimitError",
    "MethodUnavailableError",
    "OcpInfeasibleError",
    "PathError",
    "WaypointError",
    "WaypointFileError",
]


class PathError(Par4Error, ValueError):
    """A path the robot cannot follow: it leaves the workspace, crosses a singular pose or
    the sub-platforms' interference limits, or is ill-formed.

    Attributes:
        s: the first bad path parameter, or None when the whole path is to blame.
        reason: why.
    """

    def __init__(self, reason: str, s: float | None = None):
        self.s = None if s is None else float(s)
        self.reason = reason
        where = "" if s is None else f" at s = {s:.6g}"
        super().__init__(f"path refused{where}: {reason}")


class WaypointError(PathError):
    """A waypoint CSV that is empty, non-finite, not monotonic in time or unreachable.

    Attributes:
        source: the file.
        row: the 1-based data row (after the header) to blame, or None.
    """

    def __init__(self, source: str, reason: str, row: int | None = None):
        self.source = str(source)
        self.row = row
        where = "" if row is None else f", row {row}"
        Par4Error.__init__(self, f"waypoints {self.source}{where}: {reason}")
        self.s = None
        self.reason = reason


class WaypointFileError(Par4Error, FileNotFoundError):
    """A waypoint CSV that does not exist."""


class LimitError(Par4Error, ValueError):
    """Actuator limits that are not numbers the planner can use (zero, negative, NaN), or
    that gravity alone exceeds somewhere on the path.

    Attributes:
        field: the limit to blame (``"peak_torque"``, ``"margin"``...).
        joint: 1-based joint, or None.
        s: path parameter where gravity exceeds the limit, or None.
    """

    def __init__(self, field: str, reason: str, *, joint: int | None = None, s=None):
        self.field = field
        self.joint = joint
        self.s = None if s is None else float(s)
        self.reason = reason
        who = field if joint is None else f"{field} of joint {joint}"
        super().__init__(f"limit {who}: {reason}")


class InfeasiblePlanError(Par4Error, RuntimeError):
    """No time law on the path meets the limits, or a solver failed (the reason says which)."""


class MethodUnavailableError(Par4Error, NotImplementedError):
    """A planning method whose module is not installed (the OCP without ``planning/ocp.py``)."""


class OcpInfeasibleError(InfeasiblePlanError, ValueError):
    """The optimal-control problem has no solution: ``constraint`` names the limit that makes
    it so (``"peak torque"``, ``"speed"``, ``"torque-speed envelope"``, ``"gate"``,
    ``"rotation"``, ``"workspace"``, ``"cycle time"``), ``joint`` the 1-based joint or None,
    ``detail`` the numbers.
    """

    def __init__(self, constraint: str, detail: str, joint: int | None = None):
        self.constraint = constraint
        self.joint = joint
        self.detail = detail
        who = constraint if joint is None else f"{constraint} of joint {joint}"
        super().__init__(f"optimal control infeasible: {who}: {detail}")
