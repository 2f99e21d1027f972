"""A meshcat server subprocess that is always stopped, and a zmq client that never hangs.

meshcat's own ``Visualizer()`` starts ``meshcat.servers.zmqserver`` in a new session, prints
to stdout and relies on ``atexit`` alone to stop it; its zmq REQ socket blocks forever when
the server is gone. :class:`MeshcatServer` starts the same server, reads its addresses from a
log file (never a pipe that could fill), and stops its whole process group on
:meth:`MeshcatServer.stop`, on garbage collection and at interpreter exit; on Linux the
server also receives SIGTERM if this process dies first
(:func:`par4_pino._proc.popen_tied_to_parent`). :class:`Window` is meshcat's
``ViewerWindow`` with send/receive time-outs.
"""

from __future__ import annotations

import contextlib
import os
import re
import subprocess
import sys
import tempfile
import time
import weakref
from pathlib import Path

import zmq
from meshcat.visualizer import ViewerWindow

from .._proc import popen_tied_to_parent, stop_process_group
from .errors import ViewerError

#: Seconds to wait for the server to print its addresses.
START_TIMEOUT = 30.0
#: Seconds to wait for the server to answer one command.
COMMAND_TIMEOUT = 30.0
#: Seconds between SIGTERM and SIGKILL when stopping.
STOP_GRACE = 5.0

_URLS = re.compile(r"^zmq_url=(\S+)\s*$.*?^web_url=(\S+)\s*$", re.M | re.S)


def _stop_process(proc: subprocess.Popen, log: Path | None) -> None:
    """Stop the server's process group (:func:`par4_pino._proc.stop_process_group`) and
    remove its log file."""
    stop_process_group(proc, grace=STOP_GRACE)
    if log is not None:
        with contextlib.suppress(OSError):
            log.unlink()


class MeshcatServer:
    """``python -m meshcat.servers.zmqserver`` as a child process that cannot be orphaned.

    Args:
        start_timeout: seconds to wait for the server's addresses.

    Attributes:
        pid: the server's process id (also its process group id).
        zmq_url: where the client sends commands, e.g. ``tcp://127.0.0.1:6000``.
        web_url: the page to open, e.g. ``http://127.0.0.1:7000/static/``.

    Raises:
        ViewerError: if the server exits or prints no addresses within ``start_timeout``.
    """

    def __init__(self, *, start_timeout: float = START_TIMEOUT):
        fd, name = tempfile.mkstemp(prefix="par4-meshcat-", suffix=".log")
        self._log = Path(name)
        try:
            # SIGTERM if this process dies first (see par4_pino._proc)
            self._proc = popen_tied_to_parent(
                [sys.executable, "-u", "-m", "meshcat.servers.zmqserver"],
                stdin=subprocess.DEVNULL,
                stdout=fd,
                stderr=fd,
                start_new_session=True,
                close_fds=True,
            )
        except OSError as exc:
            os.close(fd)
            self._log.unlink(missing_ok=True)
            raise ViewerError(f"cannot start the meshcat server: {exc}") from None
        os.close(fd)
        self.pid = self._proc.pid
        self._finalizer = weakref.finalize(self, _stop_process, self._proc, self._log)
        try:
            self.zmq_url, self.web_url = self._wait_for_urls(start_timeout)
        except BaseException:
            self.stop()
            raise

    def _wait_for_urls(self, timeout: float) -> tuple[str, str]:
        deadline = time.monotonic() + timeout
        text = ""
        while time.monotonic() < deadline:
            text = self._log.read_text(encoding="utf-8", errors="replace")
            m = _URLS.search(text)
            if m:
                return m.group(1), m.group(2)
            if self._proc.poll() is not None:
                tail = " | ".join(text.strip().splitlines()[-3:])
                raise ViewerError(
                    f"the meshcat server exited with status {self._proc.returncode}: {tail}"
                )
            time.sleep(0.05)
        raise ViewerError(f"the meshcat server printed no address within {timeout:g} s")

    @property
    def running(self) -> bool:
        """True while the server process is alive."""
        return self._proc.poll() is None

    def stop(self) -> None:
        """Stop the server and its process group (idempotent)."""
        self._finalizer()


class Window(ViewerWindow):
    """meshcat's ``ViewerWindow`` on an existing server, with time-outs and no printing.

    Args:
        zmq_url: the server's command address.
        web_url: its page, if known; asked from the server otherwise.
        timeout: seconds to wait for any answer.

    Raises:
        ViewerError: if the server does not answer.
    """

    def __init__(
        self, zmq_url: str, web_url: str | None = None, *, timeout: float = COMMAND_TIMEOUT
    ):
        self.server_proc = None
        self.zmq_url = zmq_url
        self._timeout_ms = int(timeout * 1000)
        self.connect_zmq()
        if web_url is None:
            self.web_url = self._call(super().request_web_url)
            # meshcat: asking for the URL before a browser connects can break the server's
            # receive callback until the client reconnects.
            self.connect_zmq()
        else:
            self.web_url = web_url

    def connect_zmq(self) -> None:
        old = getattr(self, "zmq_socket", None)
        if old is not None:
            old.close(linger=0)
        sock = self.context.socket(zmq.REQ)
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.RCVTIMEO, self._timeout_ms)
        sock.setsockopt(zmq.SNDTIMEO, self._timeout_ms)
        sock.connect(self.zmq_url)
        self.zmq_socket = sock

    def _call(self, fn, *args):
        if self.zmq_socket is None:
            raise ViewerError("the viewer is closed")
        try:
            return fn(*args)
        except zmq.Again:
            # A REQ socket that missed its reply is stuck: replace it before reporting.
            self.connect_zmq()
            raise ViewerError(
                f"the meshcat server at {self.zmq_url} did not answer within "
                f"{self._timeout_ms / 1000:g} s"
            ) from None
        except zmq.ZMQError as exc:
            raise ViewerError(f"meshcat server at {self.zmq_url}: {exc}") from None

    def send(self, command) -> None:
        self._call(super().send, command)

    def get_scene(self) -> str:
        return self._call(super().get_scene)

    def get_image(self):
        raise ViewerError(
            "capturing an image needs a browser attached to the viewer's page (a headless "
            "Chromium, as the project's tests do)"
        )

    def close(self) -> None:
        """Close the zmq socket (the server keeps running)."""
        if self.zmq_socket is not None:
            self.zmq_socket.close(linger=0)
            self.zmq_socket = None
