"""The ``Robot``: one robot's parameters, its compiled model functions, and numpy entry points.

Every method takes numpy arrays in SI units and radians, one sample ``(4,)`` or a batch
``(N, 4)`` (time first), and returns the same layout: ``(4,)``/``(N, 4)`` for vectors and
``(4, 4)``/``(N, 4, 4)`` for matrices. Methods of θ alone solve the forward kinematics first;
pass ``chi=`` when the pose is known (along a trajectory) to skip it.

Every pose is in the working assembly mode (:mod:`par4_pino.kinematics.modes`), and every
output is finite: a result that float64 cannot hold raises
:class:`~par4_pino.errors.NonFiniteError` instead of returning NaN or inf.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ._checks import check_finite, positive_number, real_array
from ._source import source_key
from .codegen import FunctionLibrary, compile_functions, symbolic_library
from .errors import (
    BranchSwitchError,
    InvalidInputError,
    InvalidTypeError,
    SingularityError,
    WorkspaceError,
)
from .kinematics import (
    CHI_TOLERANCE,
    POSE_CONDITIONS,
    KinematicModel,
    assembly_mode,
    describe_mode,
    pose_codes,
    solve_fk,
)
from .models import (  # noqa: F401 - public names of this module before models.py
    MODEL_METHODS,
    MODELS,
    CompiledModel,
    check_model,
    gated,
    is_model,
    resolve_model,
    symbolic_model,
)
from .params import POSE_DOF, RobotParameters, load_robot
from .simplified import SimplifiedModel
from .trajectory import PickAndPlaceSpec, Trajectory

if TYPE_CHECKING:  # pragma: no cover
    from .complete import CompleteModel

#: Largest condition number of the normalised J_χ or J_θ accepted before a
#: :class:`SingularityError` (see :meth:`KinematicModel.normalized_jacobians`).
DEFAULT_SINGULARITY_LIMIT = 1e3


@dataclass(frozen=True)
class LimbPositions:
    """Joint points of every limb, each (4, 3) for one pose or (N, 4, 3) for a batch [m].

    Attributes:
        a: actuated joint centres A_i.
        b: elbows B_i.
        c: attachment points C_i on the sub-platforms.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray


@dataclass(frozen=True)
class Reach:
    """The closed-form IK of χ without its checks (:meth:`Robot.reach`), (4,) or (N, 4).

    Attributes:
        theta: θ of the elbow-out branch [rad]; meaningful only where ``margin`` ≥ 0.
        margin: each limb's reach margin 1 − (K/ρ)² [-], ≥ 0 iff the limb reaches χ.
    """

    theta: np.ndarray
    margin: np.ndarray

    @property
    def reachable(self) -> np.ndarray:
        """Whether every limb reaches the pose: a bool, or (N,) for a batch."""
        return np.all(self.margin >= 0, axis=-1)


@dataclass(frozen=True)
class SingularityMeasures:
    """Condition numbers of the normalised Jacobians (see ``normalized_jacobians``).

    Attributes:
        cond_chi: cond(J̃_χ), parallel (forward) singularity measure, () or (N,).
        cond_theta: ‖J̃_θ⁻¹‖₂ = 1 / min|w̃|, serial singularity measure, () or (N,). Since
            |w̃_i| ≤ 1 it bounds cond(J̃_θ) = max|w̃| / min|w̃| from above, and unlike that
            ratio it also grows when every limb reaches its serial singularity at once.
        w: w̃_i, cosine between rod i and its elbow's velocity, (4,) or (N, 4).
    """

    cond_chi: np.ndarray
    cond_theta: np.ndarray
    w: np.ndarray

    def check(self, limit: float, *, times: np.ndarray | None = None, poses=None) -> None:
        """Raise :class:`SingularityError` at the first sample beyond ``limit``."""
        cc, ct = np.atleast_1d(self.cond_chi), np.atleast_1d(self.cond_theta)
        w = np.atleast_2d(self.w)
        bad = ~(cc <= limit) | ~(ct <= limit)
        if not bad.any():
            return
        k = int(np.argmax(bad))
        t = None if times is None else float(times[k])
        pose = None if poses is None else np.atleast_2d(poses)[k]
        if not ct[k] <= limit:
            limb = int(np.argmin(np.abs(w[k]))) + 1
            raise SingularityError("J_theta", ct[k], limit, limb=limb, time=t, pose=pose)
        raise SingularityError("J_chi", cc[k], limit, time=t, pose=pose)


