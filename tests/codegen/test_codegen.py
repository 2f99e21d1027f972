"""Tests of par4_pino.codegen: compilation, cache, fallback, C export and the numpy evaluator.

Oracle: CasADi's own numeric call of the *symbolic* function (``fn(DM...)``), which shares
no code with the evaluator or the generated C.

Tolerance: compiled C and the CasADi VM perform the same operations in the same order with
the same libm, so on x86-64 (no FMA in the baseline ISA) they agree bit for bit. We allow a
relative 1e-12 (plus an absolute 1e-12 times the largest magnitude, for entries that cancel
to ~0) to cover compilers that contract a*b+c into FMAs on other platforms: each contraction
changes a result by <= 1 ulp (1.1e-16 relative) and these expression graphs are < 100
operations deep.
"""

from __future__ import annotations

import ast
import hashlib
import json
import logging
import os
import pickle
import re
import shutil
import subprocess
import sys
import textwrap
import threading
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import par4_pino.codegen as cg
from par4_pino.codegen import (
    BatchEvaluator,
    CodegenError,
    CodegenWarning,
    ExportError,
    FunctionLibrary,
    compile_functions,
    default_cache_dir,
    export_c_library,
    symbolic_library,
)
from par4_pino.codegen import build as cg_build
from par4_pino.codegen import export as cg_export
from par4_pino.errors import Par4Error
from tests.conftest import racing_children

RTOL = 1e-12  # see module docstring
LIBNAME = "cgtest"


# --------------------------------------------------------------------------- test functions


def make_functions() -> dict[str, ca.Function]:
    """A small but non-trivial set: dense 4x4 SPD matrix, vector with two inputs, matrix and
    scalar ports, sparse input and output."""
    q = ca.SX.sym("q", 4)
    A = ca.SX(4, 4)
    for i in range(4):
        for j in range(4):
            A[i, j] = ca.sin(q[i] * (j + 1)) * ca.cos(q[j] + 0.3 * i) + 0.1 * (i + j) * q[i]
    M = A.T @ A + ca.diag(1 + q**2)  # symmetric positive definite, dense
    f_M = ca.Function("M", [q], [M], ["q"], ["M"])

    x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
    xdot = ca.vertcat(
        ca.sin(x[0]) * u[0] + x[1] ** 2,
        ca.exp(-x[2]) * u[1] - ca.atan2(x[1], 1 + x[0] ** 2),
        x[0] * x[1] * x[2] + ca.cos(u[0] + u[1]),
    )
    f_vel = ca.Function("vel", [x, u], [xdot, ca.sumsqr(xdot)], ["x", "u"], ["xdot", "energy"])

    P, w = ca.SX.sym("P", 2, 3), ca.SX.sym("w")
    f_mat = ca.Function(
        "mat",
        [P, w, x],
        [P.T * ca.tanh(w), P @ x, ca.trace(P @ P.T) * w, P[0, :]],
        ["P", "w", "x"],
        ["PtW", "Px", "s", "row"],
    )

    D = ca.SX.sym("D", ca.Sparsity.diag(3))
    f_sp = ca.Function(
        "sp", [D, x], [ca.diag(ca.sin(x)) @ D, ca.sum1(ca.sum2(D))], ["D", "x"], ["SD", "t"]
    )
    return {"M": f_M, "vel": f_vel, "mat": f_mat, "sp": f_sp}


FUNCS = make_functions()


def random_sample(fn: ca.Function, rng: np.random.Generator, n: int | None = None) -> list:
    """Random numpy arguments for fn following the evaluator's shape convention."""
    args = []
    for i in range(fn.n_in()):
        r, c = fn.size_in(i)
        shape = () if (r, c) == (1, 1) else (r,) if c == 1 else (r, c)
        if n is not None:
            shape = (n, *shape)
        a = rng.uniform(-2, 2, size=shape)
        sp = fn.sparsity_in(i)
        if not sp.is_dense():  # zero the entries outside the sparsity pattern
            mask = np.array(ca.DM(sp, 1)).astype(bool)
            a = a * mask
        args.append(a)
    return args


def oracle(fn: ca.Function, args: list) -> list[np.ndarray]:
    """CasADi's numeric call of fn on one sample, reshaped to the evaluator's convention."""
    dm = [ca.DM(np.atleast_1d(a)) if np.ndim(a) < 2 else ca.DM(a) for a in args]
    res = fn.call(dm)
    out = []
    for i, r in enumerate(res):
        a = np.array(ca.densify(r))
        rr, cc = fn.size_out(i)
        out.append(a.reshape(()) if (rr, cc) == (1, 1) else a[:, 0] if cc == 1 else a)
    return out


def assert_close(actual, expected) -> None:
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.shape == expected.shape
    scale = max(1.0, float(np.max(np.abs(expected), initial=0.0)))
    np.testing.assert_allclose(actual, expected, rtol=RTOL, atol=RTOL * scale)


def as_tuple(out) -> tuple:
    return out if isinstance(out, tuple) else (out,)


def reset_warning(monkeypatch) -> None:
    monkeypatch.setattr(cg_build, "_fallback_warned", False)


# --------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def cache_root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("codegen-cache")


@pytest.fixture(scope="module")
def lib(cache_root) -> FunctionLibrary:
    lib = compile_functions(FUNCS, name=LIBNAME, cache_dir=cache_root)
    assert lib.compiled, "a C compiler is required for these tests"
    return lib


@pytest.fixture(scope="module")
def sym() -> FunctionLibrary:
    return symbolic_library(FUNCS, LIBNAME)


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch):
    for var in ("PAR4_NO_COMPILE", "PAR4_CACHE_DIR"):
        monkeypatch.delenv(var, raising=False)


# --------------------------------------------------------------------------- values


@pytest.mark.parametrize("fname", sorted(FUNCS))
def test_compiled_and_symbolic_match_oracle_single(lib, sym, fname):
    rng = np.random.default_rng(10)
    for _ in range(5):
        args = random_sample(FUNCS[fname], rng)
        expected = oracle(FUNCS[fname], args)
        for library in (lib, sym):
            got = as_tuple(library.evaluator(fname)(*args))
            assert len(got) == len(expected)
            for g, e in zip(got, expected, strict=True):
                assert_close(g, e)


