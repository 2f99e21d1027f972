r"""Physical consistency of identified base parameters.

A body's ten parameters are consistent exactly when its pseudo-inertia J is positive
semidefinite (Wensing, Kim, Slotine 2017); β̂ = E π̂ is consistent if some consistent π maps
to it. Two checks: a necessary one (base parameters that are positive combinations of masses
and diagonal inertias must be positive, against their σ) and a sufficient one, the nearest
consistent π in the fit's information metric through a log-Cholesky factor of every J
(Rucker and Wensing 2022), judged by a χ² test at 99.9 %.

The constrained fit and the test: docs/theory.md, §Base parameters (Module notes:
``par4_pino.identification.consistency``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ._deps import scipy_module
from .base import BaseParameters
from .parameters import pseudo_inertia

__all__ = ["PhysicalConsistency", "SignCheck", "physical_consistency"]

#: Confidence level of the χ² test.
CONFIDENCE = 0.999
#: Weight of the pull towards the robot's own parameters (relative to χ² = 1).
REGULARISATION = 1e-6
#: Budget of the constrained fit's solver (≈ 1 s here). The problem is not convex in u, and
#: the trust-region solver creeps once χ² is small; the χ² it reaches bounds the minimum
#: from above, which is all the test needs (below the limit: consistent).
MAX_EVALUATIONS = 200
#: Kinds whose positive combinations must be positive.
_POSITIVE_KINDS = ("m", "Ixx", "Iyy", "Izz")


@dataclass(frozen=True)
class SignCheck:
    """A base parameter that physics makes positive, against its estimate.

    Attributes:
        name: the base parameter; value, sigma: its estimate and standard deviation;
        ok: value > −3σ.
    """

    name: str
    value: float
    sigma: float

    @property
    def ok(self) -> bool:
        """The estimate is not significantly negative."""
        return self.value > -3.0 * self.sigma


@dataclass(frozen=True)
class PhysicalConsistency:
    """The physical consistency of one identified β (see the module docstring).

    Attributes:
        sign_checks: the necessary checks.
        chi2: χ² of the consistent π found (an upper bound of the minimum over consistent
            π); chi2_limit: the χ²_r quantile at :data:`CONFIDENCE`.
        pi: that consistent π (p,); beta: its base parameters E π (r,).
        min_eigenvalue: the smallest eigenvalue of its pseudo-inertias (≥ 0 by construction).
        converged: the constrained fit's solver met its tolerances within its budget (if not,
            chi2 still bounds the minimum).
    """

    sign_checks: tuple[SignCheck, ...]
    chi2: float
    chi2_limit: float
    pi: np.ndarray
    beta: np.ndarray
    min_eigenvalue: float
    converged: bool

    @property
    def consistent(self) -> bool:
        """A physically consistent π fits within the confidence ellipsoid (χ² ≤ its limit).

        The verdict is this joint test; the sign checks are necessary conditions tested one
        at a time, each of which fails by chance at 3σ now and then (seven of them, and σ a
        little optimistic: 1 in 50 fits here), so they are reported, not voted.
        """
        return self.chi2 <= self.chi2_limit

    def to_dict(self) -> dict[str, Any]:
        """Plain data, for JSON."""
        return {
            "consistent": self.consistent,
            "sign_checks": [
                {"name": c.name, "value": c.value, "sigma": c.sigma, "ok": c.ok}
                for c in self.sign_checks
            ],
            "consistent_chi2": self.chi2,
            "chi2_limit": self.chi2_limit,
            "confidence": CONFIDENCE,
            "constrained_beta": self.beta.tolist(),
            "min_pseudo_inertia_eigenvalue": self.min_eigenvalue,
            "solver_converged": self.converged,
        }


def sign_checks(base: BaseParameters, beta: np.ndarray, sigma: np.ndarray) -> tuple[SignCheck, ...]:
    """The base parameters that are positive combinations of masses and diagonal inertias."""
    out = []
    for k in range(base.rank):
        terms = base.terms(k)
        if all(n.rsplit(".", 1)[1] in _POSITIVE_KINDS and c > 0 for n, c in terms):
            out.append(SignCheck(base.names[k], float(beta[k]), float(sigma[k])))
    return tuple(out)


def _factor(J: np.ndarray) -> np.ndarray:
    """u (10,) with U Uᵀ = J: U upper triangular, diag exp(u[:4]), strict upper u[4:]."""
    P = np.eye(4)[::-1]
    L = np.linalg.cholesky(P @ J @ P)  # P J P = L Lᵀ  ⇒  J = (P L P)(P L P)ᵀ, P L P upper
    U = P @ L @ P
    iu = np.triu_indices(4, 1)
    return np.concatenate([np.log(np.diag(U)), U[iu]])


def _pseudo_from_u(u: ca.SX) -> ca.SX:
    U = ca.SX.zeros(4, 4)
    for i in range(4):
        U[i, i] = ca.exp(u[i])
    for k, (i, j) in enumerate(zip(*np.triu_indices(4, 1))):
        U[int(i), int(j)] = u[4 + k]
    return U @ U.T


def _pi_of_pseudo(J: ca.SX) -> ca.SX:
    tr = J[0, 0] + J[1, 1] + J[2, 2]
    return ca.vertcat(
        J[3, 3],
        J[0, 3],
        J[1, 3],
        J[2, 3],
        tr - J[0, 0],
        -J[0, 1],
        tr - J[1, 1],
        -J[0, 2],
        -J[1, 2],
        tr - J[2, 2],
    )


def physical_consistency(
    base: BaseParameters,
    beta: np.ndarray,
    sigma: np.ndarray,
    information: np.ndarray,
    *,
    prior: np.ndarray | None = None,
) -> PhysicalConsistency:
    """Check identified base parameters for physical consistency (see the module docstring).

    Args:
        base: the base parameters.
        beta: the estimate β̂ (r,).
        sigma: its standard deviations (r,).
        information: the fit's information matrix A (r, r), the inverse covariance of β̂.
        prior: π₀ (p,), default the robot's own parameters.
    """
    optimize = scipy_module("optimize", "the physical-consistency check")
    stats = scipy_module("stats", "the physical-consistency check")
    params = base.parameters
    pi0 = np.asarray(params.values if prior is None else prior, dtype=float)
    n_bodies = len(params.bodies)
    u = ca.SX.sym("u", 10 * n_bodies)
    blocks = [_pi_of_pseudo(_pseudo_from_u(u[10 * b : 10 * b + 10])) for b in range(n_bodies)]
    pi = ca.vertcat(*blocks)
    w, V = np.linalg.eigh(0.5 * (information + information.T))
    R = (V * np.sqrt(np.clip(w, 0.0, None))).T  # A = Rᵀ R (A positive semi-definite)
    scale = _scales(pi0, params.names)
    res = ca.vertcat(
        ca.DM(R) @ (ca.DM(base.matrix) @ pi - ca.DM(beta)),
        np.sqrt(REGULARISATION) * (pi - ca.DM(pi0)) / ca.DM(scale),
    )
    f = ca.Function("residual", [u], [res, ca.jacobian(res, u)])
    u0 = np.concatenate([_factor(_regular(pseudo_inertia(b))) for b in params.body_blocks(pi0)])
    with np.errstate(over="ignore", invalid="ignore"):  # trial steps may overflow exp(u)
        sol = _solve(optimize, f, u0)
    pi_phys = np.asarray(ca.Function("pi", [u], [pi])(sol.x)).ravel()
    beta_phys = base.beta(pi_phys)
    d = beta_phys - beta
    chi2 = float(d @ information @ d)
    eig = min(float(np.linalg.eigvalsh(pseudo_inertia(b))[0]) for b in params.body_blocks(pi_phys))
    return PhysicalConsistency(
        sign_checks=sign_checks(base, beta, sigma),
        chi2=chi2,
        chi2_limit=float(stats.chi2.ppf(CONFIDENCE, base.rank)),
        pi=pi_phys,
        beta=beta_phys,
        min_eigenvalue=eig,
        converged=bool(sol.status > 0),
    )


def _regular(J: np.ndarray) -> np.ndarray:
    """J nudged to positive definite (a lumped body's pseudo-inertia is only semidefinite)."""
    w = np.linalg.eigvalsh(J)
    floor = 1e-9 * max(float(w[-1]), 1e-12)
    return J + max(0.0, floor - float(w[0])) * np.eye(4)


def _scales(pi0: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """A scale per parameter for the pull towards π₀: its size, or its kind's typical one."""
    kinds = [n.rsplit(".", 1)[1] for n in names]
    typical = {}
    for k in set(kinds):
        vals = np.abs([v for v, kk in zip(pi0, kinds) if kk == k])
        typical[k] = float(np.max(vals)) if vals.size and np.max(vals) > 0 else 1.0
    return np.array([max(abs(v), 1e-3 * typical[k]) for v, k in zip(pi0, kinds)])


def _solve(optimize: Any, f: ca.Function, u0: np.ndarray) -> Any:
    """The constrained fit: trust-region least squares on the exact Jacobian."""
    return optimize.least_squares(
        lambda x: np.asarray(f(x)[0]).ravel(),
        u0,
        jac=lambda x: np.asarray(f(x)[1]),
        method="trf",
        tr_solver="lsmr",  # no dense SVD per step (robust where BLAS threads contend)
        x_scale="jac",
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
        max_nfev=MAX_EVALUATIONS,
    )
