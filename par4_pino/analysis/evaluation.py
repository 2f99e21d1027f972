"""Evaluation of the simplified dynamic model against the complete one (§III-C, Figs 4–7),
under its former path: the comparison (:mod:`.model_evaluation`), its error budget
(:mod:`.budget`) and its figures (:mod:`.evaluation_figures`)."""

from __future__ import annotations

from . import budget as _budget
from . import evaluation_figures as _figures
from . import model_evaluation as _core
from .budget import *  # noqa: F403
from .budget import _budget_variants  # noqa: F401 - read by the tests
from .evaluation_figures import *  # noqa: F403
from .model_evaluation import *  # noqa: F403

__all__ = sorted([*_core.__all__, *_budget.__all__, *_figures.__all__])
