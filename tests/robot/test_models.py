"""One dynamics vocabulary: every model implements the ``Model`` protocol with one argument
order (the state, then ``chi=``), the registry resolves names, and ``Robot`` delegates to it.

Oracles: the same numbers with and without ``chi`` (forward kinematics solved by the model),
C θ̇ as the product of ``Robot.coriolis``'s matrix and θ̇, and
τ = M θ̈ + C θ̇ + G assembled from ``terms``. Tolerances: 1e-12 relative where both sides
evaluate the same compiled functions at poses equal to ~1e-15 (FK by Newton to 1e-12 m
shifts the pose, so the χ-free forms are compared at 1e-9).
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from par4_pino._model import MODEL_METHODS, Model, ModelBase
from par4_pino.complete.exact import ExactModel, NumericModel
from par4_pino.control import Model as ControlModel
from par4_pino.errors import InvalidTypeError, Par4Error, UnknownNameError
from par4_pino.identification import IdentifiedModel
from par4_pino.models import MODELS, CompiledModel, resolve_model
from par4_pino.simplified import SimplifiedModel
from tests.conftest import workspace_sample

CLASSES = (CompiledModel, NumericModel, IdentifiedModel, SimplifiedModel, ExactModel, ModelBase)


def _rel(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(1.0, np.max(np.abs(b))))


def test_the_protocol_lives_in_the_base_layer_and_control_re_exports_it():
    assert ControlModel is Model
    assert set(MODEL_METHODS) == {
        "mass_matrix",
        "coriolis_dtheta",
        "gravity",
        "terms",
        "inverse_dynamics",
        "forward_dynamics",
    }


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_one_signature_per_method_across_models(cls):
    """Every model class takes the state positionally and the pose as keyword-only ``chi``
    (the argument order of docs/conventions.md)."""
    for method, n in MODEL_METHODS.items():
        sig = inspect.signature(getattr(cls, method))
        params = list(sig.parameters.values())[1:]  # self
        positional = [p.name for p in params if p.kind is p.POSITIONAL_OR_KEYWORD]
        want = {
            "mass_matrix": ["theta"],
            "gravity": ["theta"],
            "coriolis_dtheta": ["theta", "dtheta"],
            "terms": ["theta", "dtheta"],
            "inverse_dynamics": ["theta", "dtheta", "ddtheta"],
            "forward_dynamics": ["theta", "dtheta", "tau"],
        }[method]
        assert positional == want, (cls.__name__, method, positional)
        assert len(positional) == n
        chi = sig.parameters["chi"]
        assert chi.kind is chi.KEYWORD_ONLY and chi.default is None, (cls.__name__, method)


@pytest.fixture(scope="module")
def states(robot):
    chi, theta = workspace_sample(robot, 3, seed=7)
    rng = np.random.default_rng(3)
    dtheta = rng.uniform(-2, 2, theta.shape)
    ddtheta = rng.uniform(-20, 20, theta.shape)
    return chi, theta, dtheta, ddtheta


@pytest.mark.parametrize("name", list(MODELS))
def test_registered_models_implement_the_protocol_and_solve_chi(robot, states, name):
    chi, theta, dtheta, ddtheta = states
    model = resolve_model(name, robot)
    assert isinstance(model, Model) and model is robot.model(name)  # built once per robot
    tau = model.inverse_dynamics(theta, dtheta, ddtheta, chi=chi)
    assert _rel(model.inverse_dynamics(theta, dtheta, ddtheta), tau) <= 1e-9  # FK solved
    M, c, g = model.terms(theta, dtheta, chi=chi)
    assert _rel(np.einsum("kij,kj->ki", M, ddtheta) + c + g, tau) <= 1e-12
    assert _rel(model.mass_matrix(theta, chi=chi), M) <= 1e-12
    assert _rel(model.coriolis_dtheta(theta, dtheta, chi=chi), c) <= 1e-12
    assert _rel(model.gravity(theta, chi=chi), g) <= 1e-12
    assert _rel(model.forward_dynamics(theta, dtheta, tau, chi=chi), ddtheta) <= 1e-9


def test_the_numeric_fallback_implements_the_protocol(robot, states):
    chi, theta, dtheta, ddtheta = (s[:2] for s in states)
    numeric = NumericModel(robot.complete_model(), "complete")
    assert isinstance(numeric, Model)
    want = robot.model("complete").inverse_dynamics(theta, dtheta, ddtheta, chi=chi)
    assert _rel(numeric.inverse_dynamics(theta, dtheta, ddtheta, chi=chi), want) <= 1e-9
    assert _rel(numeric.inverse_dynamics(theta, dtheta, ddtheta), want) <= 1e-9  # FK solved
    M, c, g = numeric.terms(theta, dtheta, chi=chi)
    assert _rel(np.einsum("kij,kj->ki", M, ddtheta) + c + g, want) <= 1e-9


def test_chi_by_position_is_refused_by_name(robot, states):
    """``method(theta, chi)`` and the former χ-first ``method(chi, theta)`` cannot be told
    apart: both are refused, showing the call, on the compiled and the symbolic model."""
    chi, theta, dtheta, ddtheta = (a[0] for a in states)
    for m in (robot.model("simplified"), robot.symbolic_model("simplified")):
        with pytest.raises(InvalidTypeError, match=r"takes 3 state arguments .*chi=chi\)"):
            m.inverse_dynamics(theta, dtheta, ddtheta, chi)
        with pytest.raises(InvalidTypeError, match=r"gravity\(\) takes 1 state argument and"):
            m.gravity(chi, theta)
    np.testing.assert_array_equal(
        robot.model("simplified").gravity(theta, chi=chi), robot.gravity(theta, chi)
    )


def test_a_symbolic_model_needs_the_pose(robot):
    sm = robot.symbolic_model("simplified")
    with pytest.raises(TypeError, match="chi="):
        sm.mass_matrix(sm.theta)
    assert sm.mass_matrix(sm.theta, chi=sm.chi).shape == (4, 4)


def test_robot_offers_c_and_c_dtheta_and_delegates_to_its_model(robot, states):
    chi, theta, dtheta, ddtheta = states
    C = robot.coriolis(theta, dtheta, chi)
    c = robot.coriolis_dtheta(theta, dtheta, chi)
    assert _rel(np.einsum("kij,kj->ki", C, dtheta), c) <= 1e-12  # C θ̇ from the matrix
    model = robot.model()
    np.testing.assert_array_equal(c, model.coriolis_dtheta(theta, dtheta, chi=chi))
    M, c2, g = robot.terms(theta, dtheta, chi)
    np.testing.assert_array_equal(M, robot.mass_matrix(theta, chi))
    np.testing.assert_array_equal(c2, c)
    np.testing.assert_array_equal(g, robot.gravity(theta, chi))
    np.testing.assert_array_equal(
        robot.inverse_dynamics(theta, dtheta, ddtheta, chi),
        model.inverse_dynamics(theta, dtheta, ddtheta, chi=chi),
    )


def test_unknown_model_names_list_the_choices(robot):
    with pytest.raises(UnknownNameError, match="simplified, lumped, complete") as err:
        robot.model("rigid")
    assert isinstance(err.value, Par4Error) and isinstance(err.value, ValueError)
    assert err.value.choices[:3] == ("simplified", "lumped", "complete")


def test_a_model_object_stands_for_itself(robot):
    model = robot.model("simplified")
    assert resolve_model(model, robot) is model
