"""Batched test objectives for tests and benchmarks (module-level, so workers can unpickle them).

Every objective here is deterministic and batch-invariant (see
:mod:`par4_pino.optimisation.backends`) and has a ``fingerprint()``.
"""

from __future__ import annotations

import os
import time

import numpy as np


class Sphere:
    """:math:`g(x) = \\sum_k (x_k - c_k)^2`, minimum 0 at ``x = c``.

    Args:
        center: the minimiser ``c`` (scalar or ``(d,)``); default 0.
    """

    def __init__(self, center: float | np.ndarray = 0.0):
        self.center = np.asarray(center, dtype=float)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        return np.sum(np.square(X - self.center), axis=1)

    def fingerprint(self) -> str:
        return f"Sphere(center={self.center.tolist()!r})"


class Rosenbrock:
    """:math:`g(x) = \\sum_{k<d} 100 (x_{k+1} - x_k^2)^2 + (1 - x_k)^2`, minimum 0 at ``x = 1``."""

    def __call__(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        a, b = X[:, :-1], X[:, 1:]
        return np.sum(100.0 * np.square(b - np.square(a)) + np.square(1.0 - a), axis=1)

    def fingerprint(self) -> str:
        return "Rosenbrock()"


class Slow:
    """Wraps an objective and sleeps ``delay`` seconds per call (for backend/checkpoint tests).

    The delay does not change any value, so the fingerprint is the wrapped objective's: a run
    checkpointed with a slow objective may be resumed with a fast one.

    Args:
        inner: the objective whose values are returned.
        delay: sleep per call [s].
    """

    def __init__(self, inner, delay: float = 0.01):
        self.inner = inner
        self.delay = float(delay)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        time.sleep(self.delay)
        return self.inner(X)

    def fingerprint(self) -> str:
        fp = getattr(self.inner, "fingerprint", None)
        return fp() if callable(fp) else type(self.inner).__qualname__


class NaNOutside:
    """Sphere that returns NaN where ``x_0 > threshold`` (a "failed simulation" region)."""

    def __init__(self, threshold: float = 0.5):
        self.threshold = float(threshold)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        out = np.sum(np.square(X), axis=1)
        return np.where(X[:, 0] > self.threshold, np.nan, out)

    def fingerprint(self) -> str:
        return f"NaNOutside({self.threshold!r})"


class Oscillator:
    """CPU-bound, vectorised "closed-loop simulation" cost (for benchmarks).

    Each row ``x = (kp, kd, ...)`` sets the gains of a PD loop on a pendulum
    ``θ̈ = -sin θ - 0.1 θ̇ + u``, ``u = -kp (θ - 1) - kd θ̇`` (extra coordinates add a small
    quadratic penalty); explicit Euler, ``n_steps`` steps of 1 ms, all rows at once. The cost is
    the integrated absolute error. Cost per call grows with ``n_steps`` and barely with the
    number of rows, like a vectorised simulation of a population.

    Args:
        n_steps: Euler steps per call.
    """

    def __init__(self, n_steps: int = 2000):
        self.n_steps = int(n_steps)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        kp, kd = X[:, 0], X[:, 1] if X.shape[1] > 1 else np.zeros(len(X))
        theta = np.zeros(len(X))
        omega = np.zeros(len(X))
        cost = np.zeros(len(X))
        dt = 1e-3
        for _ in range(self.n_steps):
            err = theta - 1.0
            u = -kp * err - kd * omega
            acc = -np.sin(theta) - 0.1 * omega + u
            theta = theta + dt * omega
            omega = omega + dt * acc
            cost = cost + dt * np.abs(err)
        extra = np.sum(np.square(X[:, 2:]), axis=1) * 1e-3 if X.shape[1] > 2 else 0.0
        return cost + extra

    def fingerprint(self) -> str:
        return f"Oscillator(n_steps={self.n_steps})"


def busy_rosenbrock(x: np.ndarray, repeats: int = 200) -> float:
    """Per-vector, pure-Python Rosenbrock repeated ``repeats`` times (CPU-bound, not vectorised).

    Wrap in :class:`~par4_pino.optimisation.backends.Pointwise` for a batched objective.
    """
    xs = [float(v) for v in x]
    total = 0.0
    for _ in range(repeats):
        total = 0.0
        for a, b in zip(xs[:-1], xs[1:], strict=True):
            total += 100.0 * (b - a * a) ** 2 + (1.0 - a) ** 2
    return total


class WorkerPid:
    """Returns, for every row, the process id of the process evaluating it (backend tests)."""

    def __call__(self, X: np.ndarray) -> np.ndarray:
        return np.full(len(X), float(os.getpid()))


class ChunkSize:
    """Returns, for every row, the number of rows in the call (shows how a backend chunks)."""

    def __call__(self, X: np.ndarray) -> np.ndarray:
        return np.full(len(X), float(len(X)))


class Raises:
    """Raises ``RuntimeError`` when called (error propagation tests)."""

    def __call__(self, X: np.ndarray) -> np.ndarray:
        raise RuntimeError(f"objective failed on {len(X)} rows")
