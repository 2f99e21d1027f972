"""BA-TFFPD: the bat-algorithm search of the 21 fuzzy widths (§IV-C), and widths files.

A widths file is JSON holding at least ``widths`` (21 numbers) and ``objective``, beside the
seed, the bat algorithm's settings, the objective's definition and the versions; the full
history (best per iteration, every evaluation) is written beside it as
``<name>.history.json``.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from .._checks import check_finite
from .._io import atomic_write_text, parse_text_input
from ..control.fuzzy import N_WIDTHS
from ..errors import ParameterError
from .bat import DEFAULT_BATS, DEFAULT_ITERATIONS, BatResult, bat_optimize
from .objective import WidthsObjective, default_bounds

WIDTHS_KIND = "par4_pino widths"


def optimize_widths(
    *,
    iterations: int = DEFAULT_ITERATIONS,
    bats: int = DEFAULT_BATS,
    seed: int = 0,
    backend: str = "batched",
    scheduler: str | None = None,
    workers: int | None = None,
    objective: WidthsObjective | None = None,
    checkpoint: str | os.PathLike | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = False,
    **bat_options: Any,
) -> BatResult:
    """Optimise the fuzzy widths with the bat algorithm (paper's settings by default).

    Args:
        iterations: bat-algorithm iterations (the paper does not give it; default
            :data:`~par4_pino.optimisation.bat.DEFAULT_ITERATIONS`).
        bats: population size (§V: 20, :data:`~par4_pino.optimisation.bat.DEFAULT_BATS`).
        seed: the random seed; the same seed gives the same result on every backend.
        backend: ``serial``, ``batched``, ``process`` or ``dask``.
        scheduler: a Dask scheduler address (``tcp://HOST:PORT``) for ``dask``.
        workers: worker count for ``process``/``dask``.
        objective: the objective (default: :class:`WidthsObjective` with its defaults).
        checkpoint: checkpoint file, rewritten atomically after every iteration.
        resume: continue from ``checkpoint``.
        overwrite: discard an existing ``checkpoint`` (otherwise it is refused unless
            ``resume``).
        progress: show a progress bar on stderr.
        **bat_options: further options of :func:`~par4_pino.optimisation.bat_optimize`.
    """
    from .backends import make_backend

    objective = objective if objective is not None else WidthsObjective()
    lower, upper = default_bounds()
    be = make_backend(backend, workers=workers, scheduler=scheduler)
    try:
        return bat_optimize(
            objective,
            lower,
            upper,
            n_bats=bats,
            n_iterations=iterations,
            seed=seed,
            backend=be,
            checkpoint=checkpoint,
            resume=resume,
            overwrite=overwrite,
            progress=progress,
            **bat_options,
        )
    finally:
        be.close()


def save_widths(result: BatResult, path: str | os.PathLike, objective: WidthsObjective) -> Path:
    """Write the widths file (and its ``.history.json``) atomically, as strict JSON.

    A best value of +inf in the history (an iteration where every evaluation so far failed)
    is written as null.

    Raises:
        NonFiniteError: the widths or the objective are not finite (every evaluation of the
            run failed): there is no result to save.
    """
    path = Path(path)
    check_finite("widths", result.x)
    failed = "every evaluation of the run failed (NaN)" if result.f == math.inf else ""
    check_finite("objective", result.f, hint=failed or "the objective returned it")
    history = path.with_suffix(".history.json")
    result.to_json(history)
    doc = {
        "kind": WIDTHS_KIND,
        "widths": [float(v) for v in result.x],
        "objective": float(result.f),
        "objective_definition": objective.describe(),
        "seed": result.settings.get("seed"),
        "bat_settings": result.settings,
        "backend": result.backend,
        "n_evaluations": result.n_evaluations,
        "wall_time_s": result.wall_time,
        "history_best": [float(v) if math.isfinite(v) else None for v in result.history_best],
        "history_file": history.name,
        "versions": result.versions,
    }
    atomic_write_text(path, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return path


def load_widths(path: str | os.PathLike) -> np.ndarray:
    """The 21 widths of a widths file (or of a bare JSON list of 21 numbers).

    Raises:
        ParameterError: unreadable file, not UTF-8, not JSON, or widths missing, of the
            wrong length, non-finite or not positive.
    """
    src = str(path)
    doc = parse_text_input(path, json.loads, kind="JSON", field="widths")
    w = doc.get("widths") if isinstance(doc, dict) else doc
    if not isinstance(w, list):
        raise ParameterError("widths", "missing (expected a list of 21 numbers)", src)
    if len(w) != N_WIDTHS:
        raise ParameterError("widths", f"expected {N_WIDTHS} numbers (eq 47), got {len(w)}", src)
    for i, v in enumerate(w):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ParameterError(f"widths[{i}]", f"must be a finite number, got {v!r}", src)
        if v <= 0:
            raise ParameterError(f"widths[{i}]", f"must be positive, got {v!r}", src)
    return np.array(w, dtype=float)
