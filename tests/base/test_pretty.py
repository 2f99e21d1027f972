"""par4_pino._pretty: the SymPy form of the model's CasADi expressions is exact.

Oracle: CasADi's own numeric evaluation. The SymPy expression is evaluated (lambdify, numpy)
at seeded random points and compared with the CasADi Function of the same expression:
the conversion maps operation to operation, so they agree to round-off, 1e-12 relative
(SymPy may reorder sums and products, changing the rounding at ~1e-16 per operation on
graphs of < 1000 operations).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from par4_pino._pretty import latex, paper_symbol, to_sympy

sp = pytest.importorskip("sympy", reason="sympy is in the test extra")


@pytest.fixture(scope="module")
def exprs(symbolic_robot):
    sm = symbolic_robot.simplified_model
    km = sm.kin
    x, t = sm.chi, sm.theta
    # M, Cθ̇, G in terms of the Jacobian's entries, as notebook 02 shows them (the fully
    # expanded M(χ, θ) holds J = J_χ⁻¹J_θ and is far too large to read, or to convert)
    J, a = ca.SX.sym("J", 4, 4), ca.SX.sym("a", 4)
    return {
        "jac_chi": ((x, t), km.jac_chi(x, t)),
        "jac_theta": ((x, t), km.jac_theta(x, t)),
        "potential": ((x, t), sm.potential(t, chi=x)),
        "elbows": ((t,), km.elbows(t)),
        "M_of_J": ((J,), J.T @ sm.weight @ J + sm.i_b * ca.DM.eye(4)),
        "Cdtheta_of_J": ((J, a), J.T @ (sm.weight @ a)),
        "G_of_J": ((J, t), J.T @ sm.weight_gravity + sm._arm_gravity(t)),
    }


@pytest.mark.parametrize(
    "name", ["jac_chi", "jac_theta", "potential", "elbows", "M_of_J", "Cdtheta_of_J", "G_of_J"]
)
def test_conversion_is_exact(exprs, name):
    ins, expr = exprs[name]
    fn = ca.Function(name, list(ins), [expr])
    e = to_sympy(expr)
    syms = [sp.Symbol(paper_symbol(v.name()), real=True) for i in ins for v in ca.symvar(i)]
    f = sp.lambdify(syms, e, "numpy")
    rng = np.random.default_rng(3)
    for _ in range(5):
        vals = [rng.uniform(-1, 1, i.numel()) for i in ins]  # column-major, like symvar
        want = np.array(fn(*(ca.DM(i.sparsity(), v) for i, v in zip(ins, vals))))
        got = np.array(f(*np.concatenate(vals)), dtype=float).reshape(want.shape)
        scale = max(1.0, float(np.max(np.abs(want))))
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * scale)


def test_paper_symbols():
    assert [paper_symbol(f"chi_{k}") for k in range(4)] == ["x", "y", "z", "varphi"]
    assert paper_symbol("theta_0") == "theta_1" and paper_symbol("dtheta_3") == "thetadot_4"
    assert paper_symbol("J_1") == "J_21" and paper_symbol("J_4") == "J_12"  # column-major
    assert paper_symbol("other") == "other"


def test_latex_rounds_numbers_and_names_symbols():
    th = ca.SX.sym("theta", 2)
    tex = latex(0.123456789 * ca.sin(th[0]) + 1e-20 * ca.cos(th[1]) + 2.0, "f")
    assert tex.startswith("f = ") and "0.1235" in tex and r"\theta_{1}" in tex
    assert r"\theta_{2}" not in tex  # the 1e-20 round-off residue is not shown


def test_unknown_operation_is_named():
    x = ca.SX.sym("x")
    with pytest.raises(ValueError, match="cannot convert CasADi operation"):
        to_sympy(ca.floor(x))
