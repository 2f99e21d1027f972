"""The ``Robot``: one robot's parameters, its compiled model functions, and numpy entry points.

Every method takes numpy arrays in SI units and radians, one sample ``(4,)`` or a batch
``(N, 4)`` (time first), and returns the same layout: ``(4,)``/``(N, 4)`` for vectors and
``(4, 4)``/``(N, 4, 4)`` for matrices. Methods of θ alone solve the forward kinematics first;
pass ``chi=`` when the pose is known (along a trajectory) to skip it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .codegen import FunctionLibrary, compile_functions, symbolic_library
from .errors import BranchSwitchError, ConvergenceError, SingularityError, WorkspaceError
from .kinematics import FK_STEPS_PER_CALL, KinematicModel, newton_fk
from .params import RobotParameters, load_robot
from .simplified import SimplifiedModel
from .trajectory import PickAndPlaceSpec, Trajectory

if TYPE_CHECKING:  # pragma: no cover
    from .complete import CompleteModel

#: Largest condition number of the normalised J_χ or J_θ accepted before a
#: :class:`SingularityError` (see :meth:`KinematicModel.normalized_jacobians`).
DEFAULT_SINGULARITY_LIMIT = 1e3
#: Forward kinematics stops when every rod length is within this of l [m].
FK_TOLERANCE = 1e-12
#: A given χ must satisfy eq (1) for θ to within this rod-length error [m].
CHI_TOLERANCE = 1e-8
FK_MAX_CALLS = 12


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
        self.params = params if params is not None else load_robot()
        self._compiled = compiled
        self._cache_dir = cache_dir
        self.singularity_limit = float(singularity_limit)
        if not (np.isfinite(self.singularity_limit) and self.singularity_limit > 1):
            raise ValueError(
                f"singularity_limit must be a finite number > 1, got {singularity_limit!r}"
            )

    @classmethod
    def default(cls, **kwargs) -> Robot:
        """The default robot of ``par4_pino/params/default_robot.toml``."""
        return cls(load_robot(), **kwargs)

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

    def symbolic_functions(self) -> dict:
        """Every single-sample CasADi Function of the kinematics and the simplified model."""
        return {**self.kinematic_model.functions(), **self.simplified_model.functions()}

    @cached_property
    def library(self) -> FunctionLibrary:
        """The model functions, compiled (or symbolic, see ``compiled``); one protocol."""
        fns = self.symbolic_functions()
        name = f"par4_model_{self.params.fingerprint()}"
        if not self._compiled:
            return symbolic_library(fns, name=name)
        return compile_functions(fns, name=name, cache_dir=self._cache_dir)

    def _eval(self, name: str, *args):
        return self.library.evaluator(name)(*args)

    # ------------------------------------------------------------------ kinematics
    def inverse_kinematics(self, chi: np.ndarray) -> np.ndarray:
        """Closed-form IK, elbow-out branch: θ of χ, (4,) or (N, 4) [rad].

        Raises:
            WorkspaceError: naming the first limb (and sample) that cannot reach the pose.
            ValueError: non-finite values or a wrong shape.
        """
        theta, margin = self._eval("ik", chi)
        _check_reach(margin, chi)
        return theta

    def joint_positions(self, chi: np.ndarray, theta: np.ndarray | None = None) -> LimbPositions:
        """A_i, B_i, C_i at pose χ (θ from IK unless given)."""
        if theta is None:
            theta = self.inverse_kinematics(chi)
        a, b, c = self._eval("points", chi, theta)
        return LimbPositions(a=a, b=b, c=c)

    def forward_kinematics(self, theta: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """χ of θ by Newton's method on eq (1), warm-started from ``guess`` if given.

        Eq (1) has several solutions (assembly modes). Newton converges to the one nearest its
        start: the default start (``fk_guess``) hangs the platforms below the elbows, the
        working mode; a warm start from a nearby pose (the previous sample) stays in its mode.
        The mode of the result is not checked.

        Raises:
            ConvergenceError: if the rod lengths are not within 1e-12 m of l after the
                iteration budget (an unreachable θ, or a start too far from any solution),
                naming the worst sample of a batch and its θ.
        """
        theta = np.asarray(theta, dtype=float)
        start = self._eval("fk_guess", theta) if guess is None else np.asarray(guess, dtype=float)
        step = self.library.evaluator("fk_newton")
        chi, worst, ok = newton_fk(step, theta, [start], tol=FK_TOLERANCE, max_calls=FK_MAX_CALLS)
        if ok:
            return chi
        err = np.atleast_1d(step(chi, theta)[1])
        k = int(np.argmax(np.where(np.isfinite(err), err, np.inf)))
        th = np.atleast_2d(theta)[k]
        where = f"sample {k}, " if theta.ndim == 2 else ""
        raise ConvergenceError(
            "forward kinematics",
            worst,
            FK_MAX_CALLS * FK_STEPS_PER_CALL,
            detail=f"{where}theta = ({', '.join(f'{v:.6g}' for v in th)}) may be unreachable",
        )

    def _pose(self, theta, chi):
        """χ for θ: solved by forward kinematics, or the given one checked against eq (1)."""
        if chi is None:
            return self.forward_kinematics(theta)
        chi, theta = np.asarray(chi, dtype=float), np.asarray(theta, dtype=float)
        if chi.shape != theta.shape:
            raise ValueError(
                f"chi must have the shape of theta {theta.shape} (one pose per sample), "
                f"got {chi.shape}"
            )
        r = np.atleast_2d(self._eval("constraints", chi, theta))
        miss = np.abs(r) / (2 * self.params.arms.rod_length)  # rod-length error [m]
        bad = ~(miss <= CHI_TOLERANCE)
        if bad.any():
            k, limb = np.argwhere(bad)[0]
            raise ValueError(
                f"chi does not close limb {limb + 1}'s loop for theta (sample {k}): rod length "
                f"off by {miss[k, limb]:.3g} m > {CHI_TOLERANCE:g} m (eq 1)"
            )
        return chi

    def singularity(self, theta: np.ndarray, chi: np.ndarray | None = None) -> SingularityMeasures:
        """Singularity measures of the normalised J_χ and J_θ at θ (or the known pair (χ, θ))."""
        chi = self._pose(theta, chi)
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
        return self._eval("jacobian", chi, theta)

    def jacobians(self, theta: np.ndarray, chi: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Every Jacobian of §III-A: J_chi, J_theta (eqs 3–4), J (5), J_up, J_low (11)."""
        chi = self._pose(theta, chi)
        self.singularity(theta, chi).check(self.singularity_limit, poses=chi)
        names = ("jac_chi", "jac_theta", "jacobian", "jac_up", "jac_low")
        keys = ("J_chi", "J_theta", "J", "J_up", "J_low")
        return {k: self._eval(n, chi, theta) for k, n in zip(keys, names)}

    def jdot_dtheta(self, theta, dtheta, chi=None) -> np.ndarray:
        """J̇θ̇ (eq 18), (4,) or (N, 4)."""
        return self._eval("jdot_dtheta", self._pose(theta, chi), theta, dtheta)

    # ------------------------------------------------------------------ simplified dynamics
    def mass_matrix(self, theta, chi=None) -> np.ndarray:
        """M(θ) (eq 23) [kg m²], (4, 4) or (N, 4, 4)."""
        return self._eval("mass_matrix", self._pose(theta, chi), theta)

    def coriolis(self, theta, dtheta, chi=None) -> np.ndarray:
        """C(θ, θ̇) (eq 24) [kg m²/s], (4, 4) or (N, 4, 4)."""
        return self._eval("coriolis", self._pose(theta, chi), theta, dtheta)

    def gravity(self, theta, chi=None) -> np.ndarray:
        """G(θ) (eq 25) [N m], (4,) or (N, 4)."""
        return self._eval("gravity", self._pose(theta, chi), theta)

    def inverse_dynamics(self, theta, dtheta, ddtheta, chi=None) -> np.ndarray:
        """τ = M θ̈ + C θ̇ + G (eq 22) [N m], (4,) or (N, 4)."""
        return self._eval("inverse_dynamics", self._pose(theta, chi), theta, dtheta, ddtheta)

    def forward_dynamics(self, theta, dtheta, tau, chi=None) -> np.ndarray:
        """θ̈ = M⁻¹(τ − C θ̇ − G) [rad/s²], (4,) or (N, 4)."""
        return self._eval("forward_dynamics", self._pose(theta, chi), theta, dtheta, tau)

    # ------------------------------------------------------------------ trajectories
    def trajectory(self, spec: PickAndPlaceSpec | None = None, **changes) -> Trajectory:
        """The pick-and-place cycle in task and joint space (Figs 4–5).

        Args:
            spec: the cycle (default: the paper's); keyword arguments override its fields.

        Raises:
            WorkspaceError: naming the first time and limb that cannot reach the path.
            SingularityError: naming the first time (and limb) near a singularity.
        """
        if spec is None:
            spec = PickAndPlaceSpec(**changes)
        elif changes:
            from dataclasses import replace

            spec = replace(spec, **changes)
        t = spec.times()
        chi, dchi, ddchi, jerk = spec.task_motion(t)
        theta, dtheta, ddtheta, margin = self._eval("joint_motion", chi, dchi, ddchi)
        _check_reach(margin, chi, times=t)
        problems = []
        for check in (
            lambda: _check_branch(theta, dtheta, t, chi),
            lambda: self.singularity(theta, chi).check(self.singularity_limit, times=t, poses=chi),
        ):
            try:
                check()
            except (BranchSwitchError, SingularityError) as exc:
                problems.append(exc)
        if problems:  # report the first along the path
            raise min(problems, key=lambda e: e.time)
        return Trajectory(
            t=t,
            chi=chi,
            dchi=dchi,
            ddchi=ddchi,
            jerk=jerk,
            theta=theta,
            dtheta=dtheta,
            ddtheta=ddtheta,
            spec=spec,
        )

    def feedforward(self, trajectory: Trajectory) -> np.ndarray:
        """Offline feedforward τ_d = M(θ_d)θ̈_d + C(θ_d, θ̇_d)θ̇_d + G(θ_d) (eq 31), (N, 4) [N m].

        One batched call of the compiled inverse dynamics over the whole trajectory.
        """
        tr = trajectory
        return self._eval("inverse_dynamics", tr.chi, tr.theta, tr.dtheta, tr.ddtheta)

    # ------------------------------------------------------------------ complete model
    def complete_model(self, lumped: bool = False) -> CompleteModel:
        """The complete closed-chain multibody model (Pinocchio), from the same parameters.

        Args:
            lumped: replace every rod by point masses at its ends, the inner arms by thin
                rods and the shaft inertia by zero: the simplified model's assumptions.
        """
        from .complete import CompleteModel

        return CompleteModel(self.params, lumped=lumped)


