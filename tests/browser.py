"""Headless Chromium over the DevTools protocol: load a page, evaluate JavaScript, screenshot.

For checking that a page renders (the viewer's live page, an exported scene, a report)
the way a person would see it. Chromium runs as on this project's machines: Debian's
``chromium`` with ``--headless --no-sandbox --disable-gpu`` (WebGL through SwiftShader),
the background-networking switches off, and a fresh profile directory that is removed on
close. The browser is started in its own process group, and :meth:`HeadlessChromium.close`
(also on leaving ``with``, on garbage collection and at exit) kills the whole group; on Linux
the browser also receives SIGTERM if this process dies first (even by SIGKILL), and takes its
renderers down with it (:func:`par4_pino._proc.popen_tied_to_parent`).

Example::

    with HeadlessChromium() as browser:
        browser.navigate("file:///tmp/scene.html")
        browser.wait_for("typeof viewer !== 'undefined'")
        png = browser.screenshot()
        print(image_stats(png).std)

Needs the ``websocket-client`` package (a test dependency) and, for :func:`image_stats`,
Pillow (a dependency of meshcat).
"""

from __future__ import annotations

import base64
import contextlib
import itertools
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from par4_pino._proc import popen_tied_to_parent, stop_process_group
from par4_pino.viewer.errors import ViewerError

__all__ = [
    "CHROMIUM_FLAGS",
    "BrowserError",
    "HeadlessChromium",
    "ImageStats",
    "changed_fraction",
    "find_chromium",
    "headless_screenshot",
    "image_stats",
]

#: Switches every run uses (see the module docstring).
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--disable-dev-shm-usage",
    "--mute-audio",
    "--enable-unsafe-swiftshader",
    "--hide-scrollbars",
)
#: Longest URL kept in :attr:`HeadlessChromium.requests`.
URL_CHARS = 200
#: Where Debian installs Chromium; ``PAR4_CHROMIUM`` overrides it.
DEFAULT_CHROMIUM = "/usr/bin/chromium"


class BrowserError(ViewerError):
    """Chromium cannot be started, a page does not load, or a script throws."""


def find_chromium() -> str | None:
    """Path of the Chromium executable (``$PAR4_CHROMIUM``, /usr/bin/chromium, PATH), or None."""
    env = os.environ.get("PAR4_CHROMIUM")
    for cand in (env, DEFAULT_CHROMIUM, shutil.which("chromium"), shutil.which("chromium-browser")):
        if cand and os.path.isfile(cand) and os.access(cand, os.X_OK):
            return cand
    return None


def _kill_group(proc: subprocess.Popen, profile: str) -> None:
    """Stop the browser's process group (renderer, GPU, zygote share it); remove its profile
    directory."""
    stop_process_group(proc)
    shutil.rmtree(profile, ignore_errors=True)


