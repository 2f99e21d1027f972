"""Atomic checkpoints for resumable optimisation runs.

A checkpoint is one ``.npz`` file (read with ``allow_pickle=False``) holding the optimiser's
arrays and a JSON ``__meta__`` (format, settings, objective fingerprint, RNG state,
counters), written atomically (temporary file, ``fsync``, ``os.replace``). Policy
(:func:`prepare_checkpoint`): an existing file is never overwritten without
``overwrite=True``; a resume validates it (a mismatch is a :class:`CheckpointError` naming
the file, left untouched); a resume without a file starts fresh.

The write sequence and the policy: docs/paper-notes.md, §Bat algorithm, Checkpoints (Module
notes: ``par4_pino.optimisation.checkpoint``).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import zipfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_bytes
from ..errors import InvalidInputError
from .errors import CheckpointError, OptimisationInputError

FORMAT = "par4_pino.checkpoint/1"
_META_KEY = "__meta__"


@dataclass(frozen=True)
class Checkpoint:
    """A loaded checkpoint.

    Attributes:
        path: where it was read from.
        arrays: name -> array.
        meta: the JSON metadata (``format``, ``settings``, ...).
    """

    path: Path
    arrays: dict[str, np.ndarray]
    meta: dict[str, Any]


def settings_digest(settings: Mapping[str, Any]) -> str:
    """SHA-256 of the canonical JSON of ``settings`` (sorted keys)."""
    blob = json.dumps(settings, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


def fingerprint_digest(identity: str) -> str:
    """SHA-256 of an objective's identity string."""
    return hashlib.sha256(identity.encode("utf-8")).hexdigest()


def write_checkpoint(
    path: str | os.PathLike, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]
) -> None:
    """Atomically write ``arrays`` and the JSON-serialisable ``meta`` to ``path`` (``.npz``)."""
    if _META_KEY in arrays:
        raise InvalidInputError(f"array name {_META_KEY!r} is reserved")
    doc = {"format": FORMAT, **meta}
    buf = io.BytesIO()
    np.savez(buf, **{_META_KEY: np.array(json.dumps(doc))}, **dict(arrays))
    atomic_write_bytes(path, buf.getvalue())


def read_checkpoint(path: str | os.PathLike, required: Iterable[str] = ()) -> Checkpoint:
    """Load and structurally validate a checkpoint; never modifies the file.

    Args:
        path: the ``.npz`` file.
        required: array names that must be present.

    Raises:
        CheckpointError: unreadable, truncated, not a checkpoint, another format, or an array
            missing. The message names the file.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            names = set(data.files)
            if _META_KEY not in names:
                raise CheckpointError(path, "not a par4_pino checkpoint (no metadata)")
            arrays = {k: data[k] for k in names if k != _META_KEY}
            meta_text = str(data[_META_KEY][()])
    except CheckpointError:
        raise
    except FileNotFoundError:
        raise CheckpointError(path, "file does not exist") from None
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, UnicodeError) as exc:
        raise CheckpointError(path, f"corrupt or unreadable ({type(exc).__name__}: {exc})") from exc
    try:
        meta = json.loads(meta_text)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError is a ValueError
        raise CheckpointError(path, f"corrupt metadata ({type(exc).__name__}: {exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        found = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise CheckpointError(path, f"format {found!r}, expected {FORMAT!r}")
    missing = sorted(set(required) - set(arrays))
    if missing:
        raise CheckpointError(path, f"missing arrays: {', '.join(missing)}")
    return Checkpoint(path=path, arrays=arrays, meta=meta)


def compare_settings(
    path: str | os.PathLike,
    stored: Mapping[str, Any],
    current: Mapping[str, Any],
    ignore: Iterable[str] = (),
) -> None:
    """Refuse a resume whose settings differ from the checkpoint's.

    Raises:
        CheckpointError: listing every differing key with both values.
    """
    skip = set(ignore)
    # Round-trip through JSON so tuples/lists and numpy scalars compare as stored.
    cur = json.loads(json.dumps(dict(current), default=str))
    keys = sorted((set(stored) | set(cur)) - skip)
    diffs = [
        f"{k}: checkpoint {stored.get(k, '<absent>')!r} != requested {cur.get(k, '<absent>')!r}"
        for k in keys
        if stored.get(k, "<absent>") != cur.get(k, "<absent>")
    ]
    if diffs:
        raise CheckpointError(path, "settings differ from this run's: " + "; ".join(diffs))


def prepare_checkpoint(
    path: str | os.PathLike | None, *, resume: bool, overwrite: bool, required: Iterable[str]
) -> Checkpoint | None:
    """Apply the resume/overwrite policy (module docstring) before any evaluation.

    Returns:
        The loaded checkpoint when resuming from an existing file, else ``None``.

    Raises:
        CheckpointError: existing file without ``resume``/``overwrite``, or a bad file.
        OptimisationInputError: (a ``ValueError``) ``resume`` or ``overwrite`` without a
            checkpoint path, or both at once.
    """
    if path is None:
        if resume or overwrite:
            raise OptimisationInputError("resume/overwrite need a checkpoint path")
        return None
    if resume and overwrite:
        raise OptimisationInputError("resume=True and overwrite=True contradict each other")
    p = Path(path)
    if p.is_dir():
        raise CheckpointError(p, "is a directory")
    if not p.exists():
        return None
    if resume:
        return read_checkpoint(p, required=required)
    if not overwrite:
        raise CheckpointError(
            p, "already exists; pass resume=True to continue it or overwrite=True to replace it"
        )
    return None
