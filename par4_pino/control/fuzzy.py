"""Fuzzy tuning of the PD gains (§IV-B): the inference (:mod:`.fuzzy_inference`, eqs 33-40,
Table II, the widths of eq 47) and the tuner of the joints (:mod:`.fuzzy_tuner`), under
their former path."""

from __future__ import annotations

from .fuzzy_inference import *  # noqa: F403 - this module's public names, as before
from .fuzzy_inference import __all__ as _inference_all
from .fuzzy_inference import _vertices7  # noqa: F401 - read by the tests of eq 37
from .fuzzy_tuner import FuzzyTuner  # noqa: F401 - re-exported

__all__ = sorted([*_inference_all, "FuzzyTuner"])
