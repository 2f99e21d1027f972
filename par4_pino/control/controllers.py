r"""The three controllers of §IV–V: TFPD (eq 31), fuzzy-tuned TFFPD (eqs 33–34) and CTC (eq 49).

Each control law is written once and evaluates on numpy arrays (the reference simulation
loop) or on CasADi expressions (the compiled closed loop), through :func:`par4_pino._ops.backend`.

Sign conventions (the paper's are inconsistent, see ``docs/paper-notes.md``): the tracking
error is e = θ − θ_d (eq 27) for every controller. TFPD and TFFPD apply
τ = τ_d − (K_p e + K_d ė) (eqs 29, 31): negative feedback, stable. CTC applies
τ = M(θ) u + C(θ, θ̇) θ̇ + G(θ) with u = θ̈_d − K_cd ė − K_cp e (eq 49 with the signs that make
the error dynamics ë + K_cd ė + K_cp e = 0 stable; the paper writes + for both terms).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np

from .._ops import backend, is_symbolic
from ..errors import InvalidInputError
from ..params import N_LIMBS
from .base import ControlOutput, Dynamics, Reference, gain_vector, register_controller
from .fuzzy_inference import DEFAULT_WIDTHS, _np_check_widths
from .fuzzy_tuner import FuzzyTuner

#: Options of :class:`FuzzyTuner` that :meth:`TFFPD.from_options` accepts by keyword.
TUNER_OPTIONS = ("input_scale", "kp_range", "kd_range", "output_scale", "joint_controller")


def model_label(model: Any) -> str:
    """A model's name for results: the name itself, or a model object's ``name``."""
    return model if isinstance(model, str) else str(getattr(model, "name", type(model).__name__))


class GainController:
    """Base of the gain-based controllers: gains K_p, K_d sized to the joints, no tunable
    parameters. A subclass is a frozen dataclass with fields ``kp``, ``kd``, ``model`` and
    ``n_joints``, a ``name`` and a ``control`` method (see ``docs/contributing.md``)."""

    name: ClassVar[str]
    needs_model: ClassVar[bool] = False
    has_widths: ClassVar[bool] = False
    #: Units of the gains, for the CLI help and the docs.
    units: ClassVar[tuple[str, str]] = ("N m/rad", "N m s/rad")

    def __post_init__(self) -> None:
        n = int(self.n_joints)
        if n < 1:
            raise InvalidInputError(f"n_joints must be positive, got {self.n_joints!r}")
        object.__setattr__(self, "n_joints", n)
        object.__setattr__(self, "kp", gain_vector("kp", self.kp, n))
        object.__setattr__(self, "kd", gain_vector("kd", self.kd, n))
        m = self.model
        named = isinstance(m, str) and bool(m)
        if not (named or not isinstance(m, str) and callable(getattr(m, "inverse_dynamics", None))):
            raise InvalidInputError(
                f"model must be a model name or a model object, got {self.model!r}"
            )

    @property
    def n_parameters(self) -> int:
        """No tunable parameters."""
        return 0

    def parameters(self) -> np.ndarray:
        """The empty parameter vector."""
        return np.zeros(0)

    def check_parameters(self, values: Any) -> np.ndarray:
        """Accept only an empty vector (or None)."""
        v = np.zeros(0) if values is None else np.asarray(values, dtype=float).ravel()
        if v.size:
            raise InvalidInputError(f"controller {self.name!r} takes no parameters, got {v.size}")
        return v

    def with_parameters(self, values: Any) -> Any:
        """This controller with other parameter values (none here: itself)."""
        self.check_parameters(values)
        return self

    def settings(self) -> dict[str, Any]:
        """Plain-data description (saved with results)."""
        kp, kd = self.kp.tolist(), self.kd.tolist()
        return {"name": self.name, "kp": kp, "kd": kd, "model": model_label(self.model)}


@register_controller
@dataclass(frozen=True)
class TFPD(GainController):
    """PD with offline torque feedforward, eq (31): τ = τ_d − (K_p e + K_d ė).

    Attributes:
        kp: K_p, (n,) or a scalar [N m/rad] (§V: 2·10⁴).
        kd: K_d, (n,) or a scalar [N m s/rad] (§V: 2·10²).
        model: the model of the offline feedforward τ_d (eq 31): a name, or a model object
            such as an identified model.
        n_joints: number of joints the gains are sized to.
    """

    name: ClassVar[str] = "tfpd"

    kp: Any = 2e4
    kd: Any = 2e2
    model: Any = "simplified"
    n_joints: int = N_LIMBS

    def _gains(self, e: Any, de: Any, parameters: Any) -> tuple[Any, Any]:
        b = backend(e)
        return b.const(self.kp), b.const(self.kd)

    def control(
        self, theta, dtheta, ref: Reference, *, dynamics: Dynamics | None = None, parameters=None
    ) -> ControlOutput:
        """τ of eq (31) at the measured state (numpy or CasADi)."""
        e, de = theta - ref.theta, dtheta - ref.dtheta
        kp, kd = self._gains(e, de, parameters)
        return ControlOutput(ref.tau - (kp * e + kd * de), kp, kd)


@register_controller
@dataclass(frozen=True)
class TFFPD(TFPD):
    """TFPD with fuzzy-tuned gains, eqs (33)–(34): K'_p = K_p + diag(Δk_p), K'_d = K_d + diag(Δk_d).

    Its parameters are the tuner's widths L (eq 47): 21 shared, or 21 per fuzzy controller.

    Attributes:
        tuner: the fuzzy tuner (its widths are the paper's 21 bottom widths, eq 47).
    """

    name: ClassVar[str] = "tffpd"
    has_widths: ClassVar[bool] = True

    tuner: FuzzyTuner = field(default_factory=FuzzyTuner)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.tuner.n_joints != self.n_joints:
            raise InvalidInputError(
                f"the fuzzy tuner drives {self.tuner.n_joints} joints, the gains {self.n_joints}"
            )

    @classmethod
    def from_options(cls, *, widths: Any = None, **options: Any) -> TFFPD:
        """A TFFPD from keyword options: gains, ``model``, ``widths`` and the tuner's options
        (:data:`TUNER_OPTIONS`)."""
        tuner_kw = {k: options.pop(k) for k in list(options) if k in TUNER_OPTIONS}
        w = DEFAULT_WIDTHS if widths is None else widths
        if "n_joints" in options and "joint_controller" not in tuner_kw:
            n = int(options["n_joints"])
            tuner_kw["joint_controller"] = tuple(j % 2 for j in range(n))
        return cls(tuner=FuzzyTuner(widths=w, **tuner_kw), **options)

    @property
    def n_parameters(self) -> int:
        """Number of widths: 21 shared, or 21 per fuzzy controller."""
        return int(self.tuner.widths.shape[0])

    def parameters(self) -> np.ndarray:
        """The tuner's widths."""
        return np.array(self.tuner.widths)

    def check_parameters(self, values: Any) -> np.ndarray:
        """Widths as a checked (n_parameters,) array (the default widths if None)."""
        if values is None:
            return self.parameters()
        return np.array(_np_check_widths(values, self.n_parameters))

    def with_parameters(self, values: Any) -> TFFPD:
        """This controller with other widths."""
        return replace(self, tuner=replace(self.tuner, widths=self.check_parameters(values)))

    def _gains(self, e: Any, de: Any, parameters: Any) -> tuple[Any, Any]:
        if is_symbolic(e):
            g = self.tuner.casadi_gains(e, de, parameters)
        else:
            tuner = self.tuner if parameters is None else self.with_parameters(parameters).tuner
            g = tuner.gains(e, de)
        b = backend(e)
        return b.const(self.kp) + g.dkp, b.const(self.kd) + g.dkd

    def settings(self) -> dict[str, Any]:
        """Plain-data description (saved with results)."""
        t = self.tuner
        return {
            **super().settings(),
            "widths": np.asarray(t.widths).tolist(),
            "input_scale": [list(s) for s in t.input_scale],
            "kp_range": t.kp_range,
            "kd_range": t.kd_range,
            "output_scale": None if t.output_scale is None else list(t.output_scale),
            "joint_controller": list(t.joint_controller),
        }


@register_controller
@dataclass(frozen=True)
class CTC(GainController):
    """Computed-torque control, eq (49), on a model evaluated online.

    τ = M(θ) u + C(θ, θ̇) θ̇ + G(θ), u = θ̈_d − K_cd ė − K_cp e.

    Attributes:
        kp: K_cp [1/s²] (§V: 2·10⁴).
        kd: K_cd [1/s] (§V: 4·10²).
        model: the model evaluated online: a name, or a model object with ``terms`` (the
            reference engine only; the compiled engine needs its CasADi form).
        n_joints: number of joints the gains are sized to.
    """

    name: ClassVar[str] = "ctc"
    needs_model: ClassVar[bool] = True
    units: ClassVar[tuple[str, str]] = ("1/s^2", "1/s")

    kp: Any = 2e4
    kd: Any = 4e2
    model: Any = "simplified"
    n_joints: int = N_LIMBS

    def control(
        self, theta, dtheta, ref: Reference, *, dynamics: Dynamics | None = None, parameters=None
    ) -> ControlOutput:
        """τ of eq (49) at the measured state; ``dynamics`` gives M, Cθ̇, G there."""
        if dynamics is None:
            raise InvalidInputError("CTC evaluates the model online: pass dynamics=")
        e, de = theta - ref.theta, dtheta - ref.dtheta
        b = backend(e)
        kp, kd = b.const(self.kp), b.const(self.kd)
        M, c, g = dynamics(theta, dtheta)
        u = ref.ddtheta - kd * de - kp * e
        return ControlOutput(M @ u + c + g, kp, kd)
