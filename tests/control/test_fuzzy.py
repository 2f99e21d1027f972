"""Tests of the fuzzy gain tuner (§IV-B, eqs 35-40, Table II, eq 47).

Oracles: simpful (an independent fuzzy-logic engine), the CasADi twin of the numpy code,
Table II transcribed a second time from the paper's text, and the algebraic facts the rule
table implies (partition of unity, symmetries, monotonicity, bounds).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import simpful as sf
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from par4_pino.control import fuzzy as fz
from par4_pino.control.fuzzy import (
    DEFAULT_WIDTHS,
    KD_RULES,
    KP_RULES,
    TERMS_7,
    TERMS_C,
    FuzzyInputError,
    FuzzyTuner,
    casadi_fuzzy_gains,
    fuzzy_gains,
    fuzzy_infer,
    memberships,
    term_centres,
)
from par4_pino.errors import ParameterError

# Table II as printed (rows e = NB..PB, columns ė = NB..PB, entries "Δk_p,Δk_d").
TABLE_II_TEXT = """
PB,PB PB,PM PB,PS PB,Z PB,NS PB,NM PB,NB
PM,PB PM,PM PM,PS PM,Z PM,NS PM,NM PM,NB
PS,PB PS,PM PS,PS PS,Z PS,NS PS,NM PS,NB
Z,PB Z,PM Z,PS Z,Z Z,NS Z,NM Z,NB
PS,NB PS,NM PS,NS PS,Z PS,PS PS,PM PS,PB
PM,NB PM,NM PM,NS PM,Z PM,PS PM,PM PM,PB
PB,NB PB,NM PB,NS PB,Z PB,PS PB,PM PB,PB
"""

SETTINGS = settings(max_examples=60, deadline=None)
gap = st.floats(0.01, 1.0, allow_nan=False)
widths_st = arrays(float, fz.N_WIDTHS, elements=gap)
norm_x = st.floats(-2.0, 2.0, allow_nan=False)


def random_widths(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(0.02, 0.3, fz.N_WIDTHS)


# ----------------------------------------------------------------------------- rule table


def test_rule_tables_equal_table_ii_as_printed():
    rows = [line.split() for line in TABLE_II_TEXT.strip().splitlines()]
    kp = [[TERMS_C.index(cell.split(",")[0]) for cell in row] for row in rows]
    kd = [[TERMS_7.index(cell.split(",")[1]) for cell in row] for row in rows]
    np.testing.assert_array_equal(KP_RULES, kp)
    np.testing.assert_array_equal(KD_RULES, kd)
    # first rule of the text: NB/NB -> (PB, PB), centre 0.3 at default widths
    y_p, y_d = fuzzy_infer(-0.3, -0.3)
    assert KP_RULES[0, 0] == TERMS_C.index("PB") and KD_RULES[0, 0] == TERMS_7.index("PB")
    assert y_p == pytest.approx(0.3, abs=1e-15) and y_d == pytest.approx(0.3, abs=1e-15)


def test_kp_table_depends_on_abs_e_only():
    assert (KP_RULES == KP_RULES[:, :1]).all(), "constant along rows (independent of ė)"
    np.testing.assert_array_equal(KP_RULES, KP_RULES[::-1], "NB row = PB row, NM = PM, ...")
    np.testing.assert_array_equal(KP_RULES[3:, 0], [0, 1, 2, 3], "Z, PS, PM, PB with |e|")
    assert KP_RULES.min() == TERMS_C.index("Z"), "C has no negative term: Δk_p >= 0"


def test_kd_table_structure_and_point_symmetry():
    descending = np.arange(6, -1, -1)  # PB -> NB across ė
    for i in range(4):  # NB, NM, NS, Z
        np.testing.assert_array_equal(KD_RULES[i], descending)
    for i in range(4, 7):  # PS, PM, PB
        np.testing.assert_array_equal(KD_RULES[i], np.arange(7))
    # (e, ė) -> (-e, -ė) is (i, j) -> (6 - i, 6 - j); term k -> 6 - k is a sign flip.
    mirrored = KD_RULES[::-1, ::-1]
    nonzero_e = [0, 1, 2, 4, 5, 6]
    np.testing.assert_array_equal(mirrored[nonzero_e], KD_RULES[nonzero_e])  # symmetric
    np.testing.assert_array_equal(mirrored[3], 6 - KD_RULES[3])  # the Z row is antisymmetric
    assert not (mirrored == KD_RULES).all() and not (mirrored == 6 - KD_RULES).all()


# ----------------------------------------------------------------------------- memberships


@SETTINGS
@given(gaps=arrays(float, 6, elements=gap), x=st.lists(norm_x, min_size=1, max_size=20))
def test_memberships_are_a_shouldered_partition_of_unity(gaps, x):
    x = np.array(x)
    mu = memberships(x, gaps)
    q = fz._vertices7(list(gaps))
    assert mu.shape == (7, x.size)
    assert (mu >= 0).all() and (mu <= 1).all()
    np.testing.assert_allclose(mu.sum(axis=0), 1.0, rtol=0, atol=2e-15)
    assert np.sort(mu, axis=0)[:-2].max() <= 1e-15, "at most two terms fire (to rounding)"
    np.testing.assert_array_equal(mu[0][x <= q[0]], 1.0)  # NB shoulder
    np.testing.assert_array_equal(mu[6][x >= q[6]], 1.0)  # PB shoulder
    mu_q = memberships(np.array(q), gaps)
    np.testing.assert_array_equal(mu_q, np.eye(7))  # exactly 1 at its vertex, 0 at the others


def test_memberships_match_eq_37_at_default_widths():
    # eq 37 (first case read as x < q - Δq): symmetric triangles, q = -0.3..0.3, Δq = 0.1
    x = np.linspace(-0.5, 0.5, 1001)
    mu = memberships(x, DEFAULT_WIDTHS[:6])
    for k, q in enumerate(np.linspace(-0.3, 0.3, 7)):
        tri = np.clip(1 - np.abs(x - q) / 0.1, 0, 1)
        if k == 0:
            tri = np.where(x < q, 1.0, tri)
        if k == 6:
            tri = np.where(x > q, 1.0, tri)
        np.testing.assert_allclose(mu[k], tri, atol=1e-12, err_msg=TERMS_7[k])


def test_term_centres_follow_the_gap_reading_of_eq_47():
    w = np.arange(1.0, 22.0)
    c = term_centres(w)
    np.testing.assert_allclose(c["e"], [-6, -5, -3, 0, 4, 9, 15])  # L1..L6 = 1..6
    np.testing.assert_allclose(c["de"], [-24, -17, -9, 0, 10, 21, 33])
    np.testing.assert_allclose(c["dkp"], [0, 13, 27, 42])
    np.testing.assert_allclose(c["dkd"], [-51, -35, -18, 0, 19, 39, 60])


# ----------------------------------------------------------------------------- simpful


def simpful_system(w: np.ndarray) -> sf.FuzzySystem:
    """The same controller built in simpful: shouldered inputs, zero-order Sugeno outputs."""
    c = {k: [float(v) for v in vals] for k, vals in term_centres(w).items()}
    fs = sf.FuzzySystem(show_banner=False, verbose=False)
    for var in ("e", "de"):
        q = c[var]
        sets = [sf.TrapezoidFuzzySet(-np.inf, -np.inf, q[0], q[1], term="NB")]
        sets += [
            sf.TriangleFuzzySet(q[k - 1], q[k], q[k + 1], term=TERMS_7[k]) for k in range(1, 6)
        ]
        sets.append(sf.TrapezoidFuzzySet(q[5], q[6], np.inf, np.inf, term="PB"))
        fs.add_linguistic_variable(var, sf.LinguisticVariable(sets))
    for k, t in enumerate(TERMS_C):
        fs.set_crisp_output_value(f"P_{t}", c["dkp"][k])
    for k, t in enumerate(TERMS_7):
        fs.set_crisp_output_value(f"D_{t}", c["dkd"][k])
    rules = []
    for i, te in enumerate(TERMS_7):
        for j, tde in enumerate(TERMS_7):
            ante = f"IF (e IS {te}) AND (de IS {tde})"
            rules.append(f"{ante} THEN (dkp IS P_{TERMS_C[KP_RULES[i, j]]})")
            rules.append(f"{ante} THEN (dkd IS D_{TERMS_7[KD_RULES[i, j]]})")
    fs.add_rules(rules)
    return fs


@pytest.mark.parametrize("seed", [None, 1, 2])
def test_agrees_with_simpful(seed):
    """simpful's AND is min and its Sugeno output is Σ w h / Σ w over the rules of each output:
    the same function, so only rounding differs (simpful multiplies by reciprocals of the
    slopes' bases, sums 49 rules one by one): measured ≤ 3e-16 on normalised outputs, times
    the output scale 1.3e4 -> ≤ 3e-12 on Δk_p. Bounds: 1e-14 and 1e-9."""
    w = DEFAULT_WIDTHS if seed is None else random_widths(np.random.default_rng(seed))
    c = term_centres(w)
    s_e, s_de = fz.DEFAULT_INPUT_SCALE

    def axis(q):  # inside and outside the universe, and every vertex
        return np.r_[np.linspace(-0.45, 0.45, 9), q, q[0] - 0.1, q[-1] + 0.1]

    e_n, de_n = (a.ravel() for a in np.meshgrid(axis(c["e"]), axis(c["de"])))
    fs = simpful_system(w)
    ref = np.empty((e_n.size, 2))
    for k, (x, y) in enumerate(zip(e_n, de_n, strict=True)):
        fs.set_variable("e", x)
        fs.set_variable("de", y)
        out = fs.Sugeno_inference(["dkp", "dkd"])
        ref[k] = out["dkp"], out["dkd"]
    y_p, y_d = fuzzy_infer(e_n, de_n, w)
    assert np.abs(y_p - ref[:, 0]).max() <= 1e-14
    assert np.abs(y_d - ref[:, 1]).max() <= 1e-14
    g = fuzzy_gains(e_n / s_e, de_n / s_de, w)
    kp_ref = np.clip(ref[:, 0] * 4000 / 0.3, -4000, 4000)
    kd_ref = np.clip(ref[:, 1] * 40 / 0.3, -40, 40)
    assert np.abs(g.dkp - kp_ref).max() <= 1e-9
    assert np.abs(g.dkd - kd_ref).max() <= 1e-9


# ----------------------------------------------------------------------------- numpy == casadi


# Same operations in another order (CasADi's VM vs numpy's BLAS sums): a few ulp, i.e.
# ~1e-15 relative; gains reach 4000, so the bound is relative (1e-12) with a 1e-12 floor.
CLOSE = {"rtol": 1e-12, "atol": 1e-12}


@pytest.fixture(scope="module")
def sx_one_joint():
    e, de, w = ca.SX.sym("e"), ca.SX.sym("de"), ca.SX.sym("w", fz.N_WIDTHS)
    g = casadi_fuzzy_gains(e, de, w)
    return ca.Function("f", [e, de, w], [g.dkp, g.dkd])


def test_numpy_equals_casadi_sx_random_inputs_and_widths(sx_one_joint):
    rng = np.random.default_rng(7)
    fmap = sx_one_joint.map(400)
    for _ in range(5):
        w = random_widths(rng)
        e, de = rng.normal(0, 0.2, 400), rng.normal(0, 20, 400)
        kp_c, kd_c = (np.asarray(v).ravel() for v in fmap(e, de, w))
        g = fuzzy_gains(e, de, w)
        np.testing.assert_allclose(g.dkp, kp_c, **CLOSE)
        np.testing.assert_allclose(g.dkd, kd_c, **CLOSE)


def test_normalised_outputs_numpy_equal_casadi():
    e, de, w = ca.SX.sym("e"), ca.SX.sym("de"), ca.SX.sym("w", fz.N_WIDTHS)
    f = ca.Function("f", [e, de, w], list(fuzzy_infer(e, de, w, ops=fz.CASADI_OPS))).map(300)
    rng = np.random.default_rng(8)
    for _ in range(5):
        wv, x, y = random_widths(rng), rng.uniform(-1, 1, 300), rng.uniform(-1, 1, 300)
        got = np.asarray(ca.vertcat(*f(x, y, wv)))
        np.testing.assert_allclose(got, np.stack(fuzzy_infer(x, y, wv)), rtol=0, atol=1e-15)


def test_generic_function_with_casadi_ops_equals_numpy():
    e, de, w = ca.SX.sym("e"), ca.SX.sym("de"), ca.SX.sym("w", fz.N_WIDTHS)
    f = ca.Function("f", [e, de, w], list(fuzzy_gains(e, de, w, ops=fz.CASADI_OPS)))
    wv = random_widths(np.random.default_rng(3))
    for x, y in [(0.01, -3.0), (-0.15, 12.0), (0.5, 50.0)]:
        got = [float(v) for v in f(x, y, wv)]
        np.testing.assert_allclose(got, fuzzy_gains(x, y, wv), **CLOSE)


@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_tuner_casadi_function_equals_gains_per_controller_widths(sym):
    rng = np.random.default_rng(11)
    w42 = np.r_[random_widths(rng), random_widths(rng)]
    scales = ((1.5, 0.015), (2.0, 0.01))
    tuner = FuzzyTuner(widths=w42, input_scale=scales)
    f = tuner.casadi_function(sym=sym)
    f_const = FuzzyTuner(widths=w42, input_scale=scales).casadi_function(symbolic_widths=False)
    for _ in range(20):
        e, de = rng.normal(0, 0.2, 4), rng.normal(0, 20, 4)
        g = tuner.gains(e, de)
        for out in (f(e, de, w42), f_const(e, de)):
            np.testing.assert_allclose(np.asarray(out[0]).ravel(), g.dkp, **CLOSE)
            np.testing.assert_allclose(np.asarray(out[1]).ravel(), g.dkd, **CLOSE)


def test_tuner_maps_joints_to_controllers():
    rng = np.random.default_rng(5)
    w0, w1 = random_widths(rng), random_widths(rng)
    scales = ((1.5, 0.015), (2.0, 0.01))
    tuner = FuzzyTuner(widths=np.stack([w0, w1]), input_scale=scales)
    e, de = rng.normal(0, 0.2, (50, 4)), rng.normal(0, 20, (50, 4))
    g = tuner.gains(e, de)
    for j, (w, s) in enumerate([(w0, scales[0]), (w1, scales[1])] * 2):
        ref = fuzzy_gains(e[:, j], de[:, j], w, input_scale=s)
        # same maths, other array layout: BLAS may sum the 49 rules in another order
        np.testing.assert_allclose(g.dkp[:, j], ref.dkp, rtol=0, atol=1e-11)
        np.testing.assert_allclose(g.dkd[:, j], ref.dkd, rtol=0, atol=1e-13)
    single = tuner.gains(e[17], de[17])
    np.testing.assert_array_equal(single.dkp, g.dkp[17])
    np.testing.assert_array_equal(single.dkd, g.dkd[17])


# ----------------------------------------------------------------------------- properties


@SETTINGS
@given(
    w=widths_st,
    e=arrays(float, 4, elements=st.floats(-5, 5)),
    de=arrays(float, 4, elements=st.floats(-500, 500)),
)
def test_gains_stay_in_their_ranges(w, e, de):
    g = FuzzyTuner(widths=w).gains(e, de)
    assert ((g.dkp >= 0) & (g.dkp <= 4000)).all(), "C has no negative term"
    assert ((g.dkd >= -40) & (g.dkd <= 40)).all()


def test_zero_error_gives_no_change_and_saturation_at_the_universe():
    tuner = FuzzyTuner()
    g = tuner.gains(np.zeros(4), np.zeros(4))
    np.testing.assert_array_equal(g.dkp, 0.0)
    np.testing.assert_array_equal(g.dkd, 0.0)
    inside = tuner.gains(np.full(4, 0.2), np.full(4, -20.0))
    beyond = tuner.gains(np.full(4, 3.0), np.full(4, -1e4))
    np.testing.assert_array_equal(inside.dkp, beyond.dkp)
    np.testing.assert_array_equal(inside.dkd, beyond.dkd)
    np.testing.assert_allclose(inside.dkp, 4000.0)  # rule (PB, NB) -> (PB, NB)
    np.testing.assert_allclose(inside.dkd, -40.0)


@SETTINGS
@given(w=widths_st, de=norm_x, a=st.floats(0, 2), b=st.floats(0, 2))
def test_dkp_nondecreasing_in_abs_e(w, de, a, b):
    lo, hi = min(a, b), max(a, b)
    yp = fuzzy_infer(np.array([lo, hi, -lo, -hi]), np.full(4, de), w)[0]
    assert yp[1] >= yp[0] - 1e-15 and yp[3] >= yp[2] - 1e-15


@SETTINGS
@given(w=widths_st, e=st.floats(0, 2), a=norm_x, b=norm_x)
def test_dkd_monotone_in_de_away_from_the_z_row(w, e, a, b):
    """Rows PS..PB run NB->PB across ė, rows NB..Z run PB->NB."""
    lo, hi = min(a, b), max(a, b)
    q_ps = term_centres(w)["e"][4]
    e_pos, e_neg = q_ps + e, -e
    yd = fuzzy_infer(np.array([e_pos, e_pos, e_neg, e_neg]), np.array([lo, hi, lo, hi]), w)[1]
    assert yd[1] >= yd[0] - 1e-15, "nondecreasing in ė for e >= q_PS"
    assert yd[3] <= yd[2] + 1e-15, "nonincreasing in ė for e <= 0"


def test_point_symmetry_of_the_outputs_at_symmetric_widths():
    x = np.linspace(-0.4, 0.4, 41)
    e_n, de_n = (a.ravel() for a in np.meshgrid(x, x))
    y_p, y_d = fuzzy_infer(e_n, de_n)
    m_p, m_d = fuzzy_infer(-e_n, -de_n)
    np.testing.assert_allclose(m_p, y_p, atol=1e-15)  # Δk_p even
    outside_z = np.abs(e_n) >= 0.1 - 1e-12  # only rows != Z fire
    np.testing.assert_allclose(m_d[outside_z], y_d[outside_z], atol=1e-15)
    at_z = np.abs(e_n) < 1e-12  # only the (antisymmetric) Z row fires
    np.testing.assert_allclose(m_d[at_z], -y_d[at_z], atol=1e-15)


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(("index", "value"), [(0, 0.0), (7, -0.1), (14, np.nan), (20, np.inf)])
def test_bad_widths_name_index_and_value(index, value):
    w = DEFAULT_WIDTHS.copy()
    w[index] = value
    for call in (
        lambda: fuzzy_gains(0.1, 0.1, w),
        lambda: FuzzyTuner(widths=w),
        lambda: casadi_fuzzy_gains(ca.SX.sym("e"), ca.SX.sym("de"), w),
    ):
        with pytest.raises(ParameterError) as exc:
            call()
        assert exc.value.field == f"widths[{index}]"
        assert repr(float(value)) in str(exc.value)


def test_bad_widths_of_the_second_controller_are_located():
    w = np.r_[DEFAULT_WIDTHS, DEFAULT_WIDTHS]
    w[23] = -1.0
    with pytest.raises(ParameterError, match=r"widths\[23\].*controller 1, L3 "):
        FuzzyTuner(widths=w)


@pytest.mark.parametrize("n", [0, 20, 22, 63])
def test_wrong_number_of_widths(n):
    with pytest.raises(ParameterError, match=rf"got \({n},\)"):
        fuzzy_gains(0.1, 0.1, np.full(n, 0.1))
    with pytest.raises(ParameterError, match="widths"):
        FuzzyTuner(widths=np.full(n, 0.1))
    with pytest.raises(ParameterError, match="widths"):
        FuzzyTuner().casadi_gains(ca.SX.sym("e", 4), ca.SX.sym("de", 4), ca.SX.sym("w", n))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_inputs_are_rejected(bad):
    e, de = np.zeros((3, 4)), np.zeros((3, 4))
    e[2, 1] = bad
    with pytest.raises(FuzzyInputError) as exc:
        FuzzyTuner().gains(e, de)
    assert exc.value.name == "e" and exc.value.index == (2, 1)
    with pytest.raises(FuzzyInputError, match="'de'"):
        fuzzy_gains(np.zeros(3), np.array([0.0, bad, 0.0]))


@pytest.mark.parametrize(
    ("e_shape", "de_shape"), [((3,), (3,)), ((4,), (5,)), ((2, 4), (4,)), ((2, 2, 4), (2, 2, 4))]
)
def test_wrong_shapes_are_rejected(e_shape, de_shape):
    with pytest.raises(FuzzyInputError):
        FuzzyTuner().gains(np.zeros(e_shape), np.zeros(de_shape))


def test_mismatched_shapes_and_casadi_vectors_are_rejected():
    with pytest.raises(FuzzyInputError, match="differs"):
        fuzzy_gains(np.zeros(3), np.zeros(4))
    with pytest.raises(FuzzyInputError, match="scalars"):
        fuzzy_gains(ca.SX.sym("e", 2), ca.SX.sym("de", 2), ops=fz.CASADI_OPS)
    with pytest.raises(FuzzyInputError, match="vector of 4"):
        FuzzyTuner().casadi_gains(ca.SX.sym("e", 3), ca.SX.sym("de", 3))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"input_scale": ((1.5, 0.015), (0.0, 0.015))}, "input_scale[1][0]"),
        ({"joint_controller": (0, 1, 2, 1)}, "joint_controller[2]"),
        ({"kp_range": -1.0}, "kp_range"),
        ({"output_scale": (1.0, np.nan)}, "output_scale"),
    ],
)
def test_bad_tuner_configuration(kwargs, field):
    with pytest.raises(ParameterError) as exc:
        FuzzyTuner(**kwargs)
    assert exc.value.field == field
