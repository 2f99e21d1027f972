"""The package's exceptions: one base, specific subclasses that carry their evidence.

Every exception subclasses :class:`Par4Error` and, where it makes sense, the builtin a
user would catch (``ValueError``, ``RuntimeError``), so ``except ValueError`` keeps working.
The CLI turns any :class:`Par4Error` into one line on stderr and a non-zero exit.
"""

from __future__ import annotations

import math
import os
from pathlib import Path


def _rebuild(cls: type, state: dict, args: tuple) -> Par4Error:
    err = cls.__new__(cls)
    Exception.__init__(err, *args)
    err.__dict__.update(state)
    return err


def _numbers(values) -> str:
    """``v1, v2, ...`` to 6 significant digits: the evidence printed in messages."""
    return ", ".join(f"{v:.6g}" for v in values)


def _pose_evidence(theta, chi, sample, detail: str, joiner: str) -> str:
    """``sample k, theta = (...)<joiner>chi = (...) (detail)``: where a pose failed."""
    where = f"sample {sample}, " if sample is not None else ""
    extra = f" ({detail})" if detail else ""
    return f"{where}theta = ({_numbers(theta)}){joiner}chi = ({_numbers(chi)}){extra}"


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
    """A pose is outside the workspace: limb ``limb`` (1-based) cannot reach it, or the pose is
    not in the working assembly mode (``limb`` None, ``mode`` says which one it is in).

    Attributes:
        limb: 1-based limb number, or None when no single limb is to blame.
        pose: the pose χ = (x, y, z, φ) [m, m, m, rad] that was asked for.
        time: the trajectory time [s] if the pose came from a trajectory, else None.
        mode: the condition of the pose when it is not the robot's: another assembly mode or
            an interference (:data:`par4_pino.kinematics.POSE_CONDITIONS`), else None.
    """

    def __init__(
        self,
        limb: int | None,
        pose,
        time: float | None = None,
        detail: str = "",
        *,
        mode: str | None = None,
    ):
        self.limb = None if limb is None else int(limb)
        self.pose = tuple(float(v) for v in pose)
        self.time = time
        self.mode = mode
        at = f" at t = {time:.6g} s" if time is not None else ""
        pose_txt = "(" + ", ".join(f"{v:.6g}" for v in self.pose) + ")"
        extra = f": {detail}" if detail else ""
        if self.limb is None:
            super().__init__(
                f"pose chi = {pose_txt}{at} is outside the working assembly mode or the "
                f"interference limits ('{mode}'){extra}"
            )
        else:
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
        txt = _numbers(self.theta)
        super().__init__(
            "forward kinematics",
            residual,
            iterations,
            detail=f"{where}theta = ({txt}){rod} may be unreachable or singular",
        )


class AssemblyModeError(ForwardKinematicsError):
    """Forward kinematics converged, but to an assembly other than the working one.

    Eq (1) has several solutions for one θ; only the working assembly mode is physical (see
    :mod:`par4_pino.kinematics.modes`): the platform below the base plane. A pose of the
    working mode that breaks the interference limits (the sub-platforms' gap, the screw's
    travel) raises :class:`InterferenceError` instead.

    Attributes:
        mode: the mode found (one of :data:`par4_pino.kinematics.ASSEMBLY_MODES`).
        chi: the pose found, (4,) [m, m, m, rad].
        theta: the joint angles θ [rad] of the sample, (n,).
        residual: the rod-length violation left at ``chi`` [m] (converged: ≤ the tolerance;
            NaN for a simulated plant's pose, checked by its state, not by a solve).
        sample: index of the sample of a batch, if a batch was given.
    """

    def __init__(self, mode: str, chi, theta, residual: float, *, detail: str = "", sample=None):
        Par4Error.__init__(self)
        self.mode = mode
        self.chi = tuple(float(v) for v in chi)
        self.theta = tuple(float(t) for t in theta)
        self.residual = float(residual)
        self.iterations = 0
        self.limb = None
        self.sample = sample
        evidence = _pose_evidence(self.theta, self.chi, sample, detail, " gives ")
        self.args = (
            f"forward kinematics found the assembly mode '{mode}', not the working one: {evidence}",
        )


