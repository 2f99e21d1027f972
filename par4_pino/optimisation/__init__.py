"""Optimisation: the bat algorithm, baselines, backends, checkpoints, and the eq (48) objective.

The bat algorithm, the baselines, the backends and the checkpoints are generic (numpy and the
standard library; dask, nevergrad and scipy lazily): an objective is any picklable batched
callable ``(P, d) -> (P,)`` (see :mod:`.backends`). :mod:`.objective` and :mod:`.widths` are
the robot's: the closed-loop objective of the fuzzy widths and the BA-TFFPD study. Bad
arguments raise :class:`OptimisationInputError` (a ``ValueError``), a missing optional package
:class:`MissingDependencyError` (an ``ImportError``), an unusable Dask scheduler
:class:`SchedulerError` (a ``ConnectionError``); all are ``Par4Error``.
"""

from .backends import BACKEND_NAMES, Backend, Objective, Pointwise, make_backend
from .baselines import differential_evolution, nevergrad_optimize, random_search
from .bat import BatResult, OptimisationResult, bat_optimize
from .errors import (
    CheckpointError,
    MissingDependencyError,
    OptimisationInputError,
    SchedulerError,
)

__all__ = [
    "BACKEND_NAMES",
    "Backend",
    "BatResult",
    "CheckpointError",
    "MissingDependencyError",
    "Objective",
    "OptimisationInputError",
    "OptimisationResult",
    "Pointwise",
    "SchedulerError",
    "bat_optimize",
    "differential_evolution",
    "make_backend",
    "nevergrad_optimize",
    "random_search",
]
