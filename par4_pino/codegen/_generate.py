"""C source generation shared by the compile cache and the standalone export."""

from __future__ import annotations

import re
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path

import casadi

from par4_pino.codegen.errors import CodegenError
from par4_pino.errors import InvalidInputError, InvalidTypeError

#: Options given to :class:`casadi.CodeGenerator`. ``casadi_int`` is spelled out so the
#: exported header documents the integer type a C caller must use.
CODEGEN_OPTIONS: dict[str, object] = {
    "with_header": True,
    "casadi_real": "double",
    "casadi_int": "long long int",
    "with_export": True,
    "verbose": False,
}

_IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
#: Longest library name: a C file stem and the prefix of every symbol (with the suffixes of
#: its files and temporaries, a file name stays within 255 bytes).
MAX_NAME = 128
#: The helpers CasADi generates beside every function ``f``: ``f_work``, ``f_n_in``, ...
CASADI_SUFFIXES = (
    "_checkout",
    "_decref",
    "_default_in",
    "_incref",
    "_n_in",
    "_n_out",
    "_name_in",
    "_name_out",
    "_release",
    "_sparsity_in",
    "_sparsity_out",
    "_work",
    "_work_bytes",
)


def check_name(name: str) -> str:
    """Return ``name`` if it is usable as a C file stem and symbol prefix, else raise
    :class:`~par4_pino.codegen.errors.LibraryNameError` (a ValueError)."""
    from par4_pino.codegen.errors import LibraryNameError

    if not isinstance(name, str) or not _IDENTIFIER.fullmatch(name):
        raise LibraryNameError(name, "use letters, digits and '_', starting with a letter")
    if len(name) > MAX_NAME:
        raise LibraryNameError(name, f"at most {MAX_NAME} characters, got {len(name)}")
    return name


def check_functions(functions: Mapping[str, casadi.Function]) -> dict[str, casadi.Function]:
    """Validate a name -> Function mapping and return it as a dict sorted by name.

    Raises:
        TypeError: a value is not a :class:`casadi.Function`.
        ValueError: the mapping is empty, or a key differs from its function's ``name()``
            (the key is the C symbol, so they must agree).
    """
    if not isinstance(functions, Mapping) or not functions:
        raise InvalidInputError("expected a non-empty mapping of name -> casadi.Function")
    out: dict[str, casadi.Function] = {}
    for key in sorted(functions):
        fn = functions[key]
        if not isinstance(fn, casadi.Function):
            raise InvalidTypeError(
                f"functions[{key!r}] is {type(fn).__name__}, not casadi.Function"
            )
        if fn.name() != key:
            raise InvalidInputError(
                f"functions[{key!r}] is named {fn.name()!r}; the key must equal the function's "
                "name (it becomes the C symbol)"
            )
        out[key] = fn
    for key in out:  # f and f_work: CasADi's helper of f is the C symbol of f_work
        for suffix in CASADI_SUFFIXES:
            if key.endswith(suffix) and key[: -len(suffix)] in out:
                raise InvalidInputError(
                    f"function {key!r} has the C name of the helper CasADi generates for "
                    f"{key[: -len(suffix)]!r} ({suffix}): rename one of them"
                )
    return out


def generate_c(functions: Mapping[str, casadi.Function], directory: Path, name: str) -> Path:
    """Write ``<name>.c`` and ``<name>.h`` holding every function into ``directory``.

    Returns:
        Path of the generated C file.

    Raises:
        CodegenError: CasADi cannot generate code for one of the functions.
    """
    gen = casadi.CodeGenerator(f"{name}.c", dict(CODEGEN_OPTIONS))
    # CasADi refuses a prefix that contains "<name>.c" anywhere (a directory named after the
    # library, a temporary name): generate into a neutral private directory, then move.
    with tempfile.TemporaryDirectory(prefix="par4-codegen-") as scratch:
        try:
            for fname in functions:
                gen.add(functions[fname])
            gen.generate(scratch + "/")
        except RuntimeError as exc:
            raise CodegenError(
                f"CasADi could not generate C code for library {name!r}: {exc}"
            ) from exc
        for produced in Path(scratch).iterdir():
            shutil.move(produced, Path(directory) / produced.name)
    return Path(directory) / f"{name}.c"
