"""A named set of CasADi functions, symbolic or compiled, behind one interface."""

from __future__ import annotations

import hashlib
import threading
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import casadi

from par4_pino.codegen._generate import check_functions, check_name
from par4_pino.codegen.errors import UnknownFunctionError
from par4_pino.codegen.evaluator import BatchEvaluator

__all__ = ["FunctionLibrary", "symbolic_library"]


def digest(parts: Iterable[str]) -> str:
    """sha256 hex digest of a sequence of strings (length-prefixed, so unambiguous)."""
    h = hashlib.sha256()
    for part in parts:
        data = part.encode("utf-8")
        h.update(len(data).to_bytes(8, "little"))
        h.update(data)
    return h.hexdigest()


@dataclass(frozen=True, eq=False)
class FunctionLibrary:
    """Named CasADi functions, either the symbolic originals or their compiled twins.

    Both kinds have the same function names, input/output names and shapes, so callers cannot
    tell them apart except through :attr:`compiled`. Functions are reachable as
    ``lib.functions["M"]``, ``lib["M"]`` or ``lib.M`` (attribute access only for names that
    are not attributes of the class, such as ``key`` or ``path``).

    Attributes:
        name: library name (C file stem).
        functions: name -> :class:`casadi.Function` (SX/MX when symbolic, ``casadi.external``
            when compiled).
        compiled: True when the functions run compiled C code.
        path: the shared library on disk, or None when symbolic.
        key: sha256 hex digest identifying the artefact (see :func:`compile_functions`).
        blocks: name -> the function mapped over :attr:`block_size` samples, compiled into the
            same library; used by :meth:`evaluator` for large batches. Empty when symbolic;
            functions with large inputs/outputs have none.
        block_size: samples per block kernel (0 when there are none).
        origin: how this process got it: ``"compiled now"`` (built by this call),
            ``"loaded from cache"``, ``"reused (built by another process)"`` (a concurrent
            build finished first), or ``"symbolic"``.
    """

    name: str
    functions: dict[str, casadi.Function]
    compiled: bool
    path: Path | None
    key: str
    blocks: dict[str, casadi.Function] = field(default_factory=dict, repr=False)
    block_size: int = 0
    origin: str = "symbolic"
    _evaluators: dict[str, BatchEvaluator] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def __getattr__(self, item: str) -> casadi.Function:
        if item.startswith("_"):
            raise AttributeError(item)
        functions = self.__dict__.get("functions", {})
        if item in functions:
            return functions[item]
        raise AttributeError(
            f"library {self.__dict__.get('name')!r} has no function {item!r}; "
            f"it has {sorted(functions)}"
        )

    def __getitem__(self, name: str) -> casadi.Function:
        try:
            return self.functions[name]
        except (KeyError, TypeError):  # TypeError: an unhashable name
            raise UnknownFunctionError(
                f"function of library {self.name!r}", name, sorted(self.functions)
            ) from None

    def __contains__(self, name: object) -> bool:
        return name in self.functions

    def __iter__(self) -> Iterator[str]:
        return iter(self.functions)

    def __len__(self) -> int:
        return len(self.functions)

    @property
    def names(self) -> tuple[str, ...]:
        """Function names, sorted."""
        return tuple(sorted(self.functions))

    def evaluator(self, name: str) -> BatchEvaluator:
        """Return the (cached) numpy :class:`BatchEvaluator` of function ``name``."""
        ev = self._evaluators.get(name) if isinstance(name, str) else None
        if ev is None:  # (a name that is not a str: self[name] says so)
            fn = self[name]
            block = self.blocks.get(name)
            ev = BatchEvaluator(
                fn, block=block, block_size=self.block_size if block is not None else None
            )
            with _EVALUATOR_LOCK:
                ev = self._evaluators.setdefault(name, ev)
        return ev

    def __repr__(self) -> str:
        kind = f"compiled, path={str(self.path)!r}" if self.compiled else "symbolic"
        return f"FunctionLibrary({self.name!r}, {kind}, functions={sorted(self.functions)})"


_EVALUATOR_LOCK = threading.Lock()


def symbolic_library(functions: Mapping[str, casadi.Function], name: str) -> FunctionLibrary:
    """Wrap symbolic functions as an uncompiled :class:`FunctionLibrary`.

    Args:
        functions: name -> Function; each key must equal its function's ``name()``.
        name: library name (letters, digits, ``_``; starts with a letter).

    Returns:
        A library with ``compiled=False`` and ``path=None``; ``key`` hashes the serialised
        functions and the CasADi version.
    """
    check_name(name)
    funcs = check_functions(functions)
    key = digest(
        ["symbolic", name, casadi.__version__]
        + [part for fname, fn in funcs.items() for part in (fname, fn.serialize())]
    )
    return FunctionLibrary(name=name, functions=funcs, compiled=False, path=None, key=key)
