"""The run infrastructure of the optimisers: the result type, input checks, backends,
progress on stderr and the bat algorithm's checkpoint of its state (the algorithm
itself: :mod:`.bat`)."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from .._checks import real_array, whole_number
from .._io import atomic_write_text
from .._progress import progress_bar
from .._versions import versions
from ..errors import InvalidInputError
from .backends import (
    Backend,
    Objective,
    OptimisationInputError,
    check_values,
    make_backend,
)
from .checkpoint import (
    CheckpointError,
    compare_settings,
    settings_digest,
    write_checkpoint,
)

_CHECKPOINT_ARRAYS = (
    "positions",
    "velocities",
    "fitness",
    "loudness",
    "pulse_rate",
    "best_x",
    "best_f",
    "history_best",
    "evaluations",
    "values",
)


# --------------------------------------------------------------------------- results


def _encode_array(a: np.ndarray) -> dict[str, Any]:
    a = np.asarray(a, dtype=float)
    flat = [v if math.isfinite(v) else repr(v) for v in a.ravel().tolist()]
    return {"shape": list(a.shape), "data": flat}


def _decode_array(doc: dict[str, Any]) -> np.ndarray:
    return np.array([float(v) for v in doc["data"]], dtype=float).reshape(doc["shape"])


def _encode_float(v: float) -> float | str:
    v = float(v)
    return v if math.isfinite(v) else repr(v)


@dataclass
class OptimisationResult:
    """The outcome of an optimisation run, with what produced it.

    Attributes:
        x: best point found, ``(d,)``.
        f: its value (``inf`` if every evaluation failed).
        history_best: best value so far after each population evaluation, ``(K,)``; for the
            bat algorithm ``K = n_iterations + 1`` (entry 0: the initial population).
        history_evaluations: evaluations spent at each ``history_best`` entry, ``(K,)``.
        evaluations: every evaluated point in evaluation order, ``(n_evaluations, d)``.
        values: the objective's raw value for each, ``(n_evaluations,)`` (NaN kept).
        settings: every setting and modelling choice (algorithm, bounds, seed, …).
        backend: name of the evaluation backend.
        versions: python/numpy/par4_pino (and optimiser library) versions.
        wall_time: wall-clock time [s], summed over resumed segments.
        n_evaluations: number of objective evaluations (rows).
        n_nan: evaluations that returned NaN (treated as ``+inf``).
    """

    x: np.ndarray
    f: float
    settings: dict[str, Any]
    backend: str
    history_best: np.ndarray
    history_evaluations: np.ndarray
    evaluations: np.ndarray
    values: np.ndarray
    versions: dict[str, str]
    wall_time: float
    n_evaluations: int
    n_nan: int = 0

    _ARRAYS: ClassVar[tuple[str, ...]] = (
        "x",
        "history_best",
        "history_evaluations",
        "evaluations",
        "values",
    )

    def to_json(self, path: str | os.PathLike) -> None:
        """Write the result as strict JSON (non-finite floats as strings), atomically."""
        doc: dict[str, Any] = {"kind": type(self).__name__}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name in self._ARRAYS:
                doc[f.name] = _encode_array(value)
            elif f.name == "f":
                doc[f.name] = _encode_float(value)
            else:
                doc[f.name] = value
        atomic_write_text(path, json.dumps(doc, indent=1, allow_nan=False) + "\n")

    @classmethod
    def from_json(cls, path: str | os.PathLike) -> OptimisationResult:
        """Read a result written by :meth:`to_json`.

        Raises:
            ValueError: not such a file (names the file and the problem).
        """
        try:
            doc = json.loads(Path(path).read_text(encoding="utf-8"))
            kwargs = {}
            for f in dataclasses.fields(cls):
                value = doc[f.name] if f.default is dataclasses.MISSING else doc.get(f.name, 0)
                if f.name in cls._ARRAYS:
                    value = _decode_array(value)
                elif f.name == "f":
                    value = float(value)
                    if math.isnan(value):
                        raise ValueError("f is NaN (a failed best is +inf)")
                elif f.name in ("n_evaluations", "n_nan"):
                    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                        raise ValueError(f"{f.name} must be a count, got {value!r}")
                elif f.name == "wall_time":
                    value = float(value)
                kwargs[f.name] = value
        except (OSError, KeyError, TypeError, ValueError) as exc:
            raise InvalidInputError(f"{path}: not an optimisation result ({exc})") from exc
        return cls(**kwargs)

    def same_as(self, other: OptimisationResult) -> bool:
        """True if both runs evaluated the same points and found the same values, bit for bit
        (ignores wall time, backend and versions)."""
        return (
            self.settings == other.settings
            and self.f == other.f
            and self.n_evaluations == other.n_evaluations
            and all(
                np.array_equal(getattr(self, a), getattr(other, a), equal_nan=True)
                for a in self._ARRAYS
            )
        )


# --------------------------------------------------------------------------- validation


def check_box(lower: Any, upper: Any) -> tuple[np.ndarray, np.ndarray]:
    """Validate a search box.

    Returns:
        ``(lower, upper)`` as float arrays of shape ``(d,)``.

    Raises:
        OptimisationInputError: (a ``ValueError``) not 1-D, different shapes, empty,
            non-finite, ``upper <= lower`` somewhere, or ``upper - lower`` beyond float64
            (the message names the coordinate).
    """
    lo, hi = (
        np.array(real_array(f"{k} bound", v, finite=False, error=OptimisationInputError), ndmin=1)
        for k, v in (("lower", lower), ("upper", upper))
    )
    if lo.ndim != 1 or hi.ndim != 1:
        raise OptimisationInputError(
            f"lower and upper must be 1-D, got shapes {lo.shape} and {hi.shape}"
        )
    if lo.shape != hi.shape:
        raise OptimisationInputError(
            f"lower and upper have different shapes: {lo.shape} vs {hi.shape}"
        )
    if lo.size == 0:
        raise OptimisationInputError("lower and upper are empty (dimension 0)")
    for name, a in (("lower", lo), ("upper", hi)):
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise OptimisationInputError(
                f"{name} bound is not finite at index {int(bad[0])}: {a[bad[0]]}"
            )
    bad = np.flatnonzero(~(hi > lo))
    if bad.size:
        k = int(bad[0])
        raise OptimisationInputError(
            f"bounds inverted or equal at index {k}: lower={lo[k]!r} >= upper={hi[k]!r}"
        )
    with np.errstate(over="ignore"):
        bad = np.flatnonzero(~np.isfinite(hi - lo))
    if bad.size:
        k = int(bad[0])
        raise OptimisationInputError(
            f"box too wide at index {k}: upper - lower = {hi[k]!r} - {lo[k]!r} overflows float64"
        )
    return lo, hi


def check_int(name: str, value: Any, minimum: int) -> int:
    """:func:`~par4_pino._checks.whole_number`, as an OptimisationInputError."""
    return whole_number(name, value, minimum, error=OptimisationInputError)


#: Most evaluations one run may make: every point is kept in the result (``evaluations``,
#: d floats each), so 2e6 points of the 21 widths hold 0.34 GB; the paper's run makes 1020.
MAX_EVALUATIONS = 2_000_000


def check_evaluations(count: int, what: str) -> None:
    """OptimisationInputError if a run of ``count`` evaluations exceeds
    :data:`MAX_EVALUATIONS` (``what`` says how the count arises)."""
    if count > MAX_EVALUATIONS:
        raise OptimisationInputError(
            f"{what} = {count:.6g} evaluations, more than MAX_EVALUATIONS = {MAX_EVALUATIONS} "
            "(every point is kept in the result)"
        )


def check_budget(*, bats: Any, iterations: Any, seed: Any) -> tuple[int, int, int]:
    """The bat algorithm's population, iterations and seed, checked (before any work)."""
    out = check_int("bats", bats, 1), check_int("iterations", iterations, 0)
    check_evaluations(out[0] * (out[1] + 1), "bats x (iterations + 1)")
    return (*out, check_int("seed", seed, 0))


