r"""Identification from motion data, and the identified model.

Gautier's weighted least squares of the base parameters on parallel-filtered equations
(τ and Y through the states' filter): ordinary least squares for the residual variance per
joint, then least squares weighted by 1/σ_j, with Newey–West's covariance of β̂. The
condition numbers of W (SI units, and with unit columns) are reported; physical consistency
is checked (:mod:`~par4_pino.identification.consistency`; ``constrained=True`` uses the
nearest consistent β). The identified model is the closed chain with an equivalent π
(:meth:`BaseParameters.embed`), the :class:`~par4_pino.control.Model` protocol through
:class:`~par4_pino.identification.ParametricDynamics`.

The steps and their formulas: docs/theory.md, §Exciting trajectory, data, fit (Module notes:
``par4_pino.identification.fit``).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._io import atomic_write_text, parse_text_input
from .._version import __version__
from ..errors import ForwardKinematicsError, InvalidInputError, InvalidTypeError, ParameterError
from ._deps import single_blas_thread
from .base import BaseParameters, base_parameters, random_states
from .consistency import PhysicalConsistency, physical_consistency
from .data import (
    DEFAULT_CUTOFF,
    MotionData,
    StateEstimate,
    check_arm_angles,
    check_magnitudes,
    estimate_states,
)
from .errors import DataError, UnexcitedDataError
from .friction import FrictionModel
from .model import IdentifiedModel
from .parameters import UNITS
from .quality import FitQuality, judge_fit, torque_noise
from .regressor import ParametricDynamics, dynamics_of

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot

__all__ = [
    "COND_REFUSE",
    "FORMAT",
    "Identification",
    "coverage",
    "state_ranges",
    "identify",
    "identify_states",
    "load_identified_model",
    "validate",
]

#: ``format`` of ``identification.json``.
FORMAT = "par4_pino.identification/1"
#: Relative mismatch of the check torques above which a saved identification is refused
#: for a robot (another geometry, gravity or regressor).
CHECK_RTOL = 1e-9
#: Above this one (or singular) the data are refused: they do not excite the parameters.
COND_REFUSE = 1e8
#: The robot is at rest when no joint moves by more than REST_MOTION [rad] or faster than
#: REST_SPEED [rad/s].
REST_MOTION = 1e-3
REST_SPEED = 1e-3


def base_units(base: BaseParameters) -> tuple[str, ...]:
    """The unit of each base parameter: its independent parameter's (kg, kg m, kg m²; the
    parameters it absorbs enter with coefficients of the matching length powers)."""
    return tuple(UNITS[base.parameters.names[int(k)].rsplit(".", 1)[1]] for k in base.independent)


def state_ranges(chi, theta, dtheta) -> dict[str, Any]:
    """What states a data set covers: per joint the range of θ and the peak |θ̇|, and the
    range of the end-effector rotation φ [rad, rad/s, rad]."""
    theta, dtheta, chi = (np.asarray(a, dtype=float) for a in (theta, dtheta, chi))
    return {
        "theta_min": theta.min(axis=0).tolist(),
        "theta_max": theta.max(axis=0).tolist(),
        "speed_max": np.abs(dtheta).max(axis=0).tolist(),
        "phi_min": float(chi[:, 3].min()),
        "phi_max": float(chi[:, 3].max()),
    }


def coverage(ranges: dict[str, Any], chi, theta, dtheta) -> dict[str, Any]:
    """Where states leave the ranges of the data identified (``ranges``, :func:`state_ranges`):
    the fraction of samples inside every range, and per quantity how far outside the worst
    sample lies [rad, rad/s, rad] (0: covered)."""
    theta, dtheta, chi = (np.asarray(a, dtype=float) for a in (theta, dtheta, chi))
    lo, hi = np.asarray(ranges["theta_min"]), np.asarray(ranges["theta_max"])
    vmax = np.asarray(ranges["speed_max"])
    phi = chi[:, 3]
    out_theta = np.maximum(lo - theta, theta - hi).clip(0.0)
    out_speed = (np.abs(dtheta) - vmax).clip(0.0)
    out_phi = np.maximum(ranges["phi_min"] - phi, phi - ranges["phi_max"]).clip(0.0)
    inside = (out_theta.max(axis=1) == 0) & (out_speed.max(axis=1) == 0) & (out_phi == 0)
    return {
        "fraction_inside": float(np.mean(inside)),
        "theta_beyond": out_theta.max(axis=0).tolist(),
        "speed_beyond": out_speed.max(axis=0).tolist(),
        "phi_beyond": float(out_phi.max()),
    }


@dataclass(frozen=True)
class Identification:
    """The result of an identification: base parameters, friction, their σ, the fit's figures.

    Attributes:
        base: the base parameters (structure and names).
        beta: the rigid-body estimate (r,); sigma: its standard deviations (r,).
        nominal: the base parameters of the robot's own parameter file (r,).
        cond: cond(W) of the data's regressor (rigid body and friction columns);
            cond_scaled: with unit columns.
        residual_rms: per-joint RMS of τ − Y β̂ on the data [N m], (n,).
        noise_sigma: per-joint residual σ_j of the first pass (the weights are 1/σ_j).
        samples: samples fitted (after trimming).
        physical: the physical-consistency check.
        constrained: True if ``beta`` is the nearest physically consistent estimate.
        estimation: how the states were estimated; data: the data's source and sampling.
        robot: the robot's name and fingerprint.
        check: states and torques that tie the result to the robot's regressor.
        validation: per-joint torque RMS on validation data (see :func:`validate`), or None.
        seconds: wall time of the fit.
        covariance: the covariance of (β, F_c, F_v), (r + 2n)² (r² without friction).
        friction: the friction law fitted (None: rigid body only).
        friction_values: F_c [N m] ×n then F_v [N m s/rad] ×n, (2n,); friction_sigma: their
            standard deviations.
        quality: whether the fit explains its data (:class:`FitQuality`).
        ranges: the states the data cover (:func:`state_ranges`).
    """

    base: BaseParameters
    beta: np.ndarray
    sigma: np.ndarray
    nominal: np.ndarray
    cond: float
    cond_scaled: float
    residual_rms: np.ndarray
    noise_sigma: np.ndarray
    samples: int
    physical: PhysicalConsistency | None
    constrained: bool
    estimation: dict[str, Any]
    data: dict[str, Any]
    robot: dict[str, Any]
    check: dict[str, Any] = field(repr=False)
    validation: dict[str, Any] | None = None
    seconds: float = 0.0
    covariance: np.ndarray | None = field(default=None, repr=False)
    friction: FrictionModel | None = None
    friction_values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    friction_sigma: np.ndarray = field(default_factory=lambda: np.zeros(0))
    quality: FitQuality | None = None
    ranges: dict[str, Any] | None = field(default=None, repr=False)

    def model(self, dynamics: ParametricDynamics) -> IdentifiedModel:
        """The identified model on ``dynamics`` (the robot's regressor), friction included."""
        return IdentifiedModel(
            dynamics,
            self.base,
            self.beta,
            friction=self.friction,
            friction_values=self.friction_values,
            covariance=self.covariance,
            ranges=self.ranges,
        )

    @property
    def coulomb(self) -> np.ndarray:
        """F_c per joint [N m] (empty without friction)."""
        return self.friction_values[: self.friction_values.size // 2]

    @property
    def viscous(self) -> np.ndarray:
        """F_v per joint [N m s/rad] (empty without friction)."""
        return self.friction_values[self.friction_values.size // 2 :]

    @property
    def n_parameters(self) -> int:
        """Parameters estimated: r base parameters plus 2n friction coefficients."""
        return self.base.rank + self.friction_values.size

    @property
    def relative_sigma(self) -> np.ndarray:
        """σ_k / |β̂_k| (inf where β̂_k = 0)."""
        with np.errstate(divide="ignore"):
            return self.sigma / np.abs(self.beta)

    def with_validation(self, validation: dict[str, Any]) -> Identification:
        """The same result with a validation object."""
        from dataclasses import replace

        return replace(self, validation=validation)

    def to_dict(self) -> dict[str, Any]:
        """Plain data: what ``identification.json`` holds."""
        rows = [
            {
                "name": name,
                "symbol": sym,
                "unit": unit,
                "value": float(b),
                "sigma": float(s),
                "relative_sigma_percent": float(100 * s / abs(b)) if b != 0 else None,
                "nominal": float(n),
            }
            for name, sym, unit, b, s, n in zip(
                self.base.names,
                self.base.symbols,
                base_units(self.base),
                self.beta,
                self.sigma,
                self.nominal,
            )
        ]
        fr = self.friction
        friction = None
        if fr is not None:
            friction = {
                **fr.to_dict(),
                "parameters": [
                    {"name": name, "value": float(v), "sigma": float(s), "unit": unit}
                    for name, v, s, unit in zip(
                        fr.names, self.friction_values, self.friction_sigma, fr.units
                    )
                ],
                "coulomb": self.coulomb.tolist(),
                "coulomb_sigma": self.friction_sigma[: fr.n_joints].tolist(),
                "viscous": self.viscous.tolist(),
                "viscous_sigma": self.friction_sigma[fr.n_joints :].tolist(),
                "units": {"coulomb": "N m", "viscous": "N m s/rad"},
            }
        return {
            "format": FORMAT,
            "par4_pino_version": __version__,
            "robot": self.robot,
            "n_base_parameters": self.base.rank,
            "n_parameters": self.n_parameters,
            "base_parameters": rows,
            "beta": self.beta.tolist(),
            "sigma": self.sigma.tolist(),
            "units": "each base parameter's unit is its row's (kg, kg m, kg m^2); friction: "
            "N m and N m s/rad",
            "friction": friction,
            "covariance": None if self.covariance is None else self.covariance.tolist(),
            "condition_number": self.cond,
            "condition_number_scaled": self.cond_scaled,
            "residual_rms": self.residual_rms.tolist(),
            "residual_units": "N m",
            "noise_sigma": self.noise_sigma.tolist(),
            "quality": None if self.quality is None else self.quality.to_dict(),
            "samples": self.samples,
            "constrained": self.constrained,
            "physical_consistency": None if self.physical is None else self.physical.to_dict(),
            "estimation": self.estimation,
            "data": self.data,
            "ranges": self.ranges,
            "structure": self.base.to_dict(),
            "check": self.check,
            "seconds": self.seconds,
            **({"validation": self.validation} if self.validation is not None else {}),
        }

    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as JSON (atomically)."""
        text = json.dumps(_plain(self.to_dict()), indent=2, allow_nan=False) + "\n"
        return atomic_write_text(path, text)

    @classmethod
    def load(cls, path: str | Path, dynamics: ParametricDynamics) -> Identification:
        """Read ``identification.json`` for the robot of ``dynamics``.

        Raises:
            ParameterError: naming the file: unreadable, not JSON, not an identification, or
                made for another robot geometry (its check torques differ).
        """
        src = str(path)
        data = parse_text_input(path, json.loads, kind="JSON", field="identification")
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise ParameterError(
                "identification", f"not an identification file (format {FORMAT!r} expected)", src
            )
        try:
            base = BaseParameters.from_dict(data["structure"], dynamics.parameters)
            beta = np.asarray(data["beta"], dtype=float)
            sigma = np.asarray(data["sigma"], dtype=float)
            check = data["check"]
            fdoc = data.get("friction")
            friction = FrictionModel.from_dict(fdoc) if fdoc else None
            fvalues = np.asarray((fdoc["coulomb"] + fdoc["viscous"]) if fdoc else [], dtype=float)
            fsigma = np.asarray(
                (fdoc["coulomb_sigma"] + fdoc["viscous_sigma"]) if fdoc else [], dtype=float
            )
            cov = data.get("covariance")
            cov = None if cov is None else np.asarray(cov, dtype=float)
            model = IdentifiedModel(
                dynamics,
                base,
                beta,
                name=f"identified ({src})",
                friction=friction,
                friction_values=fvalues,
                covariance=cov,
            )
            _check_torques(model, check)
        except (KeyError, TypeError, ValueError) as exc:
            reason = f"missing {exc}" if isinstance(exc, KeyError) else str(exc)
            raise ParameterError("identification", reason, src) from None
        return cls(
            base=base,
            beta=beta,
            sigma=sigma,
            nominal=base.beta(dynamics.parameters.values),
            cond=float(data.get("condition_number", np.nan)),
            cond_scaled=float(data.get("condition_number_scaled", np.nan)),
            residual_rms=np.asarray(data.get("residual_rms", []), dtype=float),
            noise_sigma=np.asarray(data.get("noise_sigma", []), dtype=float),
            samples=int(data.get("samples", 0)),
            physical=None,  # its figures stay in the file; the check is not redone
            constrained=bool(data.get("constrained", False)),
            estimation=dict(data.get("estimation", {})),
            data=dict(data.get("data", {})),
            robot=dict(data.get("robot", {})),
            check=check,
            validation=data.get("validation"),
            covariance=cov,
            friction=friction,
            friction_values=fvalues,
            friction_sigma=fsigma,
            ranges=data.get("ranges"),
        )


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


def _check_states(robot: Robot) -> tuple[np.ndarray, ...]:
    return random_states(robot, 3, seed=20260)


def _check_torques(model: IdentifiedModel, check: dict[str, Any]) -> None:
    states = [np.asarray(check[k], dtype=float) for k in ("chi", "theta", "dtheta", "ddtheta")]
    tau = np.asarray(check["tau"], dtype=float)
    chi, *state = states
    got = model.inverse_dynamics(*state, chi=chi)
    scale = max(float(np.max(np.abs(tau))), 1e-12)
    err = float(np.max(np.abs(got - tau))) / scale
    if not err <= CHECK_RTOL:
        raise InvalidInputError(
            f"identified on another robot: its check torques differ by {err:.3g} (relative) "
            "from this robot's regressor (geometry, gravity or parameter set)"
        )


def _rest_check(states: StateEstimate) -> None:
    """Refuse data of a robot at rest (from the data alone: before the regressor is built)."""
    motion = float(np.max(np.ptp(states.theta, axis=0)))
    speed = float(np.max(np.abs(states.dtheta)))
    if motion < REST_MOTION or speed < REST_SPEED:
        raise UnexcitedDataError(
            states.source,
            f"the robot is at rest (joints move by at most {motion:.3g} rad, {speed:.3g} "
            f"rad/s): the data excite no inertial parameter; record them along an exciting "
            "trajectory (par4 excite)",
            np.inf,
        )


def _excitation_check(states: StateEstimate, Y: np.ndarray, names: tuple[str, ...]) -> None:
    """Refuse data whose regressor does not excite the parameters (before fitting them; a
    robot at rest is refused earlier, by :func:`_rest_check`)."""
    W = Y.reshape(-1, Y.shape[-1])
    norms = np.linalg.norm(W, axis=0)
    dead = [names[k] for k in np.flatnonzero(norms == 0)]
    if dead:
        raise UnexcitedDataError(
            states.source,
            f"the data do not excite {len(dead)} parameters at all ({', '.join(dead[:4])}"
            f"{', ...' if len(dead) > 4 else ''}): their regressor columns are zero",
            np.inf,
            tuple(dead),
        )
    _, sv, vt = np.linalg.svd(W / norms, full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf
    if not cond <= COND_REFUSE:
        weak = tuple(names[k] for k in np.argsort(-np.abs(vt[-1]))[:3])
        raise UnexcitedDataError(
            states.source,
            f"the data do not excite the parameters: cond of the regressor with unit columns "
            f"is {cond:.3g}, above {COND_REFUSE:g} (worst determined: {', '.join(weak)}); "
            "record them along an exciting trajectory (par4 excite)",
            cond,
            weak,
        )


def identify_states(
    states: StateEstimate,
    robot: Robot,
    *,
    dynamics: ParametricDynamics | None = None,
    base: BaseParameters | None = None,
    friction: FrictionModel | bool | None = True,
    weighted: bool = True,
    constrained: bool = False,
    physical: bool = True,
    chi: np.ndarray | None = None,
) -> Identification:
    """Identify the base parameters (and the joint friction) from states and torques.

    Args:
        states: θ, θ̇, θ̈ and τ (a :class:`~par4_pino.identification.data.StateEstimate`:
            estimated from data, or :meth:`~StateEstimate.given` exact states).
        robot: the robot (its kinematics and geometry).
        dynamics: its regressor (built if None).
        base: its base parameters (found if None).
        friction: the friction law fitted with them (True: :class:`FrictionModel` of
            tanh(θ̇/0.01 rad/s); False or None: the rigid body only).
        weighted: the second, weighted pass (else ordinary least squares).
        constrained: report the nearest physically consistent β instead of β̂ (the friction
            is then its least-squares value given that β).
        physical: run the physical-consistency check (needed by ``constrained``).
        chi: the poses of the states if known (else forward kinematics).

    Returns:
        The :class:`Identification`; its ``quality`` says whether the fit explains the data
        (``quality.require()`` raises :class:`PoorFitError` if not).

    Raises:
        DataError: fewer equations than four per parameter; arm angles beyond a turn
            (degrees); torques or angles beyond any
            drive's (:data:`~par4_pino.identification.data.TORQUE_LIMIT`, ``ANGLE_LIMIT``);
            angles with no pose.
        UnexcitedDataError: the robot is at rest, or the data's regressor is singular or
            its condition number (unit columns) is above :data:`COND_REFUSE`.
    """
    if not isinstance(states, StateEstimate):
        raise InvalidTypeError(
            f"states must be a StateEstimate (estimate_states(data)), got {type(states).__name__}"
        )
    start = time.perf_counter()
    # what the data alone refuse, before the regressor is built (it compiles on a cold cache)
    check_magnitudes(states.source, states.t, states.theta, states.tau)
    check_arm_angles(states.source, states.t, states.theta)
    _rest_check(states)
    dynamics = dynamics if dynamics is not None else dynamics_of(robot)
    base = base if base is not None else base_parameters(dynamics)
    n, r, m = states.theta.shape[1], base.rank, len(states)
    fr = FrictionModel(n) if friction is True else (friction or None)
    q = r + (fr.size if fr is not None else 0)
    if n * m < 4 * q:
        raise DataError(
            states.source,
            f"too few samples: {m} samples give {n * m} equations for {q} parameters "
            f"(need at least {-(-4 * q // n)} samples)",
        )
    if chi is None:
        try:
            chi = robot.forward_kinematics(states.theta)
        except ForwardKinematicsError as exc:
            raise DataError(
                states.source,
                f"the joint angles are not poses of robot {robot.params.name!r} ({exc}); "
                "are they in radians?",
            ) from None
    Y = base.select(dynamics.regressor(chi, states.theta, states.dtheta, states.ddtheta))
    names = base.symbols
    if fr is not None:
        Y = np.concatenate([Y, fr.regressor(states.dtheta)], axis=-1)
        names = names + fr.names
    _excitation_check(states, Y, names)
    tau = states.tau
    Yf, tauf = states.parallel_filter(Y, tau)
    est, _ = _lstsq(Yf, tauf, np.ones(n))
    res = tau - np.einsum("kjr,r->kj", Y, est)
    noise = np.sqrt(np.sum(res**2, axis=0) / max(m - q / n, 1.0))
    w = 1.0 / np.where(noise > 0, noise, 1.0) if weighted else np.ones(n)
    if weighted and not np.all(noise > 0):  # an exact fit: nothing to weigh
        w = np.ones(n)
    est, info = _lstsq(Yf, tauf, w)
    scores = np.einsum("kjq,kj->kq", Yf * w[None, :, None], (tauf - Yf @ est) * w)
    res = tau - np.einsum("kjr,r->kj", Y, est)
    equations = tauf.size * states.independent_fraction
    cov = _covariance(info, scores, states.correlation_lag, equations, states.source)
    noisy = bool(np.any(cov))  # else an exact fit: no uncertainty, nothing to test
    information = _information(cov[:r, :r]) if noisy else info[:r, :r] * np.inf
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    beta, sigma = est[:r], sd[:r]
    fvals, fsig = est[r:], sd[r:]
    W = Y.reshape(-1, q)
    sv = np.linalg.svd(W, compute_uv=False)
    norms = np.linalg.norm(W, axis=0)
    svs = np.linalg.svd(W / np.where(norms > 0, norms, 1.0), compute_uv=False)
    cond_scaled = float(svs[0] / svs[-1]) if svs[-1] > 0 else np.inf
    phys = None
    if physical and noisy:
        phys = physical_consistency(base, beta, sigma, information)
    elif constrained:
        raise InvalidInputError(
            "constrained=True needs the physical check on noisy data (a nonzero residual)"
        )
    if constrained and phys is not None:
        # β fixed at the consistent estimate, the friction at its conditional least squares
        d = phys.beta - beta
        if fr is not None:
            A = info
            fvals = fvals - np.linalg.solve(A[r:, r:], A[r:, :r] @ d)
        beta = phys.beta
        est = np.concatenate([beta, fvals])
        res = tau - np.einsum("kjr,r->kj", Y, est)
    residual_rms = np.sqrt(np.mean(res**2, axis=0))
    quality = judge_fit(residual_rms, torque_noise(tau), cond_scaled, phys)
    check_states = _check_states(robot)
    check_chi, *check_state = check_states
    model = IdentifiedModel(dynamics, base, beta, friction=fr, friction_values=fvals)
    check_tau = model.inverse_dynamics(*check_state, chi=check_chi)
    knames = ("chi", "theta", "dtheta", "ddtheta")
    return Identification(
        base=base,
        beta=beta,
        sigma=sigma,
        nominal=base.beta(dynamics.parameters.values),
        cond=float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf,
        cond_scaled=cond_scaled,
        residual_rms=residual_rms,
        noise_sigma=noise,
        samples=m,
        physical=phys,
        constrained=bool(constrained),
        estimation=states.settings(),
        data={"source": states.source, "samples": m, "sample_time_s": states.dt},
        robot={"name": robot.params.name, "fingerprint": robot.params.fingerprint()},
        check={**{k: v.tolist() for k, v in zip(knames, check_states)}, "tau": check_tau.tolist()},
        seconds=time.perf_counter() - start,
        covariance=cov,
        friction=fr,
        friction_values=fvals,
        friction_sigma=fsig,
        quality=quality,
        ranges=state_ranges(chi, states.theta, states.dtheta),
    )


def _covariance(
    info: np.ndarray, scores: np.ndarray, lag: int, equations: float, source: str | None
) -> np.ndarray:
    """Newey–West's sandwich C = (W̃ᵀW̃)⁻¹ S (W̃ᵀW̃)⁻¹, S = Σ_|l|≤L (1 − |l|/(L+1)) Σ_k g_k g_{k−l}ᵀ
    over the scores g_k = W̃_kᵀ ε̃_k, scaled by N/(N − q) for N independent equations
    (:attr:`StateEstimate.independent_fraction` of them) and q parameters; or a DataError
    saying why the normal matrix cannot be inverted.

    The residuals of filtered states are correlated over the filter's memory (L, one
    cut-off period) and their size follows the motion (friction at reversals, model error):
    s²(W̃ᵀW̃)⁻¹ assumes neither and was measured 1.3–1.9x too small on data not from our
    model (docs/theory.md, §fit)."""
    q = info.shape[0]
    if not np.any(scores):
        return np.zeros((q, q))
    if not np.isfinite(info).all() or not np.isfinite(scores).all():
        raise DataError(
            source, "the normal equations overflow float64: torques or angles too large"
        )
    d = np.sqrt(np.diag(info))
    if not np.all(d > 0):
        raise UnexcitedDataError(source, "a parameter's regressor column is zero", np.inf)
    scaled = info / np.outer(d, d)
    w = np.linalg.eigvalsh(scaled)
    if not w[0] > COND_REFUSE**-2 * w[-1]:
        raise UnexcitedDataError(
            source,
            f"the normal matrix is singular (smallest to largest eigenvalue {w[0] / w[-1]:.3g} "
            "with unit columns): the data leave a combination of parameters undetermined",
            float(np.sqrt(w[-1] / max(w[0], 1e-300))),
        )
    inv = np.linalg.inv(scaled) / np.outer(d, d)
    C = inv @ _bartlett(scores, lag) @ inv * (equations / max(equations - q, 1.0))
    return 0.5 * (C + C.T)


#: Eigenvalues of a covariance below this fraction of its largest are rounding's: the
#: information (its inverse) takes them at that floor, so it stays positive definite.
COVARIANCE_RCOND = 1e-12


def _information(cov: np.ndarray) -> np.ndarray:
    """C⁻¹ through C's eigenvalues, floored at :data:`COVARIANCE_RCOND` × the largest: a
    sandwich whose scores nearly span fewer directions than parameters (long saturated
    stretches) is nearly singular, and its plain inverse indefinite by rounding."""
    w, V = np.linalg.eigh(0.5 * (cov + cov.T))
    w = np.maximum(w, COVARIANCE_RCOND * w[-1])
    return (V / w) @ V.T


def _bartlett(scores: np.ndarray, lag: int) -> np.ndarray:
    """Σ_|l|≤L (1 − |l|/(L+1)) Σ_k g_k g_{k−l}ᵀ, exactly, as (1/(L+1)) Σ_t B_t B_tᵀ over the
    sums B_t of the L + 1 scores in every window of the zero-padded series (a pair at lag l
    shares L + 1 − l windows): one product of K + L rows whatever L."""
    k = len(scores)
    c = np.concatenate([np.zeros((1, scores.shape[1])), np.cumsum(scores, axis=0)])
    t = np.arange(-lag, k)
    b = c[np.clip(t + lag + 1, 0, k)] - c[np.clip(t, 0, k)]
    return b.T @ b / (lag + 1.0)


def _lstsq(Y: np.ndarray, tau: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """β minimising Σ_k Σ_j w_j² (τ_kj − Y_kj β)², and the normal matrix W̃ᵀW̃."""
    Wt = (Y * w[None, :, None]).reshape(-1, Y.shape[-1])
    yt = (tau * w[None, :]).ravel()
    with np.errstate(over="ignore", invalid="ignore"):
        beta = np.linalg.lstsq(Wt, yt, rcond=None)[0]
        return beta, Wt.T @ Wt


def identify(
    data: MotionData, robot: Robot, *, cutoff: float = DEFAULT_CUTOFF, **options: Any
) -> Identification:
    """Identify the robot's base parameters and joint friction from measured motion and torque.

    The states are estimated by :func:`~par4_pino.identification.data.estimate_states`
    (zero-phase Butterworth at ``cutoff``, central differences), then fitted by
    :func:`identify_states`.

    Args:
        data: the measurements.
        robot: the robot (its geometry: the regressor; its masses: the nominal values
            reported beside the estimates).
        cutoff: the filter's cut-off [Hz].
        **options: the options of :func:`identify_states` (``dynamics``, ``base``,
            ``friction``, ``weighted``, ``constrained``).
    """
    from dataclasses import replace

    start = time.perf_counter()
    states = estimate_states(data, cutoff=cutoff)
    with single_blas_thread():
        out = identify_states(states, robot, **options)
    return replace(out, seconds=time.perf_counter() - start)


def validate(
    model: Any,
    data: MotionData,
    robot: Robot,
    *,
    cutoff: float = DEFAULT_CUTOFF,
    reference: Any = "simplified",
) -> dict[str, Any]:
    """Per-joint torque RMS errors of a model and of a reference model on measured data.

    The states of ``data`` are estimated as for the identification; both models predict
    the torques there. An :class:`IdentifiedModel` with a covariance also gives the RMS of
    its predictions' standard deviations, and with the ranges of its data how much of the
    validation lies outside them (:func:`coverage`: there the model extrapolates).

    Returns:
        ``{"source", "samples", "rms_identified", "rms_simplified", "ratio", "units"}`` (per
        joint, [N m]; ratio = rms of the reference / rms of the model; ``rms_simplified`` is
        the reference model's, the paper's simplified model by default), and
        ``"noise_level"`` (the validation torques' own noise, :func:`torque_noise`), and
        ``"prediction_std_rms"``, ``"coverage"`` where the model knows them.
    """
    states = estimate_states(data, cutoff=cutoff)
    chi = robot.forward_kinematics(states.theta)
    args = (states.theta, states.dtheta, states.ddtheta)
    model = robot.model(model)
    std = None
    if isinstance(model, IdentifiedModel) and model.covariance is not None:
        pred = model.predict(*args, chi=chi, with_std=True)
        predicted, std = pred.tau, pred.std
    else:
        predicted = model.inverse_dynamics(*args, chi=chi)
    e_model = states.tau - predicted
    e_ref = states.tau - robot.model(reference).inverse_dynamics(*args, chi=chi)
    rms_m = np.sqrt(np.mean(e_model**2, axis=0))
    rms_r = np.sqrt(np.mean(e_ref**2, axis=0))
    out = {
        "source": data.source,
        "samples": len(states),
        "rms_identified": rms_m.tolist(),
        "rms_simplified": rms_r.tolist(),
        "ratio": (rms_r / rms_m).tolist(),
        "noise_level": torque_noise(states.tau).tolist(),
        "units": "N m",
    }
    if std is not None:
        out["prediction_std_rms"] = np.sqrt(np.mean(std**2, axis=0)).tolist()
    if isinstance(model, IdentifiedModel) and model.ranges is not None:
        out["coverage"] = coverage(model.ranges, chi, states.theta, states.dtheta)
    return out


def load_identified_model(
    path: str | Path, robot: Robot, *, dynamics: ParametricDynamics | None = None
) -> IdentifiedModel:
    """The identified model of an ``identification.json`` (``par4 identify``), for a robot.

    Raises:
        ParameterError: naming the file: unreadable, not UTF-8 or not JSON, not an
            identification, or identified on another robot geometry.
    """
    # a file that cannot be read fails before the robot's regressor is built (it compiles)
    parse_text_input(path, json.loads, kind="JSON", field="identification")
    dynamics = dynamics if dynamics is not None else dynamics_of(robot)
    ident = Identification.load(path, dynamics)
    model = ident.model(dynamics)
    model.name = f"identified ({path})"
    return model
