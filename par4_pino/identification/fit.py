r"""Identification from motion data, and the identified model.

Fit (Gautier's weighted least squares). With the base regressor Y₁ at the estimated states
stacked over the M samples (W, nM × r) and the torques stacked alike (y):

1. ordinary least squares, β₀ = argmin ‖Wβ − y‖; residual variance per joint,
   σ_j² = ‖r_j‖² / (M − r/n);
2. weighted least squares with the weights 1/σ_j on joint j's rows (W̃, ỹ):
   β̂ = argmin ‖W̃β − ỹ‖, covariance C = s²(W̃ᵀW̃)⁻¹ with s² = ‖W̃β̂ − ỹ‖² / (nM − r), the
   standard deviations σ_k = √C_kk.

The condition number reported is that of W (2-norm; the raw regressor, parameters in SI
units), beside that of W with unit columns (scale-free). Physical consistency is checked on
β̂ (:mod:`~par4_pino.identification.consistency`); ``constrained=True`` uses the nearest
physically consistent β instead.

The identified model is the closed chain with any π whose base parameters are β̂ (the
equivalent π of :meth:`BaseParameters.embed`: τ = Y π = Y₁ β̂): the
:class:`~par4_pino.control.Model` protocol through
:class:`~par4_pino.identification.ParametricDynamics`, so ``Robot.feedforward(traj,
model=identified)``, TFPD's feedforward and CTC (reference engine) take it.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._io import atomic_write_text, parse_text_input
from .._model import chi_keyword
from .._version import __version__
from ..errors import ParameterError
from ._deps import single_blas_thread
from .base import BaseParameters, base_parameters, random_states
from .consistency import PhysicalConsistency, physical_consistency
from .data import DEFAULT_CUTOFF, DataError, MotionData, StateEstimate, estimate_states
from .regressor import ParametricDynamics, dynamics_of

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot

__all__ = [
    "FORMAT",
    "Identification",
    "IdentifiedModel",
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


@chi_keyword
class IdentifiedModel:
    """The identified closed chain: the :class:`~par4_pino.control.Model` protocol of β̂.

    Every method takes one sample or a batch (time first) of θ (and its rates), like
    ``Robot.model(name)``; χ = FK(θ) is solved on the robot unless given (``chi=``).

    Args:
        dynamics: the robot's :class:`ParametricDynamics`.
        base: the base parameters.
        beta: their values (r,).
        name: the model's name (in results and messages).

    Attributes:
        pi: the equivalent parameter vector (p,) evaluated (β̂ on the independent parameters).
    """

    def __init__(
        self,
        dynamics: ParametricDynamics,
        base: BaseParameters,
        beta: np.ndarray,
        *,
        name: str = "identified",
    ):
        beta = np.asarray(beta, dtype=float)
        if beta.shape != (base.rank,) or not np.isfinite(beta).all():
            raise ValueError(f"beta must be {base.rank} finite numbers, got shape {beta.shape}")
        self.dynamics = dynamics
        self.base = base
        self.beta = beta
        self.name = name
        self.pi = base.embed(beta)

    def __repr__(self) -> str:
        return f"IdentifiedModel({self.name!r}, {self.base.rank} base parameters)"

    def _pose(self, theta, chi):
        return self.dynamics.robot.forward_kinematics(theta) if chi is None else chi

    def mass_matrix(self, theta, *, chi=None) -> np.ndarray:
        """M [kg m²], (n, n) or (N, n, n)."""
        return self.dynamics.mass_matrix(self._pose(theta, chi), theta, self.pi)

    def coriolis_dtheta(self, theta, dtheta, *, chi=None) -> np.ndarray:
        """C θ̇ [N m], (n,) or (N, n)."""
        return self.dynamics.coriolis_dtheta(self._pose(theta, chi), theta, dtheta, self.pi)

    def gravity(self, theta, *, chi=None) -> np.ndarray:
        """G [N m], (n,) or (N, n)."""
        return self.dynamics.gravity(self._pose(theta, chi), theta, self.pi)

    def terms(self, theta, dtheta, *, chi=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M, C θ̇, G) in one call (computed-torque control, eq 49)."""
        return self.dynamics.terms(self._pose(theta, chi), theta, dtheta, self.pi)

    def inverse_dynamics(self, theta, dtheta, ddtheta, *, chi=None) -> np.ndarray:
        """τ = Y₁ β̂ [N m], (n,) or (N, n)."""
        x = self._pose(theta, chi)
        return self.dynamics.inverse_dynamics(x, theta, dtheta, ddtheta, self.pi)

    def forward_dynamics(self, theta, dtheta, tau, *, chi=None) -> np.ndarray:
        """θ̈ = M⁻¹(τ − C θ̇ − G) [rad/s²], (n,) or (N, n)."""
        x = self._pose(theta, chi)
        return self.dynamics.forward_dynamics(x, theta, dtheta, tau, self.pi)


