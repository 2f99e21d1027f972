"""Build a small C++ program once into the compiled-artefact cache.

Used for programs that are expensive to compile (minutes) but take their input at run time,
such as the generator of :mod:`par4_pino.complete.generator`. The artefact is the executable
``<name>-<key>`` with its sidecar and lock file (see :mod:`par4_pino.codegen.cache`); the key
covers the source text, the compiler and its ``--version``, the flags, the include and library
directories, the libraries, the caller's extra key parts (e.g. library versions) and the
platform. While the compiler runs, progress is shown on stderr (see
:func:`par4_pino.codegen.toolchain.progress`).
"""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from par4_pino.codegen._generate import check_name
from par4_pino.codegen.cache import (
    Artefact,
    cache_directory,
    cached_build,
    env_true,
    read_sidecar,
    sha256_file,
)
from par4_pino.codegen.errors import ToolchainUnavailableError
from par4_pino.codegen.library import digest
from par4_pino.codegen.toolchain import CXX_COMPILERS, find_compiler, progress, run_compiler

__all__ = ["Program", "build_program"]

_FORMAT = "par4_pino.program/1"
#: Longest a program may take to compile [s].
PROGRAM_TIMEOUT = 3600.0


@dataclass(frozen=True)
class Program:
    """A compiled program in the cache.

    Attributes:
        path: the executable.
        key: its content key.
        meta: its sidecar: how it was built, ``compile_seconds`` and ``compile_max_rss_mb``
            (peak resident memory of the compiler) included.
    """

    path: Path
    key: str
    meta: dict


def build_program(
    source: str | Path,
    *,
    name: str,
    include_dirs: Sequence[str | Path] = (),
    library_dirs: Sequence[str | Path] = (),
    libraries: Sequence[str] = (),
    flags: Sequence[str] = ("-O1",),
    key_parts: Sequence[str] = (),
    cache_dir: str | Path | None = None,
    compiler: str | None = None,
    show_progress: bool = True,
) -> Program:
    """Compile a one-file C++ program into the cache (once per key) and return it.

    The program is linked with ``-L`` and ``-Wl,-rpath`` for every library directory, so it
    runs without ``LD_LIBRARY_PATH``. Concurrent callers wait on the lock (showing that they
    wait) and reuse the first one's build.

    Args:
        source: path of the C++ source file.
        name: program name (letters, digits, ``_``; starts with a letter).
        include_dirs: ``-I`` directories.
        library_dirs: ``-L`` directories (also written as rpaths).
        libraries: names given as ``-l<name>``.
        flags: compiler flags (standard, optimisation, defines).
        key_parts: anything else the program depends on (e.g. library versions).
        cache_dir: artefact directory; default :func:`par4_pino.codegen.default_cache_dir`.
        compiler: C++ compiler command; default ``$CXX``, else c++, g++, clang++ on PATH.
        show_progress: show progress on stderr while compiling or waiting for another
            process's build.

    Raises:
        ToolchainUnavailableError: ``PAR4_NO_COMPILE`` is set, no C++ compiler can be found or
            run, or the cache directory is unusable.
        CodegenError: the compiler fails (its command, exit status and stderr attached).
    """
    check_name(name)
    if env_true("PAR4_NO_COMPILE"):
        raise ToolchainUnavailableError("PAR4_NO_COMPILE is set")
    src = Path(source)
    text = src.read_text(encoding="utf-8")
    tool = find_compiler(compiler, env="CXX", candidates=CXX_COMPILERS)
    incs = [str(Path(d)) for d in include_dirs]
    libdirs = [str(Path(d)) for d in library_dirs]
    flags, libs = [str(f) for f in flags], [str(x) for x in libraries]
    key = digest(
        [
            _FORMAT,
            name,
            text,
            json.dumps(list(tool.argv)),
            tool.version,
            json.dumps(flags),
            json.dumps(incs),
            json.dumps(libdirs),
            json.dumps(libs),
            json.dumps(list(key_parts)),
            platform.machine(),
            platform.system(),
        ]
    )
    art = Artefact.at(cache_directory(cache_dir), name, key)

    def load() -> tuple[Program | None, str]:
        meta, why = read_sidecar(art, key, ("sha256", sha256_file))
        if meta is None:
            return None, why
        if not os.access(art.path, os.X_OK):
            return None, f"{art.path.name} is not executable"
        return Program(art.path, key, meta), ""

    def build(scratch: Path) -> tuple[Path, dict]:
        out = scratch / name
        cmd = [
            *tool.argv,
            *flags,
            *(f"-I{d}" for d in incs),
            str(src),
            "-o",
            str(out),
            *(f"-L{d}" for d in libdirs),
            *(f"-Wl,-rpath,{d}" for d in libdirs),
            *(f"-l{x}" for x in libs),
        ]
        label = f"par4_pino: compiling {name} (once; a few minutes)"
        run = run_compiler(
            cmd,
            cwd=scratch,
            timeout=PROGRAM_TIMEOUT,
            what=f"program {name!r}",
            show=label if show_progress else None,
            failure=f"compiling program {name!r} failed",
        )
        if not out.is_file():
            raise run.error(f"compiling program {name!r} wrote no executable")
        meta = {
            "format": _FORMAT,
            "key": key,
            "name": name,
            "sha256": sha256_file(out),
            "source": str(src),
            "compiler": list(tool.argv),
            "compiler_version": tool.version,
            "command": cmd,
            "key_parts": list(key_parts),
            "built_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "compile_seconds": round(run.seconds, 2),
            "compile_max_rss_mb": round(run.max_rss_mb, 1),
        }
        return out, meta

    def waiting():
        return progress(f"par4_pino: waiting for another process compiling {name}", show_progress)

    return cached_build(art, load, build, what=f"program {name!r}", waiting=waiting)
