"""Meshcat viewer of the complete robot, and headless-browser checks of pages.

* :class:`RobotViewer`: the closed-chain robot in meshcat (its own server, always stopped),
  ``display(theta)``, ``animate(times, theta, ...)`` played by the browser, ``url()``,
  ``static_html()`` and ``export_html(path)`` (a self-contained animated page).
* :func:`animate_reference`, :func:`animate_result`: the reference cycle, a simulation run.
* :mod:`par4_pino.viewer.browser`: headless Chromium driven over the DevTools protocol
  (screenshots, JavaScript evaluation, network requests), for tests of any page.

Names are imported lazily: ``par4_pino.viewer.browser`` loads neither Pinocchio nor meshcat.
"""

from __future__ import annotations

import importlib
import warnings
from typing import TYPE_CHECKING, Any

# meshcat 0.3.2's server module imports zmq.eventloop.ioloop, which pyzmq deprecates; the
# warning concerns meshcat's code, not the caller's.
warnings.filterwarnings(
    "ignore", message=r"zmq\.eventloop\.ioloop is deprecated", category=DeprecationWarning
)

if TYPE_CHECKING:  # pragma: no cover
    from .errors import BrowserError, ViewerError
    from .viewer import (
        DEFAULT_FPS,
        AnimationInfo,
        RobotViewer,
        animate_reference,
        animate_result,
        frame_indices,
    )

_WHERE = {
    "DEFAULT_FPS": "viewer",
    "AnimationInfo": "viewer",
    "RobotViewer": "viewer",
    "BrowserError": "errors",
    "ViewerError": "errors",
    "animate_reference": "viewer",
    "animate_result": "viewer",
    "frame_indices": "viewer",
}

__all__ = [
    "DEFAULT_FPS",
    "AnimationInfo",
    "BrowserError",
    "RobotViewer",
    "ViewerError",
    "animate_reference",
    "animate_result",
    "frame_indices",
]


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
