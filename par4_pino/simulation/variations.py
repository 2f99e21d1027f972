r"""How the simulated robot departs from the nominal one: payload, friction, rotor inertia,
encoder, actuator lag (the robustness study's perturbations), as blocks of the closed loop.

A :class:`PlantVariation` changes the plant (and what the controller measures of it), never
the controller's model. The blocks run in both engines; in the compiled one the variation's
numbers are an input, so :meth:`~par4_pino.simulation.CompiledLoop.population` runs a
Monte-Carlo sample in one call. Plant: M', (Cθ̇)', G' with a payload and rotor inertias
(through eq 5's J), friction τ_f = F_c tanh(θ̇/v_s) + F_v θ̇ inside the RK4 step;
measurement: an encoder of resolution q, optionally differenced velocity; actuator: a
first-order torque lag. Eq (50)'s uncertainty still acts, at the true state.

The equations and the numbers: docs/results-depend-on.md, §Robustness (Module notes:
``par4_pino.simulation.variations``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._ops import backend
from ..errors import InvalidInputError, ParameterError
from .plants import CompiledPlant

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot

__all__ = [
    "DEFAULT_FRICTION_VELOCITY",
    "PlantVariation",
    "VariedPlant",
    "actuate",
    "friction",
    "measure",
    "varied_library",
    "varied_step",
    "varied_terms",
]

#: Default width v_s of the smooth Coulomb law F_c tanh(θ̇/v_s) [rad/s].
DEFAULT_FRICTION_VELOCITY = 0.01
#: Per-joint fields of :class:`PlantVariation` (a scalar is broadcast to every joint).
_PER_JOINT = ("rotor_inertia", "coulomb", "viscous")


@dataclass(frozen=True)
class PlantVariation:
    """Departures of the plant from the nominal robot (see the module docstring).

    Every value defaults to "no departure"; per-joint values take a scalar or one value per
    joint.

    Attributes:
        payload_mass: m_p, a mass on the end-effector's axis [kg], ≥ 0.
        payload_inertia: I_p, added to the end-effector's I_zz about the φ axis [kg m²], ≥ 0.
        rotor_inertia: I_r = I_m N², a motor rotor reflected at each joint [kg m²], ≥ 0.
        coulomb: F_c, Coulomb friction of each joint [N m], ≥ 0.
        viscous: F_v, viscous friction of each joint [N m s/rad], ≥ 0.
        friction_velocity: v_s of the smooth Coulomb law [rad/s], > 0.
        encoder_resolution: q, the encoder's step at the joint [rad], ≥ 0 (0: exact angles).
        differenced_velocity: measure θ̇ as the backward difference of the measured angles
            (True) or exactly (False).
        torque_time_constant: T_a of the actuators' first-order lag [s], ≥ 0 (0: no lag).

    Raises:
        ParameterError: naming the field: a negative, non-finite or mis-sized value.
    """

    payload_mass: float = 0.0
    payload_inertia: float = 0.0
    rotor_inertia: Any = 0.0
    coulomb: Any = 0.0
    viscous: Any = 0.0
    friction_velocity: float = DEFAULT_FRICTION_VELOCITY
    encoder_resolution: float = 0.0
    differenced_velocity: bool = False
    torque_time_constant: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "differenced_velocity":
                if not isinstance(v, bool | np.bool_):
                    raise ParameterError(f.name, f"expected True or False, got {v!r}")
                object.__setattr__(self, f.name, bool(v))
                continue
            try:
                a = np.asarray(v, dtype=float)
            except (TypeError, ValueError):
                raise ParameterError(f.name, f"expected a number, got {v!r}") from None
            if f.name in _PER_JOINT:
                if a.ndim > 1:
                    raise ParameterError(f.name, f"expected a number per joint, got {v!r}")
                value: Any = float(a) if a.ndim == 0 else tuple(float(x) for x in a)
            elif a.ndim:
                raise ParameterError(f.name, f"expected one number, got {v!r}")
            else:
                value = float(a)
            if not np.all(np.isfinite(a)) or np.any(a < 0):
                raise ParameterError(f.name, f"must be finite and non-negative, got {v!r}")
            object.__setattr__(self, f.name, value)
        if not self.friction_velocity > 0:
            raise ParameterError(
                "friction_velocity", f"must be positive [rad/s], got {self.friction_velocity!r}"
            )

    @classmethod
    def size(cls, n_joints: int) -> int:
        """Length of :meth:`vector` for a robot of ``n_joints`` joints."""
        return 5 + len(_PER_JOINT) * int(n_joints)

    def vector(self, n_joints: int) -> np.ndarray:
        """The numbers of the variation, the compiled loop's input, ``(size(n),)``:
        m_p, I_p, I_r (n), F_c (n), F_v (n), v_s, q, T_a (``differenced_velocity`` is the
        loop's structure, not a number).

        Raises:
            ParameterError: a per-joint value of another length than ``n_joints``.
        """
        parts: list[np.ndarray] = [np.array([self.payload_mass, self.payload_inertia])]
        for name in _PER_JOINT:
            v = np.asarray(getattr(self, name), dtype=float)
            if v.ndim and v.size != n_joints:
                raise ParameterError(name, f"expected {n_joints} values, got {v.size}")
            parts.append(np.broadcast_to(v, (n_joints,)).astype(float))
        tail = [self.friction_velocity, self.encoder_resolution, self.torque_time_constant]
        parts.append(np.array(tail))
        return np.concatenate(parts)

    @classmethod
    def from_vector(
        cls, v: Any, n_joints: int, *, differenced_velocity: bool = False
    ) -> PlantVariation:
        """The variation of a :meth:`vector` (and the structure it does not hold)."""
        parts = split_vector(np.asarray(v, dtype=float), n_joints)
        values = {
            k: (tuple(float(x) for x in a) if k in _PER_JOINT else float(a))
            for k, a in parts.items()
        }
        return cls(**values, differenced_velocity=differenced_velocity)

    def settings(self) -> dict[str, Any]:
        """Plain data (saved with results)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


def split_vector(v: Any, n_joints: int) -> dict[str, Any]:
    """The named blocks of a :meth:`PlantVariation.vector` (numpy or CasADi)."""
    n = int(n_joints)
    out = {"payload_mass": v[0], "payload_inertia": v[1]}
    for k, name in enumerate(_PER_JOINT):
        out[name] = v[2 + k * n : 2 + (k + 1) * n]
    base = 2 + len(_PER_JOINT) * n
    for k, name in enumerate(("friction_velocity", "encoder_resolution", "torque_time_constant")):
        out[name] = v[base + k]
    return out


# ---------------------------------------------------------------------------------- blocks
def measure(theta: Any, dtheta: Any, previous: Any, resolution: Any, dt: float, differenced: bool):
    """What the controller measures: (θ_m, θ̇_m) (numpy or CasADi).

    Args:
        theta: the true joint angles [rad], (n,).
        dtheta: the true joint rates [rad/s], (n,).
        previous: θ_m of the previous sample [rad], (n,) (used when ``differenced``).
        resolution: q [rad]; 0: θ_m = θ exactly.
        dt: the control period [s].
        differenced: θ̇_m = (θ_m − previous)/dt instead of θ̇.
    """
    b = backend(theta, dtheta, previous, resolution)
    step = b.where(resolution > 0, resolution, 1.0)
    quantised = b.where(resolution > 0, step * b.floor(theta / step + 0.5), theta)
    rate = (quantised - previous) / dt if differenced else dtheta
    return quantised, rate


def actuate(tau: Any, previous: Any, time_constant: Any, dt: float) -> Any:
    """The torque the actuators apply over the coming period [N m] (numpy or CasADi):
    a first-order lag of ``tau`` from ``previous`` (T_a = ``time_constant`` [s]; 0: ``tau``)."""
    b = backend(tau, previous, time_constant)
    lagged = b.where(time_constant > 0, time_constant, 1.0)
    alpha = 1.0 - b.exp(-dt / lagged)
    return b.where(time_constant > 0, previous + alpha * (tau - previous), tau)


# ---------------------------------------------------------------------------------- plant
def _plant_model(robot: Robot, plant: str) -> Any:
    from .plants import PLANTS, check_plant

    kind = PLANTS[check_plant(plant)]
    if kind.model is None:
        raise InvalidInputError(
            f"the {kind.name!r} plant takes no variation (it has no symbolic model); use "
            f"one of {', '.join(k for k, p in PLANTS.items() if p.model is not None)}"
        )
    return robot.symbolic_model(kind.model)


def varied_terms(robot: Robot, plant: str):
    """The plant's model terms under a variation: ``(χ, θ, θ̇, v) -> (M', (Cθ̇)', G')``
    (numpy-free CasADi expressions; see the module docstring), ``v`` a
    :meth:`PlantVariation.vector`. Friction is not a model term (see :func:`varied_step`).

    Raises:
        ValueError: a plant without a symbolic model (``pinocchio``).
    """
    model = _plant_model(robot, plant)
    kin = robot.kinematic_model
    n = robot.params.n_limbs
    g0 = robot.params.gravity

    def terms(chi, theta, dtheta, v):
        p = split_vector(v, n)
        mp, ip = p["payload_mass"], p["payload_inertia"]
        M, c, g = model.terms(theta, dtheta, chi=chi)
        J = kin.jacobian(chi, theta)
        a = kin.jdot_dtheta(chi, theta, dtheta)
        jt, jphi = J[0:3, :], J[3, :]
        M = M + mp * (jt.T @ jt) + ip * (jphi.T @ jphi) + ca.diag(p["rotor_inertia"])
        c = c + mp * (jt.T @ a[0:3]) + ip * (jphi.T * a[3])
        g = g + (mp * g0) * J[2, :].T
        return M, c, g

    return terms


#: Largest condition number of the varied mass matrix M' at the reference's start: past it
#: float64 keeps fewer than four digits of the robot's own dynamics beside a payload's (a
#: payload of ~1e12 kg on the default robot; its M' is rank-deficient in the limit).
MAX_CONDITION = 1e12


def varied_mass_matrix(
    variation: PlantVariation, robot: Robot, plant: str, chi: Any, theta: Any
) -> np.ndarray:
    """M' of :func:`varied_terms` at one pose, numerically (the compiled model and
    Jacobian: no CasADi expression is built), (n, n) [kg m²]."""
    from .plants import PLANTS, check_plant

    _plant_model(robot, plant)  # a plant that takes variations
    p = split_vector(variation.vector(robot.params.n_limbs), robot.params.n_limbs)
    M = robot.model(PLANTS[check_plant(plant)].model).mass_matrix(theta, chi=chi)
    J = robot.jacobian(theta, chi)
    jt, jphi = J[0:3, :], J[3:4, :]
    return (
        M
        + p["payload_mass"] * (jt.T @ jt)
        + p["payload_inertia"] * (jphi.T @ jphi)
        + np.diag(np.broadcast_to(p["rotor_inertia"], (robot.params.n_limbs,)))
    )


def check_conditioning(
    variation: PlantVariation, robot: Robot, plant: str, chi: Any, theta: Any
) -> None:
    """Refuse a variation whose M'(θ) at the pose (χ, θ) float64 cannot solve.

    Raises:
        ParameterError: naming the payload, the condition number and the bound.
    """
    if variation.payload_mass == 0 and variation.payload_inertia == 0:
        return  # rotor inertias add a positive diagonal: M' no worse conditioned than M
    cond = float(np.linalg.cond(varied_mass_matrix(variation, robot, plant, chi, theta)))
    if not cond <= MAX_CONDITION:
        raise ParameterError(
            "payload_mass" if variation.payload_mass else "payload_inertia",
            f"m_p = {variation.payload_mass:g} kg, I_p = {variation.payload_inertia:g} kg m² "
            f"make the plant's mass matrix singular to float64 (condition number {cond:.3g} "
            f"at the start, above {MAX_CONDITION:g})",
        )


def friction(dtheta: Any, coulomb: Any, viscous: Any, velocity: Any) -> Any:
    """τ_f = F_c tanh(θ̇/v_s) + F_v θ̇ [N m], elementwise (numpy or CasADi)."""
    b = backend(dtheta, coulomb, viscous, velocity)
    return coulomb * b.tanh(dtheta / velocity) + viscous * dtheta


def varied_step(robot: Robot, plant: str):
    """The symbolic step of plant ``plant`` under a variation:
    ``(χ, θ, θ̇, τ, dt, v) -> (θ⁺, θ̇⁺, χ⁺, drift)``, one RK4 step of
    M'θ̈ = τ − τ_f(θ̇) − (Cθ̇)' − G' (:func:`varied_terms`, :func:`friction`) on the loops
    of eq (1).

    Raises:
        ValueError: a plant without a symbolic model (``pinocchio``).
    """
    from ..kinematics import rk4_step

    terms = varied_terms(robot, plant)
    kin = robot.kinematic_model
    n = robot.params.n_limbs

    def step(chi, theta, dtheta, tau, dt, v):
        p = split_vector(v, n)

        def forward(x, th, dth, u):
            M, c, g = terms(x, th, dth, v)
            f = friction(dth, p["coulomb"], p["viscous"], p["friction_velocity"])
            return ca.solve(M, u - f - c - g)

        return rk4_step(kin, forward, chi, theta, dtheta, tau, dt)

    return step


_LIBRARIES: dict[tuple[str, str], Any] = {}


def varied_library(robot: Robot, plant: str, *, compiled: bool = True) -> Any:
    """The compiled ``varied_plant_step`` (χ, θ, θ̇, τ, h, v) → (θ⁺, θ̇⁺, χ⁺, err) of
    :func:`varied_step`, built once per robot, plant and process (cached on disk)."""
    from ..codegen import compile_functions, symbolic_library
    from ..kinematics import make_function

    key = (robot.params.fingerprint(), f"{plant}{'' if compiled else '-vm'}")
    if key not in _LIBRARIES:
        kin = robot.kinematic_model
        n = robot.params.n_limbs
        tau = ca.SX.sym("tau", n)
        h = ca.SX.sym("h")
        v = ca.SX.sym("v", PlantVariation.size(n))
        out = varied_step(robot, plant)(kin.chi, kin.theta, kin.dtheta, tau, h, v)
        fn = make_function(
            "varied_plant_step",
            [kin.chi, kin.theta, kin.dtheta, tau, h, v],
            list(out),
            ["chi", "theta", "dtheta", "tau", "h", "variation"],
            ["theta_next", "dtheta_next", "chi_next", "err"],
        )
        name = f"par4_varied_{plant}_{robot.params.fingerprint()}"
        funcs = {fn.name(): fn}
        make = compile_functions if compiled else symbolic_library
        _LIBRARIES[key] = make(funcs, name=name)
    return _LIBRARIES[key]


class VariedPlant(CompiledPlant):
    """A plant under a variation, stepped by the reference engine (the
    :class:`~par4_pino.simulation.Plant` protocol): the compiled :func:`varied_step`.

    Args:
        robot: the robot.
        plant: the plant's name (``"simplified"`` or ``"complete"``).
        variation: the variation's numbers (:meth:`PlantVariation.vector`).
        theta0: the initial joint angles [rad], (n,).
        dtheta0: the initial rates [rad/s], (n,).
        chi0: the initial pose FK(θ₀), (4,).
    """

    _drift_where = "forward kinematics of the varied {name} plant"

    def __init__(
        self,
        robot: Robot,
        plant: str,
        variation: ArrayLike,
        theta0: ArrayLike,
        dtheta0: ArrayLike,
        chi0: ArrayLike,
    ) -> None:
        step = varied_library(robot, plant).evaluator("varied_plant_step")
        self.variation = np.array(variation, dtype=float)
        self._start(step, plant, theta0, dtheta0, chi0, self.variation)


def check_variation(value: Any) -> PlantVariation | None:
    """``value`` as a :class:`PlantVariation` (a dict of its fields is accepted), or None."""
    if value is None or isinstance(value, PlantVariation):
        return value
    if isinstance(value, dict):
        unknown = sorted(set(value) - set(PlantVariation.__dataclass_fields__))
        if unknown:
            raise InvalidInputError(
                f"unknown variation field {unknown[0]!r}: choose "
                f"{', '.join(PlantVariation.__dataclass_fields__)}"
            )
        return PlantVariation(**value)
    raise InvalidInputError(
        f"variation must be a PlantVariation or a dict of its fields, got {value!r}"
    )
