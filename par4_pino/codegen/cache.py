"""The compiled-artefact cache, shared by every kind of artefact the package builds.

An artefact (a shared library, an executable, a directory of generated files) lives in a cache
directory as::

    <name>-<key><suffix>   the artefact (a file or a directory)
    <name>-<key>.json      sidecar: the key, the artefact's sha256 and how it was built
    <name>-<key>.lock      flock(2) lock file serialising builds of this key (kept, empty)

The key is a content hash (:func:`par4_pino.codegen.library.digest`) of everything the
artefact depends on. :func:`cached_build` is the one protocol: load without the lock (a cache
hit costs no lock), else take the lock, load again (another process may just have built it),
else build into a temporary directory next to the artefact and move it into place with
:func:`os.replace`, sidecar last, so that readers never see a partial artefact.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import logging
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

from par4_pino._io import clean_stale_temporaries, temp_prefix
from par4_pino.codegen.errors import CodegenError, ToolchainUnavailableError

__all__ = [
    "Artefact",
    "cache_directory",
    "cached_build",
    "default_cache_dir",
    "env_true",
    "fsync",
    "locked",
    "read_sidecar",
    "sha256_file",
    "sha256_tree",
]

logger = logging.getLogger("par4_pino.codegen")

T = TypeVar("T")
_TRUE = {"1", "true", "yes", "on"}


def env_true(name: str) -> bool:
    """True when the environment variable ``name`` is set to 1, true, yes or on."""
    return os.environ.get(name, "").strip().lower() in _TRUE


def default_cache_dir() -> Path:
    """Cache directory: ``$PAR4_CACHE_DIR``, else ``$XDG_CACHE_HOME/par4_pino/codegen``, else
    ``~/.cache/par4_pino/codegen``."""
    env = os.environ.get("PAR4_CACHE_DIR", "").strip()
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME", "").strip()
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "par4_pino" / "codegen"


def cache_directory(cache_dir: str | Path | None) -> Path:
    """The cache directory to use (created if missing).

    Raises:
        ToolchainUnavailableError: it cannot be created.
    """
    directory = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ToolchainUnavailableError(
            f"cache directory {str(directory)!r} is unusable: {exc}"
        ) from exc
    return directory


@dataclass(frozen=True)
class Artefact:
    """Paths of one cached artefact: the artefact itself, its sidecar and its lock file."""

    path: Path
    meta: Path
    lock: Path

    @classmethod
    def at(cls, directory: Path, name: str, key: str, suffix: str = "") -> Artefact:
        """The artefact ``<name>-<key><suffix>`` in ``directory``."""
        stem = f"{name}-{key}"
        return cls(
            directory / (stem + suffix), directory / f"{stem}.json", directory / f"{stem}.lock"
        )


def sha256_file(path: Path) -> str:
    """sha256 hex digest of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def sha256_tree(directory: Path) -> dict[str, str]:
    """sha256 of every regular file below ``directory``, by relative POSIX path."""
    root = Path(directory)
    return {
        p.relative_to(root).as_posix(): sha256_file(p)
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def fsync(path: Path) -> None:
    """Flush a file's (or a directory's) data to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def read_sidecar(
    art: Artefact, key: str, checksum: tuple[str, Callable[[Path], object]] | None = None
) -> tuple[dict | None, str]:
    """The sidecar of ``art`` if it exists and records ``key``; else (None, why not).

    Args:
        art: the artefact.
        key: the key it must have been built for.
        checksum: (sidecar field, function of the artefact's path): the artefact must still
            give the recorded value (e.g. ``("sha256", sha256_file)``), else it is truncated
            or corrupt.
    """
    if not art.path.exists():
        return None, "no artefact"
    try:
        meta = json.loads(art.meta.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None, f"sidecar {art.meta.name} is missing"
    except (OSError, ValueError) as exc:
        return None, f"sidecar {art.meta.name} is unreadable: {exc}"
    if not isinstance(meta, dict) or meta.get("key") != key:
        return None, "stale artefact: the sidecar records a different key"
    if checksum is not None:
        field, compute = checksum
        try:
            value = compute(art.path)
        except OSError as exc:
            return None, f"cannot read {art.path.name}: {exc}"
        if value != meta.get(field):
            return None, f"checksum mismatch: {art.path.name} is truncated or corrupt"
    return meta, ""


@contextmanager
def locked(
    path: Path, waiting: Callable[[], AbstractContextManager] | None = None
) -> Iterator[None]:
    """Hold an exclusive flock(2) on ``path`` (created if missing).

    Args:
        path: the lock file.
        waiting: called, if the lock is held by someone else, for a context manager that is
            active while this process waits (e.g. a progress display).

    Raises:
        ToolchainUnavailableError: the lock file cannot be created (unusable cache directory).
    """
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise ToolchainUnavailableError(
            f"cache directory {str(path.parent)!r} is unusable: {exc}"
        ) from exc
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            with waiting() if waiting is not None else nullcontext():
                fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def _install(built: Path, art: Artefact, meta: dict, scratch: Path) -> None:
    """Move ``built`` (a file or a directory) to ``art.path``, then write the sidecar."""
    if built.is_dir():
        for p in built.rglob("*"):
            if p.is_file():
                fsync(p)
        if art.path.exists():  # a stale directory: move it aside, os.replace needs room
            old = scratch / "replaced"
            os.replace(art.path, old)
        os.replace(built, art.path)
    else:
        fsync(built)
        os.replace(built, art.path)
    meta_tmp = scratch / "meta.json"
    meta_tmp.write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    fsync(meta_tmp)
    os.replace(meta_tmp, art.meta)


#: How :func:`cached_build` obtained an artefact (its ``origin`` callback's argument).
LOADED, REUSED, BUILT = "loaded from cache", "reused (built by another process)", "compiled now"


def cached_build(
    art: Artefact,
    load: Callable[[], tuple[T | None, str]],
    build: Callable[[Path], tuple[Path, dict]],
    *,
    what: str,
    waiting: Callable[[], AbstractContextManager] | None = None,
    origin: Callable[[T, str], T] | None = None,
) -> T:
    """Load a cached artefact, or build it once under its lock and load it.

    A scratch directory left next to the artefact by a build killed with SIGKILL (ours by its
    name: :func:`par4_pino._io.temp_prefix`) is removed by the next build.

    Args:
        art: the artefact's paths.
        load: returns (the loaded artefact, "") or (None, why it cannot be used); it must
            check the sidecar (see :func:`read_sidecar`) and the artefact's checksum.
        build: given a private scratch directory next to the artefact, builds the artefact in
            it and returns (its path, the sidecar dict, which must hold the key).
        what: how to name the artefact in log messages (e.g. ``"library 'par4_model'"``).
        waiting: context manager factory shown while another process holds the lock
            (default: a line on stderr saying so, then how long this one has waited).
        origin: ``origin(artefact, how)`` labels the result with how it was obtained
            (:data:`LOADED`, :data:`REUSED` or :data:`BUILT`); default: unlabelled.

    Raises:
        CodegenError: a freshly built artefact does not load.
        ToolchainUnavailableError: the lock file cannot be created.
    """
    label = origin if origin is not None else (lambda got, _how: got)
    got, _ = load()
    if got is not None:
        logger.debug("cache hit for %s: %s", what, art.path)
        return label(got, LOADED)
    if waiting is None:

        def waiting() -> AbstractContextManager:
            from par4_pino.codegen.toolchain import progress

            return progress(
                f"par4_pino: waiting for another process building {what} (lock {art.lock})"
            )

    with locked(art.lock, waiting):
        got, why = load()
        if got is not None:
            logger.debug("reusing %s built by another process", art.path)
            return label(got, REUSED)
        if art.path.exists() or art.meta.exists():
            logger.warning("rebuilding %s: %s", art.path, why)
        else:
            logger.info("compiling %s into %s", what, art.path)
        clean_stale_temporaries(art.path.parent, ".")  # scratch of builds killed by SIGKILL
        scratch = Path(
            tempfile.mkdtemp(prefix=temp_prefix(art.path.stem), suffix=".tmp", dir=art.path.parent)
        )
        try:
            built, meta = build(scratch)
            _install(built, art, meta, scratch)
        finally:
            shutil.rmtree(scratch, ignore_errors=True)
        got, why = load()
        if got is None:
            raise CodegenError(f"freshly built {art.path} cannot be used: {why}")
        return label(got, BUILT)
