"""The bat algorithm (BA) of §IV-C, eqs (41)-(46) and Fig. 11, vectorised over the population.

One iteration for all bats at once: frequency (41), velocity (42), global move (43), local
walk around the best (44), acceptance with loudness and pulse-rate updates (45, 46). One
evaluation per bat per iteration, in one backend call: a budget of
``n_bats * (n_iterations + 1)`` evaluations. Only the optimiser draws random numbers, so every
backend gives bit-identical results and a resumed run equals an uninterrupted one. NaN from
the objective counts as ``+inf``.

The choices where the paper is open (the sign of (43), the pulse rate's start, the scale of
(44), acceptance, bounds, the RNG's order) are recorded in ``BatResult.settings`` and
explained in docs/paper-notes.md, §Bat algorithm (Module notes: ``par4_pino.optimisation.bat``).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._versions import versions
from .backends import (
    Backend,
    Objective,
    OptimisationInputError,
    objective_identity,
)
from .checkpoint import (
    fingerprint_digest,
    prepare_checkpoint,
)
from .run import (  # noqa: F401 - check_budget, check_box, fitness_from_values: former names
    _CHECKPOINT_ARRAYS,
    OptimisationResult,
    Progress,
    _check_real,
    _restore,
    _save,
    check_box,
    check_budget,
    check_evaluations,
    check_int,
    evaluate_population,
    fitness_from_values,
    resolved_backend,
)

#: The paper's population (§V: 20 bats) and our iteration budget (the paper gives none: 50).
DEFAULT_BATS = 20
DEFAULT_ITERATIONS = 50
ACCEPTANCE_RULES = ("own", "global")
#: How r_i starts (docs/paper-notes.md, §Bat algorithm, "Pulse rate"); in the settings and
#: so in the checkpoints.
INITIAL_PULSE_RATE = "eq46_n0 (0)"
BOUND_RULES = ("clip", "reflect")


@dataclass
class BatResult(OptimisationResult):
    """Result of :func:`bat_optimize` (fields as :class:`OptimisationResult`)."""


def pulse_rate(r0: float, gamma: float, n: int) -> float:
    """Eq (46): ``r0 (1 - exp(-gamma n))``; 0 at ``n = 0``, rising to ``r0`` as ``n`` grows."""
    return r0 * (1.0 - math.exp(-gamma * n))


def apply_bounds(X: np.ndarray, lower: np.ndarray, upper: np.ndarray, rule: str) -> np.ndarray:
    """Bring ``X`` into ``[lower, upper]`` by clipping or by reflection at the faces.

    Reflection folds any distance (``x = l - 3w`` lands on ``l + w``... as a mirror would).
    """
    if rule == "clip":
        return np.clip(X, lower, upper)
    width = upper - lower
    y = np.mod(X - lower, 2.0 * width)
    y = np.where(y > width, 2.0 * width - y, y)
    return np.clip(lower + y, lower, upper)  # clip guards the last-ulp rounding


# --------------------------------------------------------------------------- algorithm


def bat_optimize(
    objective: Objective,
    lower: Any,
    upper: Any,
    *,
    n_bats: int = DEFAULT_BATS,
    n_iterations: int = DEFAULT_ITERATIONS,
    alpha: float = 0.9,
    gamma: float = 0.9,
    loudness0: float = 0.25,
    pulse_rate0: float = 0.5,
    f_min: float = 0.0,
    f_max: float = 2.0,
    local_scale: float = 0.1,
    acceptance: str = "own",
    bounds: str = "clip",
    seed: int = 0,
    backend: str | Backend = "batched",
    checkpoint: str | os.PathLike | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = False,
) -> BatResult:
    """Minimise ``objective`` over the box ``[lower, upper]`` with the bat algorithm.

    Defaults are the paper's §V settings (20 bats, α = γ = 0.9, A⁰ = 0.25, r⁰ = 0.5,
    f ∈ [0, 2]); see the module docstring for the equations and
    docs/paper-notes.md, §Bat algorithm, for every interpretation made.

    Args:
        objective: batched objective ``(P, d) -> (P,)``, deterministic and batch-invariant
            (:mod:`par4_pino.optimisation.backends`); may define ``fingerprint()``.
        lower: lower bounds ``(d,)``.
        upper: upper bounds ``(d,)``, strictly above ``lower``.
        n_bats: population size m (≥ 1).
        n_iterations: iterations after the initial population (≥ 0).
        alpha: loudness decay α of (45), in (0, 1).
        gamma: pulse-rate growth γ of (46), > 0.
        loudness0: initial loudness A_i⁰ (> 0); also the acceptance probability (Fig. 11).
        pulse_rate0: limiting pulse rate r_i⁰ of (46), in [0, 1] (the rate starts at 0, (46)
            at n = 0, and rises towards r_i⁰ with every acceptance).
        f_min: lowest frequency of (41).
        f_max: highest frequency of (41), ≥ ``f_min``.
        local_scale: s in (44): the walk is ``ε Ā s (upper - lower)`` (> 0).
        acceptance: ``"own"`` (compare with the bat's own fitness) or ``"global"``
            (with the best so far, the literal Fig. 11).
        bounds: ``"clip"`` or ``"reflect"`` candidates into the box.
        seed: seed of ``numpy.random.Generator(PCG64(seed))`` (integer ≥ 0).
        backend: a :class:`~par4_pino.optimisation.backends.Backend` (left open) or a name
            for :func:`~par4_pino.optimisation.backends.make_backend` (closed at the end).
        checkpoint: ``.npz`` file written atomically after the initial population and after
            every iteration (:mod:`par4_pino.optimisation.checkpoint`).
        resume: continue from ``checkpoint`` if it exists. ``n_iterations`` may be larger
            than the checkpointed run's (the run is extended); every other setting and the
            objective's fingerprint must match.
        overwrite: replace an existing ``checkpoint`` instead of refusing.
        progress: show a tqdm bar on stderr.

    Returns:
        A :class:`BatResult`; bit-identical for equal settings and seed on every backend,
        resumed or not.

    Raises:
        OptimisationInputError: (a ``ValueError``) a bad argument (named).
        ValueError: an objective returning the wrong shape.
        CheckpointError: corrupt/incompatible checkpoint, or one that would be overwritten.
    """
    lo, hi = check_box(lower, upper)
    d = lo.size
    P = check_int("n_bats", n_bats, 1)
    N = check_int("n_iterations", n_iterations, 0)
    check_evaluations(P * (N + 1), "n_bats x (n_iterations + 1)")
    alpha = _check_real("alpha", alpha)
    if not 0.0 < alpha < 1.0:
        raise OptimisationInputError(f"alpha must lie in (0, 1), got {alpha!r}")
    gamma = _check_real("gamma", gamma)
    if gamma <= 0.0:
        raise OptimisationInputError(f"gamma must be > 0, got {gamma!r}")
    loudness0 = _check_real("loudness0", loudness0)
    if loudness0 <= 0.0:
        raise OptimisationInputError(f"loudness0 must be > 0, got {loudness0!r}")
    pulse_rate0 = _check_real("pulse_rate0", pulse_rate0)
    if not 0.0 <= pulse_rate0 <= 1.0:
        raise OptimisationInputError(f"pulse_rate0 must lie in [0, 1], got {pulse_rate0!r}")
    f_min = _check_real("f_min", f_min)
    f_max = _check_real("f_max", f_max)
    if f_min > f_max:
        raise OptimisationInputError(
            f"f_min must be <= f_max, got f_min={f_min!r} > f_max={f_max!r}"
        )
    # |v_n| <= n max|f| width by (42): below float64's range, no velocity overflows to NaN
    if not max(abs(f_min), abs(f_max)) * float(np.max(hi - lo)) * (N + 1) < 1e300:
        raise OptimisationInputError(
            f"f_min={f_min!r}, f_max={f_max!r} overflow the velocities of (42) within "
            f"{N} iterations (|f| x box width x iterations must stay below 1e300)"
        )
    local_scale = _check_real("local_scale", local_scale)
    if local_scale <= 0.0:
        raise OptimisationInputError(f"local_scale must be > 0, got {local_scale!r}")
    if acceptance not in ACCEPTANCE_RULES:
        raise OptimisationInputError(
            f"acceptance must be one of {ACCEPTANCE_RULES}, got {acceptance!r}"
        )
    if bounds not in BOUND_RULES:
        raise OptimisationInputError(f"bounds must be one of {BOUND_RULES}, got {bounds!r}")
    seed = check_int("seed", seed, 0)
    if not callable(objective):
        raise OptimisationInputError(f"objective must be callable, got {type(objective).__name__}")

    identity = objective_identity(objective)
    settings: dict[str, Any] = {
        "algorithm": "bat",
        "dimension": d,
        "lower": lo.tolist(),
        "upper": hi.tolist(),
        "n_bats": P,
        "n_iterations": N,
        "alpha": alpha,
        "gamma": gamma,
        "loudness0": loudness0,
        "pulse_rate0": pulse_rate0,
        "initial_pulse_rate": INITIAL_PULSE_RATE,
        "f_min": f_min,
        "f_max": f_max,
        "local_scale": local_scale,
        "acceptance": acceptance,
        "acceptance_comparison": "strict <",
        "bounds": bounds,
        "seed": seed,
        "rng": "numpy.random.Generator(PCG64(seed))",
        "velocity_update": "v += (x_prev - x_best) * f  (42 with previous position)",
        "position_update": "c = x_prev - v  (43, paper's sign: towards x_best)",
        "local_walk": "c = x_best + eps * mean(A) * local_scale * (upper - lower)  (44)",
        "frequency": "one scalar beta per bat and iteration (41)",
        "best_update": "greedy, once per population evaluation",
        "evaluations_per_iteration": "n_bats (one candidate per bat)",
        "nan_policy": "NaN counts as +inf",
        "objective": identity,
    }
    width = hi - lo
    ckpt = prepare_checkpoint(
        checkpoint, resume=resume, overwrite=overwrite, required=_CHECKPOINT_ARRAYS
    )
    obj_digest = fingerprint_digest(identity)

    with resolved_backend(backend) as be:
        t_start = time.perf_counter()
        if ckpt is not None:
            state = _restore(ckpt, settings, obj_digest, P, d, N)
            rng = state.pop("rng")
        else:
            rng = np.random.Generator(np.random.PCG64(seed))
            X = lo + rng.random((P, d)) * width
            raw, fit = evaluate_population(be, objective, X)
            j = int(np.argmin(fit))
            state = {
                "iteration": 0,
                "positions": X,
                "velocities": np.zeros((P, d)),
                "fitness": fit,
                "loudness": np.full(P, loudness0),
                "pulse_rate": np.full(P, pulse_rate(pulse_rate0, gamma, 0)),  # (46) at n = 0: 0
                "best_x": X[j].copy(),
                "best_f": float(fit[j]),
                "history_best": [float(fit[j])],
                "evaluations": [X],
                "values": [raw],
                "wall_time": 0.0,
            }
            if checkpoint is not None:
                _save(checkpoint, state, rng, settings, obj_digest, t_start)

        bar = Progress(progress, N, state["iteration"], "bat")
        n_segment = 0
        try:
            x, v = state["positions"], state["velocities"]
            fit, A, r = state["fitness"], state["loudness"], state["pulse_rate"]
            best_x, best_f = state["best_x"], state["best_f"]
            for n in range(state["iteration"] + 1, N + 1):
                # Fixed draw order (docs/paper-notes.md, §Bat algorithm): beta, rho, eps, lambda.
                beta = rng.random(P)
                rho = rng.random(P)
                eps = rng.uniform(-1.0, 1.0, (P, d))
                lam = rng.random(P)

                freq = f_min + (f_max - f_min) * beta  # (41)
                v = v + (x - best_x) * freq[:, None]  # (42), previous position
                cand = x - v  # (43), paper's sign
                local = rho > r
                walk = best_x + eps * (A.mean() * local_scale) * width  # (44)
                cand = np.where(local[:, None], walk, cand)
                cand = apply_bounds(cand, lo, hi, bounds)

                raw, cand_fit = evaluate_population(be, objective, cand)

                ref = fit if acceptance == "own" else np.full(P, best_f)
                accept = (lam < A) & (cand_fit < ref)
                x = np.where(accept[:, None], cand, x)
                fit = np.where(accept, cand_fit, fit)
                A = np.where(accept, alpha * A, A)  # (45)
                r = np.where(accept, pulse_rate(pulse_rate0, gamma, n), r)  # (46)

                j = int(np.argmin(cand_fit))
                if cand_fit[j] < best_f:
                    best_x, best_f = cand[j].copy(), float(cand_fit[j])

                state.update(
                    iteration=n,
                    positions=x,
                    velocities=v,
                    fitness=fit,
                    loudness=A,
                    pulse_rate=r,
                    best_x=best_x,
                    best_f=best_f,
                )
                state["history_best"].append(best_f)
                state["evaluations"].append(cand)
                state["values"].append(raw)
                n_segment += P
                if checkpoint is not None:
                    _save(checkpoint, state, rng, settings, obj_digest, t_start)
                bar.update(best_f, n_segment)
        finally:
            bar.close()
        wall = state["wall_time"] + (time.perf_counter() - t_start)
        backend_name = be.name

    values = np.concatenate(state["values"])
    history = np.asarray(state["history_best"], dtype=float)
    return BatResult(
        x=np.asarray(state["best_x"], dtype=float).copy(),
        f=float(state["best_f"]),
        history_best=history,
        history_evaluations=P * np.arange(1, len(history) + 1, dtype=float),
        evaluations=np.vstack(state["evaluations"]),
        values=values,
        settings=settings,
        backend=backend_name,
        versions=versions(),
        wall_time=float(wall),
        n_evaluations=int(values.size),
        n_nan=int(np.count_nonzero(np.isnan(values))),
    )