def _check_real(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise OptimisationInputError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise OptimisationInputError(f"{name} must be finite, got {value!r}")
    return v


def fitness_from_values(values: np.ndarray) -> np.ndarray:
    """Values as used for comparisons: NaN -> ``+inf``."""
    return np.where(np.isnan(values), np.inf, values)


@contextmanager
def resolved_backend(backend: str | Backend) -> Iterator[Backend]:
    """Yield a backend; one made from a name here is closed on exit, one passed in is not."""
    if isinstance(backend, Backend):
        yield backend
        return
    if not isinstance(backend, str):
        raise OptimisationInputError(
            f"backend must be a name or a Backend, got {type(backend).__name__}"
        )
    made = make_backend(backend)
    try:
        yield made
    finally:
        made.close()


def evaluate_population(
    backend: Backend, objective: Objective, X: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """One backend call. Returns ``(raw values, fitness)`` with NaN -> inf in the fitness."""
    # a copy: an objective that writes into its input must not change the optimiser's state
    # (the process and Dask backends pass copies anyway: every backend the same result)
    raw = check_values(backend.evaluate(objective, np.array(X, dtype=float)), len(X), objective)
    return raw, fitness_from_values(raw)


class Progress:
    """Progress on stderr (count, best value, evaluations/s); a no-op when disabled.

    A tqdm bar on a terminal, one line per tenth of the run elsewhere
    (:func:`par4_pino._progress.progress_bar`). ``total``, ``initial`` and the ``steps`` of
    :meth:`update` are in ``unit``s: iterations (``"it"``) for the bat algorithm, evaluations
    (``"eval"``) for the baselines.
    """

    def __init__(self, enabled: bool, total: int, initial: int, desc: str, unit: str = "it"):
        if not isinstance(enabled, bool | np.bool_):
            raise OptimisationInputError(f"progress must be True or False, got {enabled!r}")
        self._bar = None
        self._t0 = time.perf_counter()
        if enabled:
            self._bar = progress_bar(total, initial, desc=desc, unit=unit, stream=sys.stderr)

    def update(self, best: float, n_evals_segment: int, steps: int = 1) -> None:
        if self._bar is None:
            return
        rate = n_evals_segment / max(time.perf_counter() - self._t0, 1e-9)
        self._bar.set_postfix_str(f"best={best:.6g}, evals/s={rate:.3g}", refresh=False)
        self._bar.update(steps)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _save(
    path: str | os.PathLike,
    state: dict[str, Any],
    rng: np.random.Generator,
    settings: dict[str, Any],
    obj_digest: str,
    t_start: float,
) -> None:
    arrays = {
        "positions": state["positions"],
        "velocities": state["velocities"],
        "fitness": state["fitness"],
        "loudness": state["loudness"],
        "pulse_rate": state["pulse_rate"],
        "best_x": state["best_x"],
        "best_f": np.array(state["best_f"]),
        "history_best": np.asarray(state["history_best"], dtype=float),
        "evaluations": np.vstack(state["evaluations"]),
        "values": np.concatenate(state["values"]),
    }
    meta = {
        "algorithm": "bat",
        "iteration": state["iteration"],
        "settings": settings,
        "settings_digest": settings_digest(settings),
        "objective_digest": obj_digest,
        "rng_state": rng.bit_generator.state,
        "wall_time": state["wall_time"] + (time.perf_counter() - t_start),
        "versions": versions(),
    }
    write_checkpoint(path, arrays, meta)


#: What a checkpoint's arrays may hold beyond finite numbers: a failed evaluation is a NaN
#: (or +inf) value and a fitness of +inf (never best), so a best of +inf means none succeeded
#: yet; -inf is refused by the objective's check (:func:`~.backends.check_values`).
_RESTORED_NONFINITE = {
    "values": "nan or +inf",
    "fitness": "+inf",
    "best_f": "+inf",
    "history_best": "+inf",
}


def _check_best(path, arr, n_bats: int) -> None:
    """Refuse a best that is not the run's own: the checkpoint holds every evaluation, and a
    run's best is their first lowest fitness, its history the running minimum per iteration."""
    fit = fitness_from_values(arr["values"])
    history = np.minimum.accumulate(fit.reshape(-1, n_bats).min(axis=1))
    if not np.array_equal(history, arr["history_best"]):
        raise CheckpointError(path, "history_best is not the running best of its evaluations")
    k = int(np.argmin(fit))
    if not (arr["best_f"] == fit[k] and np.array_equal(arr["best_x"], arr["evaluations"][k])):
        raise CheckpointError(
            path,
            f"best_f {float(arr['best_f']):.6g} and best_x are not the best of its "
            f"evaluations ({fit[k]:.6g})",
        )


def _check_restored(path, name: str, a: np.ndarray) -> None:
    """Refuse an array holding what no run writes (NaN positions, a best of -inf, ...)."""
    allowed = _RESTORED_NONFINITE.get(name)
    ok = np.isfinite(a)
    if allowed is not None:
        ok |= a == np.inf
    if allowed == "nan or +inf":
        ok |= np.isnan(a)
    if not ok.all():
        k = tuple(int(i) for i in np.argwhere(~ok)[0])
        what = "finite values" if allowed is None else f"finite values or {allowed}"
        raise CheckpointError(
            path, f"array {name!r} holds {a[k]} at index {k}; a run writes only {what}"
        )


def _restore(ckpt, settings: dict[str, Any], obj_digest: str, P: int, d: int, N: int) -> dict:
    meta, arr, path = ckpt.meta, ckpt.arrays, ckpt.path
    if meta.get("algorithm") != "bat":
        raise CheckpointError(path, f"written by algorithm {meta.get('algorithm')!r}, not 'bat'")
    stored = meta.get("settings")
    if not isinstance(stored, dict):
        raise CheckpointError(path, "corrupt metadata: no settings")
    if meta.get("objective_digest") != obj_digest:
        raise CheckpointError(
            path,
            f"written for another objective: {stored.get('objective')!r}, "
            f"this run's is {settings['objective']!r}",
        )
    compare_settings(path, stored, settings, ignore=("n_iterations", "objective"))
    it = meta.get("iteration")
    if isinstance(it, bool) or not isinstance(it, int) or it < 0:
        raise CheckpointError(path, f"corrupt metadata: iteration {it!r}")
    if it > N:
        raise CheckpointError(path, f"is at iteration {it}, beyond n_iterations={N}")
    n_evals = P * (it + 1)
    expected = {
        "positions": (P, d),
        "velocities": (P, d),
        "fitness": (P,),
        "loudness": (P,),
        "pulse_rate": (P,),
        "best_x": (d,),
        "best_f": (),
        "history_best": (it + 1,),
        "evaluations": (n_evals, d),
        "values": (n_evals,),
    }
    for name, shape in expected.items():
        a = arr[name]
        if a.shape != shape or a.dtype != np.float64:
            raise CheckpointError(
                path, f"array {name!r} has shape {a.shape} {a.dtype}, expected {shape} float64"
            )
        _check_restored(path, name, a)
    _check_best(path, arr, P)
    rng = np.random.Generator(np.random.PCG64())
    try:
        rng.bit_generator.state = meta["rng_state"]
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(path, f"corrupt RNG state ({exc})") from exc
    evals, vals = arr["evaluations"], arr["values"]
    return {
        "rng": rng,
        "iteration": it,
        "positions": arr["positions"],
        "velocities": arr["velocities"],
        "fitness": arr["fitness"],
        "loudness": arr["loudness"],
        "pulse_rate": arr["pulse_rate"],
        "best_x": arr["best_x"],
        "best_f": float(arr["best_f"]),
        "history_best": [float(h) for h in arr["history_best"]],
        "evaluations": [evals[k * P : (k + 1) * P] for k in range(it + 1)],
        "values": [vals[k * P : (k + 1) * P] for k in range(it + 1)],
        "wall_time": float(meta.get("wall_time", 0.0)),
    }
