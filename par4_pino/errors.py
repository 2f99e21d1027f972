"""The package's exceptions: one base, specific subclasses that carry their evidence.

Every exception subclasses :class:`Par4Error` and, where it makes sense, the builtin a
user would catch (``ValueError``, ``RuntimeError``), so ``except ValueError`` keeps working.
The CLI turns any :class:`Par4Error` into one line on stderr and a non-zero exit.
"""

from __future__ import annotations

import os
from pathlib import Path


def _rebuild(cls: type, state: dict, args: tuple) -> Par4Error:
    err = cls.__new__(cls)
    Exception.__init__(err, *args)
    err.__dict__.update(state)
    return err


class Par4Error(Exception):
    """Base class of every par4_pino error.

    Errors pickle with their evidence (they cross process and Dask worker boundaries).
    """

    def __reduce__(self):
        return _rebuild, (type(self), dict(self.__dict__), self.args)


class ParameterError(Par4Error, ValueError):
    """A robot parameter file or value is invalid.

    Attributes:
        field: dotted name of the offending field (``"arms.rod_mass"``).
        reason: why it was rejected.
    """

    def __init__(self, field: str, reason: str, source: str | None = None):
        self.field = field
        self.reason = reason
        self.source = source
        where = f" in {source}" if source else ""
        super().__init__(f"parameter '{field}'{where}: {reason}")


class WorkspaceError(Par4Error, ValueError):
    """A pose is outside the workspace: limb ``limb`` (1-based) cannot reach it.

    Attributes:
        limb: 1-based limb number.
        pose: the pose χ = (x, y, z, φ) [m, m, m, rad] that was asked for.
        time: the trajectory time [s] if the pose came from a trajectory, else None.
    """

    def __init__(self, limb: int, pose, time: float | None = None, detail: str = ""):
        self.limb = int(limb)
        self.pose = tuple(float(v) for v in pose)
        self.time = time
        at = f" at t = {time:.6g} s" if time is not None else ""
        pose_txt = "(" + ", ".join(f"{v:.6g}" for v in self.pose) + ")"
        extra = f": {detail}" if detail else ""
        super().__init__(f"limb {self.limb} cannot reach pose chi = {pose_txt}{at}{extra}")


class SingularityError(Par4Error, ValueError):
    """A configuration is (near) singular.

    Attributes:
        which: ``"J_chi"`` (forward/parallel singularity) or ``"J_theta"`` (serial).
        condition: the condition number found.
        limit: the largest condition number accepted.
        limb: 1-based limb responsible for a serial singularity, if known.
        time: trajectory time [s], if known.
    """

    def __init__(
        self,
        which: str,
        condition: float,
        limit: float,
        limb: int | None = None,
        time: float | None = None,
        pose=None,
    ):
        self.which = which
        self.condition = float(condition)
        self.limit = float(limit)
        self.limb = limb
        self.time = time
        self.pose = None if pose is None else tuple(float(v) for v in pose)
        parts = [f"singular configuration: cond({which}) = {self.condition:.3g} > {limit:.3g}"]
        if limb is not None:
            parts.append(f"limb {limb}")
        if time is not None:
            parts.append(f"t = {time:.6g} s")
        if self.pose is not None:
            parts.append("chi = (" + ", ".join(f"{v:.6g}" for v in self.pose) + ")")
        super().__init__(", ".join(parts))


class ConvergenceError(Par4Error, RuntimeError):
    """An iterative solver (forward kinematics, assembly) did not converge.

    Attributes:
        residual: the final residual norm.
        iterations: iterations spent.
    """

    def __init__(self, what: str, residual: float, iterations: int, detail: str = ""):
        self.residual = float(residual)
        self.iterations = int(iterations)
        extra = f"; {detail}" if detail else ""
        super().__init__(
            f"{what} did not converge: residual {self.residual:.3g} after {iterations} iterations"
            f"{extra}"
        )


class ForwardKinematicsError(ConvergenceError, ValueError):
    """Forward kinematics found no pose for the joint angles (Newton on eq 1 did not converge).

    Raised by every forward kinematics of the package (the :class:`~par4_pino.Robot`'s and
    the complete model's): θ is unreachable, singular, or too far from the start. Both a
    ``ConvergenceError`` (a ``RuntimeError``) and a ``ValueError`` (bad joint angles).

    Attributes:
        theta: the joint angles θ [rad] of the worst sample, (n,).
        residual: the largest rod-length violation left [m] (inf if Newton diverged).
        iterations: Newton steps spent.
        limb: 1-based limb whose rod misses most, if known.
        sample: index of the worst sample of a batch, if a batch was given.
    """

    def __init__(
        self,
        theta,
        residual: float,
        iterations: int,
        *,
        limb: int | None = None,
        sample: int | None = None,
    ):
        self.theta = tuple(float(t) for t in theta)
        self.limb = limb
        self.sample = sample
        where = f"sample {sample}, " if sample is not None else ""
        rod = f", limb {limb}" if limb is not None else ""
        txt = ", ".join(f"{t:.6g}" for t in self.theta)
        super().__init__(
            "forward kinematics",
            residual,
            iterations,
            detail=f"{where}theta = ({txt}){rod} may be unreachable or singular",
        )


class DriftError(Par4Error, RuntimeError):
    """A simulated plant left its constraint manifold by more than its tolerance.

    The simplified plant measures the rod-length violation of its forward kinematics (eq 1),
    the complete plants the closure residual of their loops.

    Attributes:
        residual: the drift found [m].
        tolerance: the largest drift accepted [m].
        time: simulation time [s] of the state where it was found.
        where: what drifted (a closure ``"rod1_plus_end=C1_plus"``, or ``"forward
            kinematics"``).
    """

    def __init__(
        self, residual: float, tolerance: float, time: float, where: str = "", hint: str = ""
    ):
        self.residual = float(residual)
        self.tolerance = float(tolerance)
        self.time = float(time)
        self.where = where
        self.closure = where  # the complete plant's name for it
        at = f" at {where}" if where else ""
        extra = f" ({hint})" if hint else ""
        super().__init__(
            f"constraint drift {self.residual:.3g} m exceeds the tolerance {self.tolerance:.3g} m "
            f"at t = {self.time:.6g} s{at}{extra}"
        )


class BranchSwitchError(WorkspaceError):
    """Along a path, the elbow-out IK branch of limb ``limb`` switches (θ would jump).

    The pose is reachable, but only by leaving the working branch: the path crosses the
    surface where both elbows of that limb are equally far from the base's vertical axis.
    """

    def __init__(self, limb: int, pose, time: float, jump: float):
        Par4Error.__init__(self)
        self.limb = int(limb)
        self.pose = tuple(float(v) for v in pose)
        self.time = float(time)
        self.jump = float(jump)
        pose_txt = "(" + ", ".join(f"{v:.6g}" for v in self.pose) + ")"
        self.args = (
            f"limb {self.limb} leaves its elbow-out IK branch at t = {self.time:.6g} s, "
            f"chi = {pose_txt} (theta would jump by {self.jump:+.3f} rad)",
        )


class OutputError(Par4Error, OSError):
    """An output file cannot be written.

    Attributes:
        path: the target path.
        reason: why (the operating system's message).
    """

    def __init__(self, path: str | os.PathLike, reason: str):
        self.path = Path(path)
        self.reason = reason
        super().__init__(f"cannot write '{self.path}': {reason}")
