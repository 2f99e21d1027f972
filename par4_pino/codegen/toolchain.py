"""Compilers: finding them, naming them in cache keys, and running them with progress shown.

A compiler is found from an explicit argument, else an environment variable (``CC`` for C,
``CXX`` for C++), else the first of a list of names on ``PATH``. Its ``--version`` output goes
into every cache key, so a compiler upgrade rebuilds.

:func:`run_compiler` runs a command with its output captured in files, measures its wall time
and the peak resident memory of its process tree (``wait4``), enforces a timeout, and can show
progress on stderr while it runs: a spinner with the elapsed time on a terminal, a plain line
every :data:`PROGRESS_LINE_INTERVAL` seconds otherwise (logs, CI).
"""

from __future__ import annotations

import itertools
import os
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from par4_pino.codegen.errors import CodegenError, ToolchainUnavailableError

__all__ = [
    "C_COMPILERS",
    "CXX_COMPILERS",
    "Compiler",
    "CompilerRun",
    "find_compiler",
    "progress",
    "run_compiler",
]

#: Names tried on PATH for a C compiler (after ``$CC``).
C_COMPILERS = ("cc", "gcc", "clang")
#: Names tried on PATH for a C++ compiler (after ``$CXX``).
CXX_COMPILERS = ("c++", "g++", "clang++")
#: Seconds between two progress lines when stderr is not a terminal.
PROGRESS_LINE_INTERVAL = 30.0
_SPINNER = "|/-\\"


@dataclass(frozen=True)
class Compiler:
    """A resolved compiler.

    Attributes:
        argv: the executable's absolute path followed by any arguments given with it.
        version: its ``--version`` output and exit status (part of cache keys).
    """

    argv: tuple[str, ...]
    version: str


_version_cache: dict[tuple, str] = {}


def find_compiler(
    compiler: str | None, *, env: str = "CC", candidates: Sequence[str] = C_COMPILERS
) -> Compiler:
    """Resolve a compiler: ``compiler``, else ``$env``, else the first of ``candidates``.

    Raises:
        ToolchainUnavailableError: not found, not executable, or it cannot be run.
    """
    spec, origin = compiler, "the compiler argument"
    if spec is None:
        spec, origin = os.environ.get(env), env
    if spec is not None and spec.strip():
        tokens = shlex.split(spec)
        exe = shutil.which(tokens[0])
        if exe is None:
            raise ToolchainUnavailableError(
                f"compiler {tokens[0]!r} (from {origin}) not found or not executable"
            )
        argv = (exe, *tokens[1:])
    else:
        for candidate in candidates:
            exe = shutil.which(candidate)
            if exe is not None:
                break
        else:
            kind = "C++" if env == "CXX" else "C"
            raise ToolchainUnavailableError(
                f"no {kind} compiler found on PATH (tried {', '.join(candidates)}; set {env})"
            )
        argv = (exe,)
    return Compiler(argv=argv, version=_compiler_version(argv))


def _compiler_version(argv: tuple[str, ...]) -> str:
    try:
        st = os.stat(argv[0])
    except OSError as exc:
        raise ToolchainUnavailableError(f"compiler {argv[0]!r} cannot be inspected: {exc}") from exc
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
            raise ToolchainUnavailableError(f"compiler {argv[0]!r} cannot be run: {exc}") from exc
        _version_cache[cache_key] = text
    return text


@dataclass(frozen=True)
class CompilerRun:
    """What a finished compiler (or generator) run produced.

    Attributes:
        command: the command that ran.
        returncode: exit status (negative: killed by that signal).
        stdout, stderr: its output.
        seconds: wall time [s].
        max_rss_mb: peak resident memory of the largest process of its tree [MB].
    """

    command: tuple[str, ...]
    returncode: int
    stdout: str
    stderr: str
    seconds: float
    max_rss_mb: float

    def error(self, message: str) -> CodegenError:
        """A :class:`CodegenError` carrying this run's command, exit status and stderr."""
        return CodegenError(
            message, command=self.command, returncode=self.returncode, stderr=self.stderr
        )


