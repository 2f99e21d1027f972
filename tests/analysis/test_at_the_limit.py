"""The controllers at the limit: tracking the time-optimal cycle on the complete plant.

Checks (not tuned numbers): the loop's torques stay within the actuators' limits (the
saturation, 1e-12 relative); the planned cycle is the planner's; the controller with the
exact model's feedforward tracks the exact plant better than with the simplified model's
(the model mismatch is what the simplified feedforward leaves to feedback).
"""

from __future__ import annotations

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
