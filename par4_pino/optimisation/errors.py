"""Errors of the optimisation layer: bad arguments, closed backends, Dask schedulers,
checkpoints. A missing optional package is :class:`par4_pino.errors.MissingDependencyError`."""

from __future__ import annotations

import os

from ..errors import MissingDependencyError, Par4Error

__all__ = [
    "BackendClosedError",
    "CheckpointError",
    "MissingDependencyError",
    "OptimisationInputError",
    "SchedulerError",
]


class OptimisationInputError(Par4Error, ValueError):
    """A bad argument to a backend, an optimiser or a baseline (the message names it)."""


class BackendClosedError(Par4Error, RuntimeError):
    """A backend used after :meth:`Backend.close`."""


class SchedulerError(Par4Error, ConnectionError):
    """The Dask scheduler cannot be used: no connection, no handshake in time, or the server
    at the address does not speak Dask's protocol.

    Attributes:
        address: the scheduler address given.
        reason: what went wrong.
    """

    def __init__(self, address: str, reason: str):
        self.address = address
        self.reason = reason
        super().__init__(f"Dask scheduler {address}: {reason}")


class CheckpointError(Par4Error, ValueError):
    """A checkpoint cannot be used (corrupt, incompatible, or would be overwritten).

    Attributes:
        path: the checkpoint file.
        reason: what is wrong with it.
    """

    def __init__(self, path: str | os.PathLike, reason: str):
        self.path = str(path)
        self.reason = reason
        super().__init__(f"checkpoint {self.path}: {reason}")
