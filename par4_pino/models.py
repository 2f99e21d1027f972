"""The dynamic models of a robot by name: the registry :data:`MODELS`, :func:`resolve_model`,
and :class:`CompiledModel`, the :class:`~par4_pino.control.Model` protocol over compiled
functions.

A model is registered as a factory ``robot -> Model`` (a class taking the robot will do);
a factory with a ``symbolic(robot)`` method also gives the CasADi form the compiled engine
needs. A new model is one class and one ``@MODELS.register("name")`` (``docs/contributing.md``).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from ._checks import check_finite
from ._model import MODEL_METHODS, FunctionModel, Model
from ._registry import Registry
from .codegen import CodegenWarning, FunctionLibrary
from .errors import InvalidInputError

__all__ = [
    "MODELS",
    "MODEL_METHODS",
    "CompiledModel",
    "Model",
    "check_model",
    "is_model",
    "resolve_model",
]

#: The dynamic models of a robot by name (``Robot.model``, ``feedforward(model=)``): the
#: paper's simplified model (eqs 22–25); the exact closed chain of the complete model
#: (Pinocchio's algorithms on CasADi symbols, reduced to θ) with the simplified model's mass
#: distribution (``lumped``: equals the simplified model, a check) or the real one.
MODELS: Registry[Callable[[Any], Model]] = Registry("model")


def gated(library: FunctionLibrary, name: str, *args):
    """Evaluate function ``name`` of ``library`` on numpy arrays, through the finiteness gate
    (a non-finite result raises NonFiniteError naming the function and its inputs)."""
    ev = library.evaluator(name)
    return check_finite(name, ev(*args), inputs=dict(zip(ev.input_shapes, args)))


class CompiledModel(FunctionModel):
    """A compiled dynamic model on numpy arrays: the :class:`~par4_pino.control.Model`
    protocol over a library of functions named like ``SimplifiedModel.functions()``
    (whose ports are (chi, theta, ...)).

    Every method takes one sample or a batch (time first) of θ and its rates; χ = FK(θ) is
    solved by ``forward_kinematics`` unless given (``chi=``, taken as it is).

    Args:
        name: the model's name (``"simplified"``).
        library: its compiled (or symbolic) functions.
        forward_kinematics: θ → χ (the robot's), or None: then ``chi`` is required.
    """

    def __init__(
        self,
        name: str,
        library: FunctionLibrary,
        forward_kinematics: Callable[[np.ndarray], np.ndarray] | None = None,
    ):
        self.name = name
        self.library = library
        self._fk = forward_kinematics

    def __repr__(self) -> str:
        return f"CompiledModel({self.name!r}, compiled={self.library.compiled})"

    def _pose(self, theta, chi):
        if chi is None and self._fk is not None:
            return self._fk(theta)
        return super()._pose(theta, chi)

    def _function(self, name: str, chi, theta, *rest):
        return gated(self.library, name, chi, theta, *rest)


def is_model(obj: Any) -> bool:
    """Is ``obj`` a model object (not a name): the :class:`Model` protocol's methods?"""
    return not isinstance(obj, str) and isinstance(obj, Model)


def check_model(name: Any) -> Any:
    """Normalise a model name, or raise UnknownNameError (a ValueError) listing the valid
    ones; a model object (:func:`is_model`, such as an identified model) is returned as is."""
    return name if is_model(name) else MODELS.key(name)


def resolve_model(name_or_object: Any, robot: Any) -> Model:
    """The model ``name_or_object`` of ``robot`` (a :class:`~par4_pino.robot.Robot`) on numpy
    arrays: a name of :data:`MODELS`, built once per robot, or a model object as it is.

    Raises:
        UnknownNameError: an unknown name (a ValueError, listing the names).
    """
    key = check_model(name_or_object)
    if not isinstance(key, str):
        return key
    models = robot.__dict__.setdefault("_models", {})
    if key not in models:
        models[key] = MODELS[key](robot)
    return models[key]


def symbolic_model(name: Any, robot: Any) -> Any:
    """The CasADi form of model ``name`` of ``robot`` (expressions of θ with ``chi=``),
    built once per robot.

    Raises:
        UnknownNameError: an unknown name.
        ValueError: a model object, or a model registered without a symbolic form.
    """
    key = check_model(name)
    factory = None if not isinstance(key, str) else getattr(MODELS[key], "symbolic", None)
    if factory is None:
        raise InvalidInputError(
            f"model {key!r} is a numeric model: it has no CasADi form here "
            "(the reference engine takes it, the compiled engine takes names)"
        )
    models = robot.__dict__.setdefault("_symbolic_models", {})
    if key not in models:
        models[key] = factory(robot)
    return models[key]


# ---------------------------------------------------------------------------- the built-ins
class _Simplified:
    """The paper's simplified model (eqs 22–25), compiled with the kinematics."""

    def __call__(self, robot) -> Model:
        return CompiledModel("simplified", robot.library, robot.forward_kinematics)

    def symbolic(self, robot):
        return robot.simplified_model


class _Exact:
    """The exact closed chain, compiled; the numeric Pinocchio model where the generator
    cannot be built (one CodegenWarning)."""

    def __init__(self, name: str, lumped: bool):
        self.name, self.lumped = name, lumped

    def __call__(self, robot) -> Model:
        from .codegen import ToolchainUnavailableError
        from .complete.exact import NumericModel, exact_library_name

        name = exact_library_name(robot.params, lumped=self.lumped)
        try:  # a warm cache loads it by its source key, building no expression
            lib = robot.function_library(
                lambda: robot.symbolic_model(self.name).functions(),
                name,
                source_key=robot.source_key(name),
            )
        except ToolchainUnavailableError as exc:
            _warn_numeric(self.name, str(exc))
            return NumericModel(robot.complete_model(lumped=self.lumped), self.name)
        return CompiledModel(self.name, lib, robot.forward_kinematics)

    def symbolic(self, robot):
        from .complete.exact import ExactModel

        return ExactModel(robot.params, lumped=self.lumped, cache_dir=robot._cache_dir)


MODELS.register("simplified", _Simplified())
MODELS.register("lumped", _Exact("lumped", lumped=True))
MODELS.register("complete", _Exact("complete", lumped=False))

_numeric_warned: set[str] = set()


def _warn_numeric(model: str, reason: str) -> None:
    if not _numeric_warned:  # one line per process, whichever model asks first
        _numeric_warned.add(model)
        warnings.warn(
            f"par4_pino: the exact {model} model cannot be generated here ({reason}); using "
            "the numeric Pinocchio model instead",
            CodegenWarning,
            stacklevel=5,
        )
