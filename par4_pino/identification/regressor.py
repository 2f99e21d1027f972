r"""The closed-chain regressor τ = Y(χ, θ, θ̇, θ̈) π and the dynamics of any parameter vector π.

Pinocchio's joint-torque regressor of the tree is reduced to the actuated coordinates like
the inverse dynamics (:meth:`~par4_pino.complete.exact.ExactModel.regressor`):

.. math::
    Y(χ, θ, \dotθ, \ddotθ) = S^T\,Y_{tree}\big(q(χ, θ),\ S\dotθ,\ S\ddotθ + s\big),
    \qquad τ = Y π.

:class:`ParametricDynamics` compiles it, with M(π), C θ̇, G(π) and θ̈ of a parameter vector
given as an input (one library for every π); without the Pinocchio-CasADi generator it runs
on numeric Pinocchio, after one warning. Details: docs/theory.md, §The closed-chain regressor
(Module notes: ``par4_pino.identification.regressor``).
"""

from __future__ import annotations

import warnings
import weakref
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from .._checks import check_finite
from ..codegen import CodegenWarning, ToolchainUnavailableError
from ..errors import InvalidInputError
from ..kinematics import make_function
from .parameters import InertialParameters

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot

__all__ = ["ParametricDynamics", "dynamics_of", "parametric_functions"]

#: The functions of :func:`parametric_functions`, with their inputs (``pi`` last).
PARAMETRIC_PORTS = {
    "regressor": ("chi", "theta", "dtheta", "ddtheta"),
    "inverse_dynamics": ("chi", "theta", "dtheta", "ddtheta", "pi"),
    "mass_matrix": ("chi", "theta", "pi"),
    "gravity": ("chi", "theta", "pi"),
    "coriolis_dtheta": ("chi", "theta", "dtheta", "pi"),
    "model_terms": ("chi", "theta", "dtheta", "pi"),
    "forward_dynamics": ("chi", "theta", "dtheta", "tau", "pi"),
}


def parametric_functions(
    tree_regressor: ca.Function, columns: np.ndarray
) -> dict[str, ca.Function]:
    """The functions of :data:`PARAMETRIC_PORTS` from a closed-chain regressor Function.

    Args:
        tree_regressor: ``(chi, theta, dtheta, ddtheta) -> Y`` (n × p_tree), e.g.
            :meth:`~par4_pino.complete.exact.ExactModel.regressor_function`.
        columns: the columns of Y kept (the physical parameters), (p,).
    """
    n = tree_regressor.size1_in(1)
    chi = ca.SX.sym("chi", tree_regressor.size1_in(0))
    theta, dtheta, ddtheta, tau = (ca.SX.sym(s, n) for s in ("theta", "dtheta", "ddtheta", "tau"))
    pi = ca.SX.sym("pi", len(columns))
    cols = [int(c) for c in columns]
    zero = ca.DM.zeros(n)

    def Y(dt, ddt):
        return tree_regressor(chi, theta, dt, ddt)[:, cols]

    G = Y(zero, zero) @ pi
    h = Y(dtheta, zero) @ pi
    M = ca.jacobian(Y(zero, ddtheta) @ pi, ddtheta)  # exact: Y is affine in θ̈
    M = 0.5 * (M + M.T)
    sym = {"chi": chi, "theta": theta, "dtheta": dtheta, "ddtheta": ddtheta, "tau": tau, "pi": pi}
    outs = {
        "regressor": ([Y(dtheta, ddtheta)], ["Y"]),
        "inverse_dynamics": ([Y(dtheta, ddtheta) @ pi], ["tau"]),
        "mass_matrix": ([M], ["M"]),
        "gravity": ([G], ["G"]),
        "coriolis_dtheta": ([h - G], ["C_dtheta"]),
        "model_terms": ([M, h - G, G], ["M", "C_dtheta", "G"]),
        "forward_dynamics": ([ca.solve(M, tau - h)], ["ddtheta"]),
    }
    return {
        name: make_function(
            name, [sym[p] for p in ports], outs[name][0], list(ports), outs[name][1]
        )
        for name, ports in PARAMETRIC_PORTS.items()
    }


_numeric_warned = False


