"""Baselines for the bat algorithm under the same evaluation budget and the same backends.

:func:`random_search` (uniform in the box), :func:`nevergrad_optimize` (default CMA-ES,
ask/tell in batches) and :func:`differential_evolution` (scipy, vectorised, one backend call
per generation, no polishing). They share the bat algorithm's conventions (the box checked
by :func:`~par4_pino.optimisation.bat.check_box`, points clipped into it, NaN as ``+inf``,
an :class:`~par4_pino.optimisation.bat.OptimisationResult`) and draw their random numbers
in the main process only, so results are reproducible and backend-independent.

A like-for-like budget: docs/paper-notes.md, §Bat algorithm (Module notes:
``par4_pino.optimisation.baselines``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .._deps import require
from .._versions import versions
from ..errors import Par4Error
from .backends import Backend, Objective, OptimisationInputError, objective_identity
from .run import (
    OptimisationResult,
    Progress,
    check_box,
    check_evaluations,
    check_int,
    evaluate_population,
    resolved_backend,
)

#: scipy's mutation strategies (``differential_evolution(strategy=...)``).
DE_STRATEGIES = (
    "best1bin",
    "best1exp",
    "rand1bin",
    "rand1exp",
    "rand2bin",
    "rand2exp",
    "randtobest1bin",
    "randtobest1exp",
    "currenttobest1bin",
    "currenttobest1exp",
    "best2bin",
    "best2exp",
)


class _BudgetSpentError(Exception):
    """Raised inside scipy's loop when the next population would exceed the budget."""


# What nevergrad is told for a NaN/inf evaluation (DE too): it clips losses >= 5e20 itself, with a
# warning; a large finite value keeps CMA's ranking meaningful without the warning.
_FAILED_LOSS = 1.0e20


class _Recorder:
    """Evaluates batches on a backend and records points, raw values and best-so-far."""

    def __init__(self, backend: Backend, objective: Objective, lo, hi, progress: Progress):
        self.backend, self.objective, self.lo, self.hi = backend, objective, lo, hi
        self.points: list[np.ndarray] = []
        self.raw: list[np.ndarray] = []
        self.history: list[float] = []
        self.counts: list[int] = []
        self.best_x = np.full(lo.shape, np.nan)
        self.best_f = np.inf
        self.n = 0
        self.progress = progress

    def __call__(self, X: np.ndarray) -> np.ndarray:
        X = np.clip(np.asarray(X, dtype=float), self.lo, self.hi)
        raw, fit = evaluate_population(self.backend, self.objective, X)
        j = int(np.argmin(fit))
        if not self.points or fit[j] < self.best_f:  # greedy; first batch sets x even if inf
            self.best_x, self.best_f = X[j].copy(), float(fit[j])
        self.points.append(X)
        self.raw.append(raw)
        self.n += len(X)
        self.history.append(self.best_f)
        self.counts.append(self.n)
        self.progress.update(self.best_f, self.n, steps=len(X))  # the bar counts evaluations
        return fit

    def result(self, settings: dict[str, Any], wall: float, extra_versions=None):
        values = np.concatenate(self.raw) if self.raw else np.empty(0)
        d = self.lo.size
        return OptimisationResult(
            x=np.asarray(self.best_x, dtype=float),
            f=float(self.best_f),
            history_best=np.asarray(self.history, dtype=float),
            history_evaluations=np.asarray(self.counts, dtype=float),
            evaluations=np.vstack(self.points) if self.points else np.empty((0, d)),
            values=values,
            settings=settings,
            backend=self.backend.name,
            versions={**versions(), **(extra_versions or {})},
            wall_time=wall,
            n_evaluations=int(values.size),
            n_nan=int(np.count_nonzero(np.isnan(values))),
        )


def _common(objective, lower, upper, budget, seed, batch):
    lo, hi = check_box(lower, upper)
    budget = check_int("budget", budget, 1)
    check_evaluations(budget, "budget")
    seed = check_int("seed", seed, 0)
    batch = check_int("batch", batch, 1)
    if not callable(objective):
        raise OptimisationInputError(f"objective must be callable, got {type(objective).__name__}")
    settings = {
        "dimension": lo.size,
        "lower": lo.tolist(),
        "upper": hi.tolist(),
        "budget": budget,
        "batch": batch,
        "seed": seed,
        "bounds": "clip",
        "nan_policy": "NaN counts as +inf",
        "objective": objective_identity(objective),
    }
    return lo, hi, budget, seed, batch, settings


