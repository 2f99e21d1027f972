"""The fuzzy gain tuner of the joints (§IV-B): one fuzzy controller per group of joints
(the robot's sub-platforms), over the inference of :mod:`.fuzzy_inference`, on numpy arrays
or CasADi symbols (the widths of eq 47 symbolic for the compiled loop)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .._checks import real_array
from .._ops import is_symbolic
from ..errors import ParameterError
from .fuzzy_inference import (
    CASADI_OPS,
    DEFAULT_INPUT_SCALE,
    DEFAULT_WIDTHS,
    N_WIDTHS,
    NUMPY_OPS,
    FuzzyGains,
    FuzzyInputError,
    _as_casadi,
    _check_pair,
    _gains,
    _np_check_widths,
    _output_scale,
    _sets,
)

__all__ = ["FuzzyTuner"]


@dataclass(frozen=True, eq=False)
class FuzzyTuner:
    """The fuzzy gain tuners of the four joints (§IV-B).

    The paper uses two fuzzy controllers, one for joints 1 and 3 and one for joints 2 and 4
    (``joint_controller`` maps each joint, 0-based, to its controller). Both share one
    widths vector L (21 entries, the paper's d = 21) by default; pass 21·n_controllers
    widths (controller-major: controller 0's L, then controller 1's) to give each its own.

    Attributes:
        widths: L of eq 47, shape (21,) shared, or (21·n_controllers,) per controller
            (a (n_controllers, 21) array is flattened); stored read-only.
        input_scale: per controller (s_e [1/rad], s_ė [s/rad]).
        kp_range: Δk_p [N·m/rad] ∈ [−kp_range, kp_range] (§V: 4000).
        kd_range: Δk_d [N·m·s/rad] ∈ [−kd_range, kd_range] (§V: 40).
        output_scale: (kp_scale, kd_scale) gain per unit normalised output; None gives
            (kp_range, kd_range) / 0.3.
        joint_controller: controller index of each joint; its length is the joint count.
    """

    widths: Any = field(default_factory=lambda: DEFAULT_WIDTHS)
    input_scale: tuple[tuple[float, float], ...] = (DEFAULT_INPUT_SCALE, DEFAULT_INPUT_SCALE)
    kp_range: float = 4000.0
    kd_range: float = 40.0
    output_scale: tuple[float, float] | None = None
    joint_controller: tuple[int, ...] = (0, 1, 0, 1)
    _cache: dict[str, Any] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            scales = tuple((float(a), float(b)) for a, b in self.input_scale)
        except (TypeError, ValueError):
            raise ParameterError(
                "input_scale",
                f"expected ((s_e, s_de), ...) per controller, got {self.input_scale!r}",
            ) from None
        for c, pair in enumerate(scales):
            for k, s in enumerate(pair):
                if not (math.isfinite(s) and s > 0.0):
                    raise ParameterError(
                        f"input_scale[{c}][{k}]", f"must be finite and > 0, got {s!r}"
                    )
        n_c = len(scales)
        jc = tuple(int(c) for c in self.joint_controller)
        if not jc:
            raise ParameterError("joint_controller", "needs at least one joint")
        for j, c in enumerate(jc):
            if not 0 <= c < n_c:
                raise ParameterError(
                    f"joint_controller[{j}]",
                    f"controller {c} does not exist ({n_c} input scales given)",
                )
        w = None if is_symbolic(self.widths) else real_array("widths", self.widths, finite=False)
        if w is None:
            raise ParameterError(
                "widths",
                "the tuner holds numeric widths; pass symbolic widths to casadi_gains instead",
            )
        w = w.ravel() if w.ndim == 2 else w
        allowed = sorted({N_WIDTHS, N_WIDTHS * n_c})
        if w.shape not in [(n,) for n in allowed]:
            per = f" or {N_WIDTHS * n_c} (one set per fuzzy controller)" if n_c > 1 else ""
            raise ParameterError(
                "widths", f"expected {N_WIDTHS} numbers (eq 47, shared){per}, got shape {w.shape}"
            )
        n_w = w.shape[0]
        w = np.array(_np_check_widths(w, n_w))
        w.setflags(write=False)
        kp_scale, kd_scale = _output_scale(self.kp_range, self.kd_range, self.output_scale)
        object.__setattr__(self, "widths", w)
        object.__setattr__(self, "input_scale", scales)
        object.__setattr__(self, "joint_controller", jc)
        object.__setattr__(self, "kp_range", float(self.kp_range))
        object.__setattr__(self, "kd_range", float(self.kd_range))
        shared = n_w == N_WIDTHS
        sets = [_sets(self.controller_widths[c], NUMPY_OPS) for c in range(n_c)]
        cols = [np.flatnonzero(np.array(jc) == c) for c in range(n_c)]
        object.__setattr__(
            self,
            "_cache",
            {
                "shared": shared,
                "sets": sets,
                "cols": cols,
                "kp_scale": kp_scale,
                "kd_scale": kd_scale,
                "s_e": np.array([scales[c][0] for c in jc]),
                "s_de": np.array([scales[c][1] for c in jc]),
            },
        )

    @property
    def n_joints(self) -> int:
        """Number of joints (length of ``joint_controller``)."""
        return len(self.joint_controller)

    @property
    def controller_widths(self) -> np.ndarray:
        """Widths of each controller, shape (n_controllers, 21) (rows equal when shared)."""
        if self.widths.shape == (N_WIDTHS,):
            return np.broadcast_to(self.widths, (self.n_controllers, N_WIDTHS))
        return self.widths.reshape(self.n_controllers, N_WIDTHS)

    @property
    def n_controllers(self) -> int:
        """Number of fuzzy controllers (length of ``input_scale``)."""
        return len(self.input_scale)

    def gains(self, e: Any, de: Any) -> FuzzyGains:
        """Adjustable gains (Δk_p, Δk_d) of every joint, numerically.

        Args:
            e: tracking errors θ − θ_d [rad], shape (n_joints,) or (N, n_joints).
            de: their derivatives [rad/s], same shape.

        Returns:
            :class:`FuzzyGains` of numpy arrays with the shape of ``e``.

        Raises:
            FuzzyInputError: wrong shape or non-finite entry.
        """
        e, de = _check_pair(e, de, NUMPY_OPS)
        if e.ndim not in (1, 2) or e.shape[-1] != self.n_joints:
            raise FuzzyInputError(
                "e", f"expected shape ({self.n_joints},) or (N, {self.n_joints}), got {e.shape}"
            )
        c = self._cache
        args = (self.kp_range, self.kd_range, c["kp_scale"], c["kd_scale"], NUMPY_OPS)
        if c["shared"]:
            return _gains(e, de, c["sets"][0], c["s_e"], c["s_de"], *args)
        dkp, dkd = np.empty_like(e), np.empty_like(e)
        for sets, cols in zip(c["sets"], c["cols"], strict=True):
            if cols.size:
                g = _gains(
                    e[..., cols], de[..., cols], sets, c["s_e"][cols], c["s_de"][cols], *args
                )
                dkp[..., cols], dkd[..., cols] = g
        return FuzzyGains(dkp, dkd)

    def casadi_gains(self, e: Any, de: Any, widths: Any = None) -> FuzzyGains:
        """Adjustable gains as CasADi expressions, symbolic in e, ė and (optionally) L.

        Args:
            e: errors [rad], CasADi vector of n_joints.
            de: their derivatives [rad/s], same shape.
            widths: None to embed this tuner's widths as constants, or a CasADi vector of
                ``len(self.widths)`` entries (21 shared, or 21·n_controllers).

        Returns:
            :class:`FuzzyGains` of (n_joints, 1) expressions.
        """
        e_m, de_m = _as_casadi(e, "e"), _as_casadi(de, "de")
        for name, x in (("e", e_m), ("de", de_m)):
            if x.numel() != self.n_joints or min(x.shape) != 1:
                raise FuzzyInputError(
                    name, f"expected a vector of {self.n_joints}, got shape {x.shape}"
                )
        n_w = self.widths.shape[0]
        w = self.widths if widths is None else CASADI_OPS.check_widths(widths, n_w)
        c = self._cache
        per_controller = {}
        for k in set(self.joint_controller):
            wk = w if c["shared"] else w[k * N_WIDTHS : (k + 1) * N_WIDTHS]
            per_controller[k] = _sets(wk, CASADI_OPS)
        out = []
        for j, k in enumerate(self.joint_controller):
            s_e, s_de = self.input_scale[k]
            out.append(
                _gains(
                    e_m[j],
                    de_m[j],
                    per_controller[k],
                    s_e,
                    s_de,
                    self.kp_range,
                    self.kd_range,
                    c["kp_scale"],
                    c["kd_scale"],
                    CASADI_OPS,
                )
            )
        return FuzzyGains(ca.vertcat(*[o.dkp for o in out]), ca.vertcat(*[o.dkd for o in out]))

    def casadi_function(self, *, symbolic_widths: bool = True, sym: Any = ca.SX) -> ca.Function:
        """A named ``casadi.Function`` ``fuzzy_gains``: (e, de[, widths]) -> (dkp, dkd).

        Args:
            symbolic_widths: add the widths (``len(self.widths)``) as a third input;
                otherwise this tuner's widths are constants.
            sym: ``casadi.SX`` or ``casadi.MX``.

        Returns:
            The function; inputs and outputs are (n_joints, 1) column vectors.
        """
        e, de = sym.sym("e", self.n_joints), sym.sym("de", self.n_joints)
        ins, names = [e, de], ["e", "de"]
        widths = None
        if symbolic_widths:
            widths = sym.sym("widths", self.widths.shape[0])
            ins.append(widths)
            names.append("widths")
        g = self.casadi_gains(e, de, widths)
        return ca.Function("fuzzy_gains", ins, [g.dkp, g.dkd], names, ["dkp", "dkd"])
