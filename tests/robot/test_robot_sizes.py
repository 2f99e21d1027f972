"""Sizes and indices come from the robot: which joints share a fuzzy controller (the limbs'
sub-platforms), the limb count of the URDF, the objective's controller."""

from __future__ import annotations

import dataclasses

import pytest

from par4_pino.complete.urdf import ACTUATED_JOINTS, LIMBS
from par4_pino.optimisation.objective import WidthsObjective
from par4_pino.params import N_LIMBS, RobotParameters, load_robot
from par4_pino.simulation import ClosedLoop


def test_the_default_robot_groups_joints_1_3_and_2_4():
    assert load_robot().platform_groups == (0, 1, 0, 1)  # §IV-B's two fuzzy controllers


def test_platform_groups_follow_limb_platform():
    params = load_robot()
    swapped = dataclasses.replace(
        params,
        platform=dataclasses.replace(
            params.platform, limb_platform=("upper", "lower", "lower", "upper")
        ),
    )
    assert swapped.platform_groups == (0, 1, 1, 0)


def test_the_loop_groups_fuzzy_joints_by_the_robots_sub_platforms(monkeypatch):
    assert ClosedLoop("tffpd").controller.tuner.joint_controller == (0, 1, 0, 1)
    # another grouping of the same robot (a swapped geometry would be singular here)
    monkeypatch.setattr(RobotParameters, "platform_groups", property(lambda p: (0, 1, 1, 0)))
    assert ClosedLoop("tffpd").controller.tuner.joint_controller == (0, 1, 1, 0)
    given = ClosedLoop("tffpd", joint_controller=(0, 0, 0, 0))  # an explicit choice stays
    assert given.controller.tuner.joint_controller == (0, 0, 0, 0)
    assert ClosedLoop("tfpd").controller.name == "tfpd"  # no tuner: nothing passed


def test_the_urdf_limbs_are_the_robots():
    assert LIMBS == tuple(range(1, N_LIMBS + 1)) and len(ACTUATED_JOINTS) == N_LIMBS


def test_the_objective_names_its_controller():
    assert WidthsObjective().describe()["controller"] == "tffpd"
    with pytest.raises(ValueError, match="no fuzzy widths"):
        WidthsObjective(controller="tfpd")
    with pytest.raises(ValueError, match="unknown controller"):
        WidthsObjective(controller="nonesuch")