@contextmanager
def progress(label: str, enabled: bool = True, *, delay: float = 0.0) -> Iterator[None]:
    """Show ``label`` and the elapsed time on stderr while the block runs.

    On a terminal: one status line rewritten twice a second with a spinner and the elapsed
    time. Otherwise: one line at the start and one every :data:`PROGRESS_LINE_INTERVAL`
    seconds (no carriage returns), so that CI logs stay readable. Both end with a line giving
    the total time. With ``delay`` [s], nothing is shown unless the block lasts longer (a
    build that turns out quick says nothing). (No tqdm: this package depends on casadi,
    numpy and the standard library.)
    """
    from par4_pino._progress import silenced

    if not enabled or silenced():
        yield
        return
    stream = sys.stderr
    tty = bool(getattr(stream, "isatty", lambda: False)())
    stop = threading.Event()
    shown = threading.Event()
    t0 = time.monotonic()

    def elapsed() -> str:
        s = int(time.monotonic() - t0)
        return f"{s // 60}:{s % 60:02d}"

    def tick() -> None:
        if delay > 0 and stop.wait(delay):
            return
        shown.set()
        if tty:
            for k in itertools.count():
                stream.write(f"\r{label} {_SPINNER[k % 4]} {elapsed()}")
                stream.flush()
                if stop.wait(0.5):
                    break
            stream.write("\r" + " " * (len(label) + 8) + "\r")
        else:
            stream.write(f"{label} ...\n")
            stream.flush()
            while not stop.wait(PROGRESS_LINE_INTERVAL):
                stream.write(f"{label}: {elapsed()} elapsed\n")
                stream.flush()

    thread = threading.Thread(target=tick, name="par4-progress", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
        if shown.is_set():
            stream.write(f"{label}: done in {elapsed()}\n")
            stream.flush()


def run_compiler(
    cmd: Sequence[str],
    *,
    cwd: Path,
    timeout: float,
    what: str,
    show: str | None = None,
    show_after: float = 0.0,
    failure: str | None = None,
) -> CompilerRun:
    """Run a compiler (or any build step's) command, measured, and return what it did.

    Args:
        cmd: the command.
        cwd: its working directory.
        timeout: longest run [s]; the process group is then killed.
        what: what is compiled, for error messages (e.g. ``"library 'par4_model'"``).
        show: a progress label to show on stderr while it runs, or None for none.
        show_after: show it only once the command has run this long [s].
        failure: if given, a non-zero exit raises ``CompilerRun.error(failure)``.

    Raises:
        ToolchainUnavailableError: the executable cannot be started.
        CodegenError: it ran longer than ``timeout`` (a hung compiler must not hold a build
            lock, and every process waiting on it, forever), or exited non-zero with
            ``failure`` given.
    """
    cmd = [str(c) for c in cmd]
    files = {"mode": "w+", "encoding": "utf-8", "errors": "replace"}
    with tempfile.TemporaryFile(**files) as out, tempfile.TemporaryFile(**files) as err:
        t0 = time.monotonic()
        try:
            proc = subprocess.Popen(
                cmd,
                cwd=cwd,
                stdout=out,
                stderr=err,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
            )
        except (FileNotFoundError, PermissionError) as exc:
            raise ToolchainUnavailableError(f"compiler {cmd[0]!r} cannot be run: {exc}") from exc
        try:
            with progress(show or "", enabled=show is not None, delay=show_after):
                status, usage = _wait(proc, t0 + timeout)
        except BaseException:  # e.g. KeyboardInterrupt: do not leave a compiler running
            _kill(proc)
            raise
        seconds = time.monotonic() - t0
        if status is None:
            raise CodegenError(f"compiling {what} took more than {timeout:.0f} s", command=cmd)
        out.seek(0)
        err.seek(0)
        text_out, text_err = out.read(), err.read()
    code = os.waitstatus_to_exitcode(status)
    run = CompilerRun(tuple(cmd), code, text_out, text_err, seconds, usage.ru_maxrss / 1024.0)
    if failure is not None and code != 0:
        raise run.error(failure)
    return run


def _wait(proc: subprocess.Popen, deadline: float):
    """Reap ``proc`` with wait4 (its rusage covers its waited-for children); (None, None) and
    the process group killed after ``deadline``."""
    pause = 0.001
    while True:
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        if pid == proc.pid:
            proc.returncode = os.waitstatus_to_exitcode(status)  # Popen must not wait again
            return status, usage
        if time.monotonic() > deadline:
            _kill(proc)
            return None, None
        time.sleep(pause)
        pause = min(2 * pause, 0.05)  # short compilations are not slowed by the polling


def _kill(proc: subprocess.Popen) -> None:
    """Kill ``proc``'s process group (the compiler and its children) and reap it."""
    if proc.returncode is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    os.wait4(proc.pid, 0)
    proc.returncode = -signal.SIGKILL
