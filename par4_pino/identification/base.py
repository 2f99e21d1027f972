r"""Base parameters: the identifiable combinations of π, by QR with column pivoting.

The closed chain's regressor Y stacked over random states (W) has dependent columns. The rank
comes from a pivoted QR of W with unit columns; which columns to keep is then fixed in a set
order (:meth:`InertialParameters.priority`: arms, platforms and shaft, then rods), so that it
does not depend on the sample. With W = [W₁ W₂] (kept, dependent columns),

.. math::
    W_2 = W_1 K,\qquad τ = Y π = Y_1 β,\qquad β = π_1 + K π_2.

Each β_k is named by the sum it stands for; parameters with a zero column of K are not
identifiable. The grouping and the rank: docs/theory.md, §Base parameters (Module notes:
``par4_pino.identification.base``).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InvalidInputError
from ..kinematics import mode_codes
from ._deps import scipy_module
from .errors import IdentifiabilityError
from .parameters import InertialParameters

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot
    from .regressor import ParametricDynamics

__all__ = ["BaseParameters", "IdentifiabilityError", "base_parameters", "random_states"]

#: Relative size |R_kk| / |R_00| below which a pivoted column counts as dependent.
RANK_TOLERANCE = 1e-8
#: Dependence coefficients (in the unit-norm scaling) below this are round-off, set to 0.
COEFFICIENT_TOLERANCE = 1e-9
#: Random states of the sampled regressor (each gives n rows).
DEFAULT_SAMPLES = 200

#: The box of poses the random states come from (it spans the paper's cycle) [m, m, m, rad].
STATE_BOX = (np.array([-0.16, -0.10, -0.50, -np.pi]), np.array([0.16, 0.10, -0.40, np.pi]))


def random_states(
    robot: Robot, n: int, *, seed: int = 0, speed: float = 3.0, acceleration: float = 30.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """n random, reachable, well-conditioned states (χ, θ, θ̇, θ̈), each (n, 4).

    Poses are uniform in :data:`STATE_BOX`, kept when every limb reaches them with a margin,
    in the working assembly mode and with both singularity measures below 100; θ̇ and θ̈ are
    uniform in ±``speed`` [rad/s] and ±``acceleration`` [rad/s²].
    """
    rng = np.random.default_rng(seed)
    lo, hi = STATE_BOX
    ik = robot.library.evaluator("ik")
    chis, thetas = [], []
    count = 0
    for _ in range(50):
        chi = lo + (hi - lo) * rng.random((2 * n, 4))
        theta, margin = ik(chi)
        ok = np.all(margin > 1e-3, axis=1) & (mode_codes(robot.params, chi) == 0)
        chi, theta = chi[ok], theta[ok]
        if len(chi):
            s = robot.singularity(theta, chi)
            keep = (s.cond_chi < 100) & (s.cond_theta < 100)
            chis.append(chi[keep])
            thetas.append(theta[keep])
            count += int(keep.sum())
        if count >= n:
            break
    else:  # pragma: no cover - the box lies in the default robot's workspace
        raise InvalidInputError(f"only {count} of {n} random states are reachable for {robot!r}")
    chi, theta = np.vstack(chis)[:n], np.vstack(thetas)[:n]
    dtheta = rng.uniform(-speed, speed, theta.shape)
    ddtheta = rng.uniform(-acceleration, acceleration, theta.shape)
    return chi, theta, dtheta, ddtheta


@dataclass(frozen=True)
class BaseParameters:
    """The base parameters β = E π of a regressor's parameters π.

    Attributes:
        parameters: the full parameter set (names, the robot's own π).
        independent: indices of the r parameters kept, (r,) (β_k is parameter
            ``independent[k]`` plus what it absorbs).
        dependent: indices of the other p − r, (p − r,).
        K: dependence coefficients, (r, p − r): W_dependent = W_independent K.
        ratios: |R_kk| / |R_00| of the pivoted QR, (min(rows, p),): the rank gap is at r.
        samples: random states of the sampled regressor; seed: their seed.
    """

    parameters: InertialParameters
    independent: np.ndarray
    dependent: np.ndarray
    K: np.ndarray
    ratios: np.ndarray = field(repr=False)
    samples: int = 0
    seed: int = 0

    @property
    def rank(self) -> int:
        """r, the number of base parameters."""
        return int(self.independent.size)

    def __len__(self) -> int:
        return self.rank

    @property
    def matrix(self) -> np.ndarray:
        """E (r, p) with β = E π."""
        E = np.zeros((self.rank, len(self.parameters)))
        E[np.arange(self.rank), self.independent] = 1.0
        E[:, self.dependent] = self.K
        return E

    def beta(self, pi: np.ndarray) -> np.ndarray:
        """β = π₁ + K π₂ of a parameter vector π (p,) (or rows (…, p))."""
        pi = np.asarray(pi, dtype=float)
        return pi[..., self.independent] + pi[..., self.dependent] @ self.K.T

    def embed(self, beta: np.ndarray) -> np.ndarray:
        """A parameter vector π (p,) with the same torques as β: β on the independent
        parameters, zeros on the dependent ones (Y π = Y₁ β)."""
        pi = np.zeros(len(self.parameters))
        pi[self.independent] = beta
        return pi

    def select(self, Y: np.ndarray) -> np.ndarray:
        """The base regressor Y₁ = Y[..., independent] of regressors Y (…, n, p)."""
        return np.asarray(Y)[..., self.independent]

    @property
    def unidentifiable(self) -> tuple[str, ...]:
        """Parameters that act on no torque, in any combination (zero columns of K)."""
        zero = ~np.any(self.K != 0.0, axis=0)
        return tuple(self.parameters.names[i] for i in self.dependent[zero])

    def terms(self, k: int) -> list[tuple[str, float]]:
        """β_k as (parameter name, coefficient) pairs, in the order of π."""
        idx = [(int(self.independent[k]), 1.0)] + [
            (int(j), float(c)) for j, c in zip(self.dependent, self.K[k]) if c != 0.0
        ]
        return [(self.parameters.names[j], c) for j, c in sorted(idx)]

    @property
    def names(self) -> tuple[str, ...]:
        """Every β_k written as its sum of physical parameters."""
        return tuple(_expression(self.terms(k)) for k in range(self.rank))

    @property
    def symbols(self) -> tuple[str, ...]:
        """Short names: β_k's independent parameter, ``*`` marking one that absorbs others."""
        out = []
        for k in range(self.rank):
            name = self.parameters.names[self.independent[k]]
            out.append(name + ("*" if np.any(self.K[k] != 0.0) else ""))
        return tuple(out)

    def to_dict(self) -> dict[str, Any]:
        """Plain data, for JSON (:meth:`from_dict` reads it back)."""
        return {
            "rank": self.rank,
            "n_parameters": len(self.parameters),
            "parameter_names": list(self.parameters.names),
            "independent": self.independent.tolist(),
            "dependent": self.dependent.tolist(),
            "K": self.K.tolist(),
            "names": list(self.names),
            "unidentifiable": list(self.unidentifiable),
            "rank_gap": [float(self.ratios[self.rank - 1]), float(_next(self.ratios, self.rank))],
            "samples": self.samples,
            "seed": self.seed,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], parameters: InertialParameters) -> BaseParameters:
        """The base parameters of :meth:`to_dict`, for ``parameters`` (names must match).

        Raises:
            ValueError: the parameter names or the shapes differ.
        """
        names = tuple(data["parameter_names"])
        if names != parameters.names:
            raise InvalidInputError(
                "the base parameters were found for other inertial parameters "
                f"({len(names)} named, this robot has {len(parameters)})"
            )
        ind = np.asarray(data["independent"], dtype=int)
        dep = np.asarray(data["dependent"], dtype=int)
        K = np.asarray(data["K"], dtype=float).reshape(ind.size, dep.size)
        if sorted([*ind.tolist(), *dep.tolist()]) != list(range(len(names))):
            raise InvalidInputError("independent and dependent must partition the parameters")
        gap = np.asarray(data.get("rank_gap", [1.0, 0.0]), dtype=float)
        ratios = np.concatenate([np.ones(ind.size - 1), gap])
        samples, seed = int(data.get("samples", 0)), int(data.get("seed", 0))
        return cls(parameters, ind, dep, K, ratios, samples, seed)


