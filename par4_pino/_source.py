"""Source keys of generated code: what a compiled artefact was generated from, known without
generating it.

A compiled library is keyed by its content (the CasADi functions' serialisation,
:mod:`par4_pino.codegen.build`), which costs building every expression. A *source key* names
the same content by its causes instead — the caller's own inputs (the robot's parameters, a
loop's structure), every source file of the package and the versions of the libraries that
shape the expressions — so that a warm process loads the library without building anything.
Any edit to the package changes the key (the next call builds the expressions once and finds
the same content if nothing that matters changed).
"""

from __future__ import annotations

import hashlib
import sys
from functools import lru_cache
from pathlib import Path

__all__ = ["PACKAGE_ROOT", "SOURCE_SUFFIXES", "package_digest", "source_key"]

#: The package directory whose sources are hashed.
PACKAGE_ROOT = Path(__file__).resolve().parent
#: The files that can shape generated code: Python, the generator's C++, parameter files.
SOURCE_SUFFIXES = (".py", ".cpp", ".hpp", ".h", ".toml")
#: Distributions whose versions shape the expressions (and the generator).
_DISTRIBUTIONS = ("casadi", "pin", "numpy")


def package_digest(root: Path | str | None = None) -> str:
    """sha256 over every source file below ``root`` (relative path and bytes, sorted); the
    package's own (``root`` None) is computed once per process, as its modules are loaded."""
    return _own_digest() if root is None else _digest(Path(root))


@lru_cache(maxsize=1)
def _own_digest() -> str:
    return _digest(PACKAGE_ROOT)


def _digest(base: Path) -> str:
    h = hashlib.sha256()
    for path in sorted(base.rglob("*")):
        if path.suffix not in SOURCE_SUFFIXES or "__pycache__" in path.parts or not path.is_file():
            continue
        rel = path.relative_to(base).as_posix().encode()
        data = path.read_bytes()
        h.update(len(rel).to_bytes(8, "little") + rel + len(data).to_bytes(8, "little") + data)
    return h.hexdigest()


@lru_cache(maxsize=1)
def _versions() -> str:
    from importlib import metadata

    out = [sys.implementation.cache_tag]
    for dist in _DISTRIBUTIONS:
        try:
            out.append(f"{dist}={metadata.version(dist)}")
        except metadata.PackageNotFoundError:
            out.append(f"{dist}=none")
    return ";".join(out)


def source_key(*parts: str) -> str:
    """The source key of an artefact made from ``parts`` (the caller's inputs, as strings):
    sha256 of them, :func:`package_digest` and the libraries' versions."""
    h = hashlib.sha256()
    for part in (*parts, package_digest(), _versions()):
        data = part.encode("utf-8")
        h.update(len(data).to_bytes(8, "little") + data)
    return h.hexdigest()
