"""Generality: two closed chains that are not the robot go through the same generator and
the same reduction, and match numeric Pinocchio's ``constraintDynamics``.

* A planar four-bar (crank–coupler–rocker, revolutes about y, one 3-D point closure whose
  out-of-plane row is identically zero: redundant rows).
* A 3-DoF Delta (three actuated arms, each with a parallelogram of two rods on universal
  joints, a free-floating platform with a quaternion: nq = nv + 1).

Both are written below as URDF text plus closure pairs; their closed configurations are
assembled analytically (circle and sphere intersections) and checked to close to 1e-12 m.
The oracle: numeric Pinocchio, S from the numeric closure Jacobian (LOCAL rows) and
``constraintDynamics`` (proximal accuracy 1e-14; μ = 1e-12 regularises the four-bar's zero
row). Tolerance 1e-10 relative: the two solve the same linear systems in different ways
(symbolic Gram–Schmidt elimination against Pinocchio's proximal Cholesky), round-off times
the condition number of the constrained system (~10³ here).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from par4_pino.complete.constraints import LoopClosures
from par4_pino.complete.generator import tree_functions
from par4_pino.complete.model import universal_joint_angles
from par4_pino.complete.reduction import ClosedChain, PassiveSolver

pytestmark = pytest.mark.usefixtures("tree_generator")

RTOL = 1e-10  # see module docstring


# ----------------------------------------------------------------------------- URDF text
def _v(xs) -> str:
    return " ".join(repr(float(x) + 0.0) for x in xs)


def _link(name: str, mass: float = 0.0, com=(0, 0, 0), inertia=(0, 0, 0)) -> str:
    if mass == 0.0:
        return f'<link name="{name}"/>'
    ixx, iyy, izz = inertia
    return (
        f'<link name="{name}"><inertial><origin xyz="{_v(com)}" rpy="0 0 0"/>'
        f'<mass value="{mass!r}"/><inertia ixx="{ixx!r}" ixy="0" ixz="0" iyy="{iyy!r}" '
        f'iyz="0" izz="{izz!r}"/></inertial></link>'
    )


def _joint(name, kind, parent, child, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=None) -> str:
    ax = f'<axis xyz="{_v(axis)}"/>' if axis is not None else ""
    lim = (
        '<limit lower="-10" upper="10" effort="100" velocity="100"/>' if kind == "revolute" else ""
    )
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>{ax}{lim}</joint>'
    )


def _rod(mass: float, length: float) -> tuple:
    """(mass, com, inertia) of a slender rod along x, with a little axial inertia."""
    tr = mass * length**2 / 12
    return mass, (length / 2, 0, 0), (1e-3 * tr, tr, tr)


# four-bar: ground d (rocker pivot at (d, 0, 0)), crank a, coupler c, rocker r (Grashof:
# a + c <= r + d, so the crank turns fully)
A_, C_, R_, D_ = 0.1, 0.3, 0.2, 0.25


def fourbar_urdf() -> str:
    y = (0, 1, 0)
    parts = [
        _link("base"),
        _link("crank", *_rod(0.3, A_)),
        _link("coupler", *_rod(0.5, C_)),
        _link("rocker", *_rod(0.4, R_)),
        _link("coupler_tip"),
        _link("rocker_tip"),
        _joint("theta", "revolute", "base", "crank", axis=y),
        _joint("beta", "revolute", "crank", "coupler", xyz=(A_, 0, 0), axis=y),
        _joint("gamma", "revolute", "base", "rocker", xyz=(D_, 0, 0), axis=y),
        _joint("coupler_tip_fixed", "fixed", "coupler", "coupler_tip", xyz=(C_, 0, 0)),
        _joint("rocker_tip_fixed", "fixed", "rocker", "rocker_tip", xyz=(R_, 0, 0)),
    ]
    return '<?xml version="1.0"?><robot name="fourbar">' + "".join(parts) + "</robot>"


FOURBAR_PAIRS = (("coupler_tip", "rocker_tip"),)


def fourbar_configuration(model: pin.Model, theta: float) -> np.ndarray:
    """(θ, β, γ) closing the loop (one assembly branch), as a configuration vector."""

    def ang(w):  # angle of a rotation about +y carrying e_x onto w (x-z plane)
        return math.atan2(-w[1], w[0])

    a = A_ * np.array([math.cos(theta), -math.sin(theta)])  # (x, z)
    d = np.array([D_, 0.0])
    e = d - a
    dist = float(np.linalg.norm(e))
    e /= dist
    along = (C_**2 - R_**2 + dist**2) / (2 * dist)
    p = a + along * e + math.sqrt(C_**2 - along**2) * np.array([-e[1], e[0]])
    q = np.zeros(model.nq)
    for name, value in (("theta", theta), ("beta", ang(p - a) - theta), ("gamma", ang(p - d))):
        q[model.idx_qs[model.getJointId(name)]] = value
    return q


# Delta: base radius, platform radius, arm b, rods l, rod spacing w (parallelograms)
RB, RP, BD, LD, WD = 0.20, 0.05, 0.20, 0.45, 0.06
PSI = (0.0, 2 * math.pi / 3, 4 * math.pi / 3)


def _delta_frame(psi: float) -> np.ndarray:
    """R_i = R_z(ψ) R_x(−π/2): x radial, z = u tangent (the arm's axis), y down."""
    c, s = math.cos(psi), math.sin(psi)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    Rx = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
    return Rz @ Rx


def delta_urdf() -> str:
    parts = [_link("base")]
    for i, psi in enumerate(PSI, start=1):
        a = RB * np.array([math.cos(psi), math.sin(psi), 0.0])
        parts += [
            _link(f"mount{i}"),
            _joint(f"mount{i}_fixed", "fixed", "base", f"mount{i}", a, (-math.pi / 2, 0, psi)),
            _link(f"arm{i}", *_rod(0.3, BD)),
            _joint(f"theta{i}", "revolute", f"mount{i}", f"arm{i}", axis=(0, 0, 1)),
        ]
        for s, sign in (("plus", 1), ("minus", -1)):
            parts += [
                _link(f"cross{i}_{s}"),
                _joint(
                    f"u1_{i}_{s}",
                    "revolute",
                    f"arm{i}",
                    f"cross{i}_{s}",
                    (BD, 0, sign * WD / 2),
                    axis=(0, 0, 1),
                ),
                _link(f"rod{i}_{s}", *_rod(0.05, LD)),
                _joint(f"u2_{i}_{s}", "revolute", f"cross{i}_{s}", f"rod{i}_{s}", axis=(0, 1, 0)),
                _link(f"rod{i}_{s}_end"),
                _joint(
                    f"rod{i}_{s}_end_fixed", "fixed", f"rod{i}_{s}", f"rod{i}_{s}_end", (LD, 0, 0)
                ),
            ]
    parts += [
        _link("platform", 0.4, (0, 0, 0), (0.4 * RP**2 / 4, 0.4 * RP**2 / 4, 0.4 * RP**2 / 2)),
        _joint("platform_free", "floating", "base", "platform"),
    ]
    for i, psi in enumerate(PSI, start=1):
        u = np.array([-math.sin(psi), math.cos(psi), 0.0])
        c = RP * np.array([math.cos(psi), math.sin(psi), 0.0])
        for s, sign in (("plus", 1), ("minus", -1)):
            parts += [
                _link(f"C{i}_{s}"),
                _joint(f"C{i}_{s}_fixed", "fixed", "platform", f"C{i}_{s}", c + sign * WD / 2 * u),
            ]
    return '<?xml version="1.0"?><robot name="delta3">' + "".join(parts) + "</robot>"


DELTA_PAIRS = tuple((f"rod{i}_{s}_end", f"C{i}_{s}") for i in (1, 2, 3) for s in ("plus", "minus"))


def delta_configuration(model: pin.Model, p: np.ndarray) -> np.ndarray:
    """The closed configuration with the platform's centre at p (elbow-out arms)."""
    q = pin.neutral(model)
    ff = model.idx_qs[model.getJointId("platform_free")]
    q[ff : ff + 3] = p  # identity orientation (neutral quaternion)
    for i, psi in enumerate(PSI, start=1):
        R = _delta_frame(psi)
        a = RB * np.array([math.cos(psi), math.sin(psi), 0.0])
        c = p + RP * np.array([math.cos(psi), math.sin(psi), 0.0])
        d = R.T @ (c - a)
        K = (d @ d + BD**2 - LD**2) / (2 * BD)
        rho = math.hypot(d[0], d[1])
        best = None
        for sign in (1, -1):  # θ = atan2(d_y, d_x) ± acos(K/ρ): the elbow farther out
            th = math.atan2(d[1], d[0]) + sign * math.acos(K / rho)
            b = a + R @ (BD * np.array([math.cos(th), math.sin(th), 0.0]))
            if best is None or math.hypot(b[0], b[1]) > best[1]:
                best = (th, math.hypot(b[0], b[1]), b)
        th, _, b = best
        n = R.T @ (c - b) / LD
        a1, a2 = universal_joint_angles(n, math.cos(th), math.sin(th), math.atan2, math.asin)
        q[model.idx_qs[model.getJointId(f"theta{i}")]] = th
        for s in ("plus", "minus"):
            q[model.idx_qs[model.getJointId(f"u1_{i}_{s}")]] = a1
            q[model.idx_qs[model.getJointId(f"u2_{i}_{s}")]] = a2
    return q


# ----------------------------------------------------------------------------- fixtures
class Chain:
    """One test chain: model, closures, actuated indices, generated reduction, sampler."""

    def __init__(self, urdf: str, pairs, actuated_joints, configurations):
        self.model = pin.buildModelFromXML(urdf)
        self.pairs = pairs
        self.actuated = [self.model.idx_vs[self.model.getJointId(j)] for j in actuated_joints]
        self.passive = [i for i in range(self.model.nv) if i not in self.actuated]
        self.configurations = configurations
        self.tree = tree_functions(self.model, [f for pair in pairs for f in pair])
        self.chain = ClosedChain(self.tree, pairs, self.actuated)
        m = len(self.actuated)
        q, dth = ca.SX.sym("q", self.model.nq), ca.SX.sym("dtheta", m)
        ddth, tau = ca.SX.sym("ddtheta", m), ca.SX.sym("tau", m)
        red = self.chain.reduce(q, dth)
        self.S = ca.Function("S", [q], [red.S])
        self.a = ca.Function("a", [q, dth, ddth], [red.acceleration(ddth)])
        self.fd = ca.Function("fd", [q, dth, tau], [red.forward_dynamics(tau)])
        self.id = ca.Function("id", [q, dth, ddth], [red.inverse_dynamics(ddth)])
        self.M = ca.Function("M", [q], [red.mass_matrix])
        self.closures = LoopClosures(self.model, pairs)
        self.data = self.model.createData()
        self.closures.init(self.data)


@pytest.fixture(scope="module")
def fourbar():
    rng = np.random.default_rng(0)
    return Chain(
        fourbar_urdf(),
        FOURBAR_PAIRS,
        ["theta"],
        lambda m: [fourbar_configuration(m, t) for t in rng.uniform(-math.pi, math.pi, 6)],
    )


@pytest.fixture(scope="module")
def delta():
    rng = np.random.default_rng(1)
    centres = np.array([0.0, 0.0, -0.36]) + rng.uniform(-1, 1, (6, 3)) * [0.08, 0.08, 0.04]
    return Chain(
        delta_urdf(),
        DELTA_PAIRS,
        ["theta1", "theta2", "theta3"],
        lambda m: [delta_configuration(m, p) for p in centres],
    )


def _np(x) -> np.ndarray:
    a = np.array(x)
    return a.ravel() if a.ndim == 2 and 1 in a.shape else a


def rel(a, b) -> float:
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / np.abs(np.asarray(b)).max())


