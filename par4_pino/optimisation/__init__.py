"""Generic, robot-independent optimisation: the bat algorithm, baselines, backends, checkpoints.

Layer: imports only numpy/stdlib (dask, nevergrad and scipy lazily); an objective is any
picklable batched callable ``(P, d) -> (P,)`` (see :mod:`.backends`).
"""

from .backends import BACKEND_NAMES, Backend, Objective, Pointwise, make_backend
from .baselines import differential_evolution, nevergrad_optimize, random_search
from .bat import BatResult, OptimisationResult, bat_optimize
from .checkpoint import CheckpointError

__all__ = [
    "BACKEND_NAMES",
    "Backend",
    "BatResult",
    "CheckpointError",
    "Objective",
    "OptimisationResult",
    "Pointwise",
    "bat_optimize",
    "differential_evolution",
    "make_backend",
    "nevergrad_optimize",
    "random_search",
]