class ParametricDynamics:
    """The closed chain's regressor and its dynamics for any parameter vector, on numpy arrays.

    Every method takes one sample or a batch (time first) of a known (χ, θ) pair, and π as
    one (p,) vector (the parameters of :attr:`parameters`, by name).

    Args:
        robot: the robot whose geometry (and gravity) the regressor is of; its masses do not
            matter (they are π).

    Attributes:
        robot: as given.
        parameters: the :class:`InertialParameters` of the robot (names and its own π).
        backend: ``"exact"`` (compiled, or CasADi's VM for a robot with ``compiled=False``)
            or ``"numeric"`` (numeric Pinocchio: no generator here).
        library: the compiled functions (``None`` for the numeric backend).
    """

    def __init__(self, robot: Robot):
        self.robot = robot
        self.parameters = InertialParameters.of(robot.params)
        self.library = None
        try:
            exact = robot.symbolic_model("complete")
        except ToolchainUnavailableError as exc:
            global _numeric_warned
            if not _numeric_warned:
                _numeric_warned = True
                warnings.warn(
                    f"par4_pino: the symbolic regressor cannot be generated here ({exc}); using "
                    "numeric Pinocchio's computeJointTorqueRegressor instead",
                    CodegenWarning,
                    stacklevel=2,
                )
            self.backend = "numeric"
            self._complete = robot.complete_model()
            return
        self.backend = "exact"
        fns = parametric_functions(exact.regressor_function(), self.parameters.columns)
        name = f"par4_regressor_{robot.params.fingerprint()}"
        self.library = robot.function_library(fns, name)

    def __repr__(self) -> str:
        return f"ParametricDynamics({self.robot.params.name!r}, backend={self.backend!r})"

    @property
    def n_parameters(self) -> int:
        """p, the length of π."""
        return len(self.parameters)

    def _call(self, name: str, *args):
        if self.library is not None:
            ev = self.library.evaluator(name)
            return check_finite(name, ev(*args), inputs=dict(zip(ev.input_shapes, args)))
        return check_finite(name, getattr(self, f"_numeric_{name}")(*args))

    def _pi(self, pi) -> np.ndarray:
        pi = np.asarray(pi, dtype=float)
        if pi.shape != (self.n_parameters,) or not np.isfinite(pi).all():
            raise InvalidInputError(
                f"pi must be {self.n_parameters} finite inertial parameters, got shape {pi.shape}"
            )
        return pi

    # ------------------------------------------------------------------ entry points
    def regressor(self, chi, theta, dtheta, ddtheta) -> np.ndarray:
        """Y with τ = Y π, (n, p) or (N, n, p)."""
        return self._call("regressor", chi, theta, dtheta, ddtheta)

    def inverse_dynamics(self, chi, theta, dtheta, ddtheta, pi) -> np.ndarray:
        """τ = Y π [N m], (n,) or (N, n)."""
        return self._call("inverse_dynamics", chi, theta, dtheta, ddtheta, self._pi(pi))

    def mass_matrix(self, chi, theta, pi) -> np.ndarray:
        """M(π) [kg m²], (n, n) or (N, n, n)."""
        return self._call("mass_matrix", chi, theta, self._pi(pi))

    def gravity(self, chi, theta, pi) -> np.ndarray:
        """G(π) = Y(θ, 0, 0) π [N m]."""
        return self._call("gravity", chi, theta, self._pi(pi))

    def coriolis_dtheta(self, chi, theta, dtheta, pi) -> np.ndarray:
        """C θ̇ = Y(θ, θ̇, 0) π − G [N m]."""
        return self._call("coriolis_dtheta", chi, theta, dtheta, self._pi(pi))

    def terms(self, chi, theta, dtheta, pi) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M, C θ̇, G) of π in one call."""
        return self._call("model_terms", chi, theta, dtheta, self._pi(pi))

    def forward_dynamics(self, chi, theta, dtheta, tau, pi) -> np.ndarray:
        """θ̈ = M(π)⁻¹(τ − Y(θ, θ̇, 0) π) [rad/s²]."""
        return self._call("forward_dynamics", chi, theta, dtheta, tau, self._pi(pi))

    # ------------------------------------------------------------------ numeric backend
    def _numeric_regressor(self, chi, theta, dtheta, ddtheta) -> np.ndarray:
        chi, theta, dtheta, ddtheta = np.broadcast_arrays(
            *(np.asarray(a, float) for a in (chi, theta, dtheta, ddtheta))
        )
        Y = self._complete.regressor(theta, dtheta, ddtheta, chi=chi)
        return Y[..., self.parameters.columns]

    def _numeric_inverse_dynamics(self, chi, theta, dtheta, ddtheta, pi) -> np.ndarray:
        return self._numeric_regressor(chi, theta, dtheta, ddtheta) @ pi

    def _numeric_model_terms(self, chi, theta, dtheta, pi) -> tuple[Any, Any, Any]:
        theta = np.asarray(theta, float)
        zero = np.zeros_like(theta)
        G = self._numeric_inverse_dynamics(chi, theta, zero, zero, pi)
        h = self._numeric_inverse_dynamics(chi, theta, dtheta, zero, pi)
        n = theta.shape[-1]
        cols = []
        for i in range(n):
            e = zero.copy()
            e[..., i] = 1.0
            cols.append(self._numeric_inverse_dynamics(chi, theta, zero, e, pi) - G)
        M = np.stack(cols, axis=-1)
        return 0.5 * (M + np.swapaxes(M, -1, -2)), h - G, G

    def _numeric_mass_matrix(self, chi, theta, pi) -> np.ndarray:
        theta = np.asarray(theta, float)
        return self._numeric_model_terms(chi, theta, np.zeros_like(theta), pi)[0]

    def _numeric_gravity(self, chi, theta, pi) -> np.ndarray:
        zero = np.zeros_like(np.asarray(theta, float))
        return self._numeric_inverse_dynamics(chi, theta, zero, zero, pi)

    def _numeric_coriolis_dtheta(self, chi, theta, dtheta, pi) -> np.ndarray:
        return self._numeric_model_terms(chi, theta, dtheta, pi)[1]

    def _numeric_forward_dynamics(self, chi, theta, dtheta, tau, pi) -> np.ndarray:
        M, c, g = self._numeric_model_terms(chi, theta, dtheta, pi)
        return np.linalg.solve(M, (np.asarray(tau, float) - c - g)[..., None])[..., 0]


_DYNAMICS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def dynamics_of(robot: Robot) -> ParametricDynamics:
    """The :class:`ParametricDynamics` of a robot, built once per robot object."""
    out = _DYNAMICS.get(robot)
    if out is None:
        out = _DYNAMICS[robot] = ParametricDynamics(robot)
    return out
