"""Compile CasADi functions into one cached shared library and load them back.

Cache layout, in :func:`default_cache_dir` or the ``cache_dir`` given::

    <name>-<key>.so     the shared library (all functions and their block kernels)
    <name>-<key>.json   sidecar: sha256 of the .so bytes, the key and how it was built
    <name>-<key>.lock   flock(2) lock file serialising builds of this key (kept, empty)

The key is a sha256 over the library name, every function's ``serialize()`` string (sorted by
name), the CasADi version, the compiler path, command and ``--version`` output, the flags, the
code-generation options, the block kernels, ``platform.machine()``, ``platform.system()`` and
``sys.implementation.cache_tag``. A library is built into a temporary directory next to the
artefact and moved into place with :func:`os.replace`, so readers never see a partial file;
a temporary directory left by a build killed with SIGKILL is removed by the next build.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import logging
import os
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

import casadi

from par4_pino._io import clean_stale_temporaries, temp_prefix
from par4_pino.codegen._generate import CODEGEN_OPTIONS, check_functions, check_name, generate_c
from par4_pino.codegen.errors import CodegenError, CodegenWarning
from par4_pino.codegen.library import FunctionLibrary, digest, symbolic_library

__all__ = ["BLOCK_MAX_IO", "BLOCK_SIZE", "DEFAULT_FLAGS", "compile_functions", "default_cache_dir"]

logger = logging.getLogger("par4_pino.codegen")

#: Default compiler flags. ``-O2`` is portable and, measured on the ~800-operation model, as
#: fast as ``-O3``. No ``-march=native`` (a cache directory may be shared between machines,
#: and the key records only ``platform.machine()``) and no ``-ffast-math`` (it breaks IEEE
#: semantics: NaN propagation and agreement with the CasADi VM to 1e-12).
DEFAULT_FLAGS: tuple[str, ...] = ("-O2",)
#: Longest a compilation may take [s] before it is abandoned with a CodegenError.
COMPILE_TIMEOUT = 600.0

#: Samples per compiled block kernel. Mapping a ``casadi.external`` over N samples costs
#: ~0.12 µs of CasADi call overhead per sample; the block kernels loop in C instead.
BLOCK_SIZE = 64

#: Functions with more input + output nonzeros per sample than this get no block kernel: their
#: block would need > 2 MB of work memory, and their own cost dwarfs the call overhead.
BLOCK_MAX_IO = 4096

_FORMAT = "par4_pino.codegen/1"
_BLOCK_SUFFIX = f"_par4blk{BLOCK_SIZE}"
_TRUE = {"1", "true", "yes", "on"}

_warn_lock = threading.Lock()
_fallback_warned = False


def default_cache_dir() -> Path:
    """Cache directory: ``$PAR4_CACHE_DIR``, else ``$XDG_CACHE_HOME/par4_pino/codegen``, else
    ``~/.cache/par4_pino/codegen``."""
    env = os.environ.get("PAR4_CACHE_DIR", "").strip()
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME", "").strip()
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "par4_pino" / "codegen"


class _FallbackError(Exception):
    """No usable compiler or cache directory: the reason is the message."""


@dataclass(frozen=True)
class _Compiler:
    argv: tuple[str, ...]  # resolved executable followed by any arguments from CC
    version: str  # `--version` output and exit status


_version_cache: dict[tuple, str] = {}


def _find_compiler(compiler: str | None) -> _Compiler:
    """Resolve the compiler: the ``compiler`` argument, else ``$CC``, else cc / gcc / clang."""
    spec, origin = compiler, "the compiler argument"
    if spec is None:
        spec, origin = os.environ.get("CC"), "CC"
    if spec is not None and spec.strip():
        tokens = shlex.split(spec)
        exe = shutil.which(tokens[0])
        if exe is None:
            raise _FallbackError(
                f"compiler {tokens[0]!r} (from {origin}) not found or not executable"
            )
        argv = (exe, *tokens[1:])
    else:
        for candidate in ("cc", "gcc", "clang"):
            exe = shutil.which(candidate)
            if exe is not None:
                break
        else:
            raise _FallbackError("no C compiler found on PATH (tried cc, gcc, clang; set CC)")
        argv = (exe,)
    return _Compiler(argv=argv, version=_compiler_version(argv))


def _compiler_version(argv: tuple[str, ...]) -> str:
    try:
        st = os.stat(argv[0])
    except OSError as exc:
        raise _FallbackError(f"compiler {argv[0]!r} cannot be inspected: {exc}") from exc
    cache_key = (argv, st.st_mtime_ns, st.st_size, st.st_ino)
    text = _version_cache.get(cache_key)
    if text is None:
        try:
            proc = subprocess.run(
                [*argv, "--version"], capture_output=True, text=True, errors="replace", timeout=60
            )
            text = f"{proc.stdout}{proc.stderr}[exit {proc.returncode}]"
        except subprocess.TimeoutExpired:
            text = "[--version timed out]"
        except OSError as exc:
            raise _FallbackError(f"compiler {argv[0]!r} cannot be run: {exc}") from exc
        _version_cache[cache_key] = text
    return text


@dataclass(frozen=True)
class _Artefact:
    so: Path
    meta: Path
    lock: Path

    @classmethod
    def at(cls, directory: Path, name: str, key: str) -> _Artefact:
        stem = directory / f"{name}-{key}"
        return cls(stem.with_suffix(".so"), stem.with_suffix(".json"), stem.with_suffix(".lock"))


def _env_true(name: str) -> bool:
    return os.environ.get(name, "").strip().lower() in _TRUE


def _fallback(functions: Mapping[str, casadi.Function], name: str, reason: str) -> FunctionLibrary:
    global _fallback_warned
    with _warn_lock:
        first, _fallback_warned = not _fallback_warned, True
    message = f"par4_pino.codegen: using uncompiled CasADi functions for {name!r}: {reason}"
    if first:
        warnings.warn(message, CodegenWarning, stacklevel=3)
    else:
        logger.info("%s", message)
    return symbolic_library(functions, name)


@contextmanager
def _locked(path: Path) -> Iterator[None]:
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise _FallbackError(f"cache directory {str(path.parent)!r} is unusable: {exc}") from exc
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def compile_functions(
    functions: Mapping[str, casadi.Function],
    *,
    name: str,
    cache_dir: str | Path | None = None,
    flags: Sequence[str] = DEFAULT_FLAGS,
    compiler: str | None = None,
) -> FunctionLibrary:
    """Compile functions into one cached shared library and return them loaded.

    All functions (plus, for each with at most :data:`BLOCK_MAX_IO` input and output
    nonzeros, a kernel evaluating it on :data:`BLOCK_SIZE` samples) go into one C file
    generated by :class:`casadi.CodeGenerator`, compiled with ``-shared -fPIC`` and loaded
    back with :func:`casadi.external`. A valid cached artefact is reused without running the
    compiler; a missing, truncated, corrupt or stale one is rebuilt (logged on the
    ``par4_pino.codegen`` logger). Concurrent builds of the same key, from threads or
    processes, are serialised by a lock file; the waiting builder reuses the first one's
    artefact.

    Args:
        functions: name -> Function; each key must equal its function's ``name()``.
        name: library name (letters, digits, ``_``; starts with a letter).
        cache_dir: artefact directory; default :func:`default_cache_dir`.
        flags: compiler flags, added before ``-shared -fPIC``.
        compiler: compiler command (may include arguments); default ``$CC``, else the first
            of ``cc``, ``gcc``, ``clang`` on ``PATH``.

    Returns:
        A compiled :class:`FunctionLibrary`, or — when ``PAR4_NO_COMPILE`` is set to a true
        value, no compiler can be found or run, or the cache directory is unusable — the
        symbolic library, after a :class:`CodegenWarning` (once per process).

    Raises:
        CodegenError: code generation fails, or the compiler runs but fails (carries its
            command, exit status and stderr), or a fresh build cannot be loaded.
        ValueError, TypeError: invalid ``name``, ``functions`` or ``flags``.
    """
    check_name(name)
    funcs = check_functions(functions)
    if isinstance(flags, str) or not all(isinstance(f, str) for f in flags):
        raise TypeError(f"flags must be a sequence of strings, got {flags!r}")
    flags = tuple(flags)
    if _env_true("PAR4_NO_COMPILE"):
        return _fallback(funcs, name, "PAR4_NO_COMPILE is set")
    try:
        tool = _find_compiler(compiler)
    except _FallbackError as exc:
        return _fallback(funcs, name, str(exc))

    blocks = _blocks(funcs)
    key = _key(name, funcs, blocks, tool, flags)
    directory = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return _fallback(funcs, name, f"cache directory {str(directory)!r} is unusable: {exc}")
    art = _Artefact.at(directory, name, key)

    lib, _ = _load(art, name, key, funcs, blocks)
    if lib is not None:
        logger.debug("cache hit for %r: %s", name, art.so)
        return replace(lib, origin="loaded from cache")
    for attempt in (1, 2):
        try:
            with _locked(art.lock):
                return _load_or_build(art, name, key, funcs, blocks, tool, flags)
        except _FallbackError as exc:
            return _fallback(funcs, name, str(exc))
        except FileNotFoundError as exc:  # the cache directory was removed during the build
            if attempt == 2 or not _remade(directory):
                return _fallback(funcs, name, f"cache directory vanished during the build: {exc}")
    raise AssertionError("unreachable")  # pragma: no cover


def _remade(directory: Path) -> bool:
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return True


def _load_or_build(
    art: _Artefact,
    name: str,
    key: str,
    funcs: Mapping[str, casadi.Function],
    blocks: Mapping[str, casadi.Function],
    tool: _Compiler,
    flags: tuple[str, ...],
) -> FunctionLibrary:
    """Under the lock: reuse an artefact another process just built, else (re)build it."""
    lib, why = _load(art, name, key, funcs, blocks)
    if lib is not None:
        logger.debug("reusing %s built by another process", art.so)
        return replace(lib, origin="reused (built by another process)")
    if art.so.exists() or art.meta.exists():
        logger.warning("rebuilding %s: %s", art.so, why)
    else:
        logger.info("compiling %r into %s", name, art.so)
    _build(art, name, key, {**funcs, **blocks}, tool, flags)
    lib, why = _load(art, name, key, funcs, blocks)
    if lib is None:
        raise CodegenError(f"freshly built library {art.so} cannot be used: {why}")
    return replace(lib, origin="compiled now")


def _blocks(funcs: Mapping[str, casadi.Function]) -> dict[str, casadi.Function]:
    blocks = {}
    for fname, fn in funcs.items():
        bname = fname + _BLOCK_SUFFIX
        if bname in funcs:
            raise ValueError(
                f"function name {bname!r} is reserved for the block kernel of {fname!r}"
            )
        if fn.nnz_in() + fn.nnz_out() > BLOCK_MAX_IO:
            continue
        blocks[bname] = fn.map(bname, "serial", BLOCK_SIZE, [], [])
    return blocks


def _key(
    name: str,
    funcs: Mapping[str, casadi.Function],
    blocks: Mapping[str, casadi.Function],
    tool: _Compiler,
    flags: tuple[str, ...],
) -> str:
    parts = [
        _FORMAT,
        name,
        casadi.__version__,
        tool.argv[0],
        json.dumps(list(tool.argv)),
        tool.version,
        json.dumps(list(flags)),
        json.dumps(CODEGEN_OPTIONS, sort_keys=True),
        f"block={BLOCK_SIZE}",
        json.dumps(sorted(blocks)),
        platform.machine(),
        platform.system(),
        str(sys.implementation.cache_tag),
    ]
    for fname, fn in funcs.items():  # already sorted by name
        parts += [fname, fn.serialize()]
    return digest(parts)


def _load(
    art: _Artefact,
    name: str,
    key: str,
    funcs: Mapping[str, casadi.Function],
    blocks: Mapping[str, casadi.Function],
) -> tuple[FunctionLibrary | None, str]:
    """Load a cached artefact; return (library, "") or (None, why it cannot be used)."""
    if not art.so.exists():
        return None, "no artefact"
    try:
        meta = json.loads(art.meta.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None, f"sidecar {art.meta.name} is missing"
    except (OSError, ValueError) as exc:
        return None, f"sidecar {art.meta.name} is unreadable: {exc}"
    if not isinstance(meta, dict) or meta.get("key") != key:
        return None, "stale artefact: the sidecar records a different key"
    try:
        data = art.so.read_bytes()
    except OSError as exc:
        return None, f"cannot read {art.so.name}: {exc}"
    if hashlib.sha256(data).hexdigest() != meta.get("so_sha256"):
        return None, (
            f"checksum mismatch ({len(data)} bytes on disk, {meta.get('so_size')} recorded): "
            "truncated or corrupt"
        )
    try:
        loaded = {n: casadi.external(n, str(art.so)) for n in funcs}
        loaded_blocks = {n: casadi.external(n, str(art.so)) for n in blocks}
    except RuntimeError as exc:
        return None, f"casadi.external failed: {exc}"
    for n in funcs:
        problem = _interface_difference(funcs[n], loaded[n])
        if problem:
            return None, f"function {n!r} in the artefact differs: {problem}"
    block_map = {n: loaded_blocks[n + _BLOCK_SUFFIX] for n in funcs if n + _BLOCK_SUFFIX in blocks}
    lib = FunctionLibrary(
        name=name,
        functions=loaded,
        compiled=True,
        path=art.so,
        key=key,
        blocks=block_map,
        block_size=BLOCK_SIZE,
    )
    return lib, ""


def _interface_difference(a: casadi.Function, b: casadi.Function) -> str:
    if (a.n_in(), a.n_out()) != (b.n_in(), b.n_out()):
        return f"{a.n_in()}->{a.n_out()} ports vs {b.n_in()}->{b.n_out()}"
    if a.name_in() != b.name_in() or a.name_out() != b.name_out():
        return f"port names {a.name_in()}->{a.name_out()} vs {b.name_in()}->{b.name_out()}"
    for i in range(a.n_in()):
        if a.sparsity_in(i) != b.sparsity_in(i):
            return f"input {a.name_in(i)!r} sparsity"
    for i in range(a.n_out()):
        if a.sparsity_out(i) != b.sparsity_out(i):
            return f"output {a.name_out(i)!r} sparsity"
    return ""


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _build(
    art: _Artefact,
    name: str,
    key: str,
    funcs: Mapping[str, casadi.Function],
    tool: _Compiler,
    flags: tuple[str, ...],
) -> None:
    """Generate, compile and atomically install the artefact and its sidecar."""
    clean_stale_temporaries(art.so.parent, f".{name}-")  # builds killed by SIGKILL
    tmp = Path(tempfile.mkdtemp(prefix=temp_prefix(art.so.stem), suffix=".tmp", dir=art.so.parent))
    try:
        t0 = time.perf_counter()
        source = generate_c(funcs, tmp, name)
        t1 = time.perf_counter()
        out = tmp / f"lib{name}.so"
        cmd = [*tool.argv, *flags, "-shared", "-fPIC", "-o", str(out), str(source), "-lm"]
        try:
            proc = subprocess.run(
                cmd,
                capture_output=True,
                text=True,
                errors="replace",
                cwd=tmp,
                timeout=COMPILE_TIMEOUT,
            )
        except (FileNotFoundError, PermissionError) as exc:
            raise _FallbackError(f"compiler {cmd[0]!r} cannot be run: {exc}") from exc
        except subprocess.TimeoutExpired as exc:
            # a hung compiler must not hold the build lock (and every waiting process) forever
            raise CodegenError(
                f"compiling library {name!r} took more than {COMPILE_TIMEOUT:.0f} s", command=cmd
            ) from exc
        t2 = time.perf_counter()
        if proc.returncode != 0:
            raise CodegenError(
                f"compiling library {name!r} failed",
                command=cmd,
                returncode=proc.returncode,
                stderr=proc.stderr,
            )
        if not out.is_file() or out.stat().st_size == 0:
            raise CodegenError(
                f"the compiler exited 0 but wrote no shared library for {name!r}",
                command=cmd,
                returncode=proc.returncode,
                stderr=proc.stderr,
            )
        if proc.stderr.strip():
            logger.debug("compiler messages for %r:\n%s", name, proc.stderr)
        data = out.read_bytes()
        meta = {
            "format": _FORMAT,
            "key": key,
            "name": name,
            "so_sha256": hashlib.sha256(data).hexdigest(),
            "so_size": len(data),
            "functions": sorted(funcs),
            "casadi_version": casadi.__version__,
            "compiler": list(tool.argv),
            "compiler_version": tool.version,
            "flags": list(flags),
            "machine": platform.machine(),
            "system": platform.system(),
            "python": sys.implementation.cache_tag,
            "built_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "generate_seconds": round(t1 - t0, 4),
            "compile_seconds": round(t2 - t1, 4),
        }
        _fsync(out)
        os.replace(out, art.so)
        meta_tmp = tmp / "meta.json"
        meta_tmp.write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
        _fsync(meta_tmp)
        os.replace(meta_tmp, art.meta)
        logger.info("compiled %r in %.2f s: %s", name, t2 - t0, art.so)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
