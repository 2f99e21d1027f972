r"""The closed loop of §V, owned once: its setup, its signal layout, its checks, its result.

:class:`ClosedLoop` holds one controller, plant, robot, reference and setting; the reference
engine (:mod:`.reference`, a Python loop) and the compiled engine (:mod:`.compiled`, a
CasADi step repeated by ``mapaccum``, compiled to C) run it and give the same numbers
(tested to ≤ 1e-9 rad). Setting (:class:`SimulationSettings`): zero-order hold at the
trajectory's sample time, saturation at the actuators' limits, τ_plant = sat(τ) − f (eqs 26,
50), θ(0) = θ_d(0) − 0.2 rad in the ``"physical"`` convention
(:mod:`par4_pino.kinematics.senses`), θ̇(0) = 0.

The defaults in full: docs/contributing.md, §The closed loop has one owner (Module notes:
``par4_pino.simulation.spine``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from .._registry import Registry
from ..control import CONTROLLERS, Controller, make_controller
from ..errors import (
    AssemblyModeError,
    DriftError,
    InterferenceError,
    InvalidInputError,
    InvalidTypeError,
    ParameterError,
    UnstableLoopError,
    unstable_because,
)
from ..kinematics.modes import describe_mode, first_outside, pose_error
from ..kinematics.senses import check_convention, initial_offsets
from ..params import POSE_DOF
from ..trajectory import PickAndPlaceSpec, Trajectory
from .period import TorqueLimits
from .plants import PLANTS, PlantKind, check_plant
from .result import SimulationResult

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot

__all__ = [
    "DIVERGENCE_BOUND",
    "ENGINES",
    "ClosedLoop",
    "Engine",
    "Layout",
    "LoopLayout",
    "LoopState",
    "SimulationSettings",
    "register_engine",
]


#: Least tracking error [rad] past which a closed loop has diverged (5× the paper's initial
#: error of 0.2 rad, from which its runs decay).
DIVERGENCE_BOUND = 1.0


class Engine(Protocol):
    """What runs a :class:`ClosedLoop`: built as ``cls(loop, **options)``, then ``run``."""

    def run(self, parameters: Any = None) -> SimulationResult:
        """One run with the controller's ``parameters`` (default: its own)."""


#: The engines by name (the modules :mod:`.reference` and :mod:`.compiled` register theirs).
ENGINES: Registry[type] = Registry("engine")


def register_engine(name: str):
    """Class decorator adding an engine to :data:`ENGINES`."""
    return ENGINES.register(name)


#: Reference trajectories kept per robot by :func:`_reference` (one cycle is ~1.3 MB).
REFERENCES_PER_ROBOT = 8


def _reference(robot: Robot, spec: PickAndPlaceSpec | None) -> Trajectory:
    """``robot.trajectory(spec)``, computed once per robot and spec (its arrays read-only:
    loops of the same cycle share it)."""
    try:
        hash(spec)
    except TypeError:  # an unhashable spec: not cached
        return robot.trajectory(spec)
    cache = robot.__dict__.setdefault("_references", {})
    tr = cache.get(spec)
    if tr is None:
        tr = robot.trajectory(spec)
        for value in vars(tr).values():
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
        if len(cache) >= REFERENCES_PER_ROBOT:
            cache.pop(next(iter(cache)))
        cache[spec] = tr
    return tr