class InterferenceError(Par4Error, ValueError):
    """A pose of the working assembly mode breaks the robot's interference limits: the
    sub-platforms closer than ``interference.min_gap`` (they touch or pass through each
    other), or the screw beyond ``interference.screw_travel``
    (:mod:`par4_pino.kinematics.modes`). Not a change of assembly mode: the robot as built
    would collide there.

    Attributes:
        condition: ``"sub-platforms too close"`` or ``"screw beyond its travel"``.
        chi: the pose, (4,) [m, m, m, rad].
        theta: the joint angles θ [rad], (n,).
        gap: g = Δz0 + pφ, the upper sub-platform's centre above the lower's [m].
        limits: (g_min, g_max) [m], the robot's interference limits.
        sample: the sample index (0: a simulation's start), if any.
        time: the time [s], if any.
    """

    def __init__(
        self,
        condition: str,
        chi,
        theta,
        gap: float,
        limits,
        *,
        detail: str = "",
        sample=None,
        time: float | None = None,
    ):
        self.condition = condition
        self.chi = tuple(float(v) for v in chi)
        self.theta = tuple(float(t) for t in theta)
        self.gap = float(gap)
        self.limits = tuple(float(v) for v in limits)
        self.sample = sample
        self.time = time
        super().__init__(
            f"interference, {condition}: the sub-platforms are {self.gap:.6g} m apart, "
            f"outside ({self.limits[0]:.4g}, {self.limits[1]:.4g}) m: "
            + _pose_evidence(self.theta, self.chi, sample, detail, ", ")
        )

    @property
    def mode(self) -> str:
        """The condition (the name :class:`AssemblyModeError` uses)."""
        return self.condition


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
        self.mode = None
        pose_txt = "(" + ", ".join(f"{v:.6g}" for v in self.pose) + ")"
        self.args = (
            f"limb {self.limb} leaves its elbow-out IK branch at t = {self.time:.6g} s, "
            f"chi = {pose_txt} (theta would jump by {self.jump:+.3f} rad)",
        )


