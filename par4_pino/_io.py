"""Atomic output files: write to a temporary file beside the target, then ``os.replace``.

A failure at any point (an exception while writing, a full disk, an unwritable directory)
leaves the target as it was and no temporary file behind. Every failure to write is an
:class:`OutputError` naming the target path, which the CLI reports as one line.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from par4_pino.errors import OutputError

__all__ = ["OutputError", "atomic_open", "atomic_write_bytes", "atomic_write_text"]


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
        raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
    target = Path(path).expanduser()
    if target.is_dir():
        raise OutputError(target, "it is a directory")
    parent = target.parent
    try:
        if make_parents:
            parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent)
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
        with fh:
            yield fh  # an exception of the caller's propagates unchanged
            try:
                fh.flush()
                os.fsync(fh.fileno())
            except OSError as exc:
                raise OutputError(target, exc.strerror or str(exc)) from None
        try:
            os.replace(tmp, target)
        except OSError as exc:
            raise OutputError(target, exc.strerror or str(exc)) from None
        _fsync_dir(parent)
    except BaseException:
        tmp.unlink(missing_ok=True)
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
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".par4-probe."):
            pass
    except OSError as exc:
        raise OutputError(out, exc.strerror or str(exc)) from None
    return out
