"""Meshcat viewer of the complete robot.

* :class:`RobotViewer`: the closed-chain robot in meshcat (its own server, always stopped),
  ``display(theta)``, ``animate(times, theta, ...)`` played by the browser, ``url()``,
  ``static_html()`` and ``export_html(path)`` (a self-contained animated page).
* :func:`animate_reference`, :func:`animate_result`: the reference cycle, a simulation run.

The headless-Chromium machinery that checks these pages in a browser lives with the tests
(``tests/browser.py``, ``tests/probe.py``): users of the viewer do not need it.

Names are imported lazily (``import par4_pino.viewer`` loads neither Pinocchio nor meshcat).
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING

from .._lazy import lazy_exports

# meshcat 0.3.2's server module imports zmq.eventloop.ioloop, which pyzmq deprecates; the
# warning concerns meshcat's code, not the caller's.
warnings.filterwarnings(
    "ignore", message=r"zmq\.eventloop\.ioloop is deprecated", category=DeprecationWarning
)

if TYPE_CHECKING:  # pragma: no cover - names for type checkers; loaded lazily below
    from .errors import ViewerError  # noqa: F401
    from .viewer import (  # noqa: F401
        DEFAULT_FPS,
        AnimationInfo,
        RobotViewer,
        animate_reference,
        animate_result,
        frame_indices,
    )

#: The modules whose ``__all__`` this package exports, light ones first.
_MODULES = (
    "errors",
    "viewer",
)

__getattr__ = lazy_exports(__name__, _MODULES)