#: A step of θ that differs from the trapezoidal integral of θ̇ by more than this [rad]
#: is a switch of the IK branch, not motion.
BRANCH_JUMP = 0.5


def _check_branch(theta, dtheta, t, chi) -> None:
    """Raise BranchSwitchError where the elbow-out IK branch switches along a path.

    The elbow-out rule swaps roots where both elbows are equally far from the base's axis;
    a path across that surface would make θ jump while χ moves smoothly.
    """
    if len(t) < 2:
        return
    step = np.diff(theta, axis=0)
    step = (step + np.pi) % (2 * np.pi) - np.pi
    predicted = 0.5 * (dtheta[1:] + dtheta[:-1]) * np.diff(t)[:, None]
    bad = np.abs(step - predicted) > BRANCH_JUMP
    if bad.any():
        k, limb = np.argwhere(bad)[0]
        raise BranchSwitchError(int(limb) + 1, chi[k + 1], float(t[k + 1]), step[k, limb])


def _check_reach(margin: np.ndarray, chi, times=None) -> None:
    m = np.atleast_2d(margin)
    bad = ~(m >= 0)
    if bad.any():
        k, limb = np.argwhere(bad)[0]
        pose = np.atleast_2d(chi)[k]
        t = None if times is None else float(times[k])
        raise WorkspaceError(int(limb) + 1, pose, time=t)
