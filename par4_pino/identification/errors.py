"""The identification's errors, in one place.

Every one is a :class:`~par4_pino.errors.Par4Error` that also derives from ``ValueError``
(bad data, a fit that cannot be trusted), so ``except ValueError`` keeps working. The CLI
turns them into one line on stderr and exit status 1 (a data or run error).
"""

from __future__ import annotations

from ..errors import Par4Error

__all__ = [
    "DataError",
    "ExcitationError",
    "IdentifiabilityError",
    "PoorFitError",
    "UnexcitedDataError",
]


class DataError(Par4Error, ValueError):
    """A motion data file (or array) is unusable.

    Attributes:
        source: the file (or ``"<data>"``).
        reason: what is wrong.
        line: the 1-based line of the file, if one is to blame.
    """

    def __init__(self, source: str | None, reason: str, line: int | None = None):
        self.source = source or "<data>"
        self.reason = reason
        self.line = line
        where = f", line {line}" if line is not None else ""
        super().__init__(f"motion data {self.source}{where}: {reason}")


class UnexcitedDataError(DataError):
    """The data do not excite the parameters: the robot is at rest, or the regressor of the
    data is (nearly) singular, so some parameters are not determined by them.

    Attributes:
        cond: the condition number of the data's regressor with unit columns (inf: singular).
        weakest: the parameters that the data determine worst (the largest entries of the
            regressor's weakest right-singular vector).
    """

    def __init__(self, source: str | None, reason: str, cond: float, weakest: tuple = ()):
        self.cond = float(cond)
        self.weakest = tuple(weakest)
        super().__init__(source, reason)


class IdentifiabilityError(Par4Error, ValueError):
    """The sampled regressor does not separate its base parameters (no clear rank gap).

    Attributes:
        gap: the ratios |R_kk| / |R_00| around the rank found.
    """

    def __init__(self, reason: str, gap: tuple[float, float]):
        self.gap = gap
        super().__init__(f"base parameters: {reason} (|R_kk|/|R_00| = {gap[0]:.3g}, {gap[1]:.3g})")


class ExcitationError(Par4Error, ValueError):
    """An exciting trajectory breaks a limit (reach, singularity, torque or speed).

    Attributes:
        violations: one line per limit broken (what, where, by how much).
    """

    def __init__(self, violations: tuple[str, ...]):
        self.violations = tuple(violations)
        super().__init__("exciting trajectory: " + "; ".join(self.violations))


class PoorFitError(Par4Error, ValueError):
    """An identification does not explain its data (see
    :class:`~par4_pino.identification.quality.FitQuality`): its residual is far above the
    torque noise, its estimate is not physically consistent within its confidence region, or
    its regressor is ill-conditioned.

    Attributes:
        reasons: one line per failed criterion, with the figures.
    """

    def __init__(self, reasons: tuple[str, ...], hint: str = ""):
        self.reasons = tuple(reasons)
        tail = f" ({hint})" if hint else ""
        super().__init__("the fit does not explain its data: " + "; ".join(self.reasons) + tail)
