"""Exceptions and warnings of the code-generation layer.

They subclass :class:`par4_pino.errors.Par4Error` and the builtin a caller would catch, and
carry their evidence (the command, the compiler's exit status and stderr, the path).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from par4_pino.errors import Par4Error, UnknownNameError

__all__ = ["CodegenError", "CodegenWarning", "ExportError", "ToolchainUnavailableError"]


class CodegenWarning(UserWarning):
    """Compiled code is unavailable; an uncompiled path is used instead (the symbolic
    CasADi VM functions, or for the exact complete model the numeric Pinocchio model).

    Emitted at most once per process and per kind of artefact, naming the reason (no compiler
    found, missing headers, ``PAR4_NO_COMPILE`` set, unusable cache directory).
    """


class ToolchainUnavailableError(Par4Error, RuntimeError):
    """Nothing can be compiled here: no compiler, missing headers, an unusable cache directory,
    or compilation disabled with ``PAR4_NO_COMPILE``.

    Callers that have an uncompiled path take it after one :class:`CodegenWarning`; the message
    is the reason.

    Attributes:
        reason: why (the message).
    """

    def __init__(self, reason: str):
        self.reason = reason
        super().__init__(reason)


class CodegenError(Par4Error, RuntimeError):
    """Generating, compiling or loading C code failed.

    Attributes:
        command: the compiler command line that failed, or None if no compiler ran.
        returncode: the compiler's exit status, or None.
        stderr: the compiler's standard error (may be empty), or None.
    """

    def __init__(
        self,
        message: str,
        *,
        command: Sequence[str] | None = None,
        returncode: int | None = None,
        stderr: str | None = None,
    ):
        self.command = None if command is None else [str(c) for c in command]
        self.returncode = returncode
        self.stderr = stderr
        parts = [message]
        if self.command is not None:
            parts.append("command: " + " ".join(self.command))
        if returncode is not None:
            parts.append(f"exit status {returncode}")
        if stderr is not None:
            parts.append("compiler stderr:\n" + (stderr.strip() or "<empty>"))
        super().__init__("\n".join(parts))


class ExportError(Par4Error, OSError):
    """A C library cannot be exported to ``path``.

    Attributes:
        path: the output directory asked for.
        reason: why it was refused.
    """

    def __init__(self, path: str | Path, reason: str):
        self.path = Path(path)
        self.reason = reason
        super().__init__(f"cannot export C library to '{self.path}': {reason}")


class LibraryNameError(Par4Error, ValueError):
    """A C library name is not usable: not a C identifier, a C keyword, ``main``, a name of
    the C standard library (a header it would shadow, a system library it would clash
    with), or CasADi's prefix. Attributes: ``name``, ``reason``."""

    def __init__(self, name: object, reason: str):
        self.name, self.reason = name, reason
        super().__init__(f"library name {name!r} is not valid: {reason}")


class UnknownFunctionError(UnknownNameError, KeyError):
    """A name that is not a function of a library (``library["nope"]``): a KeyError too,
    as a mapping's lookup is."""

    __str__ = Exception.__str__  # the message, not KeyError's repr of it