# ----------------------------------------------------------------------------- tests
@pytest.mark.parametrize("name", ["fourbar", "delta"])
def test_structure_of_the_elimination(name, fourbar, delta):
    ch = {"fourbar": fourbar, "delta": delta}[name]
    q = ch.configurations(ch.model)[0]
    _, K, _ = ch.chain.closure_kinematics(ca.SX(q), ca.DM.zeros(ch.model.nv))
    solver = PassiveSolver(ca.SX(K)[:, ch.passive])
    if name == "fourbar":  # both passive joints belong to the one closure: no shared system
        assert solver.shared == [] and list(solver.local) == [0]
    else:  # each rod's two universal-joint angles are local; the free-flyer (6) is shared
        ff = ch.model.idx_vs[ch.model.getJointId("platform_free")]
        assert [ch.passive[c] for c in solver.shared] == list(range(ff, ff + 6))
        assert sorted(solver.local) == list(range(6))
        assert all(len(cs) == 2 for cs in solver.local.values())


@pytest.mark.parametrize("name", ["fourbar", "delta"])
def test_tree_functions_of_other_models_equal_numeric_pinocchio(name, fourbar, delta):
    ch = {"fourbar": fourbar, "delta": delta}[name]
    m, d, tf = ch.model, ch.model.createData(), ch.tree
    rng = np.random.default_rng(2)
    for _ in range(3):
        q = pin.integrate(m, pin.neutral(m), rng.normal(size=m.nv))
        v, a = rng.normal(size=m.nv), rng.normal(size=m.nv)
        M = pin.crba(m, d, q)
        assert rel(_np(tf.mass_matrix(q)), np.triu(M) + np.triu(M, 1).T) <= 1e-12
        assert rel(_np(tf.rnea(q, v, a)), pin.rnea(m, d, q, v, a)) <= 1e-12
        pin.framesForwardKinematics(m, d, q)
        p = _np(tf.frame_kinematics(q, v)[0])
        for c, f in enumerate(tf.frames):
            np.testing.assert_allclose(p[:, c], d.oMf[m.getFrameId(f)].translation, atol=1e-12)