@dataclass(frozen=True)
class SimulationSettings:
    """The closed-loop setting of §V.

    Attributes:
        torque_limit: a flat saturation ±torque_limit of every actuator [N m] (Fig. 12: 100),
            or None (default): the robot's ``[actuators]``, per joint, at its torque-speed
            envelope when a knee speed is set (:class:`~.period.TorqueLimits`; the default
            robot's is the paper's flat ±100 N m).
        initial_offset: the initial error e0 [rad] (§V: 0.2): θ(0) = θ_d(0) − e0 in the
            sense of ``initial_error_convention``.
        uncertainty: amplitude of eq (50)'s f_i = a sin θ_i − a sin θ̇_i [N m] (§V: 2); 0 off.
        velocity_uncertainty: keep eq (50)'s −a sin θ̇_i term (the paper's); False drops it,
            where a friction law of the plant (:class:`~par4_pino.simulation.PlantVariation`)
            takes its place.
        initial_error_convention: ``"physical"`` (default, the paper's protocol: every elbow
            moves the same physical way, up for e0 > 0, θ_i(0) = θ_d,i(0) + e0 s_i with the
            joint senses s_i of :func:`~par4_pino.kinematics.senses.joint_senses`) or
            ``"coordinates"`` (θ_i(0) = θ_d,i(0) − e0 on every coordinate).
    """

    torque_limit: float | None = None
    initial_offset: float = 0.2
    uncertainty: float = 2.0
    velocity_uncertainty: bool = True
    initial_error_convention: str = "physical"

    def __post_init__(self):
        for k, v in asdict(self).items():
            if k == "initial_error_convention":
                check_convention(v)
            elif k == "velocity_uncertainty":
                if not isinstance(v, bool):
                    raise InvalidInputError(
                        f"simulation setting {k} must be True or False, got {v!r}"
                    )
            elif v is None and k == "torque_limit":
                continue
            elif isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
                raise InvalidInputError(f"simulation setting {k} must be a number, got {v!r}")
            elif not math.isfinite(v):
                raise InvalidInputError(f"simulation setting {k} must be finite, got {v!r}")
        if self.uncertainty < 0:
            raise ParameterError(
                "uncertainty",
                f"the amplitude a of eq (50) must be non-negative [N m], got {self.uncertainty!r}",
            )
        if self.torque_limit is not None and self.torque_limit <= 0:
            raise InvalidInputError(
                f"torque_limit must be positive [N m], got {self.torque_limit!r}"
            )


class Layout:
    """Named consecutive blocks of one signal vector (numpy or CasADi).

    Args:
        **sizes: block name -> length, in order.
    """

    def __init__(self, **sizes: int):
        self.slices: dict[str, slice] = {}
        offset = 0
        for name, n in sizes.items():
            self.slices[name] = slice(offset, offset + int(n))
            offset += int(n)
        #: Total length.
        self.size = offset

    def __getitem__(self, name: str) -> slice:
        return self.slices[name]

    def __iter__(self):
        return iter(self.slices)

    def split(self, v: Any) -> dict[str, Any]:
        """The blocks of ``v`` (length :attr:`size` along its first axis), by name."""
        return {name: v[s] for name, s in self.slices.items()}

    def __repr__(self) -> str:
        blocks = ", ".join(f"{k}={s.stop - s.start}" for k, s in self.slices.items())
        return f"Layout({blocks})"


@dataclass(frozen=True)
class LoopLayout:
    """The signals of one control period, sized from the robot and the controller.

    Attributes:
        state: x = (θ, θ̇, χ) carried from step to step (χ warm-starts forward kinematics);
            under a plant variation also the previous measured θ and the applied torque
            (``measured``, ``actuator``: the encoder's and the actuator lag's memory).
        reference: r = (θ_d, θ̇_d, θ̈_d, τ_d) of one sample.
        outputs: y = (τ applied after saturation (and lag), τ command, f of eq 50, K_p, K_d,
            plant drift).
        n_parameters: the controller's tunable parameters (the fuzzy widths), an input.
        n_variation: the numbers of the plant variation (:meth:`PlantVariation.vector`), an
            input of the compiled loop; 0 without a variation.
    """

    state: Layout
    reference: Layout
    outputs: Layout
    n_parameters: int
    n_variation: int = 0

    @classmethod
    def of(cls, n_joints: int, n_pose: int, n_parameters: int, n_variation: int = 0) -> LoopLayout:
        """The layout of a robot with ``n_joints`` joints and ``n_pose`` pose coordinates."""
        n = n_joints
        extra = {"measured": n, "actuator": n} if n_variation else {}
        return cls(
            state=Layout(theta=n, dtheta=n, chi=n_pose, **extra),
            reference=Layout(theta=n, dtheta=n, ddtheta=n, tau=n),
            outputs=Layout(tau=n, tau_command=n, disturbance=n, kp=n, kd=n, drift=1),
            n_parameters=int(n_parameters),
            n_variation=int(n_variation),
        )


