"""Child processes that do not outlive this one.

A child started in its own session (so that it and its children can be stopped as one
process group) no longer receives the terminal's signals, and ``atexit`` handlers and
finalisers do not run when this process is SIGKILLed (e.g. by a CI time-out): such a child
would be orphaned. :func:`popen_tied_to_parent` starts the child through a tiny Python
launcher that, on Linux, asks the kernel for a signal when its parent dies
(``prctl(PR_SET_PDEATHSIG)``), exits if the parent is already gone, and then ``exec``\\ s the
real program (same pid; the setting survives ``exec`` of anything but a set-user-ID,
set-group-ID or file-capability binary). Doing it in the child after ``exec`` avoids
``preexec_fn``, which is unsafe in a threaded parent.

Caveat (Linux semantics): "parent" is the *thread* that started the child; start tied
children from a thread that lives as long as they should (e.g. the main thread). On other
systems the child is started unchanged (the caller's own clean-up still applies).
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import signal
import subprocess
import sys

from .errors import InvalidInputError, InvalidTypeError

__all__ = ["launcher_argv", "popen_tied_to_parent", "stop_process_group"]

#: Seconds between SIGTERM and SIGKILL when stopping a process group.
STOP_GRACE = 5.0

#: The launcher: ``-c <code> <parent pid> <signal> <program> <args...>``. PR_SET_PDEATHSIG
#: is 1. The parent check closes the race of the parent dying before the ``prctl``.
_LAUNCHER = """
import os, sys
parent, sig, argv = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3:]
if sys.platform.startswith("linux"):
    import ctypes
    ctypes.CDLL(None, use_errno=True).prctl(1, sig, 0, 0, 0)
    if os.getppid() != parent:
        sys.exit(0)
os.execv(argv[0], argv)
"""


def launcher_argv(
    args: list[str] | tuple[str, ...], *, death_signal: int = signal.SIGTERM
) -> list[str]:
    """The command line that runs ``args`` with ``death_signal`` sent when this process dies.

    ``args[0]`` must be a path (it is not looked up on PATH); the command must be started
    by this process, since the launcher checks that its parent is this process.
    """
    return [
        sys.executable,
        "-I",
        "-c",
        _LAUNCHER,
        str(os.getpid()),
        str(int(death_signal)),
        *map(str, args),
    ]


def popen_tied_to_parent(
    args: list[str] | tuple[str, ...],
    *,
    death_signal: int = signal.SIGTERM,
    **kwargs,
) -> subprocess.Popen:
    """:class:`subprocess.Popen` of ``args``, which receives ``death_signal`` if we die.

    Args:
        args: the program and its arguments; ``args[0]`` is looked up on ``PATH`` (of
            ``kwargs["env"]`` if given) unless it contains a slash, in which case a
            relative path is taken from ``kwargs["cwd"]`` as :class:`subprocess.Popen` does.
        death_signal: what the child receives when this process (strictly: the calling
            thread) dies; SIGTERM lets it shut down cleanly.
        **kwargs: passed to :class:`subprocess.Popen` (e.g. ``start_new_session=True``);
            not ``executable``, ``shell`` or ``preexec_fn``.

    Returns:
        The process; its pid is the program's (the launcher ``exec``\\ s it).

    Raises:
        FileNotFoundError, PermissionError: if ``args[0]`` is missing or not executable
            (as :class:`subprocess.Popen` would), checked before starting anything.
        OSError: if the launcher cannot be started.
    """
    for key in ("executable", "shell", "preexec_fn"):
        if kwargs.get(key):
            raise InvalidTypeError(f"popen_tied_to_parent() does not support {key}=")
    if not args:
        raise InvalidInputError("args must name a program")
    prog = os.fspath(args[0])
    if os.sep in prog:
        # as for Popen, a relative path is taken from the child's working directory
        where = os.path.join(os.fspath(kwargs.get("cwd") or os.curdir), prog)
        if not os.path.isfile(where):
            raise FileNotFoundError(errno.ENOENT, os.strerror(errno.ENOENT), prog)
        if not os.access(where, os.X_OK):
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), prog)
        path = prog
    else:
        env = kwargs.get("env")
        found = shutil.which(prog, path=(env or os.environ).get("PATH", os.defpath))
        if found is None:
            raise FileNotFoundError(errno.ENOENT, os.strerror(errno.ENOENT), prog)
        path = found
    return subprocess.Popen(launcher_argv([path, *args[1:]], death_signal=death_signal), **kwargs)


def stop_process_group(proc: subprocess.Popen, *, grace: float = STOP_GRACE) -> None:
    """Stop the process group led by ``proc`` and reap the leader.

    SIGTERM, then SIGKILL if the leader has not exited after ``grace`` seconds; then a
    final SIGKILL to the group, so that no child of the leader (sharing its group) is left.
    The child must have been started with ``start_new_session=True``.
    """
    if proc.poll() is None:
        for sig in (signal.SIGTERM, signal.SIGKILL):
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, sig)
            try:
                proc.wait(grace)
                break
            except subprocess.TimeoutExpired:
                continue
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
