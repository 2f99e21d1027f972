"""The identification's optional dependencies (the ``identify`` extra): SciPy, threadpoolctl."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from types import ModuleType

from .._deps import require

__all__ = ["scipy_module", "single_blas_thread"]


def scipy_module(name: str, needed_by: str) -> ModuleType:
    """``scipy.<name>`` (``linalg``, ``signal``, ``optimize``, ``stats``).

    Raises:
        MissingDependencyError: SciPy is not installed (``pip install 'par4_pino[identify]'``).
    """
    return require(f"scipy.{name}", package="scipy", extra="identify", needed_by=needed_by)


@contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the block with one BLAS thread (threadpoolctl), or unchanged if it is missing.

    The design's and the fit's linear algebra is small (SVDs of 400 × 49, least squares of
    40 000 × 49): OpenBLAS's threads only compete with each other and with other jobs.
    Measured on 2 shared cores: the 10-iteration design took 1.3 s with one thread against
    5.8 s with the default threads, the physical-consistency fit 0.75 s against 6.3 s.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield
