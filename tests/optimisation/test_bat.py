"""Bat algorithm (§IV-C, eqs 41-46, Fig. 11), checkpoints and baselines.

Tolerances: convergence bounds are ~8x (d=5) and ~4x (d=21) above the worst of 20 seeds
(re-measured with the pulse rate starting at 0: worst 1.2e-3 and 1.2e-2; Rosenbrock ratio
0.032 < 0.05); the replay of eqs (41)-(46) is bit for bit with clipping and to round-off
(1e-14) with reflection; all other checks are exact (bit-for-bit) equalities.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from par4_pino.errors import Par4Error
from par4_pino.optimisation import (
    BatResult,
    CheckpointError,
    OptimisationInputError,
    OptimisationResult,
    bat_optimize,
    differential_evolution,
    nevergrad_optimize,
    random_search,
)
from par4_pino.optimisation.bat import apply_bounds
from par4_pino.optimisation.checkpoint import read_checkpoint, settings_digest, write_checkpoint
from par4_pino.optimisation.testfunctions import NaNOutside, Rosenbrock, Slow, Sphere
from tests.conftest import python_child

REPO = Path(__file__).resolve().parents[2]


def box(d: int, half: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    return -half * np.ones(d), half * np.ones(d)


class Spy:
    """In-process objective recording every batch it is given (and its size)."""

    def __init__(self, inner):
        self.inner = inner
        self.batches: list[np.ndarray] = []

    def __call__(self, X):
        self.batches.append(np.array(X, copy=True))
        return self.inner(X)

    def fingerprint(self):
        return self.inner.fingerprint()


class FailAtCall:
    """Raises on the ``k``-th call (simulates a crash in-process)."""

    def __init__(self, inner, k):
        self.inner, self.k, self.calls = inner, k, 0

    def __call__(self, X):
        self.calls += 1
        if self.calls == self.k:
            raise RuntimeError("simulated crash")
        return self.inner(X)

    def fingerprint(self):
        return self.inner.fingerprint()


# --------------------------------------------------------------------------- convergence


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sphere_d5_converges(seed):
    c = 0.3
    res = bat_optimize(Sphere(c), *box(5), n_iterations=100, seed=seed)
    assert res.f < 1e-2
    assert np.max(np.abs(res.x - c)) < 0.1
    assert res.history_best[0] > 100 * res.f  # it did move: the initial best is far worse


def test_sphere_d21_converges():
    res = bat_optimize(Sphere(0.3), *box(21), n_iterations=150, seed=0)
    assert res.f < 5e-2
    assert res.history_best[0] > 1.0


def test_rosenbrock_improves_substantially():
    res = bat_optimize(Rosenbrock(), *box(5), n_iterations=200, seed=3)
    assert res.f < 0.05 * res.history_best[0]
    rs = random_search(Rosenbrock(), *box(5), budget=res.n_evaluations, seed=3)
    assert res.f < rs.f


def test_global_acceptance_rule_runs_and_differs():
    own = bat_optimize(Sphere(0.3), *box(5), n_iterations=100, seed=0, acceptance="own")
    glob = bat_optimize(Sphere(0.3), *box(5), n_iterations=100, seed=0, acceptance="global")
    assert glob.settings["acceptance"] == "global"
    assert not np.array_equal(own.evaluations, glob.evaluations)
    assert glob.f < 1e-2


# --------------------------------------------------------------------------- result content


def test_result_is_self_consistent():
    obj = Sphere(0.3)
    P, N, d = 8, 12, 4
    res = bat_optimize(obj, *box(d), n_bats=P, n_iterations=N, seed=5)
    assert isinstance(res, BatResult)
    assert res.evaluations.shape == (P * (N + 1), d)
    assert res.values.shape == (P * (N + 1),) and res.n_evaluations == P * (N + 1)
    np.testing.assert_array_equal(res.values, obj(res.evaluations))  # values are the objective's
    k = int(np.argmin(res.values))
    assert res.f == res.values[k]
    np.testing.assert_array_equal(res.x, res.evaluations[k])
    assert res.history_best.shape == (N + 1,)
    assert np.all(np.diff(res.history_best) <= 0)  # greedy: best ever
    for n in range(N + 1):  # best after n iterations = min of the first (n+1) P values
        assert res.history_best[n] == res.values[: (n + 1) * P].min()
    np.testing.assert_array_equal(res.history_evaluations, P * np.arange(1, N + 2))
    for key in ("acceptance", "bounds", "local_scale", "seed", "position_update", "nan_policy"):
        assert key in res.settings
    assert res.settings["acceptance"] == "own" and res.settings["bounds"] == "clip"
    assert set(res.versions) >= {"python", "numpy", "par4_pino"}
    assert res.backend == "batched" and res.wall_time > 0


def test_one_backend_call_per_iteration():
    spy = Spy(Sphere())
    bat_optimize(spy, *box(3), n_bats=7, n_iterations=9, seed=0)
    assert len(spy.batches) == 10
    assert all(b.shape == (7, 3) for b in spy.batches)


def test_zero_iterations_and_single_bat():
    res = bat_optimize(Sphere(), *box(2), n_bats=1, n_iterations=0, seed=0)
    assert res.n_evaluations == 1 and res.history_best.shape == (1,)
    res = bat_optimize(Sphere(), *box(2), n_bats=1, n_iterations=30, seed=0)
    assert res.n_evaluations == 31


def test_initial_population_follows_the_documented_rng_order():
    lo, hi = np.array([-1.0, 0.0, 10.0]), np.array([1.0, 5.0, 11.0])
    res = bat_optimize(Sphere(), lo, hi, n_bats=6, n_iterations=2, seed=11)
    rng = np.random.Generator(np.random.PCG64(11))
    np.testing.assert_array_equal(res.evaluations[:6], lo + rng.random((6, 3)) * (hi - lo))


def test_first_iteration_is_the_local_walk_around_the_initial_best():
    """r_i starts at 0 ((46) at n = 0), so rho > r_i for every bat in iteration 1: every
    candidate is the (44) walk x_* + eps * A0 * local_scale * (u - l), clipped."""
    P, d = 10, 3
    lo, hi = np.array([-1.0, 0.0, 10.0]), np.array([1.0, 5.0, 11.0])
    res = bat_optimize(Sphere(), lo, hi, n_bats=P, n_iterations=1, seed=4)
    X0, C1 = res.evaluations[:P], res.evaluations[P:]
    best = X0[np.argmin(res.values[:P])]
    rng = np.random.Generator(np.random.PCG64(4))
    rng.random((P, d))
    rng.random(P)  # beta
    assert np.all(rng.random(P) > 0.0)  # rho > r = 0 for every bat
    eps = rng.uniform(-1.0, 1.0, (P, d))
    predicted = np.clip(best + eps * (0.25 * 0.1) * (hi - lo), lo, hi)
    np.testing.assert_allclose(C1, predicted, rtol=0, atol=1e-15)


def test_global_move_has_the_papers_sign(tmp_path):
    """(42)-(43) with the paper's minus sign: c - x_* = (1 - f)(x - x_*) - v_prev, the form of
    the analysis in the module docstring (|1 - f| <= 1: towards x_* from rest). Checked on the
    bats that fly the global move (rho <= r_i, so only after they accepted once); Yang's
    ``x + v`` would give x_* + (1 + f)(x - x_*) + v_prev."""
    lo, hi = box(4, 100.0)
    kw = {"n_bats": 10, "seed": 4}
    checked = 0
    for prev, nxt in _consecutive_checkpoints(tmp_path, Sphere(), lo, hi, 25, **kw):
        a = prev.arrays
        rng = _rng_of(prev)
        P = len(a["positions"])
        freq = 0.0 + 2.0 * rng.random(P)
        glob = rng.random(P) <= a["pulse_rate"]
        x, v, best = a["positions"], a["velocities"], a["best_x"]
        e = x - best
        cand = nxt.arrays["evaluations"][-P:]
        paper = np.clip(best + (1.0 - freq)[:, None] * e - v, lo, hi)
        yang = np.clip(best + (1.0 + freq)[:, None] * e + v, lo, hi)
        np.testing.assert_allclose(cand[glob], paper[glob], rtol=1e-13, atol=1e-12)
        moved = glob & np.any(np.abs(e) > 1e-9, axis=1)
        assert not np.any(np.all(np.isclose(cand[moved], yang[moved]), axis=1))
        checked += int(np.count_nonzero(glob))
    assert checked >= 10  # the global move did happen, often enough to be a test


# --------------------------------------------------------------------------- update equations


def _consecutive_checkpoints(tmp_path, objective, lo, hi, n_iterations, **kw):
    """Run one iteration at a time (resuming the checkpoint); yield (state n-1, state n)."""
    ck = tmp_path / "step.npz"
    bat_optimize(objective, lo, hi, n_iterations=0, checkpoint=ck, **kw)
    prev = read_checkpoint(ck)
    for n in range(1, n_iterations + 1):
        bat_optimize(objective, lo, hi, n_iterations=n, checkpoint=ck, resume=True, **kw)
        nxt = read_checkpoint(ck)
        assert nxt.meta["iteration"] == n
        yield prev, nxt
        prev = nxt


def _rng_of(ckpt) -> np.random.Generator:
    rng = np.random.Generator(np.random.PCG64())
    rng.bit_generator.state = ckpt.meta["rng_state"]
    return rng


def _reflect(c: float, lo: float, hi: float) -> float:
    while c < lo or c > hi:  # mirror at the faces until inside
        c = 2.0 * lo - c if c < lo else 2.0 * hi - c
    return c


def _replay(ckpt, objective):
    """One bat-algorithm iteration from a checkpoint's state, written from the paper's
    equations bat by bat (independently of bat.py's vectorised code). Returns the next state,
    the candidates and which bats took the local walk / accepted."""
    s, a = ckpt.meta["settings"], ckpt.arrays
    n = ckpt.meta["iteration"] + 1
    rng = _rng_of(ckpt)
    x, v = a["positions"].copy(), a["velocities"].copy()
    fit, A, r = a["fitness"].copy(), a["loudness"].copy(), a["pulse_rate"].copy()
    best_x, best_f = a["best_x"].copy(), float(a["best_f"])
    P, d = x.shape
    lo, hi = np.array(s["lower"]), np.array(s["upper"])
    # Draw order of the module docstring: beta, rho, eps, lambda.
    beta, rho = rng.random(P), rng.random(P)
    eps, lam = rng.uniform(-1.0, 1.0, (P, d)), rng.random(P)
    loud_mean = float(np.mean(A))  # mean loudness before the iteration
    cand = np.empty((P, d))
    local = np.zeros(P, dtype=bool)
    for i in range(P):
        f = s["f_min"] + (s["f_max"] - s["f_min"]) * beta[i]  # (41)
        v[i] = v[i] + (x[i] - best_x) * f  # (42)
        if rho[i] > r[i]:  # (44): local walk around the best
            local[i] = True
            c = best_x + eps[i] * (loud_mean * s["local_scale"]) * (hi - lo)
        else:  # (43)
            c = x[i] - v[i]
        for k in range(d):
            if s["bounds"] == "clip":
                c[k] = min(max(c[k], lo[k]), hi[k])
            else:
                c[k] = _reflect(c[k], lo[k], hi[k])
        cand[i] = c
    raw = np.asarray(objective(cand), dtype=float)
    g = [math.inf if math.isnan(val) else float(val) for val in raw]
    accepted = np.zeros(P, dtype=bool)
    ties = 0
    for i in range(P):
        ref = fit[i] if s["acceptance"] == "own" else best_f  # best before the iteration
        ties += bool(lam[i] < A[i] and g[i] == ref)  # strict <: a tie is rejected
        if lam[i] < A[i] and g[i] < ref:  # Fig. 11 acceptance
            accepted[i] = True
            x[i], fit[i] = cand[i], g[i]
            A[i] = s["alpha"] * A[i]  # (45)
            r[i] = s["pulse_rate0"] * (1.0 - math.exp(-s["gamma"] * n))  # (46)
    k = min(range(P), key=lambda i: (g[i], i))  # first of the smallest
    if g[k] < best_f:
        best_x, best_f = cand[k].copy(), g[k]
    state = {
        "positions": x,
        "velocities": v,
        "fitness": np.array(fit),
        "loudness": A,
        "pulse_rate": r,
        "best_x": best_x,
        "best_f": np.array(best_f),
    }
    return state, cand, raw, local, accepted, ties, rng.bit_generator.state


class Terraced:
    """Piecewise-constant sphere around 0.3 (terraces of height ``step``) with NaN where
    x_0 > 1: ties are common, so the strictness of the acceptance comparison is observable."""

    def __init__(self, step: float):
        self.step = step

    def __call__(self, X):
        X = np.asarray(X, dtype=float)
        out = self.step * np.floor(np.sum(np.square(X - 0.3), axis=1) / self.step)
        return np.where(X[:, 0] > 1.0, np.nan, out)

    def fingerprint(self):
        return f"Terraced({self.step!r})"


@pytest.mark.parametrize(
    ("acceptance", "bounds", "objective"),
    [
        ("own", "clip", NaNOutside(0.0)),
        ("global", "clip", NaNOutside(0.0)),
        ("own", "reflect", NaNOutside(0.0)),
        ("own", "clip", Terraced(0.1)),
        ("global", "clip", Terraced(0.02)),  # finer: the global best can still be beaten
    ],
    ids=["own-clip", "global-clip", "own-reflect", "own-ties", "global-ties"],
)
def test_each_iteration_replays_the_update_equations(tmp_path, acceptance, bounds, objective):
    """Eqs (41)-(46) and the acceptance mask, replayed independently from every checkpoint
    and compared with the next checkpoint: RNG state, local/global choice and acceptance mask
    exactly; the floats bit for bit with clipping, to round-off with reflection (the replay
    mirrors face by face, bat.py folds with a modulo). NaN (a failed simulation) in part of the
    box: never accepted; with the terraced objective, ties: never accepted (strict <)."""
    lo, hi = box(3, 1.5)
    kw = {"n_bats": 8, "seed": 21, "acceptance": acceptance, "bounds": bounds}
    seen = {"local": 0, "global": 0, "accepted": 0, "rejected": 0, "nan": 0, "ties": 0}
    for prev, nxt in _consecutive_checkpoints(tmp_path, objective, lo, hi, 30, **kw):
        state, cand, raw, local, accepted, ties, rng_state = _replay(prev, objective)
        b = nxt.arrays
        P = len(cand)
        assert nxt.meta["rng_state"] == rng_state  # exactly P + P + P*d + P draws
        tol = {"rtol": 0, "atol": 0} if bounds == "clip" else {"rtol": 1e-14, "atol": 1e-15}
        np.testing.assert_allclose(b["evaluations"][-P:], cand, **tol)
        np.testing.assert_allclose(b["values"][-P:], raw, **tol)  # the objective's, NaN kept
        np.testing.assert_array_equal(b["evaluations"][:-P], prev.arrays["evaluations"])
        for name, want in state.items():
            np.testing.assert_allclose(b[name], want, err_msg=name, **tol)
        # The acceptance mask, read off the checkpoint: exactly the bats that moved.
        moved = b["loudness"] != prev.arrays["loudness"]
        np.testing.assert_array_equal(moved, accepted)
        np.testing.assert_array_equal(b["positions"][~moved], prev.arrays["positions"][~moved])
        assert np.all(np.isfinite(b["fitness"][moved]))
        seen["local"] += int(local.sum())
        seen["global"] += int((~local).sum())
        seen["accepted"] += int(accepted.sum())
        seen["rejected"] += int((~accepted).sum())
        seen["nan"] += int(np.isnan(raw).sum())
        seen["ties"] += ties
    if not isinstance(objective, Terraced):
        del seen["ties"]
    assert min(seen.values()) >= 5, seen  # every branch was exercised


def test_loudness_decreases_and_pulse_rate_increases_towards_r0(tmp_path):
    """(45)-(46) on acceptance: A_i <- alpha A_i only ever lowers the loudness from A0, and
    r_i = r0 (1 - exp(-gamma n)) only ever raises the pulse rate from 0 (its n = 0 value)
    towards r0 (the paper's "increase r_i and reduce A_i", Fig. 11)."""
    r0, alpha, gamma, A0 = 0.5, 0.9, 0.9, 0.25
    kw = {"n_bats": 10, "seed": 2, "pulse_rate0": r0, "alpha": alpha, "gamma": gamma}
    states = []
    for prev, nxt in _consecutive_checkpoints(tmp_path, Sphere(0.3), *box(4), 40, **kw):
        if not states:
            states.append(prev)
        states.append(nxt)
    A = np.array([c.arrays["loudness"] for c in states])  # (iterations + 1, P)
    r = np.array([c.arrays["pulse_rate"] for c in states])
    np.testing.assert_array_equal(A[0], A0)
    np.testing.assert_array_equal(r[0], 0.0)
    assert np.all(np.diff(A, axis=0) <= 0) and np.all(np.diff(r, axis=0) >= 0)
    for n in range(1, len(states)):
        acc = A[n] != A[n - 1]
        np.testing.assert_array_equal(A[n][acc], alpha * A[n - 1][acc])
        np.testing.assert_array_equal(r[n][acc], r0 * (1.0 - math.exp(-gamma * n)))
        assert np.all(r[n][acc] > r[n - 1][acc])  # every acceptance raises it
        np.testing.assert_array_equal(r[n][~acc], r[n - 1][~acc])
    assert np.all(r <= r0) and np.all(A > 0)
    late = A[-1] < A0  # bats that accepted: after a late acceptance r is within 1 % of r0
    assert late.any() and r[-1][late].max() > 0.99 * r0
    assert np.count_nonzero(A[-1] < A0) >= len(A[-1]) // 2  # most bats did accept


def test_initial_pulse_rate_is_recorded_and_old_checkpoints_are_refused(tmp_path):
    """A checkpoint written under the earlier rule (r_i = r0 at start, no
    "initial_pulse_rate" setting) has another settings digest and is refused on resume."""
    ck = tmp_path / "run.npz"
    kw = {"n_bats": 4, "n_iterations": 3, "seed": 1, "checkpoint": ck}
    res = bat_optimize(Sphere(0.3), *box(3), **kw)
    assert res.settings["initial_pulse_rate"] == "eq46_n0 (0)"
    c = read_checkpoint(ck)
    old_settings = {k: v for k, v in c.meta["settings"].items() if k != "initial_pulse_rate"}
    assert settings_digest(old_settings) != c.meta["settings_digest"]
    meta = {k: v for k, v in c.meta.items() if k != "format"}
    meta.update(settings=old_settings, settings_digest=settings_digest(old_settings))
    arrays = {**c.arrays, "pulse_rate": np.full(4, 0.5)}
    write_checkpoint(ck, arrays, meta)
    before = ck.read_bytes()
    with pytest.raises(CheckpointError, match="initial_pulse_rate: checkpoint '<absent>'"):
        bat_optimize(Sphere(0.3), *box(3), resume=True, **kw)
    assert ck.read_bytes() == before


# --------------------------------------------------------------------------- reproducibility


def test_same_seed_identical_different_seed_differs():
    a = bat_optimize(Rosenbrock(), *box(6), n_iterations=40, seed=42)
    b = bat_optimize(Rosenbrock(), *box(6), n_iterations=40, seed=42)
    c = bat_optimize(Rosenbrock(), *box(6), n_iterations=40, seed=43)
    assert a.same_as(b)
    np.testing.assert_array_equal(a.evaluations, b.evaluations)
    np.testing.assert_array_equal(a.history_best, b.history_best)
    assert not np.array_equal(a.evaluations, c.evaluations)
    assert a.f != c.f


def test_json_round_trip(tmp_path):
    res = bat_optimize(NaNOutside(0.0), *box(3), n_bats=5, n_iterations=6, seed=1)
    assert res.n_nan > 0
    path = tmp_path / "r.json"
    res.to_json(path)

    def no_constants(name):
        raise AssertionError(f"non-standard JSON constant {name}")

    json.loads(path.read_text(), parse_constant=no_constants)  # strict: no bare NaN/Infinity
    back = BatResult.from_json(path)
    assert isinstance(back, BatResult) and back.same_as(res)
    assert back.wall_time == res.wall_time and back.versions == res.versions
    with pytest.raises(ValueError, match="not an optimisation result"):
        path.write_text("{}")
        BatResult.from_json(path)


# --------------------------------------------------------------------------- bounds, NaN


@pytest.mark.parametrize("rule", ["clip", "reflect"])
def test_bounds_never_violated(rule):
    lo, hi = np.array([-1.0, 0.0, 2.0, -5.0]), np.array([1.0, 0.5, 2.1, 5.0])
    spy = Spy(Sphere(center=np.array([4.0, -3.0, 9.0, 0.0])))  # optimum outside the box
    res = bat_optimize(spy, lo, hi, n_bats=10, n_iterations=60, seed=2, bounds=rule)
    seen = np.vstack(spy.batches)
    assert seen.shape[0] == res.n_evaluations
    assert np.all(seen >= lo) and np.all(seen <= hi)
    if rule == "clip":  # the rule was exercised: candidates landed on the faces
        assert np.any(seen == lo) or np.any(seen == hi)


def test_reflection_formula():
    lo, hi = np.array([0.0]), np.array([2.0])
    X = np.array([[-0.6], [2.4], [-5.0], [7.0], [1.0], [0.0], [2.0]])
    np.testing.assert_allclose(
        apply_bounds(X, lo, hi, "reflect")[:, 0], [0.6, 1.6, 1.0, 1.0, 1.0, 0.0, 2.0]
    )
    np.testing.assert_array_equal(
        apply_bounds(X, lo, hi, "clip")[:, 0], [0.0, 2.0, 0.0, 2.0, 1.0, 0.0, 2.0]
    )


def test_nan_counts_as_worst():
    res = bat_optimize(NaNOutside(0.0), *box(4), n_iterations=40, seed=0)
    nan = np.isnan(res.values)
    assert res.n_nan == int(nan.sum()) > 0
    np.testing.assert_array_equal(nan, res.evaluations[:, 0] > 0.0)  # NaN kept where returned
    assert np.isfinite(res.f) and res.x[0] <= 0.0
    assert np.all(np.isfinite(res.history_best))


def test_all_nan_gives_inf_best():
    res = bat_optimize(NaNOutside(-10.0), *box(2), n_bats=4, n_iterations=3, seed=0)
    assert res.f == np.inf and res.n_nan == res.n_evaluations


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"lower": [1.0, 0.0], "upper": [0.0, 1.0]}, "inverted or equal at index 0"),
        ({"lower": [0.0, 1.0], "upper": [1.0, 1.0]}, "inverted or equal at index 1"),
        ({"lower": [0.0, -np.inf], "upper": [1.0, 1.0]}, "lower bound is not finite"),
        ({"lower": [0.0, 0.0], "upper": [1.0, np.nan]}, "upper bound is not finite"),
        ({"lower": [0.0, 0.0], "upper": [1.0, 1.0, 1.0]}, "different shapes"),
        ({"lower": [[0.0]], "upper": [[1.0]]}, "1-D"),
        ({"n_bats": 0}, "n_bats"),
        ({"n_bats": 2.5}, "n_bats"),
        ({"n_iterations": -1}, "n_iterations"),
        ({"alpha": 1.0}, "alpha"),
        ({"alpha": 0.0}, "alpha"),
        ({"gamma": 0.0}, "gamma"),
        ({"f_min": 3.0, "f_max": 2.0}, "f_min"),
        ({"loudness0": 0.0}, "loudness0"),
        ({"pulse_rate0": 1.5}, "pulse_rate0"),
        ({"local_scale": -1.0}, "local_scale"),
        ({"acceptance": "best"}, "acceptance"),
        ({"bounds": "wrap"}, "bounds"),
        ({"seed": -3}, "seed"),
        ({"backend": "gpu"}, "unknown backend 'gpu'"),
    ],
)
def test_bad_input_is_named(kwargs, match):
    args = {"lower": [0.0, 0.0], "upper": [1.0, 1.0], "n_iterations": 2, **kwargs}
    lo, hi = args.pop("lower"), args.pop("upper")
    with pytest.raises(ValueError, match=match) as info:  # `except ValueError` keeps working
        bat_optimize(Sphere(), lo, hi, **args)
    assert isinstance(info.value, OptimisationInputError)
    assert isinstance(info.value, Par4Error)  # the CLI's one-line error


class WrongShape:
    def __call__(self, X):
        return np.zeros((len(X), 2))


def test_objective_wrong_shape_is_named():
    with pytest.raises(ValueError, match=r"WrongShape returned shape \(4, 2\)"):
        bat_optimize(WrongShape(), [0.0], [1.0], n_bats=4, n_iterations=1)


# --------------------------------------------------------------------------- progress


def test_progress_bar_only_on_stderr(capsys):
    bat_optimize(Sphere(), *box(2), n_bats=4, n_iterations=5, progress=True)
    out, err = capsys.readouterr()
    assert out == "" and "5/5" in err and "best=" in err and "evals/s=" in err
    bat_optimize(Sphere(), *box(2), n_bats=4, n_iterations=5, progress=False)
    assert capsys.readouterr() == ("", "")


# --------------------------------------------------------------------------- checkpoints


def test_checkpoint_written_every_iteration_and_resume_of_finished_run(tmp_path):
    ck = tmp_path / "run.npz"
    res = bat_optimize(Sphere(0.3), *box(3), n_bats=5, n_iterations=7, seed=9, checkpoint=ck)
    c = read_checkpoint(ck)
    assert c.meta["iteration"] == 7
    assert c.meta["rng_state"]["bit_generator"] == "PCG64"
    np.testing.assert_array_equal(c.arrays["evaluations"], res.evaluations)
    spy = Spy(Sphere(0.3))
    again = bat_optimize(spy, *box(3), n_bats=5, n_iterations=7, seed=9, checkpoint=ck, resume=True)
    assert spy.batches == [] and again.same_as(res)  # nothing left to evaluate


def test_resume_after_in_process_crash_and_extension(tmp_path):
    ck = tmp_path / "run.npz"
    kw = {"n_bats": 6, "seed": 3, "checkpoint": ck}
    ref = bat_optimize(Rosenbrock(), *box(4), n_bats=6, n_iterations=25, seed=3)
    with pytest.raises(RuntimeError, match="simulated crash"):
        bat_optimize(FailAtCall(Rosenbrock(), 9), *box(4), n_iterations=25, **kw)
    assert read_checkpoint(ck).meta["iteration"] == 7  # calls 1..8 = init + 7 iterations
    part = bat_optimize(Rosenbrock(), *box(4), n_iterations=15, resume=True, **kw)
    assert part.history_best.shape == (16,)
    np.testing.assert_array_equal(part.evaluations, ref.evaluations[: 16 * 6])
    full = bat_optimize(Rosenbrock(), *box(4), n_iterations=25, resume=True, **kw)  # extend
    assert full.same_as(ref)


_CHILD = """
import sys
import numpy as np
from par4_pino.optimisation import bat_optimize
from par4_pino.optimisation.testfunctions import Slow, Sphere
bat_optimize(Slow(Sphere(0.3), 0.05), -2 * np.ones(5), 2 * np.ones(5), n_bats=10,
             n_iterations=60, seed=7, checkpoint=sys.argv[1])
"""


def test_resume_after_sigkill_equals_uninterrupted(tmp_path):
    ck = tmp_path / "killed.npz"
    proc = python_child("-c", _CHILD, str(ck), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if ck.exists():  # os.replace is atomic: the file is never torn, read it freely
                iteration = read_checkpoint(ck).meta["iteration"]
                if iteration >= 3:
                    break
            time.sleep(0.005)
        assert proc.poll() is None, proc.stderr.read().decode()  # still running: a real kill
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(timeout=30) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stderr.close()
    at_kill = read_checkpoint(ck).meta["iteration"]
    assert 3 <= at_kill < 60
    kw = {"n_bats": 10, "n_iterations": 60, "seed": 7}
    # The delay is not part of the objective's fingerprint: resume with a fast twin.
    resumed = bat_optimize(Slow(Sphere(0.3), 0.0), *box(5), checkpoint=ck, resume=True, **kw)
    uninterrupted = bat_optimize(Sphere(0.3), *box(5), **kw)
    assert resumed.same_as(uninterrupted)
    assert resumed.f == uninterrupted.f
    np.testing.assert_array_equal(resumed.x, uninterrupted.x)


def test_existing_checkpoint_is_not_overwritten_without_consent(tmp_path):
    ck = tmp_path / "run.npz"
    bat_optimize(Sphere(), *box(2), n_bats=3, n_iterations=2, checkpoint=ck)
    before = ck.read_bytes()
    with pytest.raises(CheckpointError, match="already exists"):
        bat_optimize(Sphere(), *box(2), n_bats=3, n_iterations=2, checkpoint=ck, seed=1)
    assert ck.read_bytes() == before
    res = bat_optimize(
        Sphere(), *box(2), n_bats=3, n_iterations=2, checkpoint=ck, seed=1, overwrite=True
    )
    assert read_checkpoint(ck).meta["settings"]["seed"] == 1 and res.settings["seed"] == 1


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"seed": 1}, "seed"),
        ({"alpha": 0.8}, "alpha"),
        ({"acceptance": "global"}, "acceptance"),
        ({"objective": Sphere(0.5)}, "another objective"),
        ({"objective": Rosenbrock()}, "another objective"),
        ({"n_iterations": 2}, "beyond n_iterations=2"),
    ],
)
def test_resume_with_other_settings_or_objective_is_refused(tmp_path, change, match):
    ck = tmp_path / "run.npz"
    bat_optimize(Sphere(0.3), *box(3), n_bats=4, n_iterations=5, checkpoint=ck)
    before = ck.read_bytes()
    kw = {"n_bats": 4, "n_iterations": 5, "checkpoint": ck, "resume": True}
    obj = change.pop("objective", Sphere(0.3))
    with pytest.raises(CheckpointError, match=match):
        bat_optimize(obj, *box(3), **{**kw, **change})
    assert ck.read_bytes() == before


@pytest.mark.parametrize("damage", ["truncate", "garbage", "empty", "zip_no_meta"])
def test_corrupt_checkpoint_raises_and_is_untouched(tmp_path, damage):
    ck = tmp_path / "run.npz"
    bat_optimize(Sphere(), *box(3), n_bats=4, n_iterations=3, checkpoint=ck)
    data = ck.read_bytes()
    if damage == "truncate":
        ck.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        ck.write_bytes(np.random.default_rng(0).bytes(3000))
    elif damage == "empty":
        ck.write_bytes(b"")
    else:
        np.savez(ck, positions=np.zeros(3))  # a valid npz, but not a checkpoint
    before = ck.read_bytes()
    kw = {"n_bats": 4, "n_iterations": 3, "checkpoint": ck}
    with pytest.raises(CheckpointError, match=str(ck)) as info:
        bat_optimize(Sphere(), *box(3), resume=True, **kw)
    assert isinstance(info.value, Par4Error) and isinstance(info.value, ValueError)
    assert info.value.path == str(ck)
    with pytest.raises(CheckpointError, match="already exists"):  # a fresh run refuses too
        bat_optimize(Sphere(), *box(3), **kw)
    assert ck.read_bytes() == before


@pytest.mark.parametrize("edit", ["best_f", "best_x", "history_best"])
def test_a_checkpoint_whose_best_is_not_its_own_is_refused(tmp_path, edit):
    """The checkpoint holds every evaluation: a best (or history) that they do not give, as
    a hand edit would leave, is refused, and an unedited rewrite resumes."""
    ck = tmp_path / "run.npz"
    bat_optimize(Sphere(), *box(3), n_bats=4, n_iterations=3, checkpoint=ck)
    c = read_checkpoint(ck)
    write_checkpoint(ck, dict(c.arrays), c.meta)  # the same content rewritten: accepted
    kw = {"n_bats": 4, "n_iterations": 4, "checkpoint": ck, "resume": True}
    resumed = bat_optimize(Sphere(), *box(3), **kw)
    assert resumed.same_as(bat_optimize(Sphere(), *box(3), n_bats=4, n_iterations=4))
    arrays = dict(c.arrays)
    arrays[edit] = arrays[edit] * 0.5 if edit != "best_x" else arrays[edit] + 1e-9
    write_checkpoint(ck, arrays, c.meta)
    before = ck.read_bytes()
    with pytest.raises(CheckpointError, match=f"{edit if edit != 'best_x' else 'best_f'}"):
        bat_optimize(Sphere(), *box(3), **kw)
    assert ck.read_bytes() == before


def test_resume_without_file_starts_fresh(tmp_path):
    ck = tmp_path / "new.npz"
    res = bat_optimize(Sphere(), *box(2), n_bats=3, n_iterations=4, checkpoint=ck, resume=True)
    assert res.same_as(bat_optimize(Sphere(), *box(2), n_bats=3, n_iterations=4))
    assert ck.exists()


def test_resume_needs_a_path():
    with pytest.raises(OptimisationInputError, match="checkpoint path"):
        bat_optimize(Sphere(), *box(2), n_iterations=1, resume=True)
    with pytest.raises(OptimisationInputError, match="contradict"):
        bat_optimize(Sphere(), *box(2), checkpoint="x.npz", resume=True, overwrite=True)


# --------------------------------------------------------------------------- baselines


@pytest.mark.parametrize(
    "method",
    [
        random_search,
        pytest.param(nevergrad_optimize, id="nevergrad_cma"),
        differential_evolution,
    ],
)
def test_baselines_budget_bounds_reproducibility(method):
    lo, hi = np.array([-1.0, 0.0, 2.0]), np.array([1.0, 0.5, 2.1])
    spy = Spy(Sphere(center=np.array([4.0, -3.0, 2.05])))
    a = method(spy, lo, hi, 200, 4)
    b = method(Sphere(center=np.array([4.0, -3.0, 2.05])), lo, hi, 200, 4)
    c = method(Sphere(center=np.array([4.0, -3.0, 2.05])), lo, hi, 200, 5)
    assert isinstance(a, OptimisationResult)
    assert a.n_evaluations == 200 and a.evaluations.shape == (200, 3)
    assert len(spy.batches) == 10 and all(len(x) == 20 for x in spy.batches)  # batch=20
    seen = np.vstack(spy.batches)
    assert np.all(seen >= lo) and np.all(seen <= hi)
    assert a.same_as(b) and not np.array_equal(a.evaluations, c.evaluations)
    assert a.history_best.shape == (10,) and np.all(np.diff(a.history_best) <= 0)
    np.testing.assert_array_equal(a.history_evaluations, 20 * np.arange(1, 11))
    k = int(np.argmin(a.values))
    assert a.f == a.values[k] and np.array_equal(a.x, a.evaluations[k])


