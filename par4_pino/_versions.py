"""The versions saved with every result: Python and the numerical libraries."""

from __future__ import annotations

import platform


def versions() -> dict[str, str]:
    """Versions of Python, numpy, CasADi, Pinocchio and par4_pino (what produced a result)."""
    import casadi
    import numpy as np

    from ._version import __version__

    out = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "casadi": casadi.__version__,
        "par4_pino": __version__,
    }
    try:
        import pinocchio

        out["pinocchio"] = pinocchio.__version__
    except ImportError:  # pragma: no cover - pin is a dependency
        pass
    return out
