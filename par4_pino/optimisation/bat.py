"""The bat algorithm (BA) of §IV-C, eqs (41)-(46) and Fig. 11, vectorised over the population.

One iteration ``n = 1, 2, …`` for all bats ``i`` at once (``x_*``/``g_*``: best so far):

.. math::

    f_i &= f_{min} + (f_{max} - f_{min})\\,\\beta_i                         && (41)\\\\
    v_i &\\leftarrow v_i + (x_i - x_*)\\,f_i                               && (42)\\\\
    c_i &= x_i - v_i                                                     && (43)\\\\
    c_i &= x_* + \\varepsilon_i\\,\\bar A\\,s\\,(u - l)
          \\quad\\text{if } \\rho_i > r_i                                  && (44)\\\\
    \\text{accept } c_i &\\text{ if } \\lambda_i < A_i \\text{ and } g(c_i) < g_{ref,i}:\\;
          x_i \\leftarrow c_i,\\; A_i \\leftarrow \\alpha A_i,\\;
          r_i \\leftarrow r_i^0 (1 - e^{-\\gamma n})                       && (45, 46)

starting from ``A_i = A^0`` and ``r_i = r_i^0 (1 - e^0) = 0`` ((46) at ``n = 0``), so the
loudness only decreases and the pulse rate only increases, towards ``r_i^0``.

with ``β_i, ρ_i, λ_i ~ U[0, 1)``, ``ε_i ~ U[-1, 1)^d`` (per coordinate), ``Ā`` the mean
loudness before the iteration, ``s = local_scale`` and ``(u - l)`` the box widths. Then
``x_*, g_*`` take the best candidate of the iteration if it beats ``g_*`` (greedy: the best
ever evaluated point). Choices (also in ``BatResult.settings`` and docs/paper-notes.md):

* **(42) uses the previous position** ``x_i^{n-1}``: the paper prints ``x_i^n``, which is the
  quantity being computed; Yang's reference code uses the current (previous-step) solution.
* **(43) keeps the paper's minus sign.** With ``e = x - x_*`` and ``v`` from (42), a first
  step from rest is ``c - x_* = (1 - f) e``: towards the best for ``f`` in (0, 2). More
  generally ``e^n = (2 - f) e^{n-1} - e^{n-2}``, whose roots have modulus 1 for ``f`` in
  [0, 4] — an undamped oscillation around ``x_*``. Yang's ``x + v`` with the same (42) gives
  ``e^n = (2 + f) e^{n-1} - e^{n-2}``: exponential flight *away* from ``x_*``.
* **(44) is scaled by the box width** ``(u - l)`` times ``local_scale`` (default 0.1): the
  paper's ``ε A^n`` is in the objective's units, meaningless when coordinates have ranges
  as different as the paper's membership-function widths. The walk is centred on ``x_*``
  ("a local solution around the selected best", Fig. 11) and replaces the global move.
* **Acceptance** compares with the bat's own fitness (``acceptance="own"``, default; Yang's
  reference implementation and most BA literature) or with the global best
  (``"global"``, the literal Fig. 11 ``g(e) < g(e_*)``, also Yang's 2010 pseudo-code). The
  comparison is strict (``<``). Velocities are updated every iteration, positions only on
  acceptance.
* **One evaluation per bat per iteration**: (43) and (44) produce one candidate per bat,
  evaluated for the whole population in one backend call. Fig. 11's two "Run the simulation"
  boxes are the fitness of the current positions (known from the previous iteration) and of
  the candidates. Budget: ``n_bats * (n_iterations + 1)`` evaluations.
* **Synchronous update**: ``x_*`` is updated once per iteration, after the population is
  evaluated (Yang's code updates it bat by bat, which forbids batching).
* **Bounds**: every candidate is clipped (``bounds="clip"``, default) or reflected
  (``"reflect"``) into ``[l, u]`` before evaluation, so no evaluated point violates them;
  velocities are left as (42) makes them.
* **Pulse rate**: ``r_i`` starts at ``0``, the value of (46) at ``n = 0``, and each acceptance
  sets it to ``r_i^0 (1 - e^{-γ n})`` with ``n`` the 1-based iteration in which the bat
  accepts: it grows towards ``r_i^0`` as Fig. 11 says ("increase r_i and reduce A_i") and as
  in Yang's BA (``r_i^n → r_i^0`` as ``n → ∞``). Starting at ``r_i^0`` instead would make
  every acceptance *lower* the rate. A bat with ``r_i = 0`` always takes the local walk (44)
  (``ρ_i > 0`` almost surely), so the first iteration searches around the initial best, and a
  bat flies the global move (43) only after it has accepted (with probability ``r_i``).
  Recorded as ``settings["initial_pulse_rate"] = "eq46_n0 (0)"``, so a checkpoint written
  with the earlier rule (``r_i = r_i^0`` at start) is refused on resume.
* **NaN** from the objective (a failed simulation) counts as ``+inf``: never accepted, never
  best. ``values`` keep the NaN; ``n_nan`` counts them.
* **RNG**: ``Generator(PCG64(seed))``; initial positions ``l + U[0,1)^{P×d} (u - l)``,
  velocities 0; then per iteration, in this order, ``β (P,)``, ``ρ (P,)``, ``ε (P, d)``,
  ``λ (P,)``, all drawn whether used or not. Only the optimiser draws, so every backend gives
  bit-identical results, and a resumed run equals an uninterrupted one.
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
    check_int,
    evaluate_population,
    fitness_from_values,
    resolved_backend,
)

#: The paper's population (§V: 20 bats) and our iteration budget (the paper gives none: 50).
DEFAULT_BATS = 20
DEFAULT_ITERATIONS = 50
ACCEPTANCE_RULES = ("own", "global")
#: How r_i starts (module docstring, "Pulse rate"); part of the settings, so of the checkpoints.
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
    f ∈ [0, 2]); see the module docstring for the equations and every interpretation made.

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
                # Fixed draw order (module docstring): beta, rho, eps, lambda.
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