class SenseError(Par4Error, ValueError):
    """A joint has no physical sense at θ: its elbow is at the top or bottom of its circle.

    Attributes:
        limb: 1-based limb.
        theta: the joint angles [rad], (n,).
    """

    def __init__(self, limb: int, theta) -> None:
        self.limb = int(limb)
        self.theta = tuple(float(t) for t in theta)
        txt = ", ".join(f"{t:.6g}" for t in self.theta)
        super().__init__(
            f"joint {self.limb} has no physical sense at theta = ({txt}): its elbow is at the "
            "top or bottom of its circle (dB_z/dtheta = 0); use "
            "initial_error_convention='coordinates'"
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


class OutputLockedError(OutputError):
    """Another run is writing the same output (it holds the output's lock file).

    Attributes:
        path: the output both runs would write.
        pid: the process id of the run holding the lock (None if it could not be read).
        lock: the lock file.
    """

    def __init__(self, path: str | os.PathLike, pid: int | None, lock: str | os.PathLike):
        self.pid = pid
        self.lock = Path(lock)
        who = f"pid {pid}" if pid is not None else "pid unknown"
        super().__init__(
            path,
            f"another run ({who}) is writing it (lock {self.lock.name}); wait for it to "
            "finish or choose another output",
        )


class NonFiniteError(Par4Error, ValueError):
    """A computation gave NaN or inf from finite input (float64 overflowed, or 0/0).

    Raised by the finiteness gate (:func:`par4_pino._checks.check_finite`) of every public
    output, so no result is silently non-finite.

    Attributes:
        quantity: what was computed (``"forward_dynamics"``, ``"tau"``).
        index: the index of the first non-finite entry.
        value: that entry (nan, inf or -inf).
        inputs: name -> the values of the inputs of that sample (as tuples), if known.
    """

    def __init__(self, quantity: str, index: tuple, value: float, inputs=None, hint: str = ""):
        self.quantity = quantity
        self.index = tuple(int(i) for i in index)
        self.value = float(value)
        self.inputs = dict(inputs or {})
        shown = "; ".join(f"{k} = {_short(v)}" for k, v in self.inputs.items())
        given = f" for {shown}" if shown else ""
        why = hint or "the inputs are beyond what float64 arithmetic can evaluate"
        super().__init__(
            f"{quantity} is not finite ({self.value} at index {self.index}){given}: {why}"
        )


def _short(v, limit: int = 8) -> str:
    """A value as ``(a, b, ...)`` with at most ``limit`` entries, 6 significant digits."""
    if isinstance(v, tuple | list):
        items = [_short(x) for x in v[:limit]]
        more = ", ..." if len(v) > limit else ""
        return "(" + ", ".join(items) + more + ")"
    if isinstance(v, float | int):
        return f"{v:.6g}"
    return str(v)


class InvalidInputError(Par4Error, ValueError):
    """An argument of a public function is out of its domain (a non-finite pose, a negative
    duration, an unknown name); the message names the argument and the reason."""


class InvalidTypeError(Par4Error, TypeError):
    """An argument of a public function has the wrong type; the message names the type
    expected and the one given."""


class UnknownNameError(InvalidInputError):
    """A name that no registry entry carries (a model, plant, controller, engine, backend,
    study): the message lists the valid ones.

    Attributes:
        what: the kind of thing asked for (``"plant"``).
        name: the name given.
        choices: the registered names, in registration order.
    """

    def __init__(self, what: str, name, choices) -> None:
        self.what = what
        self.name = name
        self.choices = tuple(choices)
        super().__init__(f"unknown {what} {name!r}; choose one of {', '.join(self.choices)}")


class InputFileNotFoundError(Par4Error, FileNotFoundError):
    """An input file does not exist (or is not a file).

    Attributes:
        path: the file asked for.
        what: what it should have held (``"trajectory CSV"``).
    """

    def __init__(self, path: str | os.PathLike, what: str, reason: str = "no such file"):
        self.path = str(path)
        self.what = what
        super().__init__(f"{what} {self.path}: {reason}")


class MissingDependencyError(Par4Error, ImportError):
    """An optional package is not installed.

    Attributes:
        package: the missing distribution (``"dask[distributed]"``, ``"nevergrad"``, ...).
        extra: the par4_pino extra that installs it (``"distributed"``, ``"optim"``).
        needed_by: what needs it (``"the 'dask' backend"``).
        detail: the underlying ImportError's message.
    """

    def __init__(self, package: str, extra: str, needed_by: str, detail: str = ""):
        self.package = package
        self.extra = extra
        self.needed_by = needed_by
        self.detail = detail
        why = f" ({detail})" if detail else ""
        super().__init__(
            f"{needed_by} needs the optional package {package}, which is not installed{why}: "
            f"pip install 'par4_pino[{extra}]'",
            name=package,
        )

    def __reduce__(self):  # rebuilt from its evidence (ImportError.name is not in __dict__)
        return type(self), (self.package, self.extra, self.needed_by, self.detail)


class TrajectoryError(Par4Error, ValueError):
    """A trajectory's arrays are inconsistent (shapes, times not increasing or not uniform)."""


class TrajectoryFileError(TrajectoryError):
    """A trajectory file cannot be read as a :class:`~par4_pino.trajectory.Trajectory`.

    Attributes:
        path: the file.
        reason: why it was refused.
        row: the 1-based line of the file at fault (the header is line 1), or None.
        column: the column at fault (its header name), or None.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        reason: str,
        *,
        row: int | None = None,
        column: str | None = None,
    ):
        self.path, self.reason, self.row, self.column = str(path), reason, row, column
        where = "".join(
            [f", line {row}" if row is not None else "", f", column {column!r}" if column else ""]
        )
        super().__init__(f"trajectory file {self.path}{where}: {reason}")


class UnstableLoopError(Par4Error, RuntimeError):
    """A closed loop diverged: its tracking error grew past a bound.

    Attributes:
        time: the first sample time at which |e| passed the bound [s].
        error: max |e_i| at that sample [rad].
        bound: the bound [rad].
        inputs: name -> value of the inputs that set the loop's stability (gains, torque
            limit, uncertainty, dt).
        what: what the bound is (``"the bound"``, or ``"the initial error"`` when the plant
            left the robot's working configuration on the way).
        cause: what else happened there, or "".
    """

    def __init__(
        self,
        time: float,
        error: float,
        bound: float,
        inputs: dict,
        what: str = "the bound",
        cause: str = "",
    ):
        self.time, self.error, self.bound = float(time), float(error), float(bound)
        self.inputs, self.what, self.cause = dict(inputs), what, cause
        shown = ", ".join(f"{k} = {_short(v)}" for k, v in self.inputs.items())
        why = f" and {cause}" if cause else ""
        grew = (
            f"max |e| = {self.error:.6g} rad grew past {what} {self.bound:.4g} rad"
            if math.isfinite(self.error)
            else f"the error is not finite (the state overflowed float64: {what} is "
            f"{self.bound:.4g} rad)"
        )
        super().__init__(
            f"the closed loop went unstable at t = {self.time:.6g} s: {grew}{why}; inputs: {shown}"
        )


class UnstableModeError(UnstableLoopError, AssemblyModeError):
    """An unstable loop that drove the plant out of the working assembly mode: both errors,
    with both errors' attributes (``except AssemblyModeError`` still catches it)."""


class UnstableDriftError(UnstableLoopError, DriftError):
    """An unstable loop whose plant lost its pose in one period: both errors, with both
    errors' attributes (``except DriftError`` still catches it)."""


class UnstableInterferenceError(UnstableLoopError, InterferenceError):
    """An unstable loop that drove the plant through the interference limits: both errors,
    with both errors' attributes (``except InterferenceError`` still catches it)."""


def unstable_because(unstable: UnstableLoopError, failure: Par4Error) -> UnstableLoopError:
    """``unstable`` as an error of both kinds when the plant failed (``failure``: an
    :class:`InterferenceError`, an :class:`AssemblyModeError` or a :class:`DriftError`)
    where the loop diverged."""
    if isinstance(failure, InterferenceError):
        cls: type = UnstableInterferenceError
    elif isinstance(failure, AssemblyModeError):
        cls = UnstableModeError
    else:
        cls = UnstableDriftError
    err = cls.__new__(cls)
    err.__dict__.update(failure.__dict__)
    err.__dict__.update(unstable.__dict__)
    err.args = unstable.args
    return err
