"""The error budget of the model evaluation: τ_complete − τ_lumped split into its physical
sources (exact: the inverse dynamics are linear in the inertial parameters)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from ..trajectory import Trajectory

if TYPE_CHECKING:  # pragma: no cover
    from ..params import RobotParameters
    from ..robot import Robot

from .model_evaluation import _complete_tau

__all__ = ["BUDGET_SOURCES", "ErrorBudget", "error_budget"]

#: Sources of τ_complete − τ_lumped, in the order of :func:`error_budget`.
BUDGET_SOURCES: dict[str, str] = {
    "rod_inertia": "rods: uniform, m_l l²/12 about the centre, instead of two point masses "
    "(m_l l²/4)",
    "rod_radius": "rods: finite radius (m_l r²/4 transverse, m_l r²/2 axial)",
    "arm_radius": "inner arms: finite radius (m_b r²/4 about the actuated axis)",
    "shaft_inertia": "end-effector shaft: I_zz about the φ axis",
}


@dataclass(frozen=True, eq=False)
class ErrorBudget:
    """τ_complete − τ_lumped split into its physical sources (exact: τ is linear in inertia).

    Attributes:
        t: sample times (N,) [s].
        total: τ_complete − τ_lumped, (N, 4) [N m] (= τ_complete − τ_simplified to round-off).
        contributions: source name (see :data:`BUDGET_SOURCES`) -> its part of ``total``,
            (N, 4) [N m].
    """

    t: np.ndarray
    total: np.ndarray
    contributions: dict[str, np.ndarray]

    @property
    def residual(self) -> np.ndarray:
        """total − Σ contributions, (N, 4) [N m]: round-off if the split is complete."""
        return self.total - sum(self.contributions.values())

    def max_abs(self) -> dict[str, np.ndarray]:
        """max over t of |contribution| per joint, (4,) [N m] each, and of the total."""
        out = {k: np.max(np.abs(v), axis=0) for k, v in self.contributions.items()}
        out["total"] = np.max(np.abs(self.total), axis=0)
        return out

    def table_markdown(self) -> str:
        """max |contribution| per joint and source, as GitHub Markdown."""
        lines = [
            "| source | joint 1 [N m] | joint 2 [N m] | joint 3 [N m] | joint 4 [N m] |",
            "|---|---:|---:|---:|---:|",
        ]
        for k, v in self.max_abs().items():
            name = BUDGET_SOURCES.get(k, "total: τ_complete − τ_lumped")
            lines.append(f"| {name} | " + " | ".join(f"{x:.2e}" for x in v) + " |")
        return "\n".join(lines) + "\n"


def _budget_variants(params: RobotParameters) -> dict[str, RobotParameters]:
    """The complete model's parameters with every non-lumped inertia source off, then each on."""
    a, p = params.arms, params.platform
    base = replace(
        params,
        arms=replace(a, rod_radius=0.0, inner_radius=0.0),
        platform=replace(p, shaft_inertia=0.0),
    )
    return {
        "base": base,
        "rod_radius": replace(base, arms=replace(base.arms, rod_radius=a.rod_radius)),
        "arm_radius": replace(base, arms=replace(base.arms, inner_radius=a.inner_radius)),
        "shaft_inertia": replace(
            base, platform=replace(base.platform, shaft_inertia=p.shaft_inertia)
        ),
    }


def error_budget(robot: Robot | None = None, trajectory: Trajectory | None = None) -> ErrorBudget:
    """Split τ_complete − τ_lumped along a trajectory into the sources of :data:`BUDGET_SOURCES`.

    With rod and arm radii and the shaft inertia set to zero, the complete model differs from
    the lumped one only in the rods' rotational inertia about their centres (uniform rod
    m_l l²/12 instead of the dumbbell's m_l l²/4; the shaft's transverse inertia has no effect,
    the shaft never tilts): that is ``rod_inertia``. Each other source is switched on alone
    on top of it. Five complete-model evaluations along the trajectory.

    Args:
        robot: the robot (default: ``Robot.default()``).
        trajectory: the motion (default: the paper's cycle).
    """
    from ..complete import CompleteModel

    if robot is None:
        from ..robot import Robot

        robot = Robot.default()
    tr = robot.trajectory() if trajectory is None else trajectory
    lumped = _complete_tau(CompleteModel(robot.params, lumped=True), tr)
    full = _complete_tau(CompleteModel(robot.params), tr)
    variants = {
        k: _complete_tau(CompleteModel(v), tr) for k, v in _budget_variants(robot.params).items()
    }
    base = variants.pop("base")
    parts = {"rod_inertia": base - lumped}
    parts.update({k: v - base for k, v in variants.items()})
    return ErrorBudget(t=tr.t, total=full - lumped, contributions=parts)
