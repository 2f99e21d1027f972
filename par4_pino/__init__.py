"""par4_pino: modelling and control of a four-limb Schönflies-motion parallel robot.

The public entry points: :class:`Robot` (parameters, kinematics, simplified model, complete
model), :func:`load_robot`, :func:`pick_and_place` (the paper's cycle) and :func:`simulate`
(one closed-loop run by names).
"""

# No ``from __future__ import annotations`` and no typing imports here: they would bind
# ``annotations`` (or ``Any``) in the package's namespace, and dir(par4_pino) would list it.
from ._version import __version__
from .errors import (
    ConvergenceError,
    Par4Error,
    ParameterError,
    SingularityError,
    WorkspaceError,
)
from .params import load_robot
from .robot import Robot
from .trajectory import PickAndPlaceSpec, Trajectory


def __getattr__(name: str) -> object:
    """``simulate``, loaded on first use (``par4 info`` needs no closed loop)."""
    if name == "simulate":
        from .simulation import simulate

        return simulate
    raise AttributeError(f"module 'par4_pino' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), "simulate"})


def pick_and_place(robot: Robot | None = None, **spec) -> Trajectory:
    """The pick-and-place cycle of Figs 4–5 in task and joint space.

    Args:
        robot: the robot (default: :meth:`Robot.default`).
        **spec: fields of :class:`PickAndPlaceSpec` (start, end, lift, rotation, phi0,
            duration, dt).
    """
    if robot is not None and not isinstance(robot, Robot):
        from .errors import InvalidTypeError

        raise InvalidTypeError(f"robot must be a Robot or None, got {type(robot).__name__}")
    return (robot if robot is not None else Robot.default()).trajectory(spec)


__all__ = [
    "ConvergenceError",
    "Par4Error",
    "ParameterError",
    "PickAndPlaceSpec",
    "Robot",
    "SingularityError",
    "Trajectory",
    "WorkspaceError",
    "__version__",
    "load_robot",
    "pick_and_place",
    "simulate",
]
