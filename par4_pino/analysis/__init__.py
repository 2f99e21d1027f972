"""Analysis: where the simplified and the complete model meet (§III-C, Figs 4–7).

* :func:`evaluate_models` → :class:`ModelEvaluation`: simplified vs complete torques along the
  pick-and-place cycle, the table of max errors, the lumped-model check;
* :func:`write_evaluation_figures`: Figs 4–7 as PNG files (shared by ``par4 evaluate`` and
  notebook 03);
* :func:`error_budget` → :class:`ErrorBudget`: the difference split into physical sources;
* :mod:`par4_pino.analysis.figures`: the package's plotting style and atomic PNG writing;
* :mod:`par4_pino.analysis.studies`: what the paper's results depend on (``par4 study``).
"""

from __future__ import annotations

from ..errors import OutputError
from .evaluation import (
    BUDGET_SOURCES,
    FIGURE_FILES,
    LUMPED_RTOL,
    PAPER_MAX_ERRORS,
    ErrorBudget,
    JointError,
    ModelEvaluation,
    error_budget,
    evaluate_models,
    write_evaluation_figures,
)

__all__ = [
    "BUDGET_SOURCES",
    "FIGURE_FILES",
    "LUMPED_RTOL",
    "PAPER_MAX_ERRORS",
    "ErrorBudget",
    "JointError",
    "ModelEvaluation",
    "OutputError",
    "error_budget",
    "evaluate_models",
    "write_evaluation_figures",
]
