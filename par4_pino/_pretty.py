r"""CasADi SX expressions as SymPy expressions and LaTeX, for reading the model's terms.

The notebooks show J, M, C, G as formulas: the expression graph is walked once into SymPy
(``latex(expr)``), symbols renamed to the paper's notation (x, y, z, φ, θ_k, θ̇_k, J_{row,col}),
numbers shown with ``digits`` significant digits (display only: the conversion is exact).
Needs SymPy (``notebooks`` and ``test`` extras), imported on first use. Details:
docs/contributing.md (Module notes: ``par4_pino._pretty``).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from typing import Any

import casadi as ca

from .errors import InvalidInputError

__all__ = ["latex", "paper_symbol", "to_sympy"]

_CHI = ("x", "y", "z", "varphi")


def paper_symbol(name: str) -> str:
    """The paper's spelling of one of the package's CasADi symbols, as a SymPy symbol name
    (SymPy prints ``theta_1`` as θ₁, ``thetadot_1`` as θ̇₁, ``J_13`` as J₁₃)."""
    m = re.fullmatch(r"(chi|theta|dtheta|ddtheta|J|a)_(\d+)", name)
    if not m:
        return name
    base, k = m.group(1), int(m.group(2))
    if base == "chi" and k < 4:
        return _CHI[k]
    if base == "J":  # SX.sym("J", 4, 4) is column-major: J_k = J[k % 4, k // 4]
        return f"J_{k % 4 + 1}{k // 4 + 1}"
    head = {"dtheta": "thetadot", "ddtheta": "thetaddot"}.get(base, base)
    return f"{head}_{k + 1}"


def _ops(sp) -> dict[int, Callable[..., Any]]:
    return {
        ca.OP_ADD: lambda a, b: a + b,
        ca.OP_SUB: lambda a, b: a - b,
        ca.OP_MUL: lambda a, b: a * b,
        ca.OP_DIV: lambda a, b: a / b,
        ca.OP_NEG: lambda a: -a,
        ca.OP_SQ: lambda a: a**2,
        ca.OP_TWICE: lambda a: 2 * a,
        ca.OP_INV: lambda a: 1 / a,
        ca.OP_SQRT: sp.sqrt,
        ca.OP_POW: lambda a, b: a**b,
        ca.OP_CONSTPOW: lambda a, b: a**b,
        ca.OP_EXP: sp.exp,
        ca.OP_LOG: sp.log,
        ca.OP_SIN: sp.sin,
        ca.OP_COS: sp.cos,
        ca.OP_TAN: sp.tan,
        ca.OP_ASIN: sp.asin,
        ca.OP_ACOS: sp.acos,
        ca.OP_ATAN: sp.atan,
        ca.OP_ATAN2: sp.atan2,
        ca.OP_FABS: sp.Abs,
        ca.OP_TANH: sp.tanh,
        ca.OP_FMIN: sp.Min,
        ca.OP_FMAX: sp.Max,
    }


def to_sympy(expr: ca.SX, rename: Callable[[str], str] | None = paper_symbol) -> Any:
    """``expr`` as a SymPy expression (a scalar) or ``Matrix`` (anything else), exactly.

    Args:
        expr: a CasADi SX expression.
        rename: CasADi symbol name → SymPy symbol name (default: :func:`paper_symbol`).

    Raises:
        ValueError: the expression uses an operation this converter does not know.
    """
    import sympy as sp

    ops, memo = _ops(sp), {}
    rename = rename or (lambda n: n)

    def convert(e: ca.SX) -> Any:
        key = e.element_hash()
        if key in memo:
            return memo[key]
        if e.is_symbolic():
            out = sp.Symbol(rename(e.name()), real=True)
        elif e.is_constant():
            v = float(e)
            out = sp.Integer(int(v)) if v.is_integer() else sp.Float(v, 17)
        else:
            op = e.op()
            if op not in ops:
                raise InvalidInputError(f"cannot convert CasADi operation {op} of {e} to SymPy")
            out = ops[op](*(convert(e.dep(i)) for i in range(e.n_dep())))
        memo[key] = out
        return out

    expr = ca.SX(expr)
    if expr.is_scalar():
        return convert(expr[0])
    return sp.Matrix(expr.size1(), expr.size2(), lambda i, j: convert(expr[int(i), int(j)]))


def latex(
    expr: ca.SX | Any,
    lhs: str | None = None,
    *,
    digits: int = 4,
    expand: bool = False,
    rename: Callable[[str], str] | None = paper_symbol,
    symbols: Mapping[str, str] | None = None,
) -> str:
    """LaTeX of a CasADi (or SymPy) expression, numbers rounded to ``digits`` significant
    digits for display; ``lhs = `` prepended if given.

    Args:
        expr: CasADi SX (converted by :func:`to_sympy`) or a SymPy expression.
        lhs: left-hand side (LaTeX), e.g. ``"M_{11}"``.
        digits: significant digits of the numbers shown.
        expand: expand products (and collect nothing else) before printing.
        rename: as for :func:`to_sympy`.
        symbols: SymPy symbol name → LaTeX, passed to ``sympy.latex`` (``symbol_names``).
    """
    import sympy as sp

    e = to_sympy(expr, rename) if isinstance(expr, ca.SX | ca.DM) else sp.sympify(expr)
    if expand:
        e = sp.expand(e)
    floats = e.atoms(sp.Float)
    big = max((abs(float(f)) for f in floats), default=0.0)
    # round-off residue (1e-17 cos θ from a rotation matrix) is dropped from the display
    e = e.xreplace({f: sp.Float(f, digits) if abs(f) > 1e-12 * big else 0 for f in floats})
    names = {s: symbols[s.name] for s in e.free_symbols if symbols and s.name in symbols}
    tex = sp.latex(e, symbol_names=names)
    return f"{lhs} = {tex}" if lhs else tex