class HeadlessChromium:
    """One headless Chromium with one page, driven over the DevTools protocol.

    Args:
        width: the page's viewport width [CSS px].
        height: the page's viewport height [CSS px].
        executable: Chromium (default: :func:`find_chromium`).
        timeout: default seconds for a command, a page load or a wait.
        extra_flags: more command-line switches.

    Attributes:
        pid: the browser's process id (its process group id too).
        requests: URLs the page requested since the last :meth:`navigate` (each cut to
            :data:`URL_CHARS` characters: data: URLs can be megabytes).
        exceptions: uncaught JavaScript exceptions (text) since the last :meth:`navigate`.

    Raises:
        BrowserError: if Chromium is missing, exits, or opens no DevTools port in time.
    """

    def __init__(
        self,
        *,
        width: int = 800,
        height: int = 600,
        executable: str | None = None,
        timeout: float = 30.0,
        extra_flags: tuple[str, ...] = (),
    ):
        import websocket  # websocket-client

        exe = executable or find_chromium()
        if exe is None:
            raise BrowserError(
                "Chromium not found (install Debian's 'chromium' or set PAR4_CHROMIUM)"
            )
        self.timeout = float(timeout)
        self.width, self.height = int(width), int(height)
        self.requests: list[str] = []
        self.exceptions: list[str] = []
        self._ids = itertools.count(1)
        self._events: list[dict] = []
        self._loads = 0
        self._profile = tempfile.mkdtemp(prefix="par4-chromium-")
        args = [
            exe,
            *CHROMIUM_FLAGS,
            *extra_flags,
            f"--user-data-dir={self._profile}",
            "--remote-debugging-port=0",
            "--remote-debugging-address=127.0.0.1",
            f"--window-size={self.width},{self.height}",
            "about:blank",
        ]
        try:
            # SIGTERM if this process dies first (e.g. SIGKILLed): Chromium then shuts
            # down with its renderers instead of being orphaned (see par4_pino._proc).
            self._proc = popen_tied_to_parent(
                args,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                start_new_session=True,
            )
        except OSError as exc:
            shutil.rmtree(self._profile, ignore_errors=True)
            raise BrowserError(f"cannot start {exe}: {exc}") from None
        self.pid = self._proc.pid
        self._finalizer = weakref.finalize(self, _kill_group, self._proc, self._profile)
        self._ws = None
        try:
            ws_url = self._devtools_url()
            self._ws = websocket.create_connection(
                ws_url, timeout=self.timeout, suppress_origin=True
            )
            target = self._call("Target.createTarget", {"url": "about:blank"})["targetId"]
            self._session = self._call(
                "Target.attachToTarget", {"targetId": target, "flatten": True}
            )["sessionId"]
            for domain in ("Page", "Runtime", "Network"):
                self.send(f"{domain}.enable")
            self.send(
                "Emulation.setDeviceMetricsOverride",
                {
                    "width": self.width,
                    "height": self.height,
                    "deviceScaleFactor": 1,
                    "mobile": False,
                },
            )
        except BaseException:
            self.close()
            raise

    def _devtools_url(self) -> str:
        port_file = Path(self._profile) / "DevToolsActivePort"
        deadline = time.monotonic() + self.timeout
        while time.monotonic() < deadline:
            if self._proc.poll() is not None:
                raise BrowserError(f"Chromium exited with status {self._proc.returncode}")
            with contextlib.suppress(OSError):
                lines = port_file.read_text().split()
                if len(lines) >= 2:
                    return f"ws://127.0.0.1:{int(lines[0])}{lines[1]}"
            time.sleep(0.05)
        raise BrowserError(f"Chromium opened no DevTools port within {self.timeout:g} s")

    # ------------------------------------------------------------------ protocol
    def _call(
        self,
        method: str,
        params: dict | None = None,
        session: str | None = None,
        timeout: float | None = None,
    ) -> dict:
        if self._ws is None:
            raise BrowserError("the browser is closed")
        msg_id = next(self._ids)
        msg: dict[str, Any] = {"id": msg_id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        self._ws.send(json.dumps(msg))
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while True:
            reply = self._receive(deadline, method)
            if reply.get("id") == msg_id:
                if "error" in reply:
                    raise BrowserError(f"{method}: {reply['error'].get('message', reply)}")
                return reply.get("result", {})
            self._on_event(reply)

    def _receive(self, deadline: float, what: str) -> dict:
        import websocket

        left = deadline - time.monotonic()
        if left <= 0:
            raise BrowserError(f"no answer to {what} in time")
        self._ws.settimeout(left)
        try:
            return json.loads(self._ws.recv())
        except websocket.WebSocketTimeoutException:
            raise BrowserError(f"no answer to {what} in time") from None
        except (websocket.WebSocketException, OSError) as exc:
            raise BrowserError(f"lost the DevTools connection during {what}: {exc}") from None

    def _on_event(self, event: dict) -> None:
        method = event.get("method", "")
        p = event.get("params", {})
        if method == "Network.requestWillBeSent":
            self.requests.append(p.get("request", {}).get("url", "")[:URL_CHARS])
        elif method == "Page.loadEventFired":
            self._loads += 1
        elif method == "Runtime.exceptionThrown":
            d = p.get("exceptionDetails", {})
            self.exceptions.append(d.get("exception", {}).get("description") or d.get("text", ""))
        self._events.append(event)
        del self._events[:-200]

    def send(
        self, method: str, params: dict | None = None, *, timeout: float | None = None
    ) -> dict:
        """Send one DevTools command to the page; return its result."""
        return self._call(method, params, self._session, timeout)

    # ------------------------------------------------------------------ page
    def navigate(self, url: str, *, timeout: float | None = None) -> None:
        """Load ``url`` and wait for its load event.

        Raises:
            BrowserError: if the page fails to load or does not finish in time.
        """
        self.requests, self.exceptions, self._events, self._loads = [], [], [], 0
        res = self.send("Page.navigate", {"url": url}, timeout=timeout)
        if res.get("errorText"):
            raise BrowserError(f"cannot load {url}: {res['errorText']}")
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while not self._loads:
            self._on_event(self._receive(deadline, f"the load of {url}"))

    def evaluate(
        self, expression: str, *, await_promise: bool = True, timeout: float | None = None
    ) -> Any:
        """Evaluate a JavaScript expression in the page; return its value (JSON-able).

        Raises:
            BrowserError: if the script throws.
        """
        res = self.send(
            "Runtime.evaluate",
            {"expression": expression, "returnByValue": True, "awaitPromise": await_promise},
            timeout=timeout,
        )
        if "exceptionDetails" in res:
            d = res["exceptionDetails"]
            text = d.get("exception", {}).get("description") or d.get("text", "")
            raise BrowserError(f"script failed: {text.splitlines()[0] if text else d}")
        return res.get("result", {}).get("value")

    def wait_for(
        self, predicate: str, *, timeout: float | None = None, interval: float = 0.1
    ) -> Any:
        """Poll the JavaScript ``predicate`` until it is truthy; return its value.

        Raises:
            BrowserError: if it stays falsy for ``timeout`` seconds (default: the browser's).
        """
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        last = None
        while time.monotonic() < deadline:
            with contextlib.suppress(BrowserError):
                last = self.evaluate(
                    f"(() => {{ try {{ return ({predicate}); }} catch (e) {{ return null; }} }})()"
                )
                if last:
                    return last
            time.sleep(interval)
        raise BrowserError(f"timed out waiting for {predicate!r} (last value {last!r})")

    def screenshot(self, path: str | Path | None = None) -> bytes:
        """A PNG of the viewport (after the next paint); written to ``path`` if given."""
        self.evaluate(
            "new Promise(r => requestAnimationFrame(() => requestAnimationFrame(() => r(true))))"
        )
        data = base64.b64decode(self.send("Page.captureScreenshot", {"format": "png"})["data"])
        if path is not None:
            Path(path).write_bytes(data)
        return data

    # ------------------------------------------------------------------ lifecycle
    @property
    def running(self) -> bool:
        """True while the browser process is alive."""
        return self._proc.poll() is None

    def close(self) -> None:
        """Close the connection, kill the browser's process group, remove its profile."""
        if self._ws is not None:
            with contextlib.suppress(Exception):
                self._ws.close()
            self._ws = None
        self._finalizer()

    def __enter__(self) -> HeadlessChromium:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class ImageStats:
    """Pixel statistics of an image.

    Attributes:
        width, height: size [px].
        std: standard deviation of the grey level over all pixels (0–255).
        distinct: number of distinct RGB colours.
    """

    width: int
    height: int
    std: float
    distinct: int


def _rgb(png: bytes):
    import io

    import numpy as np
    from PIL import Image

    with Image.open(io.BytesIO(png)) as im:
        return np.asarray(im.convert("RGB"), dtype=np.int16)


def image_stats(png: bytes) -> ImageStats:
    """:class:`ImageStats` of a PNG (needs Pillow)."""
    import numpy as np

    a = _rgb(png)
    flat = a.reshape(-1, 3)
    key = flat.astype(np.int32)
    distinct = int(np.unique(key[:, 0] * 65536 + key[:, 1] * 256 + key[:, 2]).size)
    return ImageStats(
        width=a.shape[1], height=a.shape[0], std=float(a.mean(axis=2).std()), distinct=distinct
    )


def changed_fraction(png_a: bytes, png_b: bytes, threshold: int = 24) -> float:
    """Fraction of pixels whose colour differs by more than ``threshold`` (max over RGB)."""
    import numpy as np

    a, b = _rgb(png_a), _rgb(png_b)
    if a.shape != b.shape:
        raise ValueError(f"images differ in size: {a.shape} vs {b.shape}")
    return float(np.mean(np.abs(a - b).max(axis=2) > threshold))


def headless_screenshot(
    url: str,
    path: str | Path,
    *,
    width: int = 800,
    height: int = 600,
    ready: str | None = None,
    settle: float = 0.5,
    timeout: float = 30.0,
) -> Path:
    """Load ``url`` in a fresh headless Chromium and write a PNG screenshot to ``path``.

    Args:
        url: the page (``http://``, ``file://``).
        path: the PNG to write.
        width: viewport width [px].
        height: viewport height [px].
        ready: a JavaScript predicate to wait for before the shot (e.g. the scene is built).
        settle: extra seconds to wait before the shot (rendering, animation).
        timeout: seconds for the load and for ``ready``.
    """
    with HeadlessChromium(width=width, height=height, timeout=timeout) as browser:
        browser.navigate(url)
        if ready:
            browser.wait_for(ready)
        time.sleep(settle)
        browser.screenshot(path)
    return Path(path)


if __name__ == "__main__":  # pragma: no cover - manual use: python -m ... URL OUT.png
    headless_screenshot(
        sys.argv[1], sys.argv[2], settle=float(sys.argv[3]) if len(sys.argv) > 3 else 1.0
    )
