"""Call any :class:`casadi.Function` with numpy arrays, one sample or a batch (time first).

A port declared ``(1, 1)``, ``(r, 1)`` or ``(r, c)`` takes ``()``, ``(r,)`` or ``(r, c)`` for
one sample and ``(N,)``, ``(N, r)`` or ``(N, r, c)`` for a batch of N; a call is a batch as
soon as one argument carries the leading axis, one-sample arguments are broadcast, results
follow the same convention and never share memory. CasADi is fed through
:meth:`casadi.Function.buffer`; batches use ``fn.map`` (and a compiled ``block`` kernel for
the bulk). CasADi's own errors propagate unchanged.

The shape table and the copies avoided: docs/conventions.md, §Units and shapes (Module
notes: ``par4_pino.codegen.evaluator``).
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from typing import Any

import casadi
import numpy as np

from par4_pino.errors import InvalidInputError, InvalidTypeError

__all__ = ["BatchEvaluator"]

_MISSING = object()
_F64 = np.dtype(np.float64)
_MAX_CACHED_MAPS = 32
_SMALL = 64  # arrays up to this size are checked for finiteness in pure Python


class _Port:
    """One input or output of a Function: its shape convention and storage layout."""

    __slots__ = ("name", "rows", "cols", "kind", "shape", "store", "nnz", "dense", "nz", "zero")

    def __init__(self, name: str, sparsity: casadi.Sparsity):
        self.name = name
        self.rows, self.cols = int(sparsity.size1()), int(sparsity.size2())
        self.nnz = int(sparsity.nnz())
        self.dense = bool(sparsity.is_dense())
        if (self.rows, self.cols) == (1, 1):
            self.kind, self.shape = "scalar", ()
        elif self.cols == 1:
            self.kind, self.shape = "vector", (self.rows,)
        else:
            self.kind, self.shape = "matrix", (self.rows, self.cols)
        # Storage of one sample as CasADi sees it (column-major nonzeros).
        if not self.dense:
            self.store: tuple[int, ...] = (self.nnz,)
        elif self.kind == "scalar":
            self.store = ()
        elif self.kind == "vector":
            self.store = (self.rows,)
        else:
            self.store = (self.cols, self.rows)
        if self.dense:
            self.nz = self.zero = None
        else:
            self.nz = np.asarray(sparsity.find(), dtype=np.intp)  # column-major linear indices
            mask = np.ones(self.rows * self.cols, dtype=bool)
            mask[self.nz] = False
            self.zero = np.flatnonzero(mask)

    def expected(self) -> str:
        batch = "(N,)" if not self.shape else "(N, " + ", ".join(map(str, self.shape)) + ")"
        return f"{self.shape} for one sample or {batch} for a batch"


class BatchEvaluator:
    """Evaluate a CasADi Function on numpy arrays, one sample or a batch, time first.

    See the module docstring for the shape convention. Calls are serialised by an internal
    lock (the CasADi buffers are shared), so one evaluator may be used from several threads.

    Args:
        fn: the function to evaluate (SX, MX or a compiled ``casadi.external``).
        block: optional ``fn`` mapped over ``block_size`` samples (typically compiled), used
            for the bulk of large batches.
        block_size: number of samples ``block`` evaluates; required with ``block``.

    Raises:
        TypeError: ``fn`` or ``block`` is not a :class:`casadi.Function`.
        ValueError: ``block`` does not have the signature of ``fn`` mapped ``block_size`` times.
    """

    def __init__(
        self,
        fn: casadi.Function,
        *,
        block: casadi.Function | None = None,
        block_size: int | None = None,
    ):
        if not isinstance(fn, casadi.Function):
            raise InvalidTypeError(f"expected a casadi.Function, got {type(fn).__name__}")
        self.fn = fn
        self.name: str = fn.name()
        self._in = [_Port(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
        self._out = [_Port(fn.name_out(i), fn.sparsity_out(i)) for i in range(fn.n_out())]
        self._in_index = {p.name: i for i, p in enumerate(self._in)}
        self._check_block(block, block_size)
        self.block = block
        self.block_size = int(block_size) if block is not None else 0
        self._lock = threading.Lock()
        # One-sample calls copy into and out of two contiguous arrays bound once to a
        # FunctionBuffer: binding (set_arg/set_res) costs ~2 µs per port, a copy ~0.3 µs.
        buf, self._single = fn.buffer()
        self._arg_block, self._arg_views = _storage(self._in)
        self._res_block, self._res_views = _storage(self._out)
        self._res_offsets = _offsets(self._out)
        # Fast path of one-sample calls with float64 arrays of the exact shapes.
        self._fast_ok = all(p.dense for p in self._in)
        self._in_shapes = [p.shape for p in self._in]
        self._in_matrix = [p.kind == "matrix" for p in self._in]
        self._finishers = [
            _finisher(p, lo, hi) for p, (lo, hi) in zip(self._out, self._res_offsets, strict=True)
        ]
        for i, (p, a) in enumerate(zip(self._in, self._arg_views, strict=True)):
            if p.nnz:
                buf.set_arg(i, memoryview(a))
        for i, (p, r) in enumerate(zip(self._out, self._res_views, strict=True)):
            if p.nnz:
                buf.set_res(i, memoryview(r))
        self._single_buffer = buf  # keeps the bound buffer alive
        self._maps: OrderedDict[tuple[bool, int], Any] = OrderedDict()

    def _check_block(self, block: casadi.Function | None, block_size: int | None) -> None:
        if block is None:
            if block_size is not None:
                raise InvalidInputError("block_size given without block")
            return
        if not isinstance(block, casadi.Function):
            raise InvalidTypeError(f"block must be a casadi.Function, got {type(block).__name__}")
        if block_size is None or int(block_size) < 1:
            raise InvalidInputError(f"block_size must be a positive integer, got {block_size!r}")
        fn, b = self.fn, int(block_size)
        ok = block.n_in() == fn.n_in() and block.n_out() == fn.n_out()
        ok = ok and all(
            block.sparsity_in(i) == casadi.repmat(fn.sparsity_in(i), 1, b) for i in range(fn.n_in())
        )
        ok = ok and all(
            block.sparsity_out(i) == casadi.repmat(fn.sparsity_out(i), 1, b)
            for i in range(fn.n_out())
        )
        if not ok:
            raise InvalidInputError(
                f"block {block.name()!r} is not {self.name!r} mapped over {b} samples: "
                f"{block} vs {fn}"
            )

    def __reduce__(self):
        return (_rebuild, (self.fn, self.block, self.block_size or None))

    def __repr__(self) -> str:
        kind = f", block_size={self.block_size}" if self.block is not None else ""
        return f"BatchEvaluator({self.fn}{kind})"

    @property
    def input_shapes(self) -> dict[str, tuple[int, ...]]:
        """One-sample numpy shape of every input, by name."""
        return {p.name: p.shape for p in self._in}

    @property
    def output_shapes(self) -> dict[str, tuple[int, ...]]:
        """One-sample numpy shape of every output, by name."""
        return {p.name: p.shape for p in self._out}

    def __call__(self, *args: Any, **kwargs: Any) -> np.ndarray | tuple[np.ndarray, ...]:
        """Evaluate; arguments positionally or by CasADi input name.

        Returns:
            The single output array, or a tuple of arrays (in output order) when the
            function has several outputs.

        Raises:
            TypeError: missing, unknown or duplicated arguments.
            ValueError: an argument is not real, not finite, has the wrong shape, or the batch
                sizes disagree; the message names the argument.
        """
        outs = None
        if not kwargs and len(args) == len(self._in):
            outs = self._fast_single(args)
        if outs is None:
            outs = self._evaluate(args, kwargs)
        return outs[0] if len(outs) == 1 else tuple(outs)

    def call_dict(self, *args: Any, **kwargs: Any) -> dict[str, np.ndarray]:
        """Like :meth:`__call__` but return ``{output name: array}``."""
        outs = self._evaluate(args, kwargs)
        return {p.name: o for p, o in zip(self._out, outs, strict=True)}

    # -- internals -------------------------------------------------------------------------

    def _bind(self, args: tuple, kwargs: dict) -> list:
        n_in = len(self._in)
        if len(args) > n_in:
            raise InvalidTypeError(f"{self.name}() takes {n_in} arguments, {len(args)} given")
        if not kwargs:
            if len(args) == n_in:
                return list(args)
            values = list(args) + [_MISSING] * (n_in - len(args))
        else:
            values = list(args) + [_MISSING] * (n_in - len(args))
            for key, value in kwargs.items():
                i = self._in_index.get(key)
                if i is None:
                    raise InvalidTypeError(
                        f"{self.name}() got an unknown argument {key!r}; "
                        f"inputs are {list(self._in_index)}"
                    )
                if values[i] is not _MISSING:
                    raise InvalidTypeError(f"{self.name}() got argument {key!r} twice")
                values[i] = value
        missing = [p.name for p, v in zip(self._in, values, strict=True) if v is _MISSING]
        if missing:
            raise InvalidTypeError(f"{self.name}() missing arguments {missing}")
        return values

    def _fast_single(self, args: tuple) -> list[np.ndarray] | None:
        """One-sample call when every argument is already a float64 array of the exact
        shape (the common case, ~2 µs cheaper); None means "use the general path"."""
        if not self._fast_ok:
            return None
        for a, shape in zip(args, self._in_shapes, strict=True):
            if type(a) is not np.ndarray or a.dtype is not _F64 or a.shape != shape:
                return None
        with self._lock:
            for view, a, is_matrix in zip(self._arg_views, args, self._in_matrix, strict=True):
                view[...] = a.T if is_matrix else a
            if not _all_finite(self._arg_block):
                return None  # the general path names the offending argument
            self._single()
            out = self._res_block.copy()
        return [finish(out) for finish in self._finishers]

    def _coerce(self, port: _Port, value: Any) -> tuple[np.ndarray, int | None]:
        """Check type and shape of one argument; return (float64 array, N or None)."""
        if type(value) is np.ndarray and value.dtype == np.float64:
            a = value
        else:
            try:
                a = np.asarray(value)
            except Exception as exc:  # ragged lists and the like
                raise InvalidInputError(
                    f"{self.name}(): argument {port.name!r} cannot be converted to a float64 "
                    f"array: {exc}"
                ) from exc
            if a.dtype.kind not in "biuf":
                raise InvalidInputError(
                    f"{self.name}(): argument {port.name!r} must be real numbers, "
                    f"got dtype {a.dtype}"
                )
            a = a.astype(np.float64, copy=False)
        shape = a.shape
        if shape == port.shape:
            return a, None
        if len(shape) == len(port.shape) + 1 and shape[1:] == port.shape:
            return a, shape[0]
        raise InvalidInputError(
            f"{self.name}(): argument {port.name!r} has shape {shape}, expected {port.expected()}"
        )

    def _not_finite(self, port: _Port, a: np.ndarray) -> ValueError:
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        return InvalidInputError(
            f"{self.name}(): argument {port.name!r} is not finite "
            f"(first non-finite entry at index {bad}: {a[bad]})"
        )

    def _outside_pattern(self, port: _Port) -> ValueError:
        return ValueError(
            f"{self.name}(): argument {port.name!r} has nonzero entries outside the input's "
            "sparsity pattern"
        )

    def _evaluate(self, args: tuple, kwargs: dict) -> list[np.ndarray]:
        values = self._bind(args, kwargs)
        coerced = [self._coerce(p, v) for p, v in zip(self._in, values, strict=True)]
        sizes = {n for _, n in coerced if n is not None}
        if not sizes:
            return self._eval_single([a for a, _ in coerced])
        if len(sizes) > 1:
            detail = ", ".join(
                f"{p.name!r}: N={n}"
                for p, (_, n) in zip(self._in, coerced, strict=True)
                if n is not None
            )
            raise InvalidInputError(f"{self.name}(): inconsistent batch sizes ({detail})")
        n = sizes.pop()
        data = []
        for p, (a, an) in zip(self._in, coerced, strict=True):
            if not _all_finite(a.reshape(-1)):
                raise self._not_finite(p, a)
            if p.kind == "matrix":  # column-major storage of each sample
                a = a.T if an is None else a.transpose(0, 2, 1)
            if not p.dense:
                cells = a.reshape(1 if an is None else an, p.rows * p.cols)
                if p.zero.size and np.any(cells[:, p.zero]):
                    raise self._outside_pattern(p)
                a = cells[:, p.nz]
                if an is None:
                    a = a.reshape(p.nnz)
            if an is None:  # one sample broadcast to the batch
                a = np.broadcast_to(a, (n, *a.shape))
            data.append(np.ascontiguousarray(a))  # no copy for C-contiguous vector batches
        return self._eval_batch(data, n)

    def _eval_single(self, arrays: list[np.ndarray]) -> list[np.ndarray]:
        with self._lock:
            for p, view, a in zip(self._in, self._arg_views, arrays, strict=True):
                if p.dense:
                    view[...] = a.T if p.kind == "matrix" else a
                else:
                    cells = (a.T if p.kind == "matrix" else a).reshape(-1)
                    if p.zero.size and np.any(cells[p.zero]):
                        raise self._outside_pattern(p)
                    view[...] = cells[p.nz]
            if not _all_finite(self._arg_block):  # one test for all arguments
                for p, a in zip(self._in, arrays, strict=True):
                    if not np.isfinite(a).all():
                        raise self._not_finite(p, a)
            self._single()
            out = self._res_block.copy()
        return [finish(out) for finish in self._finishers]

    def _mapped(self, use_block: bool, count: int):
        key = (use_block, count)
        entry = self._maps.get(key)
        if entry is None:
            base = self.block if use_block else self.fn
            entry = base.map(count, "serial").buffer()
            self._maps[key] = entry
            if len(self._maps) > _MAX_CACHED_MAPS:
                self._maps.popitem(last=False)
        else:
            self._maps.move_to_end(key)
        return entry

    def _eval_batch(self, data: list[np.ndarray], n: int) -> list[np.ndarray]:
        raw = [np.empty((n, *p.store)) for p in self._out]
        if n == 0:
            return [_finish_batch(p, r, 0) for p, r in zip(self._out, raw, strict=True)]
        if self.block is not None:
            chunks, rest = divmod(n, self.block_size)
        else:
            chunks, rest = 0, n
        segments = []
        if chunks:
            segments.append((True, chunks, 0, chunks * self.block_size))
        if rest:
            segments.append((False, rest, n - rest, n))
        with self._lock:
            for use_block, count, lo, hi in segments:
                buf, trigger = self._mapped(use_block, count)
                for i, (p, d) in enumerate(zip(self._in, data, strict=True)):
                    if p.nnz:
                        buf.set_arg(i, memoryview(d[lo:hi]))
                for i, (p, r) in enumerate(zip(self._out, raw, strict=True)):
                    if p.nnz:
                        buf.set_res(i, memoryview(r[lo:hi]))
                trigger()
        return [_finish_batch(p, r, n) for p, r in zip(self._out, raw, strict=True)]


def _all_finite(flat: np.ndarray) -> bool:
    """True when every entry of a 1-D float64 array is finite."""
    if flat.size <= _SMALL:
        # Python float sums propagate NaN/inf and overflow to inf without a warning; only
        # then is the exact (slower) test needed.
        return math.isfinite(sum(flat.tolist())) or bool(np.isfinite(flat).all())
    return bool(np.isfinite(flat).all())


def _storage(ports: list[_Port]) -> tuple[np.ndarray, list[np.ndarray]]:
    """One contiguous float64 array holding every port's one-sample storage, and its views."""
    offsets = _offsets(ports)
    block = np.zeros(max([hi for _, hi in offsets], default=0))
    views = [block[lo:hi].reshape(p.store) for p, (lo, hi) in zip(ports, offsets, strict=True)]
    return block, views