def _next(ratios: np.ndarray, r: int) -> float:
    return float(ratios[r]) if r < ratios.size else 0.0


def _expression(terms: list[tuple[str, float]]) -> str:
    out = ""
    for name, c in terms:
        sign = "-" if c < 0 else "+"
        mag = abs(c)
        body = name if abs(mag - 1.0) < 1e-12 else f"{mag:.6g} {name}"
        out += (f" {sign} " if out else ("-" if sign == "-" else "")) + body
    return out


def base_parameters(
    dynamics: ParametricDynamics,
    *,
    samples: int = DEFAULT_SAMPLES,
    seed: int = 0,
    tol: float = RANK_TOLERANCE,
) -> BaseParameters:
    """The base parameters of a robot's closed-chain regressor, from a sampled regressor.

    Args:
        dynamics: the regressor (:class:`~par4_pino.identification.ParametricDynamics`).
        samples: random states (:func:`random_states`); each gives n rows.
        seed: their seed.
        tol: rank tolerance on |R_kk| / |R_00| (the gap is ~10⁻² against ~10⁻¹⁵ here).

    Raises:
        IdentifiabilityError: no clear gap between kept and dropped columns (fewer samples
            than needed, or a tolerance inside the spectrum).
    """
    cache = _FOUND.setdefault(dynamics, {})
    key = (int(samples), int(seed), float(tol))
    if key not in cache:
        states = random_states(dynamics.robot, samples, seed=seed)
        Y = dynamics.regressor(*states)
        W = Y.reshape(-1, Y.shape[-1])
        cache[key] = from_regressor(W, dynamics.parameters, tol=tol, samples=samples, seed=seed)
    return cache[key]


