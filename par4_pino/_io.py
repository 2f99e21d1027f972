"""Files in and out: atomic outputs, output locks, our temporaries, and text inputs.

Outputs go to a temporary file beside the target, then ``os.replace``: a failure leaves the
target as it was and no temporary behind, and is an :class:`OutputError` naming the target.
Our temporaries are named so that :func:`clean_stale_temporaries` recognises those of a dead
writer; a long run holds :func:`output_lock` on its output; text inputs are read by
:func:`read_text_input` (a failure is a :class:`~par4_pino.errors.ParameterError`).

The naming and the rules: docs/failure-modes.md, §Outputs (Module notes: ``par4_pino._io``).
"""

from __future__ import annotations

import codecs
import contextvars
import errno
import fcntl
import hashlib
import math
import os
import re
import shutil
import socket
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

from par4_pino.errors import OutputError, OutputLockedError, ParameterError

from .errors import InvalidInputError, InvalidTypeError

__all__ = [
    "MAX_INPUT_BYTES",
    "STALE_AGE",
    "OutputError",
    "atomic_open",
    "atomic_write_bytes",
    "atomic_write_text",
    "clean_stale_temporaries",
    "format_figure",
    "output_lock",
    "staged_output_dir",
    "parse_text_input",
    "read_text_input",
    "temp_prefix",
]

#: Largest text input read (a parameter or widths file) [bytes]; ours are a few kB.
MAX_INPUT_BYTES = 16 * 2**20
#: One of our temporaries older than this [s] is stale even if its writer cannot be told dead
#: (another host, a reused pid, or a name from before pids were recorded).
STALE_AGE = 24 * 3600.0
#: Errors of a write itself (not of the caller's logic), reported with the target's path.
_WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO, errno.EROFS}
_HOST = hashlib.sha256(socket.gethostname().encode()).hexdigest()[:6]
_MARK = re.compile(r"\.par4\.(\d+)\.([0-9a-f]{6})\.")


def _read_umask() -> int:
    mask = os.umask(0)  # the only way to read it; done once, at import
    os.umask(mask)
    return mask


_UMASK = _read_umask()


def _file_mode(target: Path) -> int:
    """Permission bits for the new file: the target's if it exists, else 0o666 less umask."""
    try:
        return target.stat().st_mode & 0o7777
    except OSError:
        return 0o666 & ~_UMASK


def _fsync_dir(directory: Path) -> None:
    """Make a rename durable (best effort: not every filesystem allows it)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextmanager
def atomic_open(
    path: str | Path,
    mode: str = "w",
    *,
    encoding: str | None = "utf-8",
    newline: str | None = None,
    make_parents: bool = False,
) -> Iterator[IO]:
    """Open ``path`` for writing so that it appears complete or not at all.

    Yields a file object on a temporary file in the target's directory; on a clean exit
    from the ``with`` block the file is flushed, fsync'ed and renamed over ``path``; on an
    exception it is removed and ``path`` is untouched.

    Args:
        path: the target file.
        mode: ``"w"`` (text) or ``"wb"`` (binary).
        encoding, newline: as for :func:`open` (text mode only).
        make_parents: create missing parent directories first.

    Raises:
        OutputError: the directory is missing or unwritable, ``path`` is a directory, or
            writing or renaming fails.
    """
    if mode not in ("w", "wb"):
        raise InvalidInputError(f"mode must be 'w' or 'wb', got {mode!r}")
    check_path_type(path, "an output file")
    target = Path(path).expanduser()
    if target.is_symlink():  # write through the link: replace what it points to
        target = Path(os.path.realpath(target))
    if target.is_dir():
        raise OutputError(target, "it is a directory")
    if target.exists() and not target.is_file():
        raise OutputError(target, "it is not a regular file (a device, a pipe or a socket)")
    parent = target.parent
    try:
        if make_parents:
            parent.mkdir(parents=True, exist_ok=True)
        clean_stale_temporaries(parent, temp_stem(target.name))
        fd, tmp_name = tempfile.mkstemp(prefix=temp_prefix(target.name), suffix=".tmp", dir=parent)
    except OSError as exc:
        raise OutputError(target, exc.strerror or str(exc)) from None
    tmp = Path(tmp_name)
    kwargs = {} if "b" in mode else {"encoding": encoding, "newline": newline}
    try:
        os.fchmod(fd, _file_mode(target))
        fh = os.fdopen(fd, mode, **kwargs)
    except BaseException as exc:
        os.close(fd)
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise OutputError(target, exc.strerror or str(exc)) from None
        raise
    try:
        try:
            with fh:  # its close flushes too, and can fail on a full disk
                yield fh  # an exception of the caller's propagates unchanged...
                try:
                    fh.flush()
                    os.fsync(fh.fileno())
                except OSError as exc:
                    raise OutputError(target, exc.strerror or str(exc)) from None
        except OSError as exc:  # ...but a failed write (a full disk) names the target
            if isinstance(exc, OutputError) or not (
                exc.filename is None and exc.errno in _WRITE_ERRNOS
            ):
                raise
            raise OutputError(target, exc.strerror or str(exc)) from None
        pending = _TOGETHER.get()
        if pending is not None:  # inside atomic_together(): renamed when the block ends
            pending.append((tmp, target))
            return
        _rename(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _rename(tmp: Path, target: Path) -> None:
    try:
        os.replace(tmp, target)
    except OSError as exc:
        raise OutputError(target, exc.strerror or str(exc)) from None
    _fsync_dir(target.parent)


#: The renames :func:`atomic_together` holds back (None outside it).
_TOGETHER: contextvars.ContextVar[list | None] = contextvars.ContextVar("together", default=None)


@contextmanager
def atomic_together() -> Iterator[None]:
    """Files written with :func:`atomic_open` in this block appear together: each is
    written whole to its temporary, and all are renamed over their targets when the block
    ends cleanly; on an exception none appears (a result is never left without its run
    file). Nested blocks join the outer one.
    """
    if _TOGETHER.get() is not None:
        yield
        return
    pending: list[tuple[Path, Path]] = []
    token = _TOGETHER.set(pending)
    try:
        yield
    except BaseException:
        for tmp, _ in pending:
            tmp.unlink(missing_ok=True)
        raise
    finally:
        _TOGETHER.reset(token)
    for k, (tmp, target) in enumerate(pending):
        try:
            _rename(tmp, target)
        except BaseException:
            for later, _ in pending[k:]:
                later.unlink(missing_ok=True)
            raise


def atomic_write_text(path: str | Path, text: str, **kwargs) -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_open`); return the path."""
    with atomic_open(path, "w", **kwargs) as fh:
        fh.write(text)
    return Path(path)