@dataclass(frozen=True)
class Identification:
    """The result of an identification: base parameters, their σ, the fit's figures.

    Attributes:
        base: the base parameters (structure and names).
        beta: the estimate (r,); sigma: its standard deviations (r,).
        nominal: the base parameters of the robot's own parameter file (r,).
        cond: cond(W) of the data's base regressor; cond_scaled: with unit columns.
        residual_rms: per-joint RMS of τ − Y₁β̂ on the data [N m], (n,).
        noise_sigma: per-joint residual σ_j of the first pass (the weights are 1/σ_j).
        samples: samples fitted (after trimming).
        physical: the physical-consistency check.
        constrained: True if ``beta`` is the nearest physically consistent estimate.
        estimation: how the states were estimated; data: the data's source and sampling.
        robot: the robot's name and fingerprint.
        check: states and torques that tie the result to the robot's regressor.
        validation: per-joint torque RMS on validation data (see :func:`validate`), or None.
        seconds: wall time of the fit.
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

    def model(self, dynamics: ParametricDynamics) -> IdentifiedModel:
        """The identified model on ``dynamics`` (the robot's regressor)."""
        return IdentifiedModel(dynamics, self.base, self.beta)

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
                "value": float(b),
                "sigma": float(s),
                "relative_sigma_percent": float(100 * s / abs(b)) if b != 0 else None,
                "nominal": float(n),
            }
            for name, sym, b, s, n in zip(
                self.base.names, self.base.symbols, self.beta, self.sigma, self.nominal
            )
        ]
        return {
            "format": FORMAT,
            "par4_pino_version": __version__,
            "robot": self.robot,
            "n_base_parameters": self.base.rank,
            "base_parameters": rows,
            "beta": self.beta.tolist(),
            "sigma": self.sigma.tolist(),
            "condition_number": self.cond,
            "condition_number_scaled": self.cond_scaled,
            "residual_rms": self.residual_rms.tolist(),
            "residual_units": "N m",
            "noise_sigma": self.noise_sigma.tolist(),
            "samples": self.samples,
            "constrained": self.constrained,
            "physical_consistency": None if self.physical is None else self.physical.to_dict(),
            "estimation": self.estimation,
            "data": self.data,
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
            model = IdentifiedModel(dynamics, base, beta, name=f"identified ({src})")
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
        raise ValueError(
            f"identified on another robot: its check torques differ by {err:.3g} (relative) "
            "from this robot's regressor (geometry, gravity or parameter set)"
        )


def identify_states(
    states: StateEstimate,
    robot: Robot,
    *,
    dynamics: ParametricDynamics | None = None,
    base: BaseParameters | None = None,
    weighted: bool = True,
    constrained: bool = False,
    physical: bool = True,
    chi: np.ndarray | None = None,
) -> Identification:
    """Identify the base parameters from states and torques (see the module docstring).

    Args:
        states: θ, θ̇, θ̈ and τ (a :class:`~par4_pino.identification.data.StateEstimate`:
            estimated from data, or :meth:`~StateEstimate.given` exact states).
        robot: the robot (its kinematics and geometry).
        dynamics: its regressor (built if None).
        base: its base parameters (found if None).
        weighted: the second, weighted pass (else ordinary least squares).
        constrained: report the nearest physically consistent β instead of β̂.
        physical: run the physical-consistency check (needed by ``constrained``).
        chi: the poses of the states if known (else forward kinematics).

    Raises:
        DataError: fewer equations than four per base parameter.
        ForwardKinematicsError: a sample's θ has no pose.
    """
    start = time.perf_counter()
    dynamics = dynamics if dynamics is not None else dynamics_of(robot)
    base = base if base is not None else base_parameters(dynamics)
    n, r, m = states.theta.shape[1], base.rank, len(states)
    if n * m < 4 * r:
        raise DataError(
            states.source,
            f"too few samples: {m} samples give {n * m} equations for {r} base parameters "
            f"(need at least {-(-4 * r // n)} samples)",
        )
    if chi is None:
        chi = robot.forward_kinematics(states.theta)
    Y = base.select(dynamics.regressor(chi, states.theta, states.dtheta, states.ddtheta))
    tau = states.tau
    beta, _ = _lstsq(Y, tau, np.ones(n))
    res = tau - np.einsum("kjr,r->kj", Y, beta)
    noise = np.sqrt(np.sum(res**2, axis=0) / max(m - r / n, 1.0))
    w = 1.0 / np.where(noise > 0, noise, 1.0) if weighted else np.ones(n)
    if weighted and not np.all(noise > 0):  # an exact fit: nothing to weigh
        w = np.ones(n)
    beta, info = _lstsq(Y, tau, w)
    res = tau - np.einsum("kjr,r->kj", Y, beta)
    dof = max(n * m - r, 1)
    s2 = float(np.sum((res * w) ** 2)) / dof
    information = info / s2 if s2 > 0 else info * np.inf
    cov = np.linalg.pinv(information) if s2 > 0 else np.zeros((r, r))
    sigma = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    W = Y.reshape(-1, r)
    sv = np.linalg.svd(W, compute_uv=False)
    norms = np.linalg.norm(W, axis=0)
    svs = np.linalg.svd(W / np.where(norms > 0, norms, 1.0), compute_uv=False)
    phys = None
    if physical and s2 > 0:
        phys = physical_consistency(base, beta, sigma, information)
    elif constrained:
        raise ValueError("constrained=True needs the physical check on noisy data (s2 > 0)")
    if constrained and phys is not None:
        beta = phys.beta
        res = tau - np.einsum("kjr,r->kj", Y, beta)
    check_states = _check_states(robot)
    check_chi, *check_state = check_states
    check_tau = IdentifiedModel(dynamics, base, beta).inverse_dynamics(*check_state, chi=check_chi)
    names = ("chi", "theta", "dtheta", "ddtheta")
    return Identification(
        base=base,
        beta=beta,
        sigma=sigma,
        nominal=base.beta(dynamics.parameters.values),
        cond=float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf,
        cond_scaled=float(svs[0] / svs[-1]) if svs[-1] > 0 else np.inf,
        residual_rms=np.sqrt(np.mean(res**2, axis=0)),
        noise_sigma=noise,
        samples=m,
        physical=phys,
        constrained=bool(constrained),
        estimation=states.settings(),
        data={"source": states.source, "samples": m, "sample_time_s": states.dt},
        robot={"name": robot.params.name, "fingerprint": robot.params.fingerprint()},
        check={**{k: v.tolist() for k, v in zip(names, check_states)}, "tau": check_tau.tolist()},
        seconds=time.perf_counter() - start,
        covariance=cov,
    )


def _lstsq(Y: np.ndarray, tau: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """β minimising Σ_k Σ_j w_j² (τ_kj − Y_kj β)², and the normal matrix W̃ᵀW̃."""
    Wt = (Y * w[None, :, None]).reshape(-1, Y.shape[-1])
    yt = (tau * w[None, :]).ravel()
    beta = np.linalg.lstsq(Wt, yt, rcond=None)[0]
    return beta, Wt.T @ Wt


def identify(
    data: MotionData, robot: Robot, *, cutoff: float = DEFAULT_CUTOFF, **options: Any
) -> Identification:
    """Identify the robot's base parameters from measured motion and torque.

    The states are estimated by :func:`~par4_pino.identification.data.estimate_states`
    (zero-phase Butterworth at ``cutoff``, central differences), then fitted by
    :func:`identify_states`.

    Args:
        data: the measurements.
        robot: the robot (its geometry: the regressor; its masses: the nominal values
            reported beside the estimates).
        cutoff: the filter's cut-off [Hz].
        **options: the options of :func:`identify_states` (``dynamics``, ``base``,
            ``weighted``, ``constrained``).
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
    the torques there.

    Returns:
        ``{"source", "samples", "rms_identified", "rms_simplified", "ratio"}`` (per joint,
        [N m]; ratio = rms of the reference / rms of the model); ``rms_simplified`` is the
        reference model's (the paper's simplified model by default).
    """
    states = estimate_states(data, cutoff=cutoff)
    chi = robot.forward_kinematics(states.theta)
    args = (states.theta, states.dtheta, states.ddtheta)
    e_model = states.tau - robot.model(model).inverse_dynamics(*args, chi=chi)
    e_ref = states.tau - robot.model(reference).inverse_dynamics(*args, chi=chi)
    rms_m = np.sqrt(np.mean(e_model**2, axis=0))
    rms_r = np.sqrt(np.mean(e_ref**2, axis=0))
    return {
        "source": data.source,
        "samples": len(states),
        "rms_identified": rms_m.tolist(),
        "rms_simplified": rms_r.tolist(),
        "ratio": (rms_r / rms_m).tolist(),
        "units": "N m",
    }


def load_identified_model(
    path: str | Path, robot: Robot, *, dynamics: ParametricDynamics | None = None
) -> IdentifiedModel:
    """The identified model of an ``identification.json`` (``par4 identify``), for a robot.

    Raises:
        ParameterError: naming the file: unreadable, not UTF-8 or not JSON, not an
            identification, or identified on another robot geometry.
    """
    dynamics = dynamics if dynamics is not None else dynamics_of(robot)
    ident = Identification.load(path, dynamics)
    return IdentifiedModel(dynamics, ident.base, ident.beta, name=f"identified ({path})")
