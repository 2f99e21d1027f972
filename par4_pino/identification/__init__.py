"""Dynamic identification: the closed-chain regressor, base parameters, an exciting
trajectory, identification from motion data, and the identified model.

* :class:`ParametricDynamics`: τ = Y(χ, θ, θ̇, θ̈) π, Pinocchio's joint-torque regressor of
  the tree reduced by Sᵀ, compiled (numeric Pinocchio where the generator is missing), and
  the model functions of any π;
* :func:`base_parameters` → :class:`BaseParameters`: the identifiable combinations, named by
  the physical bodies;
* :func:`design_excitation` → :class:`ExcitationDesign`: a periodic Fourier joint motion
  minimising cond(Y_base) within reach, singularity, torque and speed limits;
* :func:`read_motion`, :class:`MotionData`, :func:`estimate_states`: the data and its states;
* :func:`identify` → :class:`Identification`: weighted least squares of the base
  parameters and the joint friction (:class:`FrictionModel`), σ, physical consistency, the
  fit's quality (:class:`FitQuality`); :class:`IdentifiedModel`: the ``Model`` protocol of
  the result, and its predictions with their uncertainty (:class:`Prediction`);
* :func:`simulate_measurements`: data recorded on the complete plant (optionally varied:
  payload, joint friction), with sensor noise; :func:`mujoco_measurements`: data recorded
  on MuJoCo's own engine, with its joint friction (a model that is not ours).

This layer sits with ``analysis``: it uses the complete model and the simulation.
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
        FitQuality,
        Identification,
        IdentifiedModel,
        Prediction,
        coverage,
        identify,
        identify_states,
        load_identified_model,
        validate,
    )
    from .friction import FrictionModel  # noqa: F401
    from .mujoco import mujoco_measurements  # noqa: F401
    from .parameters import InertialParameters  # noqa: F401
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
    "mujoco",
    "parameters",
    "regressor",
    "simulate",
)

__getattr__ = lazy_exports(__name__, _MODULES)
