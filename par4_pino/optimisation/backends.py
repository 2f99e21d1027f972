"""Evaluation backends: where a population of candidate vectors is evaluated.

An objective is a picklable callable, ``objective(X (P, d)) -> (P,)``, smaller is better; it
must be deterministic and batch-invariant, so every backend gives bit-identical results, and
may provide ``fingerprint()`` for the checkpoints. Backends (:class:`Backend`, made by
:func:`make_backend`): ``serial``, ``batched``, ``process`` and ``dask``. A bad argument is
an :class:`OptimisationInputError`, a missing optional package a
:class:`MissingDependencyError`, an unreachable Dask scheduler a :class:`SchedulerError`.

The contracts, the backends and their errors: docs/paper-notes.md, §Bat algorithm
(Module notes: ``par4_pino.optimisation.backends``).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import pickle
import signal
import threading
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from types import ModuleType
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .._checks import positive_number
from .._deps import require
from .._registry import Registry
from ..errors import InvalidInputError
from .errors import BackendClosedError, OptimisationInputError, SchedulerError

#: The evaluation backends by name: ``factory(workers, scheduler, timeout) -> Backend``.
BACKENDS: Registry[Callable[..., Backend]] = Registry("backend")
#: Their names, in order (set as they register below).
BACKEND_NAMES: tuple[str, ...] = ()
#: Seconds to connect to a Dask scheduler and complete its handshake before giving up
#: (overridden by the environment variable ``PAR4_DASK_TIMEOUT``).
DASK_CONNECT_TIMEOUT = 10.0


def _unpicklable(backend: str, fn: Any, exc: BaseException) -> OptimisationInputError:
    return OptimisationInputError(
        f"the {backend!r} backend sends the objective {objective_identity(fn)} to other "
        f"processes, and it cannot be pickled ({exc}): define it at module level, or use the "
        "batched backend"
    )


def dask_connect_timeout(timeout: float | None = None) -> float:
    """The connect-and-handshake timeout [s]: ``timeout``, else ``$PAR4_DASK_TIMEOUT``, else
    :data:`DASK_CONNECT_TIMEOUT`.

    Raises:
        OptimisationInputError: not a positive finite number of seconds.
    """
    source = "timeout"
    if timeout is None:
        env = os.environ.get("PAR4_DASK_TIMEOUT", "").strip()
        timeout, source = (env, "PAR4_DASK_TIMEOUT") if env else (DASK_CONNECT_TIMEOUT, "")
    return positive_number(source or "timeout", timeout, "seconds", error=OptimisationInputError)


def close_all(closers: Iterable[Callable[[], Any]]) -> None:
    """Call every closer, even when some raise; then raise the first error (if any).

    Later errors are attached to the first as notes, so none is silently lost.
    """
    first: BaseException | None = None
    for fn in closers:
        try:
            fn()
        except BaseException as exc:  # noqa: BLE001 - re-raised below, after the rest ran
            if first is None:
                first = exc
            else:
                first.add_note(f"also failed while closing: {type(exc).__name__}: {exc}")
    if first is not None:
        raise first


@runtime_checkable
class Objective(Protocol):
    """A batched objective: ``(P, d)`` candidates in, ``(P,)`` values out (minimised)."""

    def __call__(self, X: np.ndarray) -> np.ndarray:  # pragma: no cover - protocol
        ...


class Pointwise:
    """Adapter turning a per-vector function ``fn(x: (d,)) -> float`` into a batched objective.

    Picklable whenever ``fn`` is (a module-level function or class instance).

    Args:
        fn: the per-vector function.
    """

    def __init__(self, fn: Callable[[np.ndarray], float]):
        if not callable(fn):
            raise OptimisationInputError(f"Pointwise: fn must be callable, got {type(fn).__name__}")
        self.fn = fn

    def __call__(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        return np.array([float(self.fn(x)) for x in X], dtype=float).reshape(len(X))

    def fingerprint(self) -> str:
        """Identity of the wrapped function (its own fingerprint if it has one)."""
        return "Pointwise(" + objective_identity(self.fn) + ")"

    def __repr__(self) -> str:
        return f"Pointwise({self.fn!r})"


def objective_identity(objective: Any) -> str:
    """A string naming the objective: ``objective.fingerprint()`` if provided, else its type.

    The fallback (``module.QualName``) catches a resume against a different kind of objective
    but not against the same class with different parameters; objectives with parameters
    should define ``fingerprint()``.
    """
    fp = None if isinstance(objective, type) else getattr(objective, "fingerprint", None)
    if callable(fp):
        return str(fp())
    named = objective if hasattr(objective, "__qualname__") else type(objective)
    return f"{named.__module__}.{named.__qualname__}"


def check_values(values: Any, n_rows: int, objective: Any) -> np.ndarray:
    """Validate what an objective returned: a float array of shape ``(n_rows,)``.

    Raises:
        ValueError: wrong shape, not convertible to float, or -inf; names the objective.
    """
    try:
        raw = np.asarray(values)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"objective {objective_identity(objective)} returned non-numeric values: {exc}"
        ) from exc
    if raw.dtype.kind not in "iuf":  # complex, bool, strings, objects: not a loss
        raise InvalidInputError(
            f"objective {objective_identity(objective)} returned {raw.dtype} values; "
            "expected real numbers"
        )
    out = raw.astype(float, copy=False)
    if out.shape != (n_rows,):
        raise InvalidInputError(
            f"objective {objective_identity(objective)} returned shape {out.shape} for "
            f"{n_rows} candidates; expected ({n_rows},)"
        )
    if (out == -np.inf).any():
        k = int(np.argmax(out == -np.inf))
        raise InvalidInputError(
            f"objective {objective_identity(objective)} returned -inf for candidate {k}: "
            "no minimum is -inf (NaN or +inf mark a failed evaluation)"
        )
    return out


def evaluate_chunk(objective: Objective, X: np.ndarray) -> np.ndarray:
    """Evaluate one chunk (runs in the worker); module-level so that it pickles."""
    return check_values(objective(X), len(X), objective)


def map_chunk(fn: Callable[[np.ndarray], Any], X: np.ndarray) -> np.ndarray:
    """``fn`` on one chunk of rows (runs in the worker): a float array with one row of
    results per row of ``X``, ``(len(X), ...)``; module-level so that it pickles."""
    out = np.asarray(fn(X), dtype=float)
    if out.ndim == 0 or out.shape[0] != len(X):
        raise InvalidInputError(
            f"{objective_identity(fn)} returned shape {out.shape} for {len(X)} rows; "
            f"expected ({len(X)}, ...)"
        )
    return out


class InlineExecutor(Executor):
    """A trivial :class:`concurrent.futures.Executor` that runs each task at submission."""

    def submit(self, fn, /, *args, **kwargs) -> Future:  # noqa: D102
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - re-raised by future.result()
            future.set_exception(exc)
        return future


class Backend(ABC):
    """Evaluates a population, preserving row order. Use as a context manager or ``close()``.

    Attributes:
        name: the backend's name (one of :data:`BACKEND_NAMES`).
    """

    name: str = "?"

    @abstractmethod
    def _evaluate(self, objective: Objective, X: np.ndarray) -> np.ndarray: ...

    def evaluate(self, objective: Objective, X: np.ndarray) -> np.ndarray:
        """Evaluate the population ``X`` ``(P, d)``; returns ``(P,)`` in the order of ``X``."""
        X = np.ascontiguousarray(X, dtype=float)
        if X.ndim != 2:
            raise InvalidInputError(f"population must have shape (P, d), got {X.shape}")
        if len(X) == 0:
            return np.empty(0, dtype=float)
        return self._evaluate(objective, X)

    def map_rows(self, fn: Callable[[np.ndarray], Any], X: np.ndarray) -> np.ndarray:
        """``fn`` over the rows of ``X`` ``(P, d)``, split as :meth:`evaluate` splits a
        population: ``fn(chunk) -> (len(chunk), ...)`` results, concatenated in row order,
        ``(P, ...)``. For batch-invariant callables that return several numbers per row (the
        metrics of a simulation); ``fn`` must pickle for ``process`` and ``dask``."""
        X = np.ascontiguousarray(X, dtype=float)
        if X.ndim != 2:
            raise InvalidInputError(f"rows must have shape (P, d), got {X.shape}")
        if len(X) == 0:
            raise InvalidInputError("no rows to map")
        return self._map(fn, X)

    def _map(self, fn: Callable[[np.ndarray], Any], X: np.ndarray) -> np.ndarray:
        return map_chunk(fn, X)

    def close(self) -> None:  # noqa: B027 - in-process backends hold nothing to release
        """Release workers; idempotent."""

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r}>"


class BatchedBackend(Backend):
    """The whole population in one in-process call."""

    name = "batched"

    def _evaluate(self, objective: Objective, X: np.ndarray) -> np.ndarray:
        return evaluate_chunk(objective, X)


class ExecutorBackend(Backend):
    """Population split into ``n_chunks`` contiguous chunks, one executor task per chunk.

    Args:
        executor: any :class:`concurrent.futures.Executor`.
        name: the backend's name.
        n_chunks: number of chunks (tasks) per population; ``None``: one per row.
        on_close: callables run by :meth:`close` in order (shut the executor, client, cluster
            down); every one runs even if an earlier one raises, then the first error is raised.
    """

    def __init__(
        self,
        executor: Executor,
        name: str,
        n_chunks: int | None,
        on_close: Sequence[Callable[[], Any]] = (),
    ):
        self.executor = executor
        self.name = name
        self.n_chunks = n_chunks
        self._on_close = list(on_close)
        self._closed = False

    def _chunks(self, task: Callable, fn: Any, X: np.ndarray) -> np.ndarray:
        if self._closed:
            raise BackendClosedError(f"backend {self.name!r} is closed")
        n = len(X) if self.n_chunks is None else max(1, min(self.n_chunks, len(X)))
        try:
            futures = [self.executor.submit(task, fn, c) for c in np.array_split(X, n)]
        except (pickle.PicklingError, AttributeError, TypeError) as exc:  # Dask pickles here
            if "pickle" not in str(exc).lower():
                raise
            raise _unpicklable(self.name, fn, exc) from None
        try:
            return np.concatenate([f.result() for f in futures])  # submission order: row order
        except (pickle.PicklingError, AttributeError) as exc:
            if "pickle" not in str(exc).lower():  # the objective's own AttributeError
                raise
            raise _unpicklable(self.name, fn, exc) from None

    def _evaluate(self, objective: Objective, X: np.ndarray) -> np.ndarray:
        return check_values(self._chunks(evaluate_chunk, objective, X), len(X), objective)

    def _map(self, fn: Callable[[np.ndarray], Any], X: np.ndarray) -> np.ndarray:
        return self._chunks(map_chunk, fn, X)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        close_all(self._on_close)


def _default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _check_workers(workers: int | None) -> int | None:
    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, int | np.integer) or workers < 1:
        raise OptimisationInputError(f"workers must be a positive integer or None, got {workers!r}")
    return int(workers)


def check_backend_options(
    name: str, *, workers: int | None = None, scheduler: str | None = None
) -> int | None:
    """Check a backend's name and options before anything starts; returns ``workers``.

    Raises:
        OptimisationInputError: see :func:`make_backend`.
    """
    if name not in BACKENDS.names():
        raise OptimisationInputError(f"unknown backend {name!r}; allowed: {', '.join(BACKENDS)}")
    workers = _check_workers(workers)
    if scheduler is not None and name != "dask":
        raise OptimisationInputError(f"scheduler applies to the 'dask' backend only, not {name!r}")
    if name in ("serial", "batched") and workers is not None:
        raise OptimisationInputError(f"workers applies to 'process' and 'dask' only, not {name!r}")
    return workers


def make_backend(
    name: str,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    timeout: float | None = None,
) -> Backend:
    """Create an evaluation backend.

    Args:
        name: ``"serial"``, ``"batched"``, ``"process"`` or ``"dask"``.
        workers: ``process``: pool size and chunks per population (default: usable CPUs);
            ``dask``: chunks per population (default: the cluster's total threads) and, without
            ``scheduler``, the LocalCluster's worker count (default 2). Not accepted by
            ``serial``/``batched``.
        scheduler: ``dask`` only: scheduler address (``"tcp://host:port"``); ``None`` starts a
            local cluster that :meth:`Backend.close` shuts down (a remote one is left running).
        timeout: ``dask`` only: seconds to connect and complete the handshake (default
            :func:`dask_connect_timeout`).

    Raises:
        OptimisationInputError: (a ``ValueError``) unknown name (the message lists the allowed
            ones), or an argument the backend does not take.
        MissingDependencyError: (an ``ImportError``) ``dask`` without dask[distributed].
        SchedulerError: (a ``ConnectionError``) the scheduler cannot be reached in time or
            does not speak Dask's protocol.
    """
    workers = check_backend_options(name, workers=workers, scheduler=scheduler)
    return BACKENDS[name](workers, scheduler, timeout)


@BACKENDS.register("serial")
def _make_serial_backend(workers, scheduler, timeout) -> Backend:
    return ExecutorBackend(InlineExecutor(), "serial", n_chunks=None)


@BACKENDS.register("batched")
def _make_batched_backend(workers, scheduler, timeout) -> Backend:
    return BatchedBackend()


@BACKENDS.register("process")
def _make_process_backend(workers, scheduler, timeout) -> Backend:
    n = workers or _default_workers()
    pool = ProcessPoolExecutor(max_workers=n)
    try:
        # Start every worker now (before progress bars or other threads exist): with the
        # fork start method the pool would otherwise fork lazily at the first submission.
        for f in [pool.submit(int) for _ in range(n)]:
            f.result()
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    return ExecutorBackend(pool, "process", n_chunks=n, on_close=[lambda: pool.shutdown(wait=True)])


@BACKENDS.register("dask")
def _make_dask_backend(
    workers: int | None, scheduler: str | None, timeout: float | None = None
) -> Backend:
    distributed = require(
        "distributed",
        package="dask[distributed]",
        extra="distributed",
        needed_by="the 'dask' backend",
    )
    seconds = dask_connect_timeout(timeout)
    if scheduler is not None:
        _probe_scheduler(distributed, scheduler, seconds)
    # Closers of what exists so far, in closing order (client before its cluster). If any
    # step raises, everything already started is closed before the error propagates.
    on_close: list[Callable[[], Any]] = []
    try:
        if scheduler is None:
            with _sigint_ignored():  # the workers inherit it: Ctrl-C reaches this process only
                cluster = distributed.LocalCluster(
                    n_workers=workers or 2,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.CRITICAL,  # task errors reach us as exceptions
                )
            on_close.append(_quietly(cluster.close))
            client = distributed.Client(cluster, timeout=seconds)
        else:
            client = distributed.Client(scheduler, timeout=seconds)
        on_close.insert(0, _quietly(client.close))
        n_chunks = workers or max(1, sum(client.nthreads().values()))
        # pure=False: every chunk is a fresh task (no key deduplication across iterations).
        executor = client.get_executor(pure=False)
    except BaseException as exc:
        try:
            close_all(on_close)
        except BaseException as cleanup:  # noqa: BLE001 - the original error wins
            exc.add_note(f"while cleaning up: {type(cleanup).__name__}: {cleanup}")
        if isinstance(exc, OSError | TimeoutError) and scheduler is not None:
            raise SchedulerError(scheduler, f"{type(exc).__name__}: {exc}") from exc
        raise
    return ExecutorBackend(executor, "dask", n_chunks=n_chunks, on_close=on_close)


def _probe_scheduler(distributed: ModuleType, address: str, timeout: float) -> None:
    """Connect to ``address`` and complete Dask's handshake within ``timeout`` seconds.

    ``distributed.Client`` waits for the handshake without a limit (a server that accepts and
    never speaks hangs it), and reads another protocol's bytes as a frame length (an HTTP
    server's reply asks for exabytes); the probe turns both into one error.

    Raises:
        SchedulerError: no connection, no handshake within ``timeout``, or not Dask.
    """
    connect = distributed.comm.connect  # imported by distributed itself

    async def probe() -> None:
        # the connection itself within 0.8 timeout (so a refused one says so), the whole
        # handshake within the timeout
        comm = await asyncio.wait_for(connect(address, timeout=0.8 * timeout), timeout)
        await comm.close()

    try:
        asyncio.run(probe())
    except TimeoutError:
        raise SchedulerError(
            address, f"no Dask handshake within {timeout:g} s (is a Dask scheduler listening?)"
        ) from None
    except (MemoryError, OverflowError) as exc:  # a length read from another protocol's bytes
        raise SchedulerError(
            address, f"the server does not speak Dask's protocol ({type(exc).__name__})"
        ) from None
    except Exception as exc:  # noqa: BLE001 - bad address, refused, reset, garbage
        why = exc.__cause__
        cause = f" ({str(why) or type(why).__name__})" if why is not None else ""
        raise SchedulerError(address, f"cannot connect: {exc}{cause}") from None


@contextlib.contextmanager
def _sigint_ignored():
    """Ignore SIGINT while worker processes start (they inherit it across exec), so a Ctrl-C
    interrupts this process, which closes them, instead of printing their tracebacks."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _quietly(close: Callable[[], Any]) -> Callable[[], Any]:
    """``close`` with distributed's log messages silenced (they would print what a Ctrl-C or
    a failed task already reports as one error)."""

    def run() -> Any:
        log = logging.getLogger("distributed")
        level = log.level
        log.setLevel(logging.CRITICAL)
        try:
            return close()
        finally:
            log.setLevel(level)

    return run


BACKEND_NAMES = BACKENDS.names()
