"""Controllers of §IV: TFPD (eq 31), fuzzy-tuned TFFPD (eqs 33–40) and CTC (eq 49), the
:class:`Controller` and :class:`Model` protocols, and the registry :data:`CONTROLLERS`."""

from .._ops import backend
from .base import (
    CONTROLLERS,
    Controller,
    ControlOutput,
    Dynamics,
    Model,
    Reference,
    make_controller,
    register_controller,
    saturate,
    uncertainty,
)
from .controllers import CTC, TFFPD, TFPD, GainController
from .fuzzy import DEFAULT_WIDTHS, FuzzyGains, FuzzyTuner, casadi_fuzzy_gains, fuzzy_gains

__all__ = [
    "CONTROLLERS",
    "CTC",
    "DEFAULT_WIDTHS",
    "TFFPD",
    "TFPD",
    "ControlOutput",
    "Controller",
    "Dynamics",
    "FuzzyGains",
    "FuzzyTuner",
    "GainController",
    "Model",
    "Reference",
    "backend",
    "casadi_fuzzy_gains",
    "fuzzy_gains",
    "make_controller",
    "register_controller",
    "saturate",
    "uncertainty",
]
