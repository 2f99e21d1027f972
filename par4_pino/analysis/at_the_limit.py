r"""The controllers at the limit (issue 20, item 7): CTC, TFPD, TFFPD and BA-TFFPD on the
complete plant along the time-optimal cycle of :mod:`par4_pino.planning`.

The cycle is planned by TOPP-RA on the exact model at a fraction ``margin`` of the actuator
limits (90 %, 80 %): the rest is what feedback may use. Each controller tracks it on the
complete plant, saturating at the actuators (:class:`~par4_pino.simulation.period.TorqueLimits`),
with eq (50)'s uncertainty, from rest on the reference (θ(0) = θ_d(0)). The figure is the
end-effector's max error over the cycle, |p − p_d| [mm] and |φ − φ_d| [mrad], against 0.1 mm.
BA-TFFPD is TFFPD with its 21 widths re-optimised by the bat algorithm (§IV-C, eq 48 in its
``"max_after"`` form with t_s = 0) on that same closed loop, with the budget
:data:`BA_BUDGET`. See docs/cycle-time.md, §The controllers at the limit.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

__all__ = [
    "BA_BUDGET",
    "LimitRun",
    "TRACKING_TARGET_MM",
    "controllers_at_the_limit",
    "table_markdown",
]

#: The tracking asked for along the fast cycle [mm] (issue 20; the IRB 360 quotes 1.0 mm).
TRACKING_TARGET_MM = 0.1
#: BA-TFFPD's default search budget on the fast cycle: (bats, iterations), seed 0.
BA_BUDGET = (10, 10)


@dataclass(frozen=True)
class LimitRun:
    """One controller on one planned cycle.

    Attributes:
        controller: its name; model: the model of its feedforward or online terms.
        margin: the fraction of the limits the plan used.
        cycle_time: the planned cycle's duration [s].
        max_position_mm, max_rotation_mrad: max end-effector error over the cycle [mm, mrad].
        max_joint_error: max |e_i| over the cycle and the joints [rad].
        peak_torque_ratio: max |τ_i| / τ_peak,i over the run (1: at the limit).
        saturation_time: the longest time a joint spent at its limit [s].
        holds: max_position_mm ≤ :data:`TRACKING_TARGET_MM`.
        widths_objective: BA-TFFPD's best eq (48) value [rad] (None for the others).
        default_objective: the same objective at the default widths [rad] (BA-TFFPD only).
        budget: BA-TFFPD's (bats, iterations) (None for the others).
        widths: BA-TFFPD's 21 widths (None for the others).
    """

    controller: str
    model: str
    margin: float
    cycle_time: float
    max_position_mm: float
    max_rotation_mrad: float
    max_joint_error: float
    peak_torque_ratio: float
    saturation_time: float
    holds: bool
    widths_objective: float | None = None
    default_objective: float | None = None
    budget: tuple[int, int] | None = None
    widths: tuple[float, ...] | None = None


def controllers_at_the_limit(
    robot: Any,
    *,
    cycle: str = "paper",
    margins: tuple[float, ...] = (0.9, 0.8),
    controllers: tuple[str, ...] = ("ctc", "tfpd", "tffpd", "ba-tffpd"),
    model: str = "simplified",
    dt: float = 1e-4,
    grid: int = 500,
    engine: str = "reference",
    ba_budget: tuple[int, int] = BA_BUDGET,
    seed: int = 0,
) -> list[LimitRun]:
    """Every controller on the cycle planned at every margin (see the module docstring).

    Args:
        robot: the robot (its ``[actuators]`` are the limits of the plan and the loop).
        cycle: the planner's cycle (``"paper"``, ``"adept"``, a waypoint file).
        margins: fractions of the limits the plans use.
        controllers: names of :data:`~par4_pino.control.CONTROLLERS`, or ``"ba-tffpd"``
            (TFFPD with widths re-optimised on the planned cycle, see the module docstring).
        model: the controllers' model (the paper's simplified one by default).
        dt: the control period and the plan's sampling [s].
        grid: TOPP grid intervals.
        engine: the simulation engine.
        ba_budget: BA-TFFPD's (bats, iterations).
        seed: BA-TFFPD's random seed.
    """
    from ..simulation import SimulationSettings, simulate

    peak = np.asarray(robot.params.actuators.peak_torque, dtype=float)
    settings = SimulationSettings(initial_offset=0.0)
    out = []
    for margin in margins:
        planned = robot.plan(cycle, "topp", margin=float(margin), grid=grid)
        tr = planned.sample(dt)
        for name in controllers:
            ba: dict[str, Any] = {}
            widths = None
            if name == "ba-tffpd":
                ba = _bat_widths(robot, tr, model, ba_budget, seed)
                widths = np.asarray(ba["widths"])
            r = simulate(
                "tffpd" if name == "ba-tffpd" else name, "complete", robot=robot,
                trajectory=tr, settings=settings, engine=engine, model=model, widths=widths,
            )  # fmt: skip
            m = r.metrics()
            dp = 1e3 * float(np.max(r.ee_position_error))
            out.append(
                LimitRun(
                    controller=name,
                    model=model,
                    margin=float(margin),
                    cycle_time=float(planned.cycle_time),
                    max_position_mm=dp,
                    max_rotation_mrad=1e3 * float(np.max(np.abs(r.ee_rotation_error))),
                    max_joint_error=float(np.max(np.abs(r.error))),
                    peak_torque_ratio=float(np.max(np.abs(r.tau) / peak)),
                    saturation_time=float(np.max(m.saturation_time)),
                    holds=dp <= TRACKING_TARGET_MM,
                    **ba,
                )
            )
    return out


def _bat_widths(
    robot: Any, tr: Any, model: str, budget: tuple[int, int], seed: int
) -> dict[str, Any]:
    """BA-TFFPD's widths on the sampled cycle ``tr``, their objective and the default's."""
    from ..control import DEFAULT_WIDTHS
    from ..optimisation.objective import WidthsObjective
    from ..optimisation.widths import optimize_widths

    bats, iterations = (int(v) for v in budget)
    objective = WidthsObjective(
        "max_after", 0.0, robot=robot.params, trajectory=tr,
        settings={"initial_offset": 0.0}, plant="complete", model=model,
    )  # fmt: skip
    found = optimize_widths(bats=bats, iterations=iterations, seed=seed, objective=objective)
    return {
        "widths": tuple(float(v) for v in found.x),
        "widths_objective": float(found.f),
        "default_objective": float(objective(DEFAULT_WIDTHS[None])[0]),
        "budget": (bats, iterations),
    }


def table_markdown(runs: list[LimitRun]) -> str:
    """The runs as a Markdown table."""
    lines = [
        "| controller | margin | cycle [s] | max EE pos. [mm] | max EE rot. [mrad] | "
        "max abs(e) [mrad] | peak τ / τ_peak | saturated [ms] | ≤ 0.1 mm |",
        "|" + "---|" * 9,
    ]
    for r in runs:
        lines.append(
            f"| {r.controller} | {r.margin:.0%} | {r.cycle_time:.4f} | {r.max_position_mm:.3f} | "
            f"{r.max_rotation_mrad:.3f} | {1e3 * r.max_joint_error:.3f} | "
            f"{r.peak_torque_ratio:.2f} | {1e3 * r.saturation_time:.1f} | "
            f"{'yes' if r.holds else 'no'} |"
        )
    notes = [
        f"- {r.controller} at {r.margin:.0%}: widths re-optimised on this cycle by the bat "
        f"algorithm ({r.budget[0]} bats × {r.budget[1]} iterations, seed fixed), eq (48) "
        f"g = {1e3 * r.widths_objective:.4f} mrad against {1e3 * r.default_objective:.4f} mrad "
        f"at the default widths"
        for r in runs
        if r.budget is not None
    ]
    return "\n".join(lines + ([""] + notes if notes else [])) + "\n"


def to_dict(runs: list[LimitRun]) -> list[dict[str, Any]]:
    """Plain data."""
    return [asdict(r) for r in runs]
