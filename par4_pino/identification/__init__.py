"""Dynamic identification: the closed-chain regressor, base parameters, an exciting
trajectory, identification from motion data, and the identified model.

:class:`ParametricDynamics` (τ = Y π), :func:`base_parameters` → :class:`BaseParameters`,
:func:`design_excitation` → :class:`ExcitationDesign`, :func:`read_motion` /
:class:`MotionData` / :func:`estimate_states`, :func:`identify` → :class:`Identification`
(with :class:`FrictionModel`, :class:`FitQuality`, :class:`IdentifiedModel`,
:class:`Prediction`), :func:`simulate_measurements` and :func:`mujoco_measurements`.
This layer sits with ``analysis``: it uses the complete model and the simulation.

What each part does: docs/theory.md, §Identification (Module notes:
``par4_pino.identification``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

if TYPE_CHECKING:  # pragma: no cover - names for type checkers; loaded lazily below
    from .base import BaseParameters, IdentifiabilityError, base_parameters, random_states  # noqa: F401
    from .consistency import PhysicalConsistency, physical_consistency  # noqa: F401
    from .data import (  # noqa: F401
        DATA_HEADER,
        DataError,
        MotionData,
        StateEstimate,
        estimate_states,
        read_motion,
    )
    from .errors import PoorFitError, UnexcitedDataError  # noqa: F401
    from .excitation import (  # noqa: F401
        ExcitationDesign,
        ExcitationError,
        ExcitationLimits,
        ExcitationReport,
        FourierExcitation,
        check_excitation,
        design_excitation,
        excitation_trajectory,
    )
    from .fit import (  # noqa: F401
        Identification,
        coverage,
        identify,
        identify_states,
        load_identified_model,
        validate,
    )
    from .friction import FrictionModel  # noqa: F401
    from .model import IdentifiedModel, Prediction  # noqa: F401
    from .mujoco import mujoco_measurements  # noqa: F401
    from .parameters import InertialParameters  # noqa: F401
    from .quality import FitQuality, torque_noise  # noqa: F401
    from .regressor import ParametricDynamics, dynamics_of  # noqa: F401
    from .simulate import MeasurementNoise, SimulatedMeasurement, simulate_measurements  # noqa: F401

#: The modules whose ``__all__`` this package exports, light ones first.
_MODULES = (
    "base",
    "consistency",
    "data",
    "errors",
    "excitation",
    "fit",
    "friction",
    "model",
    "mujoco",
    "parameters",
    "quality",
    "regressor",
    "simulate",
)

__getattr__ = lazy_exports(__name__, _MODULES)
