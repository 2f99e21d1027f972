"""Fixtures of the identification tests: the robot's parametric dynamics, its base
parameters and a short excitation design, built once per module."""

from __future__ import annotations

import pytest

from par4_pino.identification import (
    BaseParameters,
    ParametricDynamics,
    base_parameters,
    design_excitation,
    dynamics_of,
)


@pytest.fixture(scope="module")
def dynamics(robot) -> ParametricDynamics:
    return dynamics_of(robot)


@pytest.fixture(scope="module")
def base(dynamics) -> BaseParameters:
    return base_parameters(dynamics)


@pytest.fixture(scope="module")
def design(robot, dynamics, base):
    """A short design (10 SLSQP iterations: cond ~10⁵, well enough excited)."""
    return design_excitation(robot, dynamics=dynamics, base=base, iterations=10)
