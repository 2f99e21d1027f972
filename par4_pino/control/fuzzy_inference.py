"""Fuzzy inference of the PD gains (§IV-B: eqs 33-40, Table II; widths of eq 47).

Each joint i gets adjustable gains (Δk_pi, Δk_di) of eqs 33-34 from a two-input fuzzy
controller fed with e_i [rad] and ė_i [rad/s] (eq 27): input scaling, fuzzification by seven
triangles whose 21 widths are the gaps between vertices (eqs 35-37, 47), min rules (Table II,
eq 38), weighted-average defuzzification (eqs 39-40), a linear output map clipped to the
ranges of §V. The maths is written once, in :func:`fuzzy_gains`, against :class:`Ops`: it
runs on numpy arrays of any shape or on CasADi symbols (symbolic in the widths too).

Numeric widths must be finite and > 0 (:class:`~par4_pino.errors.ParameterError`); symbolic
ones cannot be checked. The pipeline and the choices where the paper is silent:
docs/theory.md, §Eqs (33)–(40) (Module notes: ``par4_pino.control.fuzzy_inference``).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from .._ops import CASADI, NUMPY, Backend, is_symbolic
from ..errors import InvalidTypeError, Par4Error, ParameterError

__all__ = [
    "CASADI_OPS",
    "DEFAULT_INPUT_SCALE",
    "DEFAULT_WIDTHS",
    "FuzzyGains",
    "FuzzyInputError",
    "KD_RULES",
    "KP_RULES",
    "NUMPY_OPS",
    "N_WIDTHS",
    "Ops",
    "REFERENCE_OUTER_VERTEX",
    "TERMS_7",
    "TERMS_C",
    "casadi_fuzzy_gains",
    "fuzzy_gains",
    "fuzzy_infer",
    "memberships",
    "term_centres",
]

TERMS_7 = ("NB", "NM", "NS", "Z", "PS", "PM", "PB")
"""Terms of A (e), B (ė) and D (Δk_d), eq 35; index 3 is Z."""
TERMS_C = ("Z", "PS", "PM", "PB")
"""Terms of C (Δk_p), eq 36; index 0 is Z."""

N_WIDTHS = 21
"""Length of one widths vector L (eq 47): 6 for e, 6 for ė, 3 for Δk_p, 6 for Δk_d."""
_E, _DE, _KP, _KD = slice(0, 6), slice(6, 12), slice(12, 15), slice(15, 21)

DEFAULT_WIDTHS = np.full(N_WIDTHS, 0.1)
"""Widths of Figs 9/10: vertices every 0.1 on [-0.3, 0.3] (and [0, 0.3] for Δk_p)."""
DEFAULT_WIDTHS.setflags(write=False)
DEFAULT_INPUT_SCALE = (1.5, 0.015)
"""(s_e [1/rad], s_ė [s/rad]): 0.2 rad and 20 rad/s map onto the outer vertex 0.3."""
REFERENCE_OUTER_VERTEX = 0.3
"""Normalised output that maps onto the full gain range (outer vertex of the default sets)."""

# Table II, rows e = NB..PB, columns ė = NB..PB. Entries index TERMS_C (Δk_p) and TERMS_7 (Δk_d).
_ZC, _PSC, _PMC, _PBC = range(4)
_NB, _NM, _NS, _Z, _PS, _PM, _PB = range(7)
KP_RULES = np.array(
    [
        [_PBC] * 7,  # e = NB
        [_PMC] * 7,  # e = NM
        [_PSC] * 7,  # e = NS
        [_ZC] * 7,  # e = Z
        [_PSC] * 7,  # e = PS
        [_PMC] * 7,  # e = PM
        [_PBC] * 7,  # e = PB
    ]
)
"""Δk_p consequent of each rule of Table II (index into :data:`TERMS_C`), shape (7, 7)."""
KD_RULES = np.array(
    [
        [_PB, _PM, _PS, _Z, _NS, _NM, _NB],  # e = NB
        [_PB, _PM, _PS, _Z, _NS, _NM, _NB],  # e = NM
        [_PB, _PM, _PS, _Z, _NS, _NM, _NB],  # e = NS
        [_PB, _PM, _PS, _Z, _NS, _NM, _NB],  # e = Z
        [_NB, _NM, _NS, _Z, _PS, _PM, _PB],  # e = PS
        [_NB, _NM, _NS, _Z, _PS, _PM, _PB],  # e = PM
        [_NB, _NM, _NS, _Z, _PS, _PM, _PB],  # e = PB
    ]
)
"""Δk_d consequent of each rule of Table II (index into :data:`TERMS_7`), shape (7, 7)."""
KP_RULES.setflags(write=False)
KD_RULES.setflags(write=False)


def _groups(table: np.ndarray, n_terms: int) -> tuple[tuple[int, ...], ...]:
    """Rule indices l = 7 i + j (row-major) grouped by consequent term."""
    flat = table.ravel()
    return tuple(tuple(int(l) for l in np.flatnonzero(flat == k)) for k in range(n_terms))


# One group per output term: the 4 of C then the 7 of D (summed in one pass).
_RULE_GROUPS = _groups(KP_RULES, len(TERMS_C)) + _groups(KD_RULES, len(TERMS_7))


class FuzzyInputError(Par4Error, ValueError):
    """An input of the tuner (e or ė) has the wrong shape or a non-finite entry.

    Attributes:
        name: ``"e"`` or ``"de"``.
        reason: what is wrong.
        index: index of the first offending entry, if any.
        value: its value, if any.
    """

    def __init__(
        self,
        name: str,
        reason: str,
        index: tuple[int, ...] | None = None,
        value: float | None = None,
    ):
        self.name = name
        self.reason = reason
        self.index = index
        self.value = value
        at = f" at index {index}: {value!r}" if index is not None else ""
        super().__init__(f"fuzzy tuner input '{name}': {reason}{at}")


class FuzzyGains(NamedTuple):
    """Adjustable gains of eqs 33-34 (numpy arrays or CasADi expressions, one shape).

    Attributes:
        dkp: Δk_p [N·m/rad].
        dkd: Δk_d [N·m·s/rad].
    """

    dkp: Any
    dkd: Any


# --------------------------------------------------------------------------- ops namespace


@dataclass(frozen=True)
class Ops:
    """Array primitives the generic tuner is written against.

    A *stack* is a collection of same-shaped values along a leading "term" axis: a numpy
    array ``(n, *shape)`` or a CasADi column ``(n, 1)`` of scalars. Elementwise arithmetic
    (``+ - * /``) and slicing of stacks along the term axis are used directly.

    Attributes:
        name: ``"numpy"`` or ``"casadi"``.
        base: the elementwise primitives (``par4_pino._ops.Backend``: min, max, clip).
        vector: stack a sequence of scalars (numbers or symbols).
        against: reshape a stack of scalars to broadcast against a value ``x``.
        concat: concatenate stacks along the term axis.
        outer_min: stacks (n, ...) and (m, ...) -> stack (n·m, ...) of min(a_i, b_j), l = m i + j.
        group_sum: stack, groups of term indices -> stack of the sums over each group.
        total: sum of a stack over its term axis.
        dot: Σ_k c_k W_k of a stack of scalars c and a stack W.
        check_input: validate/convert an input (e or ė) for this backend.
        check_widths: validate/convert a widths vector of length n for this backend.
    """

    name: str
    base: Backend
    vector: Callable[[Sequence[Any]], Any]
    against: Callable[[Any, Any], Any]
    concat: Callable[[Sequence[Any]], Any]
    outer_min: Callable[[Any, Any], Any]
    group_sum: Callable[[Any, tuple[tuple[int, ...], ...]], Any]
    total: Callable[[Any], Any]
    dot: Callable[[Any, Any], Any]
    check_input: Callable[[Any, str], Any]
    check_widths: Callable[[Any, int], Any]


@functools.lru_cache(maxsize=8)
def _one_hot(groups: tuple[tuple[int, ...], ...], n: int) -> np.ndarray:
    g = np.zeros((len(groups), n))
    for k, idx in enumerate(groups):
        g[k, list(idx)] = 1.0
    return g


def _np_outer_min(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    m = np.minimum(a[:, None], b[None, :])
    return m.reshape((a.shape[0] * b.shape[0],) + m.shape[2:])


def _np_group_sum(m: np.ndarray, groups: tuple[tuple[int, ...], ...]) -> np.ndarray:
    g = _one_hot(groups, m.shape[0])
    return (g @ m.reshape(m.shape[0], -1)).reshape(g.shape[:1] + m.shape[1:])


def _np_dot(c: np.ndarray, w: np.ndarray) -> np.ndarray:
    return (c @ w.reshape(w.shape[0], -1)).reshape(w.shape[1:])


def _np_check_input(x: Any, name: str) -> np.ndarray:
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise FuzzyInputError(name, f"not a real numeric array ({exc})") from None
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise FuzzyInputError(name, "must be finite", idx, float(arr[idx]))
    return arr


def _width_label(i: int) -> str:
    """Human name of entry i of a (possibly per-controller) widths vector."""
    c, k = divmod(i, N_WIDTHS)
    if k < 12:
        var, terms, j = ("e" if k < 6 else "de"), TERMS_7, k % 6
    elif k < 15:
        var, terms, j = "dkp", TERMS_C, k - 12
    else:
        var, terms, j = "dkd", TERMS_7, k - 15
    gap = f"{terms[j]}-{terms[j + 1]}"
    ctl = f"controller {c}, " if i >= N_WIDTHS else ""
    return f"{ctl}L{k + 1} of eq 47, gap {var} {gap}"


def _np_check_widths(widths: Any, n: int = N_WIDTHS) -> np.ndarray:
    try:
        arr = np.asarray(widths, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError("widths", f"not a real numeric vector ({exc})") from None
    if arr.shape != (n,):
        raise ParameterError("widths", f"expected shape ({n},), got {arr.shape}")
    bad = np.flatnonzero(~(np.isfinite(arr) & (arr > 0.0)))
    if bad.size:
        i = int(bad[0])
        raise ParameterError(
            f"widths[{i}]", f"must be finite and > 0, got {float(arr[i])!r} ({_width_label(i)})"
        )
    return arr


def _ca_outer_min(a: Any, b: Any) -> Any:
    return ca.vertcat(*[ca.fmin(a[i], b[j]) for i in range(a.shape[0]) for j in range(b.shape[0])])


def _ca_group_sum(m: Any, groups: tuple[tuple[int, ...], ...]) -> Any:
    return ca.vertcat(*[ca.sum1(m[list(idx)]) for idx in groups])


def _ca_check_input(x: Any, name: str) -> Any:
    if is_symbolic(x):
        if x.numel() != 1:
            raise FuzzyInputError(
                name,
                f"the CasADi backend works on scalars, got shape {x.shape}; "
                "use casadi_fuzzy_gains for matrices",
            )
        return x
    arr = _np_check_input(x, name)
    if arr.size != 1:
        raise FuzzyInputError(name, f"the CasADi backend works on scalars, got shape {arr.shape}")
    return float(arr.reshape(()))


def _ca_check_widths(widths: Any, n: int = N_WIDTHS) -> Any:
    if is_symbolic(widths):
        if widths.numel() != n or min(widths.shape) != 1:
            raise ParameterError("widths", f"expected a vector of {n}, got shape {widths.shape}")
        return widths
    return _np_check_widths(np.asarray(widths, dtype=float).ravel(), n)


NUMPY_OPS = Ops(
    name="numpy",
    base=NUMPY,
    vector=lambda values: np.asarray(values, dtype=float),
    against=lambda v, x: v.reshape(v.shape[:1] + (1,) * np.ndim(x)),
    concat=lambda stacks: np.concatenate(stacks, axis=0),
    outer_min=_np_outer_min,
    group_sum=_np_group_sum,
    total=lambda w: w.sum(axis=0),
    dot=_np_dot,
    check_input=_np_check_input,
    check_widths=_np_check_widths,
)
"""Numpy backend: inputs of any (common) shape, evaluated elementwise."""

CASADI_OPS = Ops(
    name="casadi",
    base=CASADI,
    vector=lambda values: ca.vertcat(*values),
    against=lambda v, x: v,
    concat=lambda stacks: ca.vertcat(*stacks),
    outer_min=_ca_outer_min,
    group_sum=_ca_group_sum,
    total=ca.sum1,
    dot=ca.dot,
    check_input=_ca_check_input,
    check_widths=_ca_check_widths,
)
"""CasADi backend: scalar ``SX``/``MX`` inputs; widths symbolic or numeric."""


# --------------------------------------------------------------------------- generic maths


def _vertices7(g: Sequence[Any]) -> list[Any]:
    """Vertices NB..PB of a 7-term set from its 6 gaps (Z at 0, sums taken outward)."""
    ns = g[2]
    nm = g[1] + ns
    nb = g[0] + nm
    pm = g[3] + g[4]
    return [-nb, -nm, -ns, 0.0, g[3], pm, pm + g[5]]


def _spans(q: list[Any]) -> list[Any]:
    """Gaps as differences of the vertices: exact 0/1 memberships at every vertex."""
    return [q[k + 1] - q[k] for k in range(len(q) - 1)]


def term_centres(widths: Any, ops: Ops = NUMPY_OPS) -> dict[str, list[Any]]:
    """Vertices (centres) of every term from one widths vector L (eq 47).

    Args:
        widths: L, 21 gaps > 0 (numeric, or a CasADi vector with ``CASADI_OPS``).
        ops: backend.

    Returns:
        ``{"e": 7, "de": 7, "dkp": 4, "dkd": 7}`` lists of vertices, normalised units.
    """
    return _centres(ops.check_widths(widths, N_WIDTHS))


def _centres(widths: Any) -> dict[str, list[Any]]:
    g = [widths[i] for i in range(N_WIDTHS)]
    c1 = g[12] + g[13]
    return {
        "e": _vertices7(g[_E]),
        "de": _vertices7(g[_DE]),
        "dkp": [0.0, g[12], c1, c1 + g[14]],
        "dkd": _vertices7(g[_KD]),
    }


class _Sets(NamedTuple):
    """Everything inference needs from one widths vector, computed once."""

    e_left: Any  # left vertex of each of the 6 gaps of e
    e_gap: Any  # the 6 gaps, as differences of the (rounded) vertices
    de_left: Any
    de_gap: Any
    centres: Any  # 4 centres of C then 7 of D, the order of _RULE_GROUPS


def _sets(widths: Any, ops: Ops) -> _Sets:
    """Precompute vertices, gaps and output centres (widths already checked)."""
    c = _centres(widths)
    return _Sets(
        ops.vector(c["e"][:6]),
        ops.vector(_spans(c["e"])),
        ops.vector(c["de"][:6]),
        ops.vector(_spans(c["de"])),
        ops.vector(c["dkp"] + c["dkd"]),
    )


def _memberships(x: Any, left: Any, gap: Any, ops: Ops) -> Any:
    """Shouldered triangular partition of unity (eq 37) as a stack of n = len(left)+1.

    With ramps r_k = clip((x − q_k)/(q_{k+1} − q_k), 0, 1), the memberships are
    μ_0 = 1 − r_0, μ_k = r_{k−1} − r_k, μ_n−1 = r_n−2: on [q_{k−1}, q_k] term k rises as
    (x − q_{k−1})/Δq, on [q_k, q_{k+1}] it falls as (q_{k+1} − x)/Δq', as in eq 37.
    """
    r = ops.base.clip((x - ops.against(left, x)) / ops.against(gap, x), 0.0, 1.0)
    return ops.concat([1.0 - r[:1], r[:-1] - r[1:], r[-1:]])


def memberships(x: Any, gaps: Any, ops: Ops = NUMPY_OPS) -> Any:
    """Memberships of x in the 7 terms NB..PB of a set with the given 6 gaps (eq 37).

    Args:
        x: normalised value(s); numpy array of any shape, or a CasADi scalar.
        gaps: the 6 gaps between adjacent vertices, NB→PB (Z at 0), all > 0.
        ops: backend.

    Returns:
        Stack of 7 memberships: numpy ``(7, *x.shape)`` or a CasADi ``(7, 1)`` column. They
        sum to 1; NB and PB are shoulders.
    """
    x = ops.check_input(x, "x")
    g = ops.check_widths(gaps, 6)
    g = [g[i] for i in range(6)]
    q = _vertices7(g)
    return _memberships(x, ops.vector(q[:6]), ops.vector(_spans(q)), ops)


def _infer(e_n: Any, de_n: Any, sets: _Sets, ops: Ops) -> tuple[Any, Any]:
    """Normalised outputs (y_p, y_d) of eqs 38-40 at normalised inputs."""
    mu_e = _memberships(e_n, sets.e_left, sets.e_gap, ops)
    mu_de = _memberships(de_n, sets.de_left, sets.de_gap, ops)
    w = ops.group_sum(ops.outer_min(mu_e, mu_de), _RULE_GROUPS)  # eq 38, min operator
    wp, wd = w[:4], w[4:]
    den = ops.total(wp)  # = Σ of all 49 firing strengths
    return ops.dot(sets.centres[:4], wp) / den, ops.dot(sets.centres[4:], wd) / den


def _clip(x: Any, bound: float, ops: Ops) -> Any:
    return ops.base.clip(x, -bound, bound)


def _positive(name: str, value: Any) -> Any:
    arr = np.asarray(value, dtype=float)
    if not (np.all(np.isfinite(arr)) and np.all(arr > 0.0)):
        raise ParameterError(name, f"must be finite and > 0, got {value!r}")
    return value


def _gains(
    e: Any,
    de: Any,
    sets: _Sets,
    s_e: Any,
    s_de: Any,
    kp_range: float,
    kd_range: float,
    kp_scale: float,
    kd_scale: float,
    ops: Ops,
) -> FuzzyGains:
    y_p, y_d = _infer(e * s_e, de * s_de, sets, ops)
    return FuzzyGains(_clip(kp_scale * y_p, kp_range, ops), _clip(kd_scale * y_d, kd_range, ops))


def _output_scale(
    kp_range: float, kd_range: float, output_scale: tuple[float, float] | None
) -> tuple[float, float]:
    _positive("kp_range", kp_range)
    _positive("kd_range", kd_range)
    if output_scale is None:
        return kp_range / REFERENCE_OUTER_VERTEX, kd_range / REFERENCE_OUTER_VERTEX
    if len(output_scale) != 2:
        raise ParameterError("output_scale", f"expected (kp_scale, kd_scale), got {output_scale!r}")
    _positive("output_scale", output_scale)
    return float(output_scale[0]), float(output_scale[1])


def fuzzy_infer(
    e_n: Any, de_n: Any, widths: Any = DEFAULT_WIDTHS, *, ops: Ops = NUMPY_OPS
) -> tuple[Any, Any]:
    """Normalised fuzzy outputs (y_p, y_d) at normalised inputs (eqs 37-40).

    Args:
        e_n: normalised error ẽ; numpy array of any shape, or a CasADi scalar.
        de_n: normalised error derivative ė̃, same shape as ``e_n``.
        widths: L of eq 47, 21 gaps > 0 (numeric, or a CasADi vector with ``CASADI_OPS``).
        ops: backend, :data:`NUMPY_OPS` or :data:`CASADI_OPS`.

    Returns:
        (y_p, y_d), weighted averages of the rules' output centres; y_p ∈ [0, q_C,PB],
        y_d ∈ [q_D,NB, q_D,PB].
    """
    e_n, de_n = _check_pair(e_n, de_n, ops)
    return _infer(e_n, de_n, _sets(ops.check_widths(widths, N_WIDTHS), ops), ops)


def _check_pair(e: Any, de: Any, ops: Ops) -> tuple[Any, Any]:
    e, de = ops.check_input(e, "e"), ops.check_input(de, "de")
    # (the CasADi backend's check_input already insists on scalars)
    if isinstance(e, np.ndarray) and isinstance(de, np.ndarray) and e.shape != de.shape:
        raise FuzzyInputError("de", f"shape {np.shape(de)} differs from e's {np.shape(e)}")
    return e, de


def fuzzy_gains(
    e: Any,
    de: Any,
    widths: Any = DEFAULT_WIDTHS,
    *,
    input_scale: tuple[Any, Any] = DEFAULT_INPUT_SCALE,
    kp_range: float = 4000.0,
    kd_range: float = 40.0,
    output_scale: tuple[float, float] | None = None,
    ops: Ops = NUMPY_OPS,
) -> FuzzyGains:
    """Adjustable gains (Δk_p, Δk_d) of one fuzzy controller (eqs 33-40, Table II).

    The single implementation behind both backends: ẽ = s_e e, ė̃ = s_ė ė, fuzzy inference
    (:func:`fuzzy_infer`), then Δk = clip(scale · y, −range, range).

    Args:
        e: tracking error θ − θ_d [rad] (eq 27); numpy array of any shape, or a CasADi scalar.
        de: its derivative [rad/s], same shape as ``e``.
        widths: L of eq 47, 21 gaps > 0 (numeric, or a CasADi vector with ``CASADI_OPS``).
        input_scale: (s_e [1/rad], s_ė [s/rad]); each a scalar or (numpy) an array that
            broadcasts against ``e`` (e.g. one value per joint).
        kp_range: Δk_p [N·m/rad] is clipped to [−kp_range, kp_range].
        kd_range: Δk_d [N·m·s/rad] is clipped to [−kd_range, kd_range].
        output_scale: (kp_scale, kd_scale), gains per unit of normalised output; default
            (kp_range, kd_range) / 0.3, so the default outer vertex maps onto the range.
        ops: backend, :data:`NUMPY_OPS` or :data:`CASADI_OPS`.

    Returns:
        :class:`FuzzyGains` with the shape of ``e``.

    Raises:
        FuzzyInputError: non-finite or mismatched inputs.
        ParameterError: invalid widths (the index and value are named), scales or ranges.
    """
    e, de = _check_pair(e, de, ops)
    sets = _sets(ops.check_widths(widths, N_WIDTHS), ops)
    kp_scale, kd_scale = _output_scale(kp_range, kd_range, output_scale)
    if len(input_scale) != 2:
        raise ParameterError("input_scale", f"expected (s_e, s_de), got {input_scale!r}")
    _positive("input_scale", np.asarray(input_scale[0], dtype=float))
    _positive("input_scale", np.asarray(input_scale[1], dtype=float))
    return _gains(
        e, de, sets, input_scale[0], input_scale[1], kp_range, kd_range, kp_scale, kd_scale, ops
    )


def casadi_fuzzy_gains(e: Any, de: Any, widths: Any = DEFAULT_WIDTHS, **options: Any) -> FuzzyGains:
    """CasADi expressions of :func:`fuzzy_gains`, elementwise over ``SX``/``MX`` matrices.

    Args:
        e: error [rad], CasADi matrix (or number).
        de: its derivative [rad/s], same shape.
        widths: L of eq 47: a CasADi vector of 21 symbols, or 21 numbers (checked).
        **options: ``input_scale`` (numbers), ``kp_range``, ``kd_range``, ``output_scale`` of
            :func:`fuzzy_gains`.

    Returns:
        :class:`FuzzyGains` of CasADi expressions shaped like ``e`` (common subexpressions,
        the vertices and centres, are shared by every element once in a Function).
    """
    if "ops" in options:
        raise InvalidTypeError("casadi_fuzzy_gains() always uses CASADI_OPS")
    e_m, de_m = _as_casadi(e, "e"), _as_casadi(de, "de")
    if e_m.shape != de_m.shape:
        raise FuzzyInputError("de", f"shape {de_m.shape} differs from e's {e_m.shape}")
    out = [
        fuzzy_gains(e_m[k], de_m[k], widths, ops=CASADI_OPS, **options) for k in range(e_m.numel())
    ]
    return FuzzyGains(
        ca.reshape(ca.vertcat(*[o.dkp for o in out]), *e_m.shape),
        ca.reshape(ca.vertcat(*[o.dkd for o in out]), *e_m.shape),
    )


def _as_casadi(x: Any, name: str) -> Any:
    if is_symbolic(x):
        return x
    arr = _np_check_input(x, name)
    return ca.DM(np.atleast_1d(arr).reshape(arr.size, 1) if arr.ndim < 2 else arr)
