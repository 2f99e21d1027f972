"""Whether a fit explains its data: the residual against the torque noise estimated from
the data alone, physical consistency, and the conditioning of the data's regressor.

The criteria and their measured thresholds: docs/theory.md, §Exciting trajectory, data, fit
(Module notes: ``par4_pino.identification.fit``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .consistency import CONFIDENCE as CONSISTENCY_CONFIDENCE
from .consistency import PhysicalConsistency
from .errors import PoorFitError

__all__ = [
    "COND_POOR",
    "RESIDUAL_FACTOR",
    "RESIDUAL_FLOOR",
    "FitQuality",
    "judge_fit",
    "torque_noise",
]

#: A fit whose residual RMS exceeds this factor times the torque noise estimated from the
#: data (:func:`torque_noise`) on some joint does not explain its data. Measured on data not
#: from our model (MuJoCo, 18-bit encoder, 0.02 N m torque noise; tests/
#: test_identification_friction.py): with the friction fitted 1.3-2.3 (0.5 N m Coulomb) and
#: 1.6-3.1 (1.5 N m: MuJoCo's dry friction sticks at reversals, which no function of θ̇
#: fits); without it 17-37; with MuJoCo's default soft friction constraint, whose force is
#: not a function of θ̇, 6.7-7.0. The factor 5 lies between.
RESIDUAL_FACTOR = 5.0
#: Below this residual RMS [N m] a fit explains its data whatever the noise estimate says
#: (noise-free simulated data, where the estimate is ~0).
RESIDUAL_FLOOR = 1e-3
#: Above this condition number of the data's regressor with unit columns the fit is
#: ill-conditioned (poor, kept only on request); the designed excitation gives 10²-10³.
COND_POOR = 1e4


@dataclass(frozen=True)
class FitQuality:
    """Whether a fit explains its data, criterion by criterion.

    Attributes:
        residual_rms: per-joint RMS of the fit's residual [N m], (n,).
        noise_level: per-joint torque noise estimated from the data alone [N m], (n,)
            (:func:`torque_noise`: second differences of the measured torque).
        residual_ratio: residual_rms / max(noise_level, :data:`RESIDUAL_FLOOR`), (n,).
        cond_scaled: cond of the data's regressor with unit columns.
        consistent: the physical-consistency χ² test (None: not run).
        chi2, chi2_limit: its figures (None: not run).
        reasons: one line per criterion failed (empty: a good fit).
    """

    residual_rms: np.ndarray
    noise_level: np.ndarray
    residual_ratio: np.ndarray
    cond_scaled: float
    consistent: bool | None
    chi2: float | None
    chi2_limit: float | None
    reasons: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """No criterion failed."""
        return not self.reasons

    def require(self, hint: str = "") -> FitQuality:
        """Itself if the fit is good; else raise :class:`PoorFitError` with the reasons."""
        if self.reasons:
            raise PoorFitError(self.reasons, hint)
        return self

    def to_dict(self) -> dict[str, Any]:
        """Plain data, for JSON."""
        return {
            "ok": self.ok,
            "reasons": list(self.reasons),
            "residual_rms": self.residual_rms.tolist(),
            "noise_level": self.noise_level.tolist(),
            "residual_ratio": self.residual_ratio.tolist(),
            "residual_factor_limit": RESIDUAL_FACTOR,
            "residual_floor": RESIDUAL_FLOOR,
            "condition_number_scaled": self.cond_scaled,
            "condition_limit": COND_POOR,
            "physically_consistent": self.consistent,
            "chi2": self.chi2,
            "chi2_limit": self.chi2_limit,
            "units": "N m",
        }


def torque_noise(tau: np.ndarray) -> np.ndarray:
    """The white noise of sampled torques, per joint, from the data alone [N m]:
    σ² = mean((τ_{k+1} − 2τ_k + τ_{k−1})²) / 6.

    The second difference removes a signal that is smooth at the sample rate (a motion of a
    few hertz sampled at 1 kHz: its own second difference is ~(2πfΔt)² ≈ 10⁻⁴ of it) and
    multiplies white noise's variance by 1 + 4 + 1 = 6. What the torque holds above the
    motion's bandwidth and below the sample rate counts as noise too (as it does for the fit,
    whose states are filtered).
    """
    tau = np.asarray(tau, dtype=float)
    d2 = tau[2:] - 2.0 * tau[1:-1] + tau[:-2]
    return np.sqrt(np.mean(d2**2, axis=0) / 6.0)


def judge_fit(
    residual_rms: np.ndarray,
    noise_level: np.ndarray,
    cond_scaled: float,
    phys: PhysicalConsistency | None,
) -> FitQuality:
    """The fit's :class:`FitQuality`: a reason per criterion failed (residual RMS above
    :data:`RESIDUAL_FACTOR` times the noise, the χ² test failed, cond above :data:`COND_POOR`)."""
    ratio = residual_rms / np.maximum(noise_level, RESIDUAL_FLOOR)
    reasons = []
    bad = np.flatnonzero(ratio > RESIDUAL_FACTOR)
    if bad.size:
        joints = ", ".join(
            f"joint {j + 1}: {residual_rms[j]:.3g} N m, {ratio[j]:.3g}x" for j in bad
        )
        reasons.append(
            f"residual far above the torque noise ({joints}; limit {RESIDUAL_FACTOR:g}x the "
            "noise estimated from the data)"
        )
    if phys is not None and not phys.consistent:
        reasons.append(
            f"not physically consistent: chi2 {phys.chi2:.4g} > {phys.chi2_limit:.4g} (the "
            f"{100 * CONSISTENCY_CONFIDENCE:g} % quantile): no physical body fits within the "
            "estimate's confidence region"
        )
    if not cond_scaled <= COND_POOR:
        reasons.append(
            f"ill-conditioned: cond of the regressor with unit columns {cond_scaled:.3g} > "
            f"{COND_POOR:g} (the data excite some parameters weakly)"
        )
    return FitQuality(
        residual_rms=residual_rms,
        noise_level=noise_level,
        residual_ratio=ratio,
        cond_scaled=cond_scaled,
        consistent=None if phys is None else bool(phys.consistent),
        chi2=None if phys is None else float(phys.chi2),
        chi2_limit=None if phys is None else float(phys.chi2_limit),
        reasons=tuple(reasons),
    )