def _in_batches(
    objective: Objective,
    lo: np.ndarray,
    hi: np.ndarray,
    budget: int,
    batch: int,
    backend: str | Backend,
    progress: bool,
    label: str,
    step: Callable[[_Recorder, int], None],
) -> tuple[_Recorder, float]:
    """Call ``step(recorder, k)`` on batches of ``k <= batch`` points until ``budget``
    evaluations, under one backend and one progress bar; return the recorder and the
    wall-clock time [s]."""
    t0 = time.perf_counter()
    bar = Progress(progress, budget, 0, label, unit="eval")
    try:
        with resolved_backend(backend) as be:
            rec = _Recorder(be, objective, lo, hi, bar)
            done = 0
            while done < budget:
                k = min(batch, budget - done)
                step(rec, k)
                done += k
    finally:
        bar.close()
    return rec, time.perf_counter() - t0


def random_search(
    objective: Objective,
    lower: Any,
    upper: Any,
    budget: int,
    seed: int = 0,
    backend: str | Backend = "batched",
    *,
    batch: int = 20,
    progress: bool = False,
) -> OptimisationResult:
    """Uniform random search: ``budget`` points ``l + U[0,1)^d (u - l)``, in batches.

    Args:
        objective: batched objective ``(P, d) -> (P,)``.
        lower: lower bounds ``(d,)``.
        upper: upper bounds ``(d,)``.
        budget: number of evaluations.
        seed: seed of ``Generator(PCG64(seed))``.
        backend: backend or backend name.
        batch: points per backend call.
        progress: tqdm bar on stderr.
    """
    lo, hi, budget, seed, batch, settings = _common(objective, lower, upper, budget, seed, batch)
    settings = {"algorithm": "random_search", **settings}
    rng = np.random.Generator(np.random.PCG64(seed))

    def step(rec: _Recorder, k: int) -> None:
        rec(lo + rng.random((k, lo.size)) * (hi - lo))

    rec, seconds = _in_batches(objective, lo, hi, budget, batch, backend, progress, "random", step)
    return rec.result(settings, seconds)


def nevergrad_optimize(
    objective: Objective,
    lower: Any,
    upper: Any,
    budget: int,
    seed: int = 0,
    optimizer: str = "CMA",
    backend: str | Backend = "batched",
    batch: int = 20,
    *,
    progress: bool = False,
) -> OptimisationResult:
    """A nevergrad optimiser (default CMA-ES) by ask/tell in batches of ``batch``.

    The search runs in the unit cube ``z ∈ [0, 1]^d`` (``x = l + z (u - l)``), so nevergrad's
    step sizes are relative to each coordinate's range, like the bat algorithm's local walk.

    Args:
        objective: batched objective ``(P, d) -> (P,)``.
        lower: lower bounds ``(d,)``.
        upper: upper bounds ``(d,)``.
        budget: number of evaluations.
        seed: seeds the parametrization's ``RandomState`` (nevergrad's only RNG).
        optimizer: a name in ``nevergrad.optimizers.registry`` (``"CMA"``, ``"DE"``, ...).
        backend: backend or backend name.
        batch: candidates asked per backend call (nevergrad's ``num_workers``).
        progress: tqdm bar on stderr.

    Raises:
        OptimisationInputError: (a ``ValueError``) unknown optimizer name, or a bad argument.
        MissingDependencyError: (an ``ImportError``) nevergrad is not installed (extra
            ``optim``).
    """
    lo, hi, budget, seed, batch, settings = _common(objective, lower, upper, budget, seed, batch)
    ng = require("nevergrad", package="nevergrad", extra="optim", needed_by="nevergrad_optimize")
    if not isinstance(optimizer, str) or optimizer not in ng.optimizers.registry:
        raise OptimisationInputError(f"unknown nevergrad optimizer {optimizer!r}")
    if seed >= 2**32:
        raise OptimisationInputError(f"seed must be below 2**32 for nevergrad, got {seed}")
    if batch > budget:
        raise OptimisationInputError(
            f"batch (nevergrad's workers) must be at most budget {budget}, got {batch}"
        )
    settings = {
        "algorithm": f"nevergrad.{optimizer}",
        **settings,
        "parametrization": "unit cube [0, 1]^d, init 0.5, nevergrad's default sigma",
        "failed_loss_told": _FAILED_LOSS,
    }
    d = lo.size
    param = ng.p.Array(shape=(d,), lower=0.0, upper=1.0)  # init 0.5, sigma 1/6
    param.random_state = np.random.RandomState(seed)
    opt = ng.optimizers.registry[optimizer](parametrization=param, budget=budget, num_workers=batch)

    def step(rec: _Recorder, k: int) -> None:
        cands = [opt.ask() for _ in range(k)]
        Z = np.array([c.value for c in cands], dtype=float).reshape(k, d)
        fit = rec(lo + np.clip(Z, 0.0, 1.0) * (hi - lo))
        for c, fv in zip(cands, fit, strict=True):
            opt.tell(c, float(fv) if np.isfinite(fv) else _FAILED_LOSS)

    rec, seconds = _in_batches(objective, lo, hi, budget, batch, backend, progress, optimizer, step)
    return rec.result(settings, seconds, {"nevergrad": ng.__version__})