@dataclass(frozen=True)
class LoopState:
    """The plant's state: θ, θ̇ [rad, rad/s], (n,), and its pose χ = FK(θ), (4,)."""

    theta: np.ndarray
    dtheta: np.ndarray
    chi: np.ndarray

    def vector(self) -> np.ndarray:
        """x = (θ, θ̇, χ), the layout's state vector."""
        return np.concatenate([self.theta, self.dtheta, self.chi])


class ClosedLoop:
    """One closed loop of §V: a controller on a plant, tracking a reference.

    Args:
        controller: a name of :data:`~par4_pino.control.CONTROLLERS` or a
            :class:`~par4_pino.control.Controller` object.
        plant: a name of :data:`~par4_pino.simulation.PLANTS`.
        robot: the robot (default: the default robot, one per process:
            :meth:`Robot.shared <par4_pino.robot.Robot.shared>`).
        trajectory: the reference, a :class:`Trajectory` or a :class:`PickAndPlaceSpec`
            (default: the paper's pick-and-place cycle).
        settings: saturation, initial offset and uncertainty (:class:`SimulationSettings`).
        widths: the fuzzy widths (eq 47) of a controller given by name that takes them.
        variation: how the plant departs from the nominal robot
            (:class:`~par4_pino.simulation.PlantVariation`, or a dict of its fields); the
            controller's model stays nominal. None: the nominal plant.
        **controller_options: the controller's options (gains ``kp``, ``kd``, ``model``, ...).

    Raises:
        ValueError: unknown controller, plant or option; a controller sized to another robot;
            a variation of a plant without a symbolic model.
    """

    def __init__(
        self,
        controller: str | Controller = "tffpd",
        plant: str = "simplified",
        *,
        robot: Robot | None = None,
        trajectory: Trajectory | PickAndPlaceSpec | None = None,
        settings: SimulationSettings | None = None,
        widths: Any = None,
        variation: Any = None,
        **controller_options: Any,
    ) -> None:
        from ..robot import Robot
        from .variations import PlantVariation, check_conditioning, check_variation

        if robot is not None and not isinstance(robot, Robot):
            raise InvalidTypeError(f"robot must be a Robot or None, got {type(robot).__name__}")
        self.robot = robot if robot is not None else Robot.shared()
        n = self.robot.params.n_limbs
        if isinstance(controller, str):
            controller_options.setdefault("n_joints", n)
            if getattr(CONTROLLERS.get(controller, None), "has_widths", False):
                # joints on one sub-platform share a fuzzy controller (§IV-B)
                controller_options.setdefault("joint_controller", self.robot.params.platform_groups)
            controller = make_controller(controller, widths=widths, **controller_options)
        elif widths is not None or controller_options:
            raise InvalidInputError("options and widths go with a controller given by name")
        if not isinstance(controller, Controller):
            raise InvalidInputError(f"not a controller: {controller!r} (see par4_pino.control)")
        if getattr(controller, "n_joints", n) != n:
            raise InvalidInputError(
                f"controller {controller.name!r} drives {controller.n_joints} joints, "
                f"the robot has {n}"
            )
        from ..robot import check_model

        check_model(controller.model)  # the feedforward's or the online terms' model
        self.controller = controller
        self.plant_kind: PlantKind = PLANTS[check_plant(plant)]
        if settings is not None and not isinstance(settings, SimulationSettings):
            raise InvalidTypeError(
                f"settings must be a SimulationSettings or None, got {type(settings).__name__}"
            )
        self.settings = settings if settings is not None else SimulationSettings()
        tr = trajectory
        self.trajectory = tr if isinstance(tr, Trajectory) else _reference(self.robot, tr)
        self.variation: PlantVariation | None = check_variation(variation)
        n_var = 0
        if self.variation is not None:
            if self.plant_kind.model is None:
                raise InvalidInputError(
                    f"the {self.plant!r} plant takes no variation (it has no symbolic model); "
                    f"use one of {', '.join(k for k, p in PLANTS.items() if p.model is not None)}"
                )
            self.variation.vector(n)  # sized to the robot
            tr = self.trajectory
            check_conditioning(self.variation, self.robot, plant, tr.chi[0], tr.theta[0])
            n_var = PlantVariation.size(n)
        self.layout = LoopLayout.of(n, POSE_DOF, controller.n_parameters, n_var)

    # ------------------------------------------------------------------ setup
    @property
    def plant(self) -> str:
        """The plant's name."""
        return self.plant_kind.name

    @property
    def n_samples(self) -> int:
        """N, the number of control samples."""
        return len(self.trajectory)

    @property
    def dt(self) -> float:
        """The control period [s] (the trajectory's sample time)."""
        return self.trajectory.dt

    @cached_property
    def torque_limits(self) -> TorqueLimits:
        """The saturation of the loop: the setting's flat limit, or the robot's actuators."""
        return TorqueLimits.of(self.robot, self.settings.torque_limit)

    @cached_property
    def tau_d(self) -> np.ndarray:
        """The offline feedforward τ_d (eq 31) of the controller's model, (N, n) [N m];
        zero for a controller that evaluates its model online (CTC)."""
        tr = self.trajectory
        if self.controller.needs_model:
            return np.zeros_like(tr.theta)
        return self.robot.feedforward(tr, model=self.controller.model)

    @cached_property
    def reference(self) -> np.ndarray:
        """r of every sample, (N, reference.size): θ_d, θ̇_d, θ̈_d, τ_d."""
        tr = self.trajectory
        return np.ascontiguousarray(np.hstack([tr.theta, tr.dtheta, tr.ddtheta, self.tau_d]))

    @cached_property
    def initial_state(self) -> LoopState:
        """θ(0) = θ_d(0) − δ (δ of the setting's initial error in its convention,
        :func:`~par4_pino.kinematics.senses.initial_offsets`), θ̇(0) = 0, χ(0) = FK(θ(0))
        warm-started at χ_d(0).

        Raises:
            InterferenceError: χ(0) outside the robot's interference limits (the start
                itself collides or lies beyond the screw's travel): refused at t = 0.
        """
        tr, s = self.trajectory, self.settings
        offsets = initial_offsets(
            self.robot.params, tr.theta[0], s.initial_offset, s.initial_error_convention
        )
        theta0 = tr.theta[0] - offsets
        try:
            chi0 = self.robot.forward_kinematics(theta0, guess=tr.chi[0])
        except (AssemblyModeError, InterferenceError) as exc:
            p = self.robot.params
            txt = ", ".join(f"{d:+.4g}" for d in offsets)
            raise pose_error(
                p,
                exc.mode,
                exc.chi,
                theta0,
                detail=f"the start theta(0) = theta_d(0) - ({txt}) rad (initial error "
                f"{s.initial_offset:g} rad, {s.initial_error_convention} convention) is "
                "refused at t = 0; " + describe_mode(p, exc.chi),
                sample=0,
                time=float(tr.t[0]),
            ) from None
        return LoopState(theta0, np.zeros_like(theta0), chi0)

    def parameters(self, values: Any = None) -> np.ndarray:
        """The controller's parameters: ``values`` checked, or its own if None."""
        if values is None:
            return self.controller.parameters()
        return self.controller.check_parameters(values)

    def variation_vector(self, variation: Any = None) -> np.ndarray:
        """The plant variation's numbers (:meth:`PlantVariation.vector`): of ``variation``
        (a :class:`~par4_pino.simulation.PlantVariation` or a vector), or the loop's own;
        empty for a loop without a variation."""
        from .variations import PlantVariation

        n = self.robot.params.n_limbs
        if self.variation is None:
            if variation is not None:
                raise InvalidInputError(
                    "this loop has no plant variation; build it with variation="
                )
            return np.zeros(0)
        if variation is None:
            return self.variation.vector(n)
        if isinstance(variation, PlantVariation):
            if variation.differenced_velocity != self.variation.differenced_velocity:
                raise InvalidInputError(
                    "differenced_velocity is the loop's structure: build another loop to change it"
                )
            return variation.vector(n)
        v = np.asarray(variation, dtype=float)
        if v.shape != (self.layout.n_variation,):
            raise InvalidInputError(
                f"a variation vector has {self.layout.n_variation} numbers, got shape {v.shape}"
            )
        return v

    def initial_vector(self, variation: Any = None) -> np.ndarray:
        """x(0), the layout's state vector: θ(0), θ̇(0), χ(0) and, under a variation, the
        encoder's first reading (so that a differenced θ̇_m(0) = 0) and no applied torque."""
        x0 = self.initial_state.vector()
        if self.variation is None:
            return x0
        from .variations import measure, split_vector

        v = split_vector(self.variation_vector(variation), self.robot.params.n_limbs)
        th0 = self.initial_state.theta
        first, _ = measure(th0, th0, th0, v["encoder_resolution"], self.dt, False)
        return np.concatenate([x0, first, np.zeros_like(th0)])

    # ------------------------------------------------------------------ checks
    @property
    def divergence_bound(self) -> float:
        """B, the tracking error past which the loop has diverged [rad]:
        max(:data:`DIVERGENCE_BOUND`, 2 |initial offset|)."""
        return max(DIVERGENCE_BOUND, 2.0 * abs(self.settings.initial_offset))

    def first_divergence(self, theta: np.ndarray, failed: np.ndarray, start: int) -> int | None:
        """The first of consecutive samples ``start``, ``start + 1``, ... at which the loop
        diverged, or None: max_i |e_i| is not finite or passes :attr:`divergence_bound`, or
        the plant failed there (``failed``: it lost its pose or left the working assembly
        mode) with the error grown past the initial one (the loop drove it there, not a
        reference near a boundary).

        Args:
            theta: the plant's θ of those samples, (K, n) [rad].
            failed: whether the plant failed at each, (K,) bool.
            start: the index of the first sample.
        """
        ref = self.trajectory.theta[start : start + len(theta)]
        with np.errstate(invalid="ignore", over="ignore"):
            e = np.max(np.abs(np.asarray(theta) - ref), axis=1)
            e0 = max(abs(self.settings.initial_offset), 2e-3)
            bad = ~(e <= self.divergence_bound) | (np.asarray(failed) & (e > e0))
        return int(np.argmax(bad)) if bad.any() else None

    def raise_unstable(self, k: int, theta: np.ndarray, failure: Exception | None = None) -> None:
        """Raise :class:`~par4_pino.errors.UnstableLoopError` for sample ``k`` of state θ;
        ``failure``: the plant's error at that sample, if it failed there (the error raised
        is then of both kinds, :func:`~par4_pino.errors.unstable_because`)."""
        with np.errstate(invalid="ignore", over="ignore"):
            e = float(np.max(np.abs(np.asarray(theta) - self.trajectory.theta[k])))
        ctrl = self.controller.settings()
        inputs = {key: ctrl[key] for key in ("kp", "kd") if key in ctrl}
        inputs.update(
            {
                "torque limit [N m]": self.torque_limits.describe(),
                "uncertainty a [N m]": self.settings.uncertainty,
                "dt [s]": self.dt,
            }
        )
        if self.variation is not None:
            inputs["plant variation"] = "set"
        t, bound = float(self.trajectory.t[k]), self.divergence_bound
        if e <= bound and failure is not None:  # the plant failed, |e| grown past e(0)
            e0 = max(abs(self.settings.initial_offset), 2e-3)
            if isinstance(failure, AssemblyModeError | InterferenceError):
                cause = (
                    f"the {self.plant} plant at t = {t:.6g} s left the robot's working "
                    f"configuration ({failure.mode})"
                )
            else:
                cause = f"the {self.plant} plant lost its pose within one period"
            unstable = UnstableLoopError(t, e, e0, inputs, "the initial error", cause)
            raise unstable_because(unstable, failure)
        raise UnstableLoopError(t, e, bound, inputs)

    def check_sample(self, k: int, theta: np.ndarray, chi: np.ndarray, drift: float) -> None:
        """The checks of sample ``k`` (the state the step from k − 1 reached, its drift),
        in order: divergence (:meth:`first_divergence`), drift, assembly mode."""
        lost = not drift <= self.plant_kind.drift_tolerance
        outside = first_outside(self.robot.params, chi) is not None
        failure = None
        try:
            if lost:
                self.check_drift(np.array([drift]), k - 1)
            if outside:
                self.check_modes(chi, theta, k)
        except (DriftError, AssemblyModeError, InterferenceError) as exc:
            failure = exc
        if self.first_divergence(theta[None, :], np.array([lost or outside]), k) is not None:
            self.raise_unstable(k, theta, failure)
        if failure is not None:
            raise failure

    def check_drift(self, drift: np.ndarray, start: int = 0) -> None:
        """Raise :class:`DriftError` at the first sample whose plant drift is too large.

        Args:
            drift: the drift after each step [m], (N,) (the compiled engine's output).
            start: the index of the step of ``drift[0]`` (the step from that sample).
        """
        tol = self.plant_kind.drift_tolerance
        bad = ~(np.asarray(drift) <= tol)
        if bad.any():
            k = int(np.argmax(bad))
            raise DriftError(
                float(drift[k]),
                tol,
                float(self.trajectory.t[min(start + k + 1, self.n_samples - 1)]),
                f"forward kinematics of the {self.plant} plant",
            )

    def check_modes(self, chi: np.ndarray, theta: np.ndarray, start: int = 0) -> None:
        """Raise at the first sample whose plant pose is not the robot's
        (:mod:`par4_pino.kinematics.modes`): :class:`~par4_pino.errors.InterferenceError`
        where it breaks the interference limits, :class:`~par4_pino.errors.AssemblyModeError`
        where it left the working assembly mode.

        The plant's forward kinematics tracks its pose continuously, so a state can carry
        the sub-platforms through each other on the screw, or the screw beyond its travel:
        there the robot as built would have collided, and the numbers are not its motion.
        Both engines stop there alike; sample 0 (the start) is refused before any step.

        Args:
            chi: the plant's poses, (4,) or (K, 4) [m, rad].
            theta: the joint angles of those samples, the same leading shape [rad].
            start: the sample index of the first row.
        """
        outside = first_outside(self.robot.params, chi)
        if outside is None:
            return
        k, condition = outside
        found, th = np.atleast_2d(chi)[k], np.atleast_2d(theta)[k]
        sample = start + k
        t = float(self.trajectory.t[min(sample, self.n_samples - 1)])
        what = "starts" if sample == 0 else f"at t = {t:.6g} s left the robot's poses"
        raise pose_error(
            self.robot.params,
            condition,
            found,
            th,
            detail=f"the {self.plant} plant {what}; " + describe_mode(self.robot.params, found),
            sample=sample,
            time=t,
        )

    # ------------------------------------------------------------------ results
    def result(
        self,
        signals: dict[str, np.ndarray],
        *,
        parameters: np.ndarray,
        engine: str,
        timing: dict[str, float],
        variation: np.ndarray | None = None,
    ) -> SimulationResult:
        """The :class:`SimulationResult` of one run.

        Args:
            signals: ``theta``, ``dtheta`` and the output blocks (``tau``, ``tau_command``,
                ``disturbance``, ``kp``, ``kd``), each (N, n), time first, and the plant's
                pose ``chi`` (N, 4).
            parameters: the controller's parameters of the run.
            engine: which engine ran it.
            timing: wall-clock figures.
            variation: the plant variation's numbers of the run (default: the loop's own).
        """
        from .variations import PlantVariation

        varied = {}
        if self.variation is not None:
            v = self.variation_vector(variation)
            used = PlantVariation.from_vector(
                v,
                self.robot.params.n_limbs,
                differenced_velocity=self.variation.differenced_velocity,
            )
            varied = {"variation": used.settings()}
        tr = self.trajectory
        ctrl = self.controller.settings()
        if self.controller.n_parameters and "widths" in ctrl:
            ctrl["widths"] = np.asarray(parameters).tolist()
        return SimulationResult(
            t=tr.t,
            theta=signals["theta"],
            dtheta=signals["dtheta"],
            theta_d=tr.theta,
            dtheta_d=tr.dtheta,
            tau=signals["tau"],
            tau_command=signals["tau_command"],
            tau_d=self.tau_d,
            disturbance=signals["disturbance"],
            kp=signals["kp"],
            kd=signals["kd"],
            chi=signals.get("chi"),
            chi_d=tr.chi,
            controller=ctrl,
            plant=self.plant,
            settings={
                **asdict(self.settings),
                "torque_limit": self.torque_limits.describe(),
                "torque_envelope": self.torque_limits.envelope(),
                **varied,
                "dt": self.dt,
                "duration": tr.duration,
                "trajectory": None if tr.spec is None else asdict(tr.spec),
                "robot": self.robot.params.name,
                "robot_fingerprint": self.robot.params.fingerprint(),
                "robot_parameters": self.robot.params.to_dict(),
                "engine": engine,
            },
            timing=timing,
        )

    # ------------------------------------------------------------------ engines
    def engine(self, name: str = "compiled", **options: Any) -> Engine:
        """The engine ``name`` of this loop (:data:`ENGINES`), built once per options.

        Raises:
            ValueError: an unknown engine, or one that cannot run this loop's plant.
        """
        name = ENGINES.key(name)
        cache = self.__dict__.setdefault("_engines", {})
        key = (name, tuple(sorted(options.items())))
        if key not in cache:
            cache[key] = ENGINES[name](self, **options)
        return cache[key]

    def compiled(self, *, compiled: bool = True) -> Any:
        """The compiled engine (:class:`~par4_pino.simulation.CompiledLoop`); ``compiled=False``
        evaluates it in CasADi's virtual machine."""
        return self.engine("compiled", compiled=compiled)

    def auto_engine(self) -> str:
        """The fastest engine for this loop that gives the same answer (to the engines'
        agreement, 1e-9 rad): ``"compiled"`` if its compiled loop is ready without compiling
        (built in this process or cached on disk), else ``"reference"`` (compiling a new
        loop takes 1-25 s, more than one reference run)."""
        from ..codegen import ToolchainUnavailableError
        from ..models import MODELS

        ctrl = self.controller
        if self.plant_kind.symbolic_step is None:
            return "reference"
        if ctrl.needs_model and not (  # online terms need the model's CasADi form
            isinstance(ctrl.model, str) and hasattr(MODELS[ctrl.model], "symbolic")
        ):
            return "reference"
        try:
            return "compiled" if ENGINES["compiled"].is_warm(self) else "reference"
        except ToolchainUnavailableError:  # no generator here: the exact model is numeric
            return "reference"

    def run(
        self, engine: str = "auto", parameters: Any = None, variation: Any = None
    ) -> SimulationResult:
        """One run on ``engine`` (``"reference"``, ``"compiled"`` or ``"auto"``).

        Args:
            engine: a name of :data:`ENGINES`, or ``"auto"`` (:meth:`auto_engine`).
            parameters: the controller's parameters (default: its own).
            variation: the plant variation's numbers (default: the loop's own, if any).
        """
        if engine == "auto":
            engine = self.auto_engine()
        if variation is None:
            return self.engine(engine).run(parameters)
        return self.engine(engine).run(parameters, variation)