class Robot:
    """One robot: parameters, symbolic and compiled model, and numpy entry points.

    Args:
        params: the robot's parameters (default: the shipped default robot).
        compiled: generate C, compile and load it (cached on disk); if False, evaluate the
            CasADi functions in CasADi's virtual machine. Both give the same numbers.
        cache_dir: where compiled artefacts are cached (default: ``PAR4_CACHE_DIR`` or
            ``~/.cache/par4_pino``).
        singularity_limit: largest accepted condition number of the normalised Jacobians.
    """

    def __init__(
        self,
        params: RobotParameters | None = None,
        *,
        compiled: bool = True,
        cache_dir: str | Path | None = None,
        singularity_limit: float = DEFAULT_SINGULARITY_LIMIT,
    ):
        if params is not None and not isinstance(params, RobotParameters):
            raise InvalidTypeError(
                f"Robot params must be RobotParameters (par4_pino.load_robot(FILE)) or None, "
                f"got {type(params).__name__}: Robot.from_file(FILE) reads a file"
            )
        self.params = params if params is not None else load_robot()
        self._compiled = compiled
        self._cache_dir = cache_dir
        limit = positive_number("singularity_limit", singularity_limit)  # finite, > 0
        if not limit > 1:
            raise InvalidInputError(
                f"singularity_limit must be a finite number > 1, got {singularity_limit!r}"
            )
        self.singularity_limit = limit

    @classmethod
    def default(cls, **kwargs) -> Robot:
        """The default robot of ``par4_pino/params/default_robot.toml``."""
        return cls(load_robot(), **kwargs)

    @classmethod
    def shared(cls, params: RobotParameters | None = None) -> Robot:
        """One robot per parameters for the whole process (default options), so that calls
        that are given no robot (``simulate()``) build its models once: a small cache keyed
        by every parameter (:data:`SHARED_ROBOTS` entries, oldest dropped first)."""
        key = None if params is None else json.dumps(params.to_dict(), sort_keys=True)
        robot = _SHARED.pop(key, None)  # None: the default robot (its file read once)
        if robot is None:
            robot = cls(params)
        _SHARED[key] = robot  # most recent last
        while len(_SHARED) > SHARED_ROBOTS:
            _SHARED.pop(next(iter(_SHARED)))
        return robot

    @classmethod
    def from_file(cls, path: str | Path, **kwargs) -> Robot:
        """A robot from a TOML parameter file (see :func:`par4_pino.load_robot`)."""
        return cls(load_robot(path), **kwargs)

    def __repr__(self) -> str:
        return f"Robot({self.params.name!r}, compiled={self._compiled})"

    # ------------------------------------------------------------------ model functions
    @cached_property
    def kinematic_model(self) -> KinematicModel:
        """The symbolic kinematics (eqs 1–12)."""
        return KinematicModel(self.params)

    @cached_property
    def simplified_model(self) -> SimplifiedModel:
        """The symbolic simplified dynamics (eqs 13–25)."""
        return SimplifiedModel(self.params)

    def symbolic_functions(self, model: str = "simplified") -> dict:
        """Every single-sample CasADi Function of the kinematics and of one dynamic model
        (:data:`MODELS`; the simplified model by default)."""
        return {**self.kinematic_model.functions(), **self.symbolic_model(model).functions()}

    @cached_property
    def library(self) -> FunctionLibrary:
        """The model functions, compiled (or symbolic, see ``compiled``); one protocol.

        A warm cache loads the compiled library by its source key (the parameters, the
        package's sources and the libraries' versions) without building any expression."""
        name = f"par4_model_{self.params.fingerprint()}"
        return self.function_library(
            self.symbolic_functions, name, source_key=self.source_key(name)
        )

    def _eval(self, name: str, *args):
        return self.library.evaluator(name)(*args)

    def symbolic_model(self, name: str = "simplified") -> Any:
        """A dynamic model as CasADi expressions of (θ, …; ``chi=``) (:data:`MODELS`): the
        :class:`SimplifiedModel`, or the exact :class:`~par4_pino.complete.ExactModel`.

        Raises:
            ValueError: an unknown model name.
            ToolchainUnavailableError: an exact model where its generator cannot be built
                (no C++ compiler, no Pinocchio headers, ``PAR4_NO_COMPILE``).
        """
        return symbolic_model(name, self)

    def model(self, name: Any = "simplified") -> Any:
        """A dynamic model on numpy arrays (:data:`MODELS`), compiled (cached on disk), built
        once (:func:`~par4_pino.models.resolve_model`).

        Where the exact model's generator cannot be built, ``"lumped"`` and ``"complete"``
        fall back to the numeric Pinocchio model (same numbers, ~200× slower) after one
        :class:`~par4_pino.codegen.CodegenWarning` line. A model object (the
        :class:`~par4_pino.control.Model` protocol, such as an
        :class:`~par4_pino.identification.IdentifiedModel`) is returned as it is.

        Raises:
            UnknownNameError: an unknown model name (a ValueError).
        """
        return resolve_model(name, self)

    def source_key(self, *parts: str) -> str:
        """The source key (``par4_pino._source.source_key``) of code generated for this
        robot from ``parts``: they, every parameter, the package's sources and versions."""
        return source_key(*parts, json.dumps(self.params.to_dict(), sort_keys=True))

    def function_library(
        self, functions: Any, name: str, *, source_key: str | None = None
    ) -> FunctionLibrary:
        """Single-sample CasADi Functions as a library on this robot's terms: compiled and
        cached in its cache directory, or symbolic if the robot was made with
        ``compiled=False`` (the models and the identification's regressor take this path).

        ``functions``: a mapping name -> Function, or, with a ``source_key``
        (``par4_pino._source.source_key``), a callable building it only when the cache
        does not know that source (see :func:`~par4_pino.codegen.compile_functions`)."""
        if not self._compiled:
            fns = functions() if callable(functions) else functions
            return symbolic_library(fns, name=name)
        return compile_functions(
            functions, name=name, cache_dir=self._cache_dir, source_key=source_key
        )

    # ------------------------------------------------------------------ kinematics
    def inverse_kinematics(self, chi: np.ndarray) -> np.ndarray:
        """Closed-form IK, elbow-out branch: θ of χ, (4,) or (N, 4) [rad].

        Raises:
            WorkspaceError: naming the first limb (and sample) that cannot reach the pose, or
                a pose outside the working assembly mode (``mode`` says which).
            ValueError: non-finite values or a wrong shape.
        """
        chi = real_array("chi", chi, (POSE_DOF,))
        theta, margin = self._eval("ik", chi)
        self._check_mode(chi)
        _check_reach(margin, chi)
        return check_finite("inverse_kinematics", theta, inputs={"chi": chi})

    def reach(self, chi: np.ndarray) -> Reach:
        """θ and each limb's reach margin at χ (4,) or (N, 4) [m, m, m, rad], never raising
        for an unreachable pose or another assembly mode: for sampling a workspace or
        finding its boundary. :meth:`inverse_kinematics` is the same θ, checked."""
        chi = real_array("chi", chi, (POSE_DOF,))
        theta, margin = self._eval("ik", chi)
        if np.isnan(margin).any():  # float64 overflow (inf − inf); −inf is a fair margin
            nan_only = np.where(np.isnan(margin), np.nan, 0.0)
            check_finite("reach margin", nan_only, inputs={"chi": chi})
        return Reach(theta=theta, margin=margin)

    def assembly_mode(self, chi: np.ndarray) -> str:
        """The assembly mode of one pose χ (4,): ``"working"`` or the condition it fails
        (:data:`~par4_pino.kinematics.POSE_CONDITIONS`: another assembly mode or an
        interference)."""
        return assembly_mode(self.params, chi)

    def rod_residual(self, chi: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """The largest rod-length violation max_i |‖C_i − B_i‖ − l| of (χ, θ) [m], () or (N,)."""
        chi = real_array("chi", chi, (POSE_DOF,))
        theta = real_array("theta", theta, (self.params.n_limbs,))
        return np.max(self._rod_violation(chi, theta), axis=-1)

    def _check_mode(self, chi, times=None) -> None:
        """Raise WorkspaceError at the first pose outside the working assembly mode or the
        interference limits."""
        codes = np.atleast_1d(pose_codes(self.params, chi))
        if not codes.any():
            return
        k = int(np.argmax(codes != 0))
        pose = np.atleast_2d(chi)[k]
        t = None if times is None else float(times[k])
        mode = POSE_CONDITIONS[int(codes[k])]
        raise WorkspaceError(None, pose, time=t, detail=describe_mode(self.params, pose), mode=mode)

    def joint_positions(self, chi: np.ndarray, theta: np.ndarray | None = None) -> LimbPositions:
        """A_i, B_i, C_i at pose χ (θ from IK unless given)."""
        chi = real_array("chi", chi, (POSE_DOF,))
        if theta is None:
            theta = self.inverse_kinematics(chi)
        else:
            theta = real_array("theta", theta, (self.params.n_limbs,))
        a, b, c = self._eval("points", chi, theta)
        return LimbPositions(a=a, b=b, c=c)

    def forward_kinematics(self, theta: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """χ of θ by Newton's method on eq (1), warm-started from ``guess`` if given.

        Eq (1) has several solutions (assembly modes). Newton converges to the one nearest its
        start: the default start (``fk_guess``) hangs the platforms below the elbows, the
        working mode; a warm start from a nearby pose (the previous sample) stays in its mode.
        The result must be in the working mode (:mod:`par4_pino.kinematics.modes`).

        Raises:
            AssemblyModeError: Newton converged to another assembly mode (the error's
                ``mode`` says which, ``chi`` where): θ has no working assembly near the start.
            InterferenceError: it converged in the working mode, outside the interference
                limits (the sub-platforms' gap, the screw's travel).
            ForwardKinematicsError: if the rod lengths are not within
                :data:`~par4_pino.kinematics.FK_TOLERANCE` of l after the iteration budget (an
                unreachable θ, or a start too far from any solution), naming the worst sample
                of a batch, its θ and the limb that misses most.
            ValueError: non-finite values, a wrong shape or an empty batch.
        """
        theta = real_array("theta", theta, (self.params.n_limbs,))
        if guess is None:
            start = self._eval("fk_guess", theta)
        else:
            start = real_array("guess", guess, (POSE_DOF,))
            if start.shape not in ((POSE_DOF,), theta.shape[:-1] + (POSE_DOF,)):
                raise InvalidInputError(
                    f"guess must be one pose ({POSE_DOF},) or one per sample of theta, got "
                    f"{start.shape} for theta {theta.shape}"
                )
        return solve_fk(
            self.library.evaluator("fk_newton"),
            theta,
            [start],
            rod_violation=self._rod_violation,
            params=self.params,
        )

    def _rod_violation(self, chi: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """|‖C_i − B_i‖ − l| per limb [m] (to first order, |r_i| / 2l with r of eq 1)."""
        return np.abs(self._eval("constraints", chi, theta)) / (2 * self.params.arms.rod_length)

    def _pose(self, theta, chi, *, working: bool = True):
        """χ for θ: solved by forward kinematics, or the given one checked against eq (1)
        and, if ``working``, to be in the working assembly mode."""
        if chi is None:
            return self.forward_kinematics(theta)
        chi = real_array("chi", chi, (POSE_DOF,))
        theta = real_array("theta", theta, (self.params.n_limbs,))
        if chi.shape != theta.shape:
            raise InvalidInputError(
                f"chi must have the shape of theta {theta.shape} (one pose per sample), "
                f"got {chi.shape}"
            )
        miss = np.atleast_2d(self._rod_violation(chi, theta))
        bad = ~(miss <= CHI_TOLERANCE)
        if bad.any():
            k, limb = np.argwhere(bad)[0]
            raise InvalidInputError(
                f"chi does not close limb {limb + 1}'s loop for theta (sample {k}): rod length "
                f"off by {miss[k, limb]:.3g} m > {CHI_TOLERANCE:g} m (eq 1)"
            )
        if working:
            self._check_mode(chi)
        return chi

    def singularity(self, theta: np.ndarray, chi: np.ndarray | None = None) -> SingularityMeasures:
        """Singularity measures of the normalised J_χ and J_θ at θ (or the known pair (χ, θ)).

        A measure of any configuration: a given χ need not be in the working assembly mode
        (forward kinematics, when χ is not given, finds one that is)."""
        chi = self._pose(theta, chi, working=False)
        jc, w = self._eval("normalized_jac", chi, theta)
        with np.errstate(divide="ignore"):
            ct = 1.0 / np.min(np.abs(w), axis=-1)
        sv = np.linalg.svd(jc, compute_uv=False)  # cheaper than np.linalg.cond's full SVD
        with np.errstate(divide="ignore"):
            cc = sv[..., 0] / sv[..., -1]
        return SingularityMeasures(cond_chi=cc, cond_theta=ct, w=w)

    def jacobian(self, theta: np.ndarray, chi: np.ndarray | None = None) -> np.ndarray:
        """J = J_χ⁻¹ J_θ (eq 5), χ̇ = J θ̇, (4, 4) or (N, 4, 4).

        Raises:
            SingularityError: if J_χ or J_θ is near singular.
        """
        chi = self._pose(theta, chi)
        self.singularity(theta, chi).check(self.singularity_limit, poses=chi)
        return self._out("jacobian", chi, theta)

    def jacobians(self, theta: np.ndarray, chi: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Every Jacobian of §III-A: J_chi, J_theta (eqs 3–4), J (5), J_up, J_low (11)."""
        chi = self._pose(theta, chi)
        self.singularity(theta, chi).check(self.singularity_limit, poses=chi)
        names = ("jac_chi", "jac_theta", "jacobian", "jac_up", "jac_low")
        keys = ("J_chi", "J_theta", "J", "J_up", "J_low")
        return {k: self._out(n, chi, theta) for k, n in zip(keys, names)}

    def jdot_dtheta(self, theta, dtheta, chi=None) -> np.ndarray:
        """J̇θ̇ (eq 18), (4,) or (N, 4)."""
        return self._out("jdot_dtheta", self._pose(theta, chi), theta, dtheta)

    def _out(self, name: str, *args):
        """Evaluate ``name`` through the finiteness gate."""
        return gated(self.library, name, *args)

    # ------------------------------------------------------------------ simplified dynamics
    # The paper's model, delegated to ``self.model("simplified")`` at the checked pose.
    def mass_matrix(self, theta, chi=None) -> np.ndarray:
        """M(θ) (eq 23) [kg m²], (4, 4) or (N, 4, 4)."""
        return self.model().mass_matrix(theta, chi=self._pose(theta, chi))

    def coriolis(self, theta, dtheta, chi=None) -> np.ndarray:
        """The matrix C(θ, θ̇) (eq 24) [kg m²/s], (4, 4) or (N, 4, 4); the torque C θ̇ is
        :meth:`coriolis_dtheta`."""
        return self._out("coriolis", self._pose(theta, chi), theta, dtheta)

    def coriolis_dtheta(self, theta, dtheta, chi=None) -> np.ndarray:
        """The torque C(θ, θ̇)θ̇ (eq 22) [N m], (4,) or (N, 4)."""
        return self.model().coriolis_dtheta(theta, dtheta, chi=self._pose(theta, chi))

    def gravity(self, theta, chi=None) -> np.ndarray:
        """G(θ) (eq 25) [N m], (4,) or (N, 4)."""
        return self.model().gravity(theta, chi=self._pose(theta, chi))

    def terms(self, theta, dtheta, chi=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M, C θ̇, G) in one call (computed-torque control, eq 49)."""
        return self.model().terms(theta, dtheta, chi=self._pose(theta, chi))

    def inverse_dynamics(self, theta, dtheta, ddtheta, chi=None) -> np.ndarray:
        """τ = M θ̈ + C θ̇ + G (eq 22) [N m], (4,) or (N, 4)."""
        return self.model().inverse_dynamics(theta, dtheta, ddtheta, chi=self._pose(theta, chi))

    def forward_dynamics(self, theta, dtheta, tau, chi=None) -> np.ndarray:
        """θ̈ = M⁻¹(τ − C θ̇ − G) [rad/s²], (4,) or (N, 4)."""
        return self.model().forward_dynamics(theta, dtheta, tau, chi=self._pose(theta, chi))

    # ------------------------------------------------------------------ trajectories
    def trajectory(self, spec: PickAndPlaceSpec | None = None, **changes) -> Trajectory:
        """The pick-and-place cycle in task and joint space (Figs 4–5).

        Args:
            spec: the cycle (default: the paper's), or a mapping of its fields; keyword
                arguments override its fields.

        Raises:
            TypeError: ``spec`` is neither a :class:`PickAndPlaceSpec` nor a mapping.
            WorkspaceError: naming the first time and limb that cannot reach the path, or
                the first time the path leaves the working assembly mode.
            BranchSwitchError: naming the first time a limb would leave its IK branch.
            SingularityError: naming the first time (and limb) near a singularity.
            NonFiniteError: the joint motion overflows float64.
        """
        if isinstance(spec, Mapping):
            spec, changes = None, {**spec, **changes}
        if spec is None:
            spec = PickAndPlaceSpec().with_fields(**changes)
        elif not isinstance(spec, PickAndPlaceSpec):
            raise InvalidTypeError(
                f"trajectory spec must be a PickAndPlaceSpec or a mapping of its fields, "
                f"got {type(spec).__name__}"
            )
        elif changes:
            spec = spec.with_fields(**changes)
        t = spec.times()
        chi, dchi, ddchi, jerk = spec.task_motion(t)
        theta, dtheta, ddtheta, margin = self._eval("joint_motion", chi, dchi, ddchi)
        _first_problem(
            (lambda: self._check_mode(chi, times=t), lambda: _check_reach(margin, chi, times=t)),
            WorkspaceError,
        )

        def refine(t0: float, t1: float):
            """The joint motion sampled finely between t0 and t1 (None: already fine)."""
            n = math.ceil((t1 - t0) * BRANCH_RESOLUTION / spec.duration - 1e-9)
            if n <= 1:
                return None
            tt = np.linspace(t0, t1, n + 1)
            x, dx, ddx, _ = spec.task_motion(tt)
            th, dth, _, _ = self._eval("joint_motion", x, dx, ddx)
            return tt, th, dth, x

        _first_problem(
            (
                lambda: _check_branch(theta, dtheta, t, chi, refine),
                lambda: self.singularity(theta, chi).check(
                    self.singularity_limit, times=t, poses=chi
                ),
            ),
            (BranchSwitchError, SingularityError),
        )
        return Trajectory(t, chi, dchi, ddchi, jerk, theta, dtheta, ddtheta, spec)

    def feedforward(self, trajectory: Trajectory, model: Any = "simplified") -> np.ndarray:
        """Offline feedforward τ_d = M(θ_d)θ̈_d + C(θ_d, θ̇_d)θ̇_d + G(θ_d) (eq 31), (N, n) [N m].

        One batched call of the compiled inverse dynamics of ``model`` over the whole
        trajectory: a name of :data:`MODELS` or a model object (see :meth:`model`).

        Raises:
            InvalidTypeError (a TypeError): ``trajectory`` is not a :class:`Trajectory` (nor
                anything with its ``chi``, ``theta``, ``dtheta``, ``ddtheta``).
            ValueError: its χ does not close the loops at its θ (eq 1), naming the sample.
        """
        if not all(hasattr(trajectory, k) for k in ("chi", "theta", "dtheta", "ddtheta")):
            from .errors import InvalidTypeError

            shape = getattr(trajectory, "shape", None)
            got = type(trajectory).__name__ + (f" of shape {shape}" if shape is not None else "")
            raise InvalidTypeError(
                f"Robot.feedforward: expected a Trajectory (from Robot.trajectory()), got {got}"
            )
        tr = trajectory
        chi = self._pose(tr.theta, tr.chi)  # a hand-built χ must close the loops at θ
        return self.model(model).inverse_dynamics(tr.theta, tr.dtheta, tr.ddtheta, chi=chi)

    def plan(self, cycle: Any = "paper", method: str = "topp", **options: Any) -> Any:
        """The shortest cycle within the actuator limits: a
        :class:`~par4_pino.planning.PlanResult` (see :func:`par4_pino.planning.plan` for
        ``cycle``, ``method`` and the options: model, margin, grid, limits, dwell)."""
        from .planning import plan

        return plan(self, cycle, method, **options)

    # ------------------------------------------------------------------ complete model
    def complete_model(self, lumped: bool = False) -> CompleteModel:
        """The complete closed-chain multibody model (Pinocchio), from the same parameters
        (built once per variant).

        Args:
            lumped: replace every rod by point masses at its ends, the inner arms by thin
                rods and the shaft inertia by zero: the simplified model's assumptions.
        """
        from .complete import CompleteModel

        if not isinstance(lumped, bool | np.bool_):
            raise InvalidTypeError(f"lumped must be True or False, got {lumped!r}")
        models = self.__dict__.setdefault("_complete_models", {})
        key = bool(lumped)
        if key not in models:
            models[key] = CompleteModel(self.params, lumped=key)
        return models[key]


#: Robots kept by :meth:`Robot.shared`.
SHARED_ROBOTS = 4
_SHARED: dict[str | None, Robot] = {}

#: A step of θ that differs from the trapezoidal integral of θ̇ by more than this [rad]
#: is a switch of the IK branch, not motion.
BRANCH_JUMP = 0.5
#: Samples per cycle at which the branch check trusts the trapezoidal rule (the default
#: cycle's 5000 steps); a coarser step that looks like a jump is re-checked this finely.
BRANCH_RESOLUTION = 5000


def _branch_steps(theta, dtheta, t) -> tuple[np.ndarray, np.ndarray]:
    """(wrapped θ steps, where they differ from the integral of θ̇ by > BRANCH_JUMP)."""
    step = np.diff(theta, axis=0)
    step = (step + np.pi) % (2 * np.pi) - np.pi
    predicted = 0.5 * (dtheta[1:] + dtheta[:-1]) * np.diff(t)[:, None]
    return step, np.abs(step - predicted) > BRANCH_JUMP


def _check_branch(theta, dtheta, t, chi, refine=None) -> None:
    """Raise BranchSwitchError where the elbow-out IK branch switches along a path.

    The elbow-out rule swaps roots where both elbows are equally far from the base's axis;
    a path across that surface would make θ jump while χ moves smoothly. A step that looks
    like a jump is re-sampled by ``refine(t0, t1) -> (t, θ, θ̇, χ) | None`` where the
    sampling is too coarse for the trapezoidal rule, so a coarse ``dt`` reports no switch
    that is not there.
    """
    if len(t) < 2:
        return
    step, bad = _branch_steps(theta, dtheta, t)
    for k in np.flatnonzero(bad.any(axis=1)):
        fine = None if refine is None else refine(float(t[k]), float(t[k + 1]))
        if fine is None:
            limb = int(np.argmax(bad[k]))
            raise BranchSwitchError(limb + 1, chi[k + 1], float(t[k + 1]), step[k, limb])
        tt, th, dth, x = fine
        sub_step, sub_bad = _branch_steps(th, dth, tt)
        if sub_bad.any():
            j, limb = np.argwhere(sub_bad)[0]
            raise BranchSwitchError(int(limb) + 1, x[j + 1], float(tt[j + 1]), sub_step[j, limb])


def _first_problem(checks, errors) -> None:
    """Run every check of a path; raise the error of ``errors`` first along the path."""
    problems = []
    for check in checks:
        try:
            check()
        except errors as exc:
            problems.append(exc)
    if problems:
        raise min(problems, key=lambda e: e.time)


def _check_reach(margin: np.ndarray, chi, times=None) -> None:
    m = np.atleast_2d(margin)
    bad = ~(m >= 0)
    if bad.any():
        k, limb = np.argwhere(bad)[0]
        pose = np.atleast_2d(chi)[k]
        t = None if times is None else float(times[k])
        raise WorkspaceError(int(limb) + 1, pose, time=t)
