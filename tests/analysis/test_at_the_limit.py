"""The controllers at the limit: tracking the time-optimal cycle on the complete plant.

Checks (not tuned numbers): the loop's torques stay within the actuators' limits (the
saturation, 1e-12 relative); the planned cycle is the planner's; the controller with the
exact model's feedforward tracks the exact plant better than with the simplified model's
(the model mismatch is what the simplified feedforward leaves to feedback).
"""

from __future__ import annotations

import numpy as np
import pytest

from par4_pino.analysis.at_the_limit import controllers_at_the_limit, table_markdown

pytestmark = pytest.mark.usefixtures("tree_generator")


@pytest.mark.slow
def test_tfpd_on_the_fast_cycle(robot):
    kw = {"margins": (0.9,), "controllers": ("tfpd",), "grid": 200}
    exact = controllers_at_the_limit(robot, model="complete", **kw)[0]
    paper = controllers_at_the_limit(robot, model="simplified", **kw)[0]
    planned = robot.plan("paper", "topp", margin=0.9, grid=200)
    assert exact.cycle_time == paper.cycle_time == pytest.approx(planned.cycle_time, rel=1e-12)
    assert 0 < exact.cycle_time < 0.5  # far below the paper's 0.5 s
    for run in (exact, paper):
        assert run.peak_torque_ratio <= 1 + 1e-12
        assert run.holds == (run.max_position_mm <= 0.1)
    assert exact.max_position_mm < paper.max_position_mm
    assert "| tfpd | 90% |" in table_markdown([exact])


@pytest.mark.slow
def test_ba_tffpd_on_the_fast_cycle(robot):
    """BA-TFFPD's search (a tiny budget) runs on the planned cycle's own closed loop.

    The oracle: its objective (the compiled loop's ‖per-joint max|e|‖₂) and the reference
    engine's run of the same widths agree: max_j max|e_j| ≤ g ≤ 2 max_j max|e_j| (4 joints),
    to the engines' agreement (1e-9 rad).
    """
    from par4_pino.optimisation.objective import WidthsObjective

    kw = {"margins": (0.9,), "grid": 200, "model": "complete", "ba_budget": (2, 1)}
    (ba,) = controllers_at_the_limit(robot, controllers=("ba-tffpd",), **kw)
    assert ba.controller == "ba-tffpd" and ba.budget == (2, 1) and len(ba.widths) == 21
    assert ba.max_joint_error - 1e-9 <= ba.widths_objective <= 2 * ba.max_joint_error + 1e-9
    assert ba.default_objective > 0 and ba.peak_torque_ratio <= 1 + 1e-12
    assert ba.holds == (ba.max_position_mm <= 0.1)
    # the objective is the planned cycle's: re-evaluated at the widths found, it gives g
    tr = robot.plan("paper", "topp", margin=0.9, grid=200).sample(1e-4)
    g = WidthsObjective(
        "max_after", 0.0, robot=robot.params, trajectory=tr,
        settings={"initial_offset": 0.0}, plant="complete", model="complete",
    )(np.array([ba.widths]))[0]  # fmt: skip
    assert g == pytest.approx(ba.widths_objective, rel=1e-12)
    assert "| ba-tffpd | 90% |" in table_markdown([ba])