@pytest.mark.parametrize("n", [1, 7, 63, 64, 65, 5000])
@pytest.mark.parametrize("fname", sorted(FUNCS))
def test_batch_matches_oracle(lib, sym, fname, n):
    # N around BLOCK_SIZE exercises the block kernels, the remainder map and both together.
    assert cg.BLOCK_SIZE == 64
    fn = FUNCS[fname]
    rng = np.random.default_rng(n)
    args = random_sample(fn, rng, n)
    compiled = as_tuple(lib.evaluator(fname)(*args))
    symbolic = as_tuple(sym.evaluator(fname)(*args))
    for c, s in zip(compiled, symbolic, strict=True):
        assert c.shape[0] == n
        assert_close(c, s)
    for k in sorted({0, n // 2, n - 1}):  # spot checks against the independent oracle
        expected = oracle(fn, [a[k] for a in args])
        for c, e in zip(compiled, expected, strict=True):
            assert_close(c[k], e)


def test_interface_indistinguishable(lib, sym):
    assert lib.compiled and not sym.compiled
    assert lib.path is not None and lib.path.is_file() and sym.path is None
    assert sorted(lib.functions) == sorted(sym.functions) == sorted(FUNCS)
    assert lib.names == sym.names
    for name in FUNCS:
        a, b = lib[name], sym[name]
        assert a.name() == b.name() == name
        assert (a.n_in(), a.n_out()) == (b.n_in(), b.n_out())
        assert a.name_in() == b.name_in() and a.name_out() == b.name_out()
        for i in range(a.n_in()):
            assert a.size_in(i) == b.size_in(i)
            assert a.sparsity_in(i) == b.sparsity_in(i)
        for i in range(a.n_out()):
            assert a.size_out(i) == b.size_out(i)
            assert a.sparsity_out(i) == b.sparsity_out(i)
        ea, eb = lib.evaluator(name), sym.evaluator(name)
        assert ea.input_shapes == eb.input_shapes
        assert ea.output_shapes == eb.output_shapes


def test_library_access(lib):
    assert lib.M is lib["M"] is lib.functions["M"]
    assert "vel" in lib and "nope" not in lib and len(lib) == 4
    assert sorted(lib) == sorted(FUNCS)
    with pytest.raises(AttributeError, match="nope"):
        _ = lib.nope
    with pytest.raises(KeyError, match="nope"):
        lib["nope"]
    assert lib.evaluator("M") is lib.evaluator("M")
    assert len(lib.key) == 64 and lib.key in lib.path.name
    assert "compiled" in repr(lib)


def test_symbolic_library_holds_the_originals(sym):
    for name, fn in FUNCS.items():
        assert sym[name] is fn
    assert len(sym.key) == 64 and sym.blocks == {} and sym.block_size == 0


# --------------------------------------------------------------------------- evaluator


def test_shape_convention(lib):
    rng = np.random.default_rng(3)
    ev = lib.evaluator("mat")
    P1, w1, x1 = random_sample(FUNCS["mat"], rng)
    PtW, Px, s, row = ev(P1, w1, x1)
    assert PtW.shape == (3, 2) and Px.shape == (2,) and s.shape == () and row.shape == (1, 3)
    assert isinstance(s, np.floating)
    PN, wN, xN = random_sample(FUNCS["mat"], rng, 5)
    PtW, Px, s, row = ev(PN, wN, xN)
    assert PtW.shape == (5, 3, 2) and Px.shape == (5, 2) and s.shape == (5,)
    assert row.shape == (5, 1, 3)
    assert ev.input_shapes == {"P": (2, 3), "w": (), "x": (3,)}
    assert ev.output_shapes == {"PtW": (3, 2), "Px": (2,), "s": (), "row": (1, 3)}


def test_single_results_are_fresh_arrays(lib):
    ev = lib.evaluator("M")
    a = ev(np.zeros(4))
    b = ev(np.ones(4))
    assert not np.shares_memory(a, b) and not np.shares_memory(a, ev._res_block)
    xdot, energy = lib.evaluator("vel")(np.zeros(3), np.ones(2))
    xdot[:] = 7.0  # results are the caller's: writing one leaves the next call alone
    assert_close(lib.evaluator("vel")(np.zeros(3), np.ones(2))[1], energy)
    assert_close(a, oracle(FUNCS["M"], [np.zeros(4)])[0])


def test_broadcast_single_argument_to_batch(lib):
    rng = np.random.default_rng(4)
    X = rng.uniform(-1, 1, (6, 3))
    u = np.array([0.3, -0.7])
    xdot, energy = lib.evaluator("vel")(X, u)
    for k in range(6):
        e = oracle(FUNCS["vel"], [X[k], u])
        assert_close(xdot[k], e[0])
        assert_close(energy[k], e[1])


def test_keyword_arguments_and_call_dict(lib):
    ev = lib.evaluator("vel")
    x, u = np.array([0.1, 0.2, 0.3]), np.array([1.0, -1.0])
    by_pos = ev(x, u)
    by_kw = ev(u=u, x=x)
    mixed = ev(x, u=u)
    for a, b, c in zip(by_pos, by_kw, mixed, strict=True):
        assert_close(a, b)
        assert_close(a, c)
    d = ev.call_dict(x, u)
    assert list(d) == ["xdot", "energy"]
    assert_close(d["energy"], by_pos[1])


def test_non_float_inputs_are_converted(lib):
    ev = lib.evaluator("vel")
    assert_close(ev([1, 2, 3], [0, 1])[0], ev(np.array([1.0, 2, 3]), np.array([0.0, 1]))[0])
    X = np.asfortranarray(np.arange(12.0).reshape(4, 3) / 10)  # non-C-contiguous batch
    assert_close(ev(X, np.zeros(2))[0], ev(np.ascontiguousarray(X), np.zeros(2))[0])


def test_empty_batch(lib):
    xdot, energy = lib.evaluator("vel")(np.zeros((0, 3)), np.zeros((0, 2)))
    assert xdot.shape == (0, 3) and energy.shape == (0,)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_input_names_argument(lib, bad):
    x = np.array([0.1, bad, 0.3])
    with pytest.raises(ValueError, match=r"'x'.*not finite"):
        lib.evaluator("vel")(x, np.zeros(2))
    U = np.zeros((5, 2))
    U[3, 1] = bad
    with pytest.raises(ValueError, match=r"'u'.*not finite.*\(3, 1\)"):
        lib.evaluator("vel")(np.zeros((5, 3)), U)


def test_huge_finite_values_are_accepted(lib):
    # The fast finiteness test squares the entries; 1e200**2 overflows but 1e200 is finite.
    SD, t = lib.evaluator("sp")(np.diag([1e200] * 3), np.zeros(3))
    assert t == 3e200 and not SD.any()


@pytest.mark.parametrize(
    ("args", "pattern"),
    [
        ((np.zeros(4), np.zeros(2)), r"'x' has shape \(4,\), expected \(3,\)"),
        ((np.zeros(3), np.zeros((2, 1))), r"'u' has shape \(2, 1\), expected \(2,\) .*\(N, 2\)"),
        ((np.zeros((5, 3)), np.zeros((4, 2))), r"inconsistent batch sizes.*'x': N=5.*'u': N=4"),
        ((np.zeros(3), np.array([1 + 2j, 0])), r"'u' must be real"),
        ((np.zeros(3), np.array(["a", "b"])), r"'u' must be real"),
        ((np.zeros(3), [[1.0], [2.0, 3.0]]), r"'u' cannot be converted"),
    ],
)
def test_bad_inputs_raise_value_error_naming_argument(lib, args, pattern):
    with pytest.raises(ValueError, match=pattern):
        lib.evaluator("vel")(*args)


def test_matrix_and_scalar_shape_errors(lib):
    ev = lib.evaluator("mat")
    with pytest.raises(ValueError, match=r"'P' has shape \(3, 2\), expected \(2, 3\)"):
        ev(np.zeros((3, 2)), 0.0, np.zeros(3))
    with pytest.raises(ValueError, match=r"'w' has shape \(1, 1\), expected \(\) .*\(N,\)"):
        ev(np.zeros((2, 3)), np.zeros((1, 1)), np.zeros(3))


def test_sparse_input_outside_pattern_rejected(lib):
    D = np.eye(3)
    D[0, 2] = 1.0
    with pytest.raises(ValueError, match=r"'D' has nonzero entries outside"):
        lib.evaluator("sp")(D, np.zeros(3))


def test_call_signature_errors(lib):
    ev = lib.evaluator("vel")
    with pytest.raises(TypeError, match="missing"):
        ev(np.zeros(3))
    with pytest.raises(TypeError, match="unknown argument 'y'"):
        ev(np.zeros(3), y=np.zeros(2))
    with pytest.raises(TypeError, match="twice"):
        ev(np.zeros(3), np.zeros(2), x=np.zeros(3))
    with pytest.raises(TypeError, match="takes 2 arguments"):
        ev(np.zeros(3), np.zeros(2), np.zeros(2))
    with pytest.raises(TypeError):
        BatchEvaluator("not a function")


def test_block_validation():
    f = FUNCS["vel"]
    with pytest.raises(ValueError, match="not 'vel' mapped over 8"):
        BatchEvaluator(f, block=f.map(4, "serial"), block_size=8)
    with pytest.raises(ValueError, match="block_size given without block"):
        BatchEvaluator(f, block_size=8)
    with pytest.raises(ValueError, match="positive"):
        BatchEvaluator(f, block=f.map(4, "serial"))
    ev = BatchEvaluator(f, block=f.map(4, "serial"), block_size=4)  # a symbolic block works
    X = np.random.default_rng(0).uniform(-1, 1, (10, 3))
    assert_close(ev(X, np.ones(2))[0], BatchEvaluator(f)(X, np.ones(2))[0])


def test_evaluator_is_thread_safe(lib):
    ev = lib.evaluator("M")
    rng = np.random.default_rng(5)
    qs = rng.uniform(-2, 2, (64, 4))
    expected = ev(qs)

    def work(k: int):
        return [ev(qs[(k + j) % 64]) for j in range(64)]

    with ThreadPoolExecutor(4) as pool:
        results = list(pool.map(work, range(4)))
    for k, res in enumerate(results):
        for j, m in enumerate(res):
            assert_close(m, expected[(k + j) % 64])


def test_evaluators_and_libraries_pickle(lib, sym):
    q = np.array([0.1, -0.2, 0.3, 0.4])
    for library in (lib, sym):
        ev = pickle.loads(pickle.dumps(library.evaluator("M")))
        assert_close(ev(q), library.evaluator("M")(q))
        again = pickle.loads(pickle.dumps(library))
        assert again.compiled == library.compiled and again.names == library.names
        assert_close(again.evaluator("M")(q), library.evaluator("M")(q))


# --------------------------------------------------------------------------- cache


def _artefacts(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


def test_cache_hit_does_not_invoke_compiler(lib, cache_root, monkeypatch):
    mtime = lib.path.stat().st_mtime_ns

    def no_build(*args, **kwargs):
        raise AssertionError("the compiler must not run on a cache hit")

    monkeypatch.setattr(cg_build, "_build", no_build)
    again = compile_functions(FUNCS, name=LIBNAME, cache_dir=cache_root)
    assert again.compiled and again.path == lib.path and again.key == lib.key
    assert lib.path.stat().st_mtime_ns == mtime
    meta = json.loads(lib.path.with_suffix(".json").read_text())
    assert meta["key"] == lib.key
    assert meta["so_sha256"] == hashlib.sha256(lib.path.read_bytes()).hexdigest()


def test_cache_dir_from_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("PAR4_CACHE_DIR", str(tmp_path / "envcache"))
    assert default_cache_dir() == tmp_path / "envcache"
    small = {"vel": FUNCS["vel"]}
    got = compile_functions(small, name="envlib")
    assert got.compiled and got.path.parent == tmp_path / "envcache"
    monkeypatch.delenv("PAR4_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert default_cache_dir() == tmp_path / "xdg" / "par4_pino" / "codegen"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert default_cache_dir() == tmp_path / "home" / ".cache" / "par4_pino" / "codegen"


REBUILD_FUNCS = {"M": FUNCS["M"]}  # one function keeps the rebuilds quick


@pytest.fixture(scope="module")
def seed(tmp_path_factory) -> FunctionLibrary:
    """A valid artefact that the corruption tests copy into their own cache directories."""
    return compile_functions(
        REBUILD_FUNCS, name="rebuild", cache_dir=tmp_path_factory.mktemp("seed")
    )


def _check_rebuilt(directory: Path, seed: FunctionLibrary, caplog, corrupt, preload=False):
    """Copy the seed artefact, corrupt it with ``corrupt(path)``, check it is rebuilt.

    With ``preload`` the artefact is loaded in this process before it is corrupted, as in a
    long-running process; dlopen() then keeps serving the first mapping under that path
    name, so the rebuilt file is also checked from a fresh path.
    """
    directory.mkdir()
    for f in seed.path.parent.iterdir():
        shutil.copy(f, directory / f.name)
    path = directory / seed.path.name
    if preload:
        assert compile_functions(REBUILD_FUNCS, name="rebuild", cache_dir=directory).compiled
    corrupt(path)
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="par4_pino.codegen"):
        again = compile_functions(REBUILD_FUNCS, name="rebuild", cache_dir=directory)
    assert any("rebuilding" in r.getMessage() for r in caplog.records), caplog.text
    assert again.compiled and again.path == path
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["so_sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    q = np.array([0.3, -0.1, 0.7, 1.1])
    assert_close(again.evaluator("M")(q), oracle(FUNCS["M"], [q])[0])
    if preload:
        fresh = directory.parent / f"check-{directory.name}.so"
        shutil.copy(path, fresh)
        assert_close(BatchEvaluator(ca.external("M", str(fresh)))(q), oracle(FUNCS["M"], [q])[0])
    assert _artefacts(directory) == sorted([path.name, path.stem + ".json", path.stem + ".lock"])


def _replace_bytes(path: Path, data: bytes) -> None:
    # Unlink first: the library is mmapped by this process, and truncating or rewriting the
    # same inode would make the mapped pages vanish (SIGBUS). A new inode is what a crash or
    # a careless copy leaves behind anyway.
    path.unlink()
    path.write_bytes(data)


def test_truncated_artefact_is_rebuilt(tmp_path, seed, caplog):
    def truncate(p: Path) -> None:
        _replace_bytes(p, p.read_bytes()[: p.stat().st_size // 3])

    _check_rebuilt(tmp_path / "pre", seed, caplog, truncate, preload=True)
    _check_rebuilt(tmp_path / "cold", seed, caplog, truncate)


def test_corrupt_artefact_is_rebuilt(tmp_path, seed, caplog):
    def flip(p: Path) -> None:
        data = bytearray(p.read_bytes())
        for i in range(len(data) // 2, len(data) // 2 + 64):
            data[i] ^= 0xFF
        _replace_bytes(p, bytes(data))

    _check_rebuilt(tmp_path / "c", seed, caplog, flip)


def test_missing_or_corrupt_sidecar_is_rebuilt(tmp_path, seed, caplog):
    _check_rebuilt(tmp_path / "a", seed, caplog, lambda p: p.with_suffix(".json").unlink())
    _check_rebuilt(
        tmp_path / "b", seed, caplog, lambda p: p.with_suffix(".json").write_text("{not json")
    )


def test_stale_key_is_rebuilt(tmp_path, seed, caplog):
    def stale(p: Path) -> None:
        meta_path = p.with_suffix(".json")
        meta = json.loads(meta_path.read_text())
        meta["key"] = "0" * 64
        meta_path.write_text(json.dumps(meta))

    _check_rebuilt(tmp_path / "c", seed, caplog, stale)


def test_unloadable_artefact_with_valid_checksum_is_rebuilt(tmp_path, seed, caplog):
    def garbage(p: Path) -> None:  # not an ELF file, but the sidecar agrees with it
        data = b"definitely not a shared library\n" * 100
        _replace_bytes(p, data)
        meta_path = p.with_suffix(".json")
        meta = json.loads(meta_path.read_text())
        meta["so_sha256"] = hashlib.sha256(data).hexdigest()
        meta_path.write_text(json.dumps(meta))

    _check_rebuilt(tmp_path / "c", seed, caplog, garbage)
    assert "casadi.external failed" in caplog.text


def test_large_functions_get_no_block_kernel(tmp_path):
    X = ca.MX.sym("X", 80, 60)  # 4800 input nonzeros > BLOCK_MAX_IO; MX keeps the C small
    assert X.nnz() > cg.BLOCK_MAX_IO
    big = ca.Function("big", [X], [ca.sum2(X) * 2], ["X"], ["s"])
    funcs = {"big": big, "vel": FUNCS["vel"]}
    got = compile_functions(funcs, name="bigio", cache_dir=tmp_path)
    assert got.compiled and sorted(got.blocks) == ["vel"]
    Xs = np.random.default_rng(6).uniform(-1, 1, (70, 80, 60))
    assert_close(got.evaluator("big")(Xs), 2 * Xs.sum(axis=2))


def test_different_flags_give_a_different_artefact(lib, cache_root):
    other = compile_functions(FUNCS, name=LIBNAME, cache_dir=cache_root, flags=("-O1",))
    assert other.compiled and other.key != lib.key and other.path != lib.path
    assert lib.path.is_file() and other.path.is_file()
    meta = json.loads(other.path.with_suffix(".json").read_text())
    assert meta["flags"] == ["-O1"]
    q = np.array([0.5, 0.4, -0.3, 0.2])
    assert_close(other.evaluator("M")(q), lib.evaluator("M")(q))


def test_different_functions_give_a_different_key(lib, cache_root):
    changed = dict(FUNCS)
    x = ca.SX.sym("x", 3)
    u = ca.SX.sym("u", 2)
    changed["vel"] = ca.Function(
        "vel", [x, u], [x * 2, ca.sumsqr(u)], ["x", "u"], ["xdot", "energy"]
    )
    other = symbolic_library(changed, LIBNAME)
    assert other.key != symbolic_library(FUNCS, LIBNAME).key


_CHILD = textwrap.dedent(
    """
    import json, logging, os, sys, time
    logging.basicConfig(level=logging.DEBUG, stream=sys.stderr, format="%(message)s")
    import casadi
    from par4_pino.codegen import compile_functions
    src, cache, me, other = sys.argv[1:5]
    funcs = {k: casadi.Function.deserialize(v) for k, v in json.load(open(src)).items()}
    open(os.path.join(os.path.dirname(src), me), "w").close()
    while not os.path.exists(os.path.join(os.path.dirname(src), other)):  # start together
        time.sleep(0.001)
    lib = compile_functions(funcs, name="concurrent", cache_dir=cache)
    print(json.dumps({"compiled": lib.compiled, "path": str(lib.path),
                      "M": lib.evaluator("M")([0.1, 0.2, 0.3, 0.4]).tolist()}))
    """
)


def test_concurrent_builds_from_two_processes(tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    cache = tmp_path / "cache"  # fresh, does not exist yet
    src = work / "funcs.json"
    src.write_text(json.dumps({k: f.serialize() for k, f in FUNCS.items()}))
    procs = racing_children(_CHILD, str(src), str(cache), names=("ready-a", "ready-b"))
    outputs = [p.communicate(timeout=120) for p in procs]
    for p, (_out, err) in zip(procs, outputs, strict=True):
        assert p.returncode == 0, err
    results = [json.loads(out) for out, _ in outputs]
    assert all(r["compiled"] for r in results)
    assert results[0]["path"] == results[1]["path"]
    logs = "".join(err for _, err in outputs)
    assert logs.count("compiling 'concurrent'") == 1, logs  # one built, the other reused
    expected = oracle(FUNCS["M"], [np.array([0.1, 0.2, 0.3, 0.4])])[0]
    for r in results:
        assert_close(np.array(r["M"]), expected)
    path = Path(results[0]["path"])
    assert _artefacts(cache) == sorted([path.name, path.stem + ".json", path.stem + ".lock"])
    # The artefact built by other processes is a cache hit here: the key is stable.
    monkeypatch.setattr(cg_build, "_build", lambda *a, **k: pytest.fail("rebuilt"))
    assert compile_functions(FUNCS, name="concurrent", cache_dir=cache).path == path


def test_concurrent_builds_from_threads(tmp_path):
    funcs = {"vel": FUNCS["vel"]}
    barrier = threading.Barrier(3)

    def build(_):
        barrier.wait()
        return compile_functions(funcs, name="threads", cache_dir=tmp_path)

    with ThreadPoolExecutor(3) as pool:
        libs = list(pool.map(build, range(3)))
    assert all(x.compiled for x in libs) and len({x.path for x in libs}) == 1
    assert len(_artefacts(tmp_path)) == 3


# --------------------------------------------------------------------------- fallbacks


def _check_fallback(reason_pattern: str, call) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        first = call()
        second = call()
    ours = [w for w in caught if issubclass(w.category, CodegenWarning)]
    assert len(ours) == 1, [str(w.message) for w in caught]
    assert ours[0].filename == __file__  # points at the caller
    assert re.search(reason_pattern, str(ours[0].message)), str(ours[0].message)
    for got in (first, second):
        assert not got.compiled and got.path is None
        q = np.array([0.1, 0.2, 0.3, 0.4])
        assert_close(got.evaluator("M")(q), oracle(FUNCS["M"], [q])[0])


def test_missing_compiler_falls_back_with_one_warning(tmp_path, monkeypatch):
    reset_warning(monkeypatch)
    monkeypatch.setenv("CC", str(tmp_path / "no" / "such-cc"))
    _check_fallback(
        r"such-cc.*not found", lambda: compile_functions(FUNCS, name=LIBNAME, cache_dir=tmp_path)
    )
    assert not any(tmp_path.iterdir())


def test_no_compiler_on_path_falls_back(tmp_path, monkeypatch):
    reset_warning(monkeypatch)
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path / "empty-bin"))
    _check_fallback(
        r"no C compiler found", lambda: compile_functions(FUNCS, name=LIBNAME, cache_dir=tmp_path)
    )


def test_par4_no_compile_forces_fallback(lib, cache_root, monkeypatch):
    reset_warning(monkeypatch)
    monkeypatch.setenv("PAR4_NO_COMPILE", "1")  # even though a valid artefact is cached
    _check_fallback(
        r"PAR4_NO_COMPILE",
        lambda: compile_functions(FUNCS, name=LIBNAME, cache_dir=cache_root),
    )
    monkeypatch.setenv("PAR4_NO_COMPILE", "0")
    assert compile_functions(FUNCS, name=LIBNAME, cache_dir=cache_root).compiled


def test_compiler_vanishing_before_compile_falls_back(tmp_path, monkeypatch):
    reset_warning(monkeypatch)
    fake = tmp_path / "vanishing-cc"  # answers --version, then deletes itself
    fake.write_text('#!/bin/sh\necho "vanishing-cc 1.0"\nrm -f "$0"\n')
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = compile_functions(FUNCS, name=LIBNAME, cache_dir=tmp_path / "c")
    ours = [w for w in caught if issubclass(w.category, CodegenWarning)]
    assert len(ours) == 1 and "cannot be run" in str(ours[0].message)
    assert not got.compiled
    assert [p.suffix for p in (tmp_path / "c").iterdir()] == [".lock"]  # no temp files


def test_unusable_cache_dir_falls_back(tmp_path, monkeypatch):
    reset_warning(monkeypatch)
    blocker = tmp_path / "file"
    blocker.write_text("")
    _check_fallback(
        r"cache directory .*unusable",
        lambda: compile_functions(FUNCS, name=LIBNAME, cache_dir=blocker / "sub"),
    )


def test_failing_compiler_raises_with_stderr(tmp_path, monkeypatch):
    fake = tmp_path / "fakecc"
    fake.write_text("#!/bin/sh\necho 'fakecc: error: this code is broken' >&2\nexit 3\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    with pytest.raises(CodegenError, match="this code is broken") as info:
        compile_functions(FUNCS, name=LIBNAME, cache_dir=tmp_path / "c")
    err = info.value
    assert isinstance(err, Par4Error) and isinstance(err, RuntimeError)
    assert err.returncode == 3 and "this code is broken" in err.stderr
    assert err.command[0] == str(fake)
    assert [p.suffix for p in (tmp_path / "c").iterdir()] == [".lock"]  # no temp files


def test_bin_false_compiler_raises(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "/bin/false")
    with pytest.raises(CodegenError, match="exit status 1") as info:
        compile_functions(FUNCS, name=LIBNAME, cache_dir=tmp_path)
    assert info.value.stderr is not None and info.value.command[0] == "/bin/false"


def test_compiler_writing_nothing_raises(tmp_path):
    with pytest.raises(CodegenError, match="wrote no shared library"):
        compile_functions(FUNCS, name=LIBNAME, cache_dir=tmp_path, compiler="/bin/true")


def test_real_compiler_rejecting_flags_raises_with_stderr(tmp_path):
    with pytest.raises(CodegenError) as info:
        compile_functions(FUNCS, name=LIBNAME, cache_dir=tmp_path, flags=("-fno-such-flag-xyz",))
    assert "no-such-flag-xyz" in info.value.stderr


class _Doubler(ca.Callback):
    """A Python callback: CasADi evaluates it but cannot generate C code for it."""

    def __init__(self):
        ca.Callback.__init__(self)
        self.construct("doubler", {})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def eval(self, arg):
        return [arg[0] * 2]


def test_code_the_compiler_rejects_raises_with_stderr(tmp_path):
    # CasADi warns and emits C that references the callback's missing code; gcc fails on it.
    cb = _Doubler()
    x = ca.MX.sym("x")
    f = ca.Function("viacb", [x], [cb(x) * 3], ["x"], ["y"])
    with pytest.raises(CodegenError, match="compiling library 'cblib' failed") as info:
        compile_functions({"viacb": f}, name="cblib", cache_dir=tmp_path)
    assert info.value.returncode != 0 and "error" in info.value.stderr.lower()
    assert symbolic_library({"viacb": f}, "cblib").evaluator("viacb")(2.0) == 12.0


def test_generation_failure_raises_codegen_error(tmp_path, monkeypatch):
    class Broken:
        def __init__(self, *args):
            pass

        def add(self, fn):
            raise RuntimeError("cannot generate this")

    monkeypatch.setattr(ca, "CodeGenerator", Broken)
    with pytest.raises(CodegenError, match="could not generate C code.*cannot generate this"):
        compile_functions({"vel": FUNCS["vel"]}, name="broken", cache_dir=tmp_path)
    with pytest.raises(CodegenError, match="cannot generate this"):
        export_c_library({"vel": FUNCS["vel"]}, tmp_path / "out", name="broken")
    assert not any((tmp_path / "out").iterdir())


def test_argument_validation(tmp_path):
    with pytest.raises(ValueError, match="not valid"):
        compile_functions(FUNCS, name="bad-name", cache_dir=tmp_path)
    with pytest.raises(ValueError, match="key must equal"):
        compile_functions({"other": FUNCS["M"]}, name=LIBNAME, cache_dir=tmp_path)
    with pytest.raises(ValueError, match="non-empty"):
        compile_functions({}, name=LIBNAME, cache_dir=tmp_path)
    with pytest.raises(TypeError, match="not casadi.Function"):
        symbolic_library({"M": "M"}, LIBNAME)
    with pytest.raises(TypeError, match="sequence of strings"):
        compile_functions(FUNCS, name=LIBNAME, cache_dir=tmp_path, flags="-O2")
    x = ca.SX.sym("x")
    clash = {"f": ca.Function("f", [x], [x]), "f_par4blk64": ca.Function("f_par4blk64", [x], [x])}
    with pytest.raises(ValueError, match="reserved"):
        compile_functions(clash, name=LIBNAME, cache_dir=tmp_path)


# --------------------------------------------------------------------------- C export


_C_MAIN = r"""
#include <stdio.h>
#include <stdlib.h>
#include "NAME.h"

/* nonzeros of a pattern: {nrow, ncol, 1} is dense, else compressed column storage */
static casadi_int nnz_of(const casadi_int* sp) {
  return sp[2] == 1 ? sp[0] * sp[1] : sp[2 + sp[1]];
}

/* Evaluate F on the inputs IN (an array of pointers) and print every output's nonzeros. */
#define RUN(F, IN)                                                              \
  do {                                                                          \
    casadi_int sz_arg, sz_res, sz_iw, sz_w, i, k;                               \
    F##_work(&sz_arg, &sz_res, &sz_iw, &sz_w);                                  \
    const casadi_real** arg = calloc(sz_arg + 1, sizeof(casadi_real*));         \
    casadi_real** res = calloc(sz_res + 1, sizeof(casadi_real*));               \
    casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw + 1));                  \
    casadi_real* w = malloc(sizeof(casadi_real) * (sz_w + 1));                  \
    for (i = 0; i < F##_n_in(); i++) arg[i] = (IN)[i];                          \
    for (i = 0; i < F##_n_out(); i++) {                                         \
      const casadi_int* sp = F##_sparsity_out(i);                               \
      res[i] = malloc(sizeof(casadi_real) * (nnz_of(sp) + 1));                     \
    }                                                                           \
    F##_incref();                                                               \
    int mem = F##_checkout();                                                   \
    int flag = F(arg, res, iw, w, mem);                                         \
    F##_release(mem);                                                           \
    F##_decref();                                                               \
    for (i = 0; i < F##_n_out(); i++) {                                         \
      const casadi_int* sp = F##_sparsity_out(i);                               \
      printf("%s %d %d", #F, flag, (int)i);                                     \
      for (k = 0; k < nnz_of(sp); k++) printf(" %.17g", res[i][k]);                \
      printf("\n");                                                             \
      free(res[i]);                                                             \
    }                                                                           \
    free(arg); free(res); free(iw); free(w);                                    \
  } while (0)

int main(void) {
  const casadi_real q[4] = {0.3, -1.2, 0.7, 2.1};
  const casadi_real x[3] = {0.5, -0.25, 1.5}, u[2] = {-0.75, 1.25};
  const casadi_real P[6] = {0.1, 0.2, 0.3, 0.4, 0.5, 0.6};  /* column-major 2x3 */
  const casadi_real wv[1] = {0.9};
  const casadi_real* in_M[1] = {q};
  const casadi_real* in_vel[2] = {x, u};
  const casadi_real* in_mat[3] = {P, wv, x};
  const casadi_real Dnz[3] = {2.0, -3.0, 0.5};  /* nonzeros of the diagonal input */
  const casadi_real* in_sp[2] = {Dnz, x};
  RUN(NAME_M, in_M);
  RUN(NAME_vel, in_vel);
  RUN(NAME_mat, in_mat);
  RUN(NAME_sp, in_sp);
  {  /* NULL input = zeros, NULL output = skipped */
    casadi_real energy = -1.0, w[NAME_vel_SZ_W + 1];
    casadi_int iw[NAME_vel_SZ_IW + 1];
    const casadi_real* arg[NAME_vel_SZ_ARG] = {x, NULL};
    casadi_real* res[NAME_vel_SZ_RES] = {NULL, &energy};
    int flag = NAME_vel(arg, res, iw, w, 0);
    printf("null %d 0 %.17g\n", flag, energy);
  }
  return 0;
}
"""


def _python_nonzeros() -> dict[tuple[str, int], np.ndarray]:
    q = [0.3, -1.2, 0.7, 2.1]
    x, u = [0.5, -0.25, 1.5], [-0.75, 1.25]
    P = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]).reshape(3, 2).T  # from column-major
    D = ca.DM(ca.Sparsity.diag(3), [2.0, -3.0, 0.5])
    calls = {"M": [q], "vel": [x, u], "mat": [P, 0.9, x], "sp": [D, x]}
    out = {("null", 0): np.array(FUNCS["vel"](ca.DM(x), ca.DM.zeros(2))[1].nonzeros())}
    for name, args in calls.items():
        res = FUNCS[name].call([ca.DM(a) for a in args])
        for i, r in enumerate(res):
            out[(name, i)] = np.array(r.nonzeros())
    return out


def _parse(stdout: str, prefix: str = "") -> dict[tuple[str, int], np.ndarray]:
    out = {}
    for line in stdout.strip().splitlines():
        label, flag, i, *vals = line.split()
        assert flag == "0"
        out[(label.removeprefix(prefix), int(i))] = np.array([float(v) for v in vals])
    return out


def test_export_c_library_builds_and_runs_without_python(tmp_path):
    outdir = tmp_path / "clib"
    assert export_c_library(FUNCS, outdir, name="par4demo") == outdir
    expected_files = ["Makefile", "README.txt", "build.sh", "par4demo.c", "par4demo.h"]
    assert _artefacts(outdir) == expected_files
    readme = (outdir / "README.txt").read_text()
    assert "F_work" in readme and "par4demo_M: (q[4x1, dense]) -> (M[4x4, dense])" in readme
    assert "begin main.c" not in readme  # no model example for a foreign function set
    assert os.access(outdir / "build.sh", os.X_OK)
    env = {**os.environ, "CC": "gcc"}
    subprocess.run(["sh", "build.sh"], cwd=outdir, env=env, check=True, capture_output=True)
    assert (outdir / "libpar4demo.so").is_file() and (outdir / "libpar4demo.a").is_file()

    main = tmp_path / "main.c"
    main.write_text(_C_MAIN.replace("NAME", "par4demo"))
    static, shared = tmp_path / "main_static", tmp_path / "main_shared"
    inc = f"-I{outdir}"
    subprocess.run(
        ["gcc", "-O2", inc, str(main), str(outdir / "libpar4demo.a"), "-lm", "-o", str(static)],
        check=True,
        capture_output=True,
    )
    subprocess.run(
        [
            "gcc",
            "-O2",
            inc,
            str(main),
            f"-L{outdir}",
            "-lpar4demo",
            f"-Wl,-rpath,{outdir}",
            "-lm",
            "-o",
            str(shared),
        ],
        check=True,
        capture_output=True,
    )
    expected = _python_nonzeros()
    clean_env = {"PATH": "/usr/bin:/bin"}  # no Python, no CasADi involved
    for exe in (static, shared):
        proc = subprocess.run([str(exe)], capture_output=True, text=True, check=True, env=clean_env)
        got = _parse(proc.stdout, "par4demo_")
        assert sorted(got) == sorted(expected)
        for k, v in expected.items():
            assert_close(got[k], v)  # %.17g round-trips doubles exactly


def _build(outdir: Path) -> None:
    env = {**os.environ, "CC": "gcc"}
    subprocess.run(["sh", "build.sh"], cwd=outdir, env=env, check=True, capture_output=True)


def _exported_symbols(path: Path) -> list[str]:
    """Defined global symbols of a shared library (``nm -D``) or an archive (``nm -g``)."""
    flags = ["-D", "--defined-only"] if path.suffix == ".so" else ["-g", "--defined-only"]
    proc = subprocess.run(["nm", *flags, str(path)], capture_output=True, text=True, check=True)
    return [ln.split()[-1] for ln in proc.stdout.splitlines() if len(ln.split()) == 3]


@pytest.mark.skipif(shutil.which("nm") is None, reason="binutils' nm is not installed")
def test_every_exported_symbol_carries_the_library_name(tmp_path):
    outdir = export_c_library(FUNCS, tmp_path / "lib", name="alpha")
    _build(outdir)
    for lib in (outdir / "libalpha.so", outdir / "libalpha.a"):
        symbols = _exported_symbols(lib)
        assert "alpha_vel" in symbols and "alpha_M_sparsity_out" in symbols, lib
        assert [s for s in symbols if not s.startswith("alpha_")] == [], lib
    header = (outdir / "alpha.h").read_text()
    assert "alpha_vel_SZ_W" in header and not re.search(r"\bint vel\(", header)


_TWO_LIBS = r"""
#include <stdio.h>
#include "alpha.h"
#include "beta.h"
int main(void) {
  const casadi_real x[1] = {1.5};
  casadi_real a = 0, b = 0;
  const casadi_real* arg[1] = {x};
  casadi_real* ra[1] = {&a};
  casadi_real* rb[1] = {&b};
  casadi_int iwa[alpha_f_SZ_IW + 1], iwb[beta_f_SZ_IW + 1];
  casadi_real wa[alpha_f_SZ_W + 1], wb[beta_f_SZ_W + 1];
  if (alpha_f(arg, ra, iwa, wa, 0) || beta_f(arg, rb, iwb, wb, 0)) return 1;
  printf("%.17g %.17g\n", a, b);
  return 0;
}
"""


def test_two_libraries_link_into_one_program(tmp_path):
    """Two function sets with the same function name ``f``: without the prefix their
    symbols would collide (a static link fails, a shared one silently picks one)."""
    x = ca.SX.sym("x")
    for name, k in (("alpha", 2.0), ("beta", 3.0)):
        _build(export_c_library({"f": ca.Function("f", [x], [k * ca.sin(x)])}, tmp_path, name=name))
    main = tmp_path / "two.c"
    main.write_text(_TWO_LIBS)
    builds = {
        "static": [str(tmp_path / "libalpha.a"), str(tmp_path / "libbeta.a")],
        "shared": [f"-L{tmp_path}", "-lalpha", "-lbeta", f"-Wl,-rpath,{tmp_path}"],
    }
    for kind, libs in builds.items():
        exe = tmp_path / f"two_{kind}"
        cmd = ["gcc", "-O2", f"-I{tmp_path}", str(main), *libs, "-lm", "-o", str(exe)]
        subprocess.run(cmd, check=True, capture_output=True)
        out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
        a, b = (float(v) for v in out.split())
        assert (a, b) == (2.0 * np.sin(1.5), 3.0 * np.sin(1.5)), kind


def test_prefixed_functions_compute_the_same():
    renamed = cg_export.prefixed_functions(FUNCS, "lib9")
    assert sorted(renamed) == sorted(f"lib9_{k}" for k in FUNCS)
    rng = np.random.default_rng(4)
    for key, fn in FUNCS.items():
        new = renamed[f"lib9_{key}"]
        assert new.name() == f"lib9_{key}" and new.name_in() == fn.name_in()
        assert new.n_instructions() == fn.n_instructions()
        args = random_sample(fn, rng)
        for got, want in zip(oracle(new, args), oracle(fn, args)):
            np.testing.assert_array_equal(got, want)


@pytest.mark.slow
def test_readme_example_program_builds_runs_and_agrees_with_python(tmp_path, robot):
    """The README's main.c, cut out of the text as a user would, against the CasADi
    functions and Robot.forward_kinematics (tolerance: see the module docstring)."""
    from par4_pino.codegen._example import BEGIN, END, EXAMPLE_INPUTS

    fns = robot.symbolic_functions()
    outdir = export_c_library(fns, tmp_path / "model", name="par4_model")
    readme = (outdir / "README.txt").read_text()
    program = readme.split(BEGIN + "\n", 1)[1].split(END, 1)[0]
    assert (
        "int main(void)" in program and "CALL(fk_guess" in program and "CALL(fk_newton" in program
    )
    (outdir / "main.c").write_text(program)
    _build(outdir)
    cmd = [
        "gcc",
        "-O2",
        "-Wall",
        "-Werror",
        "main.c",
        "-I.",
        "libpar4_model.a",
        "-lm",
        "-o",
        "main",
    ]
    subprocess.run(cmd, cwd=outdir, check=True, capture_output=True)
    proc = subprocess.run(
        ["./main"], cwd=outdir, capture_output=True, text=True, check=True, env={"PATH": "/bin"}
    )
    lines = {ln.split()[0]: ln.split()[1:] for ln in proc.stdout.splitlines()}
    got = {k: np.array([float(v) for v in vals]) for k, vals in lines.items() if k != "fk_newton"}
    theta, dtheta, ddtheta = (np.array(EXAMPLE_INPUTS[k]) for k in ("theta", "dtheta", "ddtheta"))
    chi = robot.forward_kinematics(theta)
    assert_close(got["chi"], chi)
    assert_close(got["theta_ik"], theta)
    assert np.all(got["margin"] >= 0)
    tau = np.array(fns["inverse_dynamics"](chi, theta, dtheta, ddtheta)).ravel()
    assert_close(got["tau"], tau)
    M = np.array(fns["mass_matrix"](chi, theta))
    assert_close(got["M"], M.ravel(order="F"))
    calls, err = int(lines["fk_newton"][1]), float(lines["fk_newton"][3])
    assert 1 <= calls <= 12 and err < 1e-12


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
def test_export_makefile_builds(tmp_path):
    outdir = export_c_library({"vel": FUNCS["vel"]}, tmp_path / "mk", name="velonly")
    subprocess.run(["make", "-s", "CC=gcc"], cwd=outdir, check=True, capture_output=True)
    assert (outdir / "libvelonly.so").is_file() and (outdir / "libvelonly.a").is_file()


def test_export_refuses_bad_outdir(tmp_path, monkeypatch):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    with pytest.raises(ExportError, match="a_file.*not a directory") as info:
        export_c_library(FUNCS, a_file, name="x1")
    assert info.value.path == a_file and isinstance(info.value, OSError)
    with pytest.raises(ExportError, match="cannot create"):
        export_c_library(FUNCS, a_file / "sub", name="x1")

    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    # (tests run as root here, where chmod cannot make a directory unwritable)
    target = tmp_path / "ro"
    target.mkdir()
    monkeypatch.setattr(cg_export.tempfile, "mkdtemp", denied)
    with pytest.raises(ExportError, match=r"ro'.*not writable"):
        export_c_library(FUNCS, target, name="x1")
    assert not any(target.iterdir())


def test_export_failure_leaves_no_partial_files(tmp_path, monkeypatch):
    outdir = tmp_path / "out"
    export_c_library(FUNCS, outdir, name="lib1")
    before = {p.name: p.read_bytes() for p in outdir.iterdir()}
    real_replace = os.replace
    calls = []

    def failing_replace(src, dst):
        calls.append(dst)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        real_replace(src, dst)

    monkeypatch.setattr(cg_export.os, "replace", failing_replace)
    with pytest.raises(ExportError, match="No space left"):
        export_c_library(FUNCS, outdir, name="lib1")
    after = {p.name: p.read_bytes() for p in outdir.iterdir()}
    assert sorted(after) == sorted(before)  # temp directory removed, no stray files
    for name, data in after.items():  # each file is either the old or a complete new one
        assert data == before[name]


# --------------------------------------------------------------------------- layering


def test_codegen_imports_only_generic_modules():
    allowed_roots = {"casadi", "numpy", "par4_pino"}
    pkg = Path(cg.__file__).parent
    for path in pkg.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            for n in names:
                root = n.split(".")[0]
                if root == "par4_pino":
                    # only the base layer's generic leaves: errors, file output, progress
                    leaf = n in ("par4_pino.errors", "par4_pino._io", "par4_pino._progress")
                    assert leaf or n.startswith("par4_pino.codegen"), (path, n)
                else:
                    assert (
                        root in allowed_roots
                        or root in sys.stdlib_module_names
                        or root in {"__future__"}
                    ), (path, n)


def test_generation_into_a_directory_named_after_the_library(tmp_path):
    """CasADi's CodeGenerator rejects an output prefix containing "<name>.c"; the export must
    work wherever the user points it (and whatever random name its temporary dir gets)."""
    x = ca.SX.sym("x", 2)
    funcs = {"twice": ca.Function("twice", [x], [2 * x])}
    out = tmp_path / "demo.c.lib"
    export_c_library(funcs, out, name="demo")
    assert (out / "demo.c").is_file() and (out / "demo.h").is_file()