@pytest.mark.parametrize("name", ["fourbar", "delta"])
def test_reduced_dynamics_equals_constraint_dynamics(name, fourbar, delta):
    ch = {"fourbar": fourbar, "delta": delta}[name]
    m, d, cl = ch.model, ch.data, ch.closures
    rng = np.random.default_rng(3)
    n_act = len(ch.actuated)
    for q in ch.configurations(m):
        residual = np.abs(cl.residual(d, q)).max()
        assert residual <= 1e-12  # the analytic assembly closes the loops
        K = cl.jacobian(d, q)  # numeric, LOCAL rows
        S_num = np.zeros((m.nv, n_act))
        S_num[ch.actuated] = np.eye(n_act)
        S_num[ch.passive] = -np.linalg.lstsq(K[:, ch.passive], K[:, ch.actuated], rcond=None)[0]
        S = _np(ch.S(q)).reshape(m.nv, n_act)
        assert rel(S, S_num) <= RTOL
        dth = rng.normal(size=n_act) * 2.0
        tau = rng.normal(size=n_act) * 3.0
        v = S_num @ dth
        tau_tree = np.zeros(m.nv)
        tau_tree[ch.actuated] = tau
        a_num = cl.dynamics(d, q, v, tau_tree)
        ddth = _np(ch.fd(q, dth, tau))
        assert rel(ddth, a_num[ch.actuated]) <= RTOL
        assert rel(_np(ch.a(q, dth, ddth)), a_num) <= RTOL  # the whole tree acceleration
        assert rel(_np(ch.id(q, dth, a_num[ch.actuated])), tau) <= RTOL
        M = _np(ch.M(q)).reshape(n_act, n_act)
        assert np.all(np.linalg.eigvalsh(M) > 0)
