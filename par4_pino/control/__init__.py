"""Controllers of §IV: TFPD (eq 31), fuzzy-tuned TFFPD (eqs 33–40) and CTC (eq 49)."""

from .controllers import (
    CONTROLLERS,
    CTC,
    TFFPD,
    TFPD,
    Controller,
    ControlOutput,
    Reference,
    make_controller,
    saturate,
    uncertainty,
)
from .fuzzy import DEFAULT_WIDTHS, FuzzyGains, FuzzyTuner, casadi_fuzzy_gains, fuzzy_gains

__all__ = [
    "CONTROLLERS",
    "CTC",
    "DEFAULT_WIDTHS",
    "TFFPD",
    "TFPD",
    "ControlOutput",
    "Controller",
    "FuzzyGains",
    "FuzzyTuner",
    "Reference",
    "casadi_fuzzy_gains",
    "fuzzy_gains",
    "make_controller",
    "saturate",
    "uncertainty",
]