def test_established_baselines_beat_random_search_and_bat_is_comparable():
    budget = 20 * 51
    bat = bat_optimize(Sphere(0.3), *box(5), n_iterations=50, seed=0)
    rs = random_search(Sphere(0.3), *box(5), budget, 0)
    cma = nevergrad_optimize(Sphere(0.3), *box(5), budget, 0)
    de = differential_evolution(Sphere(0.3), *box(5), budget, 0)
    assert bat.n_evaluations == rs.n_evaluations == cma.n_evaluations == de.n_evaluations
    assert max(bat.f, cma.f, de.f) < 0.1 * rs.f


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: random_search(Sphere(), [0.0], [1.0], 0), "budget"),
        (lambda: random_search(Sphere(), [0.0], [1.0], 10, seed=-1), "seed"),
        (lambda: random_search(Sphere(), [1.0], [0.0], 10), "inverted"),
        (lambda: random_search(Sphere(), [0.0], [1.0], 10, batch=0), "batch"),
        (lambda: random_search(3, [0.0], [1.0], 10), "callable"),
        (lambda: random_search(Sphere(), [0.0], [1.0], 10, backend=1), "backend must be"),
        (
            lambda: nevergrad_optimize(Sphere(), [0.0], [1.0], 10, optimizer="NoSuchThing"),
            "unknown nevergrad optimizer",
        ),
        (lambda: differential_evolution(Sphere(), [0.0], [1.0], 10, batch=3), ">= 5"),
        (lambda: differential_evolution(Sphere(), [0.0], [1.0], 10, batch=20), "budget must"),
    ],
)
def test_baselines_bad_input(call, match):
    with pytest.raises(ValueError, match=match) as info:
        call()
    assert isinstance(info.value, OptimisationInputError) and isinstance(info.value, Par4Error)


@pytest.mark.parametrize(
    "method",
    [random_search, pytest.param(nevergrad_optimize, id="nevergrad_cma"), differential_evolution],
)
def test_baseline_progress_bar_counts_evaluations(method, capsys):
    """The bar's total is the budget in evaluations: it advances by the batch size per call."""
    method(Sphere(), *box(2), 60, 0, progress=True)  # batch 20: three calls
    out, err = capsys.readouterr()
    assert out == ""
    assert "60/60" in err and "eval" in err and "best=" in err