#: Base parameters found, per regressor (the sampled QR is deterministic: found once).
_FOUND: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def from_regressor(
    W: np.ndarray,
    parameters: InertialParameters,
    *,
    tol: float = RANK_TOLERANCE,
    samples: int = 0,
    seed: int = 0,
) -> BaseParameters:
    """The base parameters of a stacked regressor W (rows, p) (see the module docstring).

    Raises:
        IdentifiabilityError: no clear rank gap.
    """
    linalg = scipy_module("linalg", "the base parameters (QR with column pivoting)")
    W = np.asarray(W, dtype=float)
    norms = np.linalg.norm(W, axis=0)
    Ws = W / np.where(norms > 0, norms, 1.0)  # unit columns (zero columns stay zero)
    # The rank, from the rank-revealing factorisation: QR with column pivoting.
    R = linalg.qr(Ws, mode="r", pivoting=True)[0]
    d = np.abs(np.diag(R))
    ratios = d / d[0]
    r = int(np.sum(ratios > tol))
    if not _next(ratios, r) < 1e-3 * tol or r >= W.shape[0]:
        raise IdentifiabilityError(
            "no clear rank gap in the sampled regressor (more samples, or another tol)",
            (float(ratios[r - 1]), _next(ratios, r)),
        )
    # Which r: the first columns in the order of π that are not combinations of earlier ones
    # (QR without pivoting: |R_kk| is column k's distance from the span of columns < k).
    # Deterministic, and inner bodies absorb outer ones (arm1.Izz takes its rods' masses).
    order = parameters.priority()
    R0 = linalg.qr(Ws[:, order], mode="r")[0]
    d0 = np.abs(np.diag(R0))
    ind = np.sort(order[d0 > tol])
    dep = np.sort(order[~(d0 > tol)])
    if ind.size != r:
        raise IdentifiabilityError(
            f"the columns in order give {ind.size} independent ones, the pivoted QR {r}",
            (float(ratios[r - 1]), _next(ratios, r)),
        )
    Ks = np.linalg.lstsq(Ws[:, ind], Ws[:, dep], rcond=None)[0]
    Ks[np.abs(Ks) < COEFFICIENT_TOLERANCE] = 0.0
    scale = np.where(norms > 0, norms, 1.0)
    K = Ks / scale[ind][:, None] * scale[dep][None, :]
    return BaseParameters(parameters, ind, dep, K, ratios, samples, seed)
