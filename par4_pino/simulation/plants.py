r"""The plants of the closed loop: the :class:`Plant` protocol and the registry :data:`PLANTS`.

A plant is the simulated robot: it holds the measured state (θ, θ̇) and its pose χ, and
advances under a torque held over one control period (zero-order hold). Each kind in
:data:`PLANTS` says how to start one for a robot (the reference engine steps it) and, if it
can be written in CasADi, its symbolic step (the compiled engine inlines it):

* ``simplified``: the simplified model (eqs 22–25), compiled, integrated by one classical
  RK4 step per control period with forward kinematics re-solved at every stage
  (:func:`par4_pino.kinematics.rk4_step`);
* ``complete``: the closed-chain Pinocchio model (:class:`~par4_pino.complete.CompletePlant`,
  velocity Verlet on ``constraintDynamics``), the honest "real robot": the feedforward and
  CTC use the simplified model, so their model error is real. Reference engine only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from ..errors import DriftError

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot

__all__ = ["FK_DRIFT_TOLERANCE", "PLANTS", "Plant", "PlantKind", "SimplifiedPlant", "check_plant"]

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
    """

    name: str
    description: str
    start: Callable[..., Plant]
    symbolic_step: Callable[[Robot], SymbolicStep] | None = None
    drift_tolerance: float = FK_DRIFT_TOLERANCE


class SimplifiedPlant:
    """The compiled simplified plant (``plant_step`` of the robot's library), stepped one
    control period at a time."""

    def __init__(self, robot: Robot, theta0, dtheta0, chi0):
        self._step = robot.library.evaluator("plant_step")
        self.theta, self.dtheta = np.array(theta0, float), np.array(dtheta0, float)
        self.chi = np.array(chi0, float)
        self.t = 0.0

    def step(self, tau: np.ndarray, dt: float) -> None:
        """One RK4 step; DriftError if its forward kinematics lost the pose."""
        th, dth, chi, err = self._step(self.chi, self.theta, self.dtheta, tau, dt)
        if not err <= FK_DRIFT_TOLERANCE:
            raise DriftError(
                float(err), FK_DRIFT_TOLERANCE, self.t, "forward kinematics of the simplified plant"
            )
        self.theta, self.dtheta, self.chi = th, dth, chi
        self.t += dt


def _complete_plant(robot: Robot, theta0, dtheta0, chi0) -> Plant:
    return robot.complete_model().plant(theta0, dtheta0)


PLANTS: dict[str, PlantKind] = {
    "simplified": PlantKind(
        "simplified",
        "the paper's simplified model (eqs 22-25), compiled, RK4",
        SimplifiedPlant,
        lambda robot: robot.simplified_model.plant_step,
    ),
    "complete": PlantKind(
        "complete",
        "the closed-chain Pinocchio model (constraintDynamics, velocity Verlet)",
        _complete_plant,
    ),
}
"""The plants by name."""


def check_plant(name: str) -> str:
    """Normalise a plant name, or raise ValueError listing the valid ones."""
    key = str(name).lower()
    if key not in PLANTS:
        raise ValueError(f"unknown plant {name!r}; choose one of {', '.join(PLANTS)}")
    return key
