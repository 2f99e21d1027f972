r"""The plants of the closed loop: the :class:`Plant` protocol and the registry :data:`PLANTS`.

A plant holds the measured state (θ, θ̇) and its pose χ and advances under a torque held over
one control period. Kinds: ``simplified`` (eqs 22–25, RK4 per period), ``complete`` (the
exact closed chain, :class:`~par4_pino.complete.ExactModel`, compiled, RK4; the ``pinocchio``
plant where its generator cannot be built) and ``pinocchio``
(:class:`~par4_pino.complete.CompletePlant`, reference engine only).
Details: docs/contributing.md, §The closed loop has one owner (Module notes:
``par4_pino.simulation.plants``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from .._registry import Registry
from ..codegen import FunctionLibrary
from ..errors import DriftError

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot

__all__ = ["FK_DRIFT_TOLERANCE", "PLANTS", "CompiledPlant", "Plant", "PlantKind", "check_plant"]

#: Largest rod-length violation of the simplified plant's forward kinematics [m]: its RK4
#: step re-solves eq (1) to ~1e-15 m, so 1e-9 m flags a lost pose, never round-off.
FK_DRIFT_TOLERANCE = 1e-9

#: A symbolic plant step: (χ, θ, θ̇, τ, dt) → (θ⁺, θ̇⁺, χ⁺, drift [m]).
SymbolicStep = Callable[[Any, Any, Any, Any, Any], tuple[Any, Any, Any, Any]]


@runtime_checkable
class Plant(Protocol):
    """A simulated robot stepped by the reference engine.

    Attributes:
        t: simulation time [s].
        theta, dtheta: measured joint angles and rates [rad, rad/s], (n,).
        chi: the pose (x, y, z, φ) of the current state [m, rad], (4,).
    """

    t: float
    theta: np.ndarray
    dtheta: np.ndarray
    chi: np.ndarray

    def step(self, tau: np.ndarray, dt: float) -> None:
        """Advance by ``dt`` under ``tau`` [N m] held constant.

        Raises:
            DriftError: the state left its constraint manifold.
        """


@dataclass(frozen=True)
class PlantKind:
    """How to simulate one kind of plant.

    Attributes:
        name: its key in :data:`PLANTS`.
        description: one line for the CLI and the docs.
        start: ``(robot, theta0, dtheta0, chi0) -> Plant`` for the reference engine.
        symbolic_step: ``robot -> SymbolicStep`` for the compiled engine, or None if the
            plant cannot be written in CasADi.
        drift_tolerance: largest drift of the symbolic step accepted [m].
        model: the robot's model (:data:`par4_pino.robot.MODELS`) whose forward dynamics the
            plant integrates, or None if it has no symbolic model; a plant with one can run
            under a :class:`~par4_pino.simulation.PlantVariation`.
    """

    name: str
    description: str
    start: Callable[..., Plant]
    symbolic_step: Callable[[Robot], SymbolicStep] | None = None
    drift_tolerance: float = FK_DRIFT_TOLERANCE
    model: str | None = None


class CompiledPlant:
    """A model's compiled ``plant_step`` (one RK4 step on the loops of eq 1), stepped one
    control period at a time.

    Args:
        library: a library holding ``plant_step`` (the robot's, or an exact model's).
        theta0: the initial joint angles [rad], (n,).
        dtheta0: the initial rates [rad/s], (n,).
        chi0: the initial pose FK(θ₀), (4,).
        name: the plant's name (in the drift error).
    """

    #: What the drift error names as lost ({name}: the plant's name).
    _drift_where = "forward kinematics of the {name} plant"

    def __init__(
        self,
        library: FunctionLibrary,
        theta0: ArrayLike,
        dtheta0: ArrayLike,
        chi0: ArrayLike,
        name: str = "simplified",
    ) -> None:
        self._start(library.evaluator("plant_step"), name, theta0, dtheta0, chi0)

    def _start(self, step: Callable, name: str, theta0, dtheta0, chi0, *extra: Any) -> None:
        """The state and the compiled step ``(χ, θ, θ̇, τ, h, *extra) -> (θ⁺, θ̇⁺, χ⁺, err)``."""
        self._step, self._extra = step, extra
        self.name = name
        self.theta, self.dtheta = np.array(theta0, float), np.array(dtheta0, float)
        self.chi = np.array(chi0, float)
        self.t = 0.0

    def step(self, tau: np.ndarray, dt: float) -> None:
        """One RK4 step; DriftError if its forward kinematics lost the pose."""
        th, dth, chi, err = self._step(self.chi, self.theta, self.dtheta, tau, dt, *self._extra)
        if not err <= FK_DRIFT_TOLERANCE:
            where = self._drift_where.format(name=self.name)
            raise DriftError(float(err), FK_DRIFT_TOLERANCE, self.t, where)
        self.theta, self.dtheta, self.chi = th, dth, chi
        self.t += dt

    def advance(self, tau: np.ndarray, dt: float) -> float:
        """One RK4 step whatever its drift; returns the drift [m] (the closed loop checks it)."""
        self.theta, self.dtheta, self.chi, err = self._step(
            self.chi, self.theta, self.dtheta, tau, dt, *self._extra
        )
        self.t += dt
        return float(err)


def _simplified_plant(robot: Robot, theta0, dtheta0, chi0) -> Plant:
    return CompiledPlant(robot.library, theta0, dtheta0, chi0)


def _pinocchio_plant(robot: Robot, theta0, dtheta0, chi0) -> Plant:
    return robot.complete_model().plant(theta0, dtheta0)


def _exact_plant(robot: Robot, theta0, dtheta0, chi0) -> Plant:
    model = robot.model("complete")
    if not hasattr(model, "library"):  # the numeric fallback (warned): the Pinocchio plant
        return _pinocchio_plant(robot, theta0, dtheta0, chi0)
    return CompiledPlant(model.library, theta0, dtheta0, chi0, "complete")


#: The plants by name.
PLANTS: Registry[PlantKind] = Registry("plant")
for _kind in (
    PlantKind(
        "simplified",
        "the paper's simplified model (eqs 22-25), compiled, RK4",
        _simplified_plant,
        lambda robot: robot.simplified_model.plant_step,
        model="simplified",
    ),
    PlantKind(
        "complete",
        "the exact closed chain (Pinocchio on CasADi symbols, reduced), compiled, RK4",
        _exact_plant,
        lambda robot: robot.symbolic_model("complete").plant_step,
        model="complete",
    ),
    PlantKind(
        "pinocchio",
        "the numeric closed chain (Pinocchio constraintDynamics, velocity Verlet)",
        _pinocchio_plant,
    ),
):
    PLANTS.register(_kind.name, _kind)


def check_plant(name: str) -> str:
    """Normalise a plant name, or raise UnknownNameError (a ValueError) listing the valid
    ones."""
    return PLANTS.key(name)
