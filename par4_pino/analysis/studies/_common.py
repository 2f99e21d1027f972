"""Pieces shared by the studies that simulate: the paper's controllers by label, the BA
widths (optimised once per study, checkpointed in its directory), compiled loops cached per
process (a worker that gets the same job again reuses its loop), and summary statistics."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..._io import output_lock
from ...errors import InvalidInputError

if TYPE_CHECKING:  # pragma: no cover
    from ...optimisation import Backend
    from ...params import RobotParameters

#: The bat-algorithm budget of the BA widths: (bats, iterations), quick and full.
BA_BUDGET = {True: (10, 3), False: (20, 50)}

_LOOPS: dict[str, Any] = {}


def ba_widths(
    robot_params: RobotParameters, out: Path, *, quick: bool, seed: int, backend: Backend
) -> dict[str, Any]:
    """The BA-TFFPD widths: the bat algorithm on eq (48) (``max_after``) on the complete
    plant, the paper's cycle and setting (what ``par4 reproduce`` optimises), checkpointed in
    the directory ``out`` so that an interrupted study resumes inside the optimisation too,
    and studies that share the directory share the run (the checkpoint of a finished run is
    read back, not rerun)."""
    from ...optimisation import bat_optimize
    from ...optimisation.objective import WidthsObjective, default_bounds

    bats, iterations = BA_BUDGET[bool(quick)]
    objective = WidthsObjective(robot=robot_params, plant="complete")
    lo, hi = default_bounds()
    ckpt = Path(out) / f"ba-{bats}x{iterations}-seed{seed}.checkpoint.npz"
    with output_lock(ckpt):  # one writer of a shared run at a time
        r = bat_optimize(
            objective,
            lo,
            hi,
            n_bats=bats,
            n_iterations=iterations,
            seed=seed,
            backend=backend,
            checkpoint=ckpt,
            resume=True,
        )
    return {
        "widths": r.x,
        "g": r.f,
        "bats": bats,
        "iterations": iterations,
        "seed": seed,
        "history_best": r.history_best,
        "objective": objective.describe(),
    }


def loop_key(**what: Any) -> str:
    """A key naming a closed loop's configuration (for the per-process cache)."""
    blob = json.dumps(what, sort_keys=True, default=lambda o: np.asarray(o).tolist())
    return hashlib.sha256(blob.encode()).hexdigest()


def cached_loop(key: str, build):
    """The compiled loop ``build()`` of ``key``, built once per process."""
    if key not in _LOOPS:
        _LOOPS[key] = build()
    return _LOOPS[key]


def quantiles(x: Any, qs=(0.05, 0.5, 0.95)) -> list[float]:
    """Quantiles of the finite values of ``x`` (NaN if none)."""
    v = np.asarray(x, dtype=float)
    v = v[np.isfinite(v)]
    return [float(np.quantile(v, q)) if v.size else float("nan") for q in qs]


def ranks(x: np.ndarray) -> np.ndarray:
    """Ranks of ``x`` (ties get their mean rank), for Spearman's correlation."""
    x = np.asarray(x, dtype=float)
    order = np.argsort(x, kind="mergesort")
    r = np.empty(len(x))
    r[order] = np.arange(len(x), dtype=float)
    for v in np.unique(x):
        same = x == v
        if same.sum() > 1:
            r[same] = r[same].mean()
    return r


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman's rank correlation of two samples over the pairs where both are finite (NaN
    if either is constant there)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    both = np.isfinite(a) & np.isfinite(b)
    ra, rb = ranks(a[both]), ranks(b[both])
    if ra.size < 2:
        return float("nan")
    sa, sb = ra.std(), rb.std()
    if sa == 0 or sb == 0:
        return float("nan")
    return float(np.mean((ra - ra.mean()) * (rb - rb.mean())) / (sa * sb))


def bootstrap_ci(x: Any, stat=np.median, n: int = 2000, level: float = 0.95, seed: int = 0):
    """Percentile bootstrap confidence interval of ``stat`` of the sample ``x`` (seeded)."""
    v = np.asarray(x, dtype=float)
    rng = np.random.default_rng(seed)
    boot = np.array([stat(v[rng.integers(0, v.size, v.size)]) for _ in range(n)])
    a = (1 - level) / 2
    return float(np.quantile(boot, a)), float(np.quantile(boot, 1 - a))


#: z of a two-sided 95 % normal interval, Φ⁻¹(0.975).
Z95 = 1.959963984540054


def wilson_interval(failed: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``failed``/``n`` (95 % by default):
    (p̂ + z²/2n ± z √(p̂(1 − p̂)/n + z²/4n²)) / (1 + z²/n). Chosen over the normal interval
    because it stays inside [0, 1] and keeps its coverage at 0 or n failures."""
    k, n = int(failed), int(n)
    if n <= 0 or not 0 <= k <= n:
        raise InvalidInputError(f"need 0 <= failed <= n and n > 0, got failed={failed!r}, n={n!r}")
    p = k / n
    centre = p + z * z / (2 * n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return float((centre - half) / (1 + z * z / n)), float((centre + half) / (1 + z * z / n))


def failure_rate(ok: Any) -> dict[str, Any]:
    """The failures of a set of runs (``ok``: True where a run did not fail): count, runs,
    rate and its 95 % Wilson interval (:func:`wilson_interval`)."""
    good = np.asarray(ok, dtype=bool)
    n, k = int(good.size), int(np.sum(~good))
    lo, hi = wilson_interval(k, n)
    return {"failed": k, "runs": n, "rate": k / n, "ci95": [lo, hi]}


def scores_of_all_runs(x: Any, ok: Any) -> np.ndarray:
    """The metric of every run with each failed run (or non-finite value) counted as a
    failure: +inf, worse than any run that did not fail."""
    v = np.asarray(x, dtype=float).copy()
    bad = ~np.asarray(ok, dtype=bool)
    if v.ndim > 1:
        bad = bad.reshape(bad.shape + (1,) * (v.ndim - 1)) & np.ones(v.shape, dtype=bool)
    v[bad | ~np.isfinite(v)] = np.inf
    return v


def quantiles_of_all(x: Any, qs=(0.05, 0.5, 0.95)) -> list[float]:
    """Empirical quantiles over every run, failures included as +inf
    (:func:`scores_of_all_runs`): the inverted-CDF order statistic (numpy's
    ``method="inverted_cdf"``), so a quantile that falls among the failures is +inf rather
    than an interpolation towards it."""
    v = np.asarray(x, dtype=float)
    v = np.where(np.isnan(v), np.inf, v)
    return [float(np.quantile(v, q, method="inverted_cdf")) for q in qs]