def atomic_write_bytes(path: str | Path, data: bytes, *, make_parents: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_open`); return the path."""
    with atomic_open(path, "wb", encoding=None, make_parents=make_parents) as fh:
        fh.write(data)
    return Path(path)


def output_dir(path: str | os.PathLike) -> Path:
    """``path`` as a writable directory, created with its parents if missing.

    Checked before long work starts, so a bad output path fails at once.

    Raises:
        OutputError: the directory cannot be created or written.
    """
    out = Path(path).expanduser()
    if out.exists() and not out.is_dir():
        raise OutputError(out, "it exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".par4-probe."):
            pass
    except OSError as exc:
        raise OutputError(out, exc.strerror or str(exc)) from None
    return out


def _existing_ancestor(path: Path) -> Path:
    for parent in path.parents:
        if parent.is_dir():
            return parent
    return Path.cwd()  # pragma: no cover - a relative path's parents end at "."


@contextmanager
def staged_output_dir(path: str | os.PathLike) -> Iterator[Path]:
    """Write an output directory so that it appears only when the command succeeds.

    Yields a temporary directory, a sibling of ``path`` (named as our temporaries are, so a
    killed writer's is cleaned up by the next one); on a clean exit its files are published:
    renamed to ``path`` if ``path`` does not exist (its missing parents are created then), or
    moved into the existing ``path`` one by one with ``os.replace`` (each file of the same
    name replaced atomically, other files left alone). On an exception the temporary is
    removed and ``path`` is as it was, or absent.

    Raises:
        OutputError: ``path`` is a file, or it or its nearest existing parent is not
            writable (at once, before the work).
    """
    target = _named(path)
    if target.exists() and not target.is_dir():
        raise OutputError(target, "it exists and is not a directory")
    for parent in target.parents:  # a missing parent is made at the end: can it be?
        if parent.is_dir():
            break
        if parent.exists() or parent.is_symlink():
            raise OutputError(target, f"{parent} is not a directory")
    where = target.parent if target.parent.is_dir() else _existing_ancestor(target)
    try:
        if target.is_dir():  # an existing output: writable? (probe before the work)
            with tempfile.NamedTemporaryFile(dir=target, prefix=".par4-probe."):
                pass
        clean_stale_temporaries(where, temp_stem(target.name))
        tmp = Path(tempfile.mkdtemp(prefix=temp_prefix(target.name), suffix=".tmp", dir=where))
        os.chmod(tmp, 0o777 & ~_UMASK)  # mkdtemp's is 0o700: the directory as mkdir makes it
    except OSError as exc:
        raise OutputError(target, exc.strerror or str(exc)) from None
    try:
        yield tmp
        _publish(tmp, target)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _publish(tmp: Path, target: Path) -> None:
    """Move the staged tree ``tmp`` to ``target`` (see :func:`staged_output_dir`)."""
    try:
        if not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            try:
                os.rename(tmp, target)
                _fsync_dir(target.parent)
                return
            except OSError:
                if not target.is_dir():  # not "created meanwhile": a real failure
                    raise
        for src in sorted(tmp.rglob("*")):
            dest = target / src.relative_to(tmp)
            if src.is_dir():
                dest.mkdir(exist_ok=True)
            else:
                os.replace(src, dest)
        _fsync_dir(target)
    except OSError as exc:
        raise OutputError(target, exc.strerror or str(exc)) from None


# ---------------------------------------------------------------------------------- locks
def _named(path: str | os.PathLike) -> Path:
    """``path`` with a last component (``.`` and ``..`` made absolute: they have none)."""
    p = Path(path).expanduser()
    return Path(os.path.abspath(p)) if p.name in ("", "..") else p


def _lock_path(target: Path) -> Path:
    return target.with_name(f"{target.name}.lock")


@contextmanager
def output_lock(path: str | os.PathLike) -> Iterator[Path]:
    """Hold an exclusive lock on the output ``path`` (a file or a directory) while writing it.

    The lock is ``flock(2)`` on ``<path>.lock`` beside the output, holding the holder's pid;
    it is removed on release and released by the kernel if the holder dies (even by SIGKILL).
    A second run asking for the same output is refused at once.

    Raises:
        OutputLockedError: another process holds the lock (the message gives its pid).
        OutputError: the lock file cannot be created (a missing or unwritable directory).
    """
    target = _named(path)
    lock = _lock_path(target)
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise OutputError(target, exc.strerror or str(exc)) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_pid(fd)
            os.close(fd)
            raise OutputLockedError(target, holder, lock) from None
        try:
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # the holder released and removed it meanwhile: lock the new file
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield target
    finally:
        try:
            os.unlink(lock)  # while holding it: a waiter then retries on a fresh file
        except OSError:
            pass
        os.close(fd)


def _read_pid(fd: int) -> int | None:
    try:
        text = os.pread(fd, 32, 0).decode("ascii").strip()
        return int(text) if text else None
    except (OSError, ValueError):
        return None


# ---------------------------------------------------------------------------------- temporaries
#: Longest name a temporary keeps of its target's (a long name is cut and hashed): with the
#: suffixes the temporary's name stays within the 255 bytes of a file name.
_TEMP_STEM = 160


def temp_stem(name: str) -> str:
    """``.<name>.``, its name cut to :data:`_TEMP_STEM` bytes plus a hash when longer: what
    our temporaries for ``name`` start with (:func:`clean_stale_temporaries` looks for it)."""
    if len(name.encode()) > _TEMP_STEM:
        digest = hashlib.sha256(name.encode()).hexdigest()[:12]
        name = name.encode()[: _TEMP_STEM - 13].decode(errors="ignore") + "~" + digest
    return f".{name}."


def temp_prefix(name: str) -> str:
    """The prefix of our temporaries for ``name``: ``.<name>.par4.<pid>.<host>.``."""
    return f"{temp_stem(name)}par4.{os.getpid()}.{_HOST}."


def _writer_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # exists, owned by someone else
        return True
    return True


def clean_stale_temporaries(directory: str | os.PathLike, prefix: str) -> list[Path]:
    """Remove our stale temporaries in ``directory`` whose names start with ``prefix``.

    A temporary (``<prefix>...tmp``, a file or a directory) is stale when the pid in its name
    is a dead process of this host, or when it is older than :data:`STALE_AGE`. Best effort:
    an entry that cannot be removed (or that another process removes first) is skipped.

    Returns:
        The entries removed.
    """
    removed = []
    now = time.time()
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return removed
    for entry in entries:
        if not (entry.name.startswith(prefix) and entry.name.endswith(".tmp")):
            continue
        mark = _MARK.search(entry.name, len(prefix) - 1)
        try:
            age = now - entry.stat(follow_symlinks=False).st_mtime
        except OSError:
            continue
        dead = mark is not None and mark[2] == _HOST and not _writer_alive(int(mark[1]))
        if not (dead or age > STALE_AGE):
            continue
        try:
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(entry.path)
            else:
                os.unlink(entry.path)
            removed.append(Path(entry.path))
        except OSError:
            pass
    return removed


def format_figure(value: float | None, spec: str = ".6g", missing: str | None = None) -> str:
    """``value`` formatted by ``spec``; a figure that does not exist (None, NaN, inf) as the
    text ``missing`` (``"n/a"``, ``"not converged"``), right-aligned to the width of
    ``spec``. The one rule of every report of the package: JSON writes such a figure as
    null (:func:`to_plain`), text as ``missing``.

    Without ``missing`` a non-finite value is formatted as it is (``nan``): pass ``missing``
    only for figures that may legitimately not exist, never to hide a failed computation
    (the CLI's last gate refuses a printed ``nan``).
    """
    if value is None or not math.isfinite(float(value)):
        if missing is not None:
            width = re.match(r"[<>^]?(\d*)", spec.lstrip("+- ")).group(1)
            return missing.rjust(int(width)) if width else missing
        value = math.nan if value is None else value
    return format(float(value), spec)


def to_plain(obj: Any) -> Any:
    """Plain data for strict JSON: numpy arrays and scalars (nested in dicts, lists, tuples)
    as Python lists and numbers, paths as strings, keys as strings.

    Non-finite floats (an infinite condition number at a singularity) become ``None``.
    """
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind == "f" and not np.isfinite(obj).all():
            return to_plain(obj.astype(object))
        if obj.dtype == object:
            return [to_plain(v) for v in obj]
        return obj.tolist()
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None  # JSON has no inf or nan
    if isinstance(obj, dict):
        return {str(k): to_plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_plain(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    return obj


# ---------------------------------------------------------------------------------- inputs
def check_path_type(path: Any, what: str) -> None:
    """InvalidTypeError unless ``path`` is a str or an ``os.PathLike`` (naming ``what``)."""
    if not isinstance(path, str | os.PathLike) or (isinstance(path, str) and not path):
        raise InvalidTypeError(f"{what}: a path must be a non-empty str or Path, got {path!r}")


_BOMS = (
    (codecs.BOM_UTF32_LE, "UTF-32"),
    (codecs.BOM_UTF32_BE, "UTF-32"),
    (codecs.BOM_UTF16_LE, "UTF-16"),
    (codecs.BOM_UTF16_BE, "UTF-16"),
)


def read_text_input(path: str | os.PathLike, *, field: str = "<file>") -> str:
    """The text of an input file, decoded as UTF-8 (a UTF-8 byte-order mark is dropped).

    Args:
        path: the file.
        field: the field to name in errors (``"<file>"``, ``"widths"``).

    Raises:
        ParameterError: naming the file: it cannot be read, is larger than
            :data:`MAX_INPUT_BYTES`, is UTF-16 or UTF-32 (save it as UTF-8), holds NUL bytes,
            or is not UTF-8 (the offset and line of the first bad byte).
    """
    check_path_type(path, field)
    src = str(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_INPUT_BYTES + 1)
    except OSError as exc:
        raise ParameterError(field, f"cannot read: {exc.strerror or exc}", src) from None
    if len(data) > MAX_INPUT_BYTES:
        raise ParameterError(field, f"larger than {MAX_INPUT_BYTES} bytes: not an input file", src)
    for bom, name in _BOMS:
        if data.startswith(bom):
            raise ParameterError(field, f"is {name} text; save it as UTF-8", src)
    if data.startswith(codecs.BOM_UTF8):
        data = data[len(codecs.BOM_UTF8) :]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ParameterError(
            field,
            f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}, line {line}); "
            "save it as UTF-8",
            src,
        ) from None
    if "\x00" in text:
        raise ParameterError(field, "holds NUL bytes (UTF-16 text?); save it as UTF-8", src)
    return text


def parse_text_input(
    path: str | os.PathLike, parse: Callable[[str], Any], *, kind: str, field: str = "<file>"
) -> Any:
    """``parse(read_text_input(path))``, every failure a ParameterError naming the file.

    Args:
        path: the file.
        parse: the parser (``tomllib.loads``, ``json.loads``); its ``ValueError`` (which
            ``TOMLDecodeError`` and ``JSONDecodeError`` are) is "not valid ``kind``".
        kind: the format's name for messages (``"TOML"``, ``"JSON"``).
        field: the field to name in errors.

    Raises:
        ParameterError: see :func:`read_text_input`; not valid ``kind``; nested too deeply
            (RecursionError); a number out of range (OverflowError).
    """
    text = read_text_input(path, field=field)
    src = str(path)
    try:
        return parse(text)
    except RecursionError:
        raise ParameterError(field, f"not valid {kind}: nested too deeply", src) from None
    except OverflowError as exc:
        raise ParameterError(
            field, f"not valid {kind}: a number is out of range ({exc})", src
        ) from None
    except ValueError as exc:
        raise ParameterError(field, f"not valid {kind}: {exc}", src) from None