def differential_evolution(
    objective: Objective,
    lower: Any,
    upper: Any,
    budget: int,
    seed: int = 0,
    backend: str | Backend = "batched",
    batch: int = 20,
    *,
    strategy: str = "best1bin",
    progress: bool = False,
) -> OptimisationResult:
    """scipy's differential evolution with a population of ``batch`` and at most ``budget``
    evaluations (``batch * (1 + (budget - batch) // batch)``; no polishing, no early stop).

    Args:
        objective: batched objective ``(P, d) -> (P,)``.
        lower: lower bounds ``(d,)``.
        upper: upper bounds ``(d,)``.
        budget: maximum number of evaluations (≥ ``batch``).
        seed: seed of the ``Generator(PCG64(seed))`` passed to scipy (initial population too).
        backend: backend or backend name.
        batch: population size (≥ 5, scipy's minimum).
        strategy: scipy's mutation strategy.
        progress: tqdm bar on stderr.

    Raises:
        OptimisationInputError: (a ``ValueError``) a bad argument.
        MissingDependencyError: (an ``ImportError``) scipy is not installed (extra
            ``optim``).
    """
    lo, hi, budget, seed, batch, settings = _common(objective, lower, upper, budget, seed, batch)
    if batch < 5:
        raise OptimisationInputError(f"batch (the DE population) must be >= 5, got {batch}")
    if budget < batch:
        raise OptimisationInputError(
            f"budget must be >= batch for differential evolution, got {budget}"
        )
    needed_by = "differential_evolution"
    scipy = require("scipy", package="scipy", extra="optim", needed_by=needed_by)
    _de = require(
        "scipy.optimize", package="scipy", extra="optim", needed_by=needed_by
    ).differential_evolution
    if not isinstance(strategy, str) or strategy not in DE_STRATEGIES:
        raise OptimisationInputError(
            f"unknown DE strategy {strategy!r}; choose one of {', '.join(DE_STRATEGIES)}"
        )

    generations = (budget - batch) // batch
    settings = {
        "algorithm": "scipy.differential_evolution",
        **settings,
        "strategy": strategy,
        "generations": generations,
        "updating": "deferred",
        "polish": False,
    }
    rng = np.random.Generator(np.random.PCG64(seed))
    init = lo + rng.random((batch, lo.size)) * (hi - lo)
    t0 = time.perf_counter()
    bar = Progress(progress, batch * (1 + generations), 0, "DE", unit="eval")
    try:
        with resolved_backend(backend) as be:
            rec = _Recorder(be, objective, lo, hi, bar)
            total = batch * (1 + generations)

            def energies(xt: np.ndarray) -> np.ndarray:
                X = np.atleast_2d(xt.T)
                if rec.n + len(X) > total:  # scipy re-evaluates a population of +inf only
                    raise _BudgetSpentError
                fit = rec(X)  # a failed evaluation as a large finite loss: ranked, never redone
                return np.where(np.isfinite(fit), fit, _FAILED_LOSS)

            if generations > 0:
                try:
                    _de(
                        energies,
                        bounds=list(zip(lo, hi, strict=True)),
                        strategy=strategy,
                        maxiter=generations,
                        init=init,
                        tol=0.0,
                        atol=-1.0,  # std(energies) <= -1 never: no early stop, even for std 0
                        polish=False,
                        updating="deferred",
                        vectorized=True,
                        rng=rng,
                    )
                except _BudgetSpentError:
                    pass
                except RuntimeError as exc:  # scipy wraps what the objective raised
                    if isinstance(exc.__cause__, Par4Error):
                        raise exc.__cause__ from None
                    raise
            else:
                rec(init)
    finally:
        bar.close()
    return rec.result(settings, time.perf_counter() - t0, {"scipy": scipy.__version__})