def _offsets(ports: list[_Port]) -> list[tuple[int, int]]:
    out, lo = [], 0
    for p in ports:
        out.append((lo, lo + p.nnz))
        lo += p.nnz
    return out


def _finisher(port: _Port, lo: int, hi: int):
    """A function taking a fresh copy of the output storage to the one-sample result."""
    if not port.dense:

        def sparse(out: np.ndarray) -> np.ndarray:
            cells = np.zeros(port.rows * port.cols)
            cells[port.nz] = out[lo:hi]
            if port.kind == "matrix":
                return cells.reshape(port.cols, port.rows).T
            return cells[0] if port.kind == "scalar" else cells

        return sparse
    if port.kind == "matrix":
        shape = (port.cols, port.rows)
        return lambda out: out[lo:hi].reshape(shape).T  # Fortran-ordered (r, c) view
    if port.kind == "scalar":
        return lambda out: out[lo]  # numpy float64, shape ()
    return lambda out: out[lo:hi]


def _finish_batch(port: _Port, raw: np.ndarray, n: int) -> np.ndarray:
    if not port.dense:
        cells = np.zeros((n, port.rows * port.cols))
        cells[:, port.nz] = raw
        if port.kind == "matrix":
            raw = cells.reshape(n, port.cols, port.rows)
        elif port.kind == "scalar":
            raw = cells.reshape(n)
        else:
            raw = cells
    if port.kind == "matrix":
        return raw.transpose(0, 2, 1)
    return raw


def _rebuild(fn: casadi.Function, block: casadi.Function | None, block_size: int | None):
    return BatchEvaluator(fn, block=block, block_size=block_size)
