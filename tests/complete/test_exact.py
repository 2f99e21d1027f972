"""The exact closed-chain model (Pinocchio's algorithms on CasADi symbols) against oracles.

Oracles and tolerances (relative to the largest entry of the reference unless stated):

* Tree functions against numeric Pinocchio (``crba``, ``nonLinearEffects``,
  ``computeGeneralizedGravity``, ``rnea``, the regressor, the energies, frame placements,
  Jacobians and classical accelerations) at random (q, v, a): the same algorithm with the
  operations reordered (common-subexpression elimination, SX simplification): round-off,
  ≤ 1e-12.
* The drift γ = J̇v against central differences of J(q(t))v along q(t) = q ⊕ t v with
  h = 1e-6 s: truncation ~h² ≈ 1e-12, round-off ~ε/h ≈ 1e-10, so 1e-7.
* The lumped ExactModel against the SimplifiedModel (the paper's equations; the same physics,
  derived independently): ≤ 1e-12 (measured ~1e-15).
* The ExactModel against the numeric CompleteModel (Newton-polished assembly, ``crba``,
  ``constraintDynamics`` with proximal accuracy 1e-14): ≤ 1e-10 (measured ~1e-14).
* The two velocity maps (tangent of the analytic assembly; closures' Jacobians): two exact
  formulae, ≤ 1e-12.
* Identities: forward ∘ inverse dynamics = identity, M_red SPD, ½θ̇ᵀM_redθ̇ equals the tree's
  kinetic energy at v = Sθ̇, G_red = dV/dθ along the closed-chain manifold: ≤ 1e-12
  (≤ 1e-10 for the identity: a 4×4 solve with cond(M_red) ~ 10²).

Every test needs the generator (the session fixture ``tree_generator``: compiled at most
once per session, cached on disk) and skips only where no C++ compiler or no headers exist.
"""

from __future__ import annotations

import shutil
import subprocess
import warnings

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

import par4_pino.complete.generator as gen_mod
import par4_pino.models as models_mod
from par4_pino.codegen import (
    CodegenError,
    CodegenWarning,
    ToolchainUnavailableError,
    export_c_library,
)
from par4_pino.complete import CompleteModel
from par4_pino.complete.exact import ExactModel, NumericModel
from par4_pino.complete.generator import TREE_FUNCTIONS, tree_functions
from par4_pino.params import load_robot
from par4_pino.robot import CompiledModel, Robot
from par4_pino.simplified import SimplifiedModel
from tests.conftest import workspace_sample

pytestmark = pytest.mark.usefixtures("tree_generator")

INTERFACE = (
    "mass_matrix",
    "coriolis_dtheta",
    "gravity",
    "potential",
    "inverse_dynamics",
    "forward_dynamics",
    "model_terms",
    "plant_step",
)


@pytest.fixture(scope="module")
def params():
    return load_robot()


@pytest.fixture(scope="module")
def exact(params):
    return ExactModel(params)


@pytest.fixture(scope="module")
def exact_closures(params):
    return ExactModel(params, velocity_map="closures")


@pytest.fixture(scope="module")
def exact_lumped(params):
    return ExactModel(params, lumped=True)


@pytest.fixture(scope="module")
def dynamics(robot):
    """The robot's compiled exact model (numpy in and out, a known (χ, θ))."""
    return robot.model("complete")


@pytest.fixture(scope="module")
def cycle(robot):
    return robot.trajectory()


def _np(x) -> np.ndarray:
    """A CasADi result (DM, or SX without symbols) as a numpy array, columns flattened."""
    a = np.array(ca.evalf(x) if isinstance(x, ca.SX) else x)
    return a.ravel() if a.ndim == 2 and 1 in a.shape else a


def rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.abs(a - b).max() / np.abs(b).max())


def states(robot, cycle, n: int, seed: int):
    """n states (χ, θ, θ̇, θ̈): half random reachable poses (IK of a seeded box), half joint
    angles near the paper's cycle (perturbed by ~0.03 rad, χ from the compiled FK)."""
    rng = np.random.default_rng(seed)
    chi_w, th_w = workspace_sample(robot, n - n // 2, seed=seed)
    k = rng.integers(0, len(cycle.t), n // 2)
    th_c = cycle.theta[k] + rng.normal(scale=0.03, size=(n // 2, 4))
    chi_c = robot.forward_kinematics(th_c, guess=cycle.chi[k])
    chi, th = np.vstack([chi_w, chi_c]), np.vstack([th_w, th_c])
    return chi, th, rng.normal(size=(n, 4)) * 4.0, rng.normal(size=(n, 4)) * 100.0


# ----------------------------------------------------------------------------- tree functions


def _random_tree_state(model: pin.Model, rng):
    q = pin.integrate(model, pin.neutral(model), rng.normal(size=model.nv))
    return q, rng.normal(size=model.nv), rng.normal(size=model.nv)


@pytest.mark.parametrize("which", ["complete", "lumped"])
def test_tree_functions_equal_numeric_pinocchio(exact, exact_lumped, which):
    em = exact if which == "complete" else exact_lumped
    m, tf = em.complete.model, em.tree
    d = m.createData()
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, v, a = _random_tree_state(m, rng)
        M = pin.crba(m, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        assert rel(_np(tf.mass_matrix(q)), M) <= 1e-12
        assert rel(_np(tf.bias(q, v)), pin.nonLinearEffects(m, d, q, v)) <= 1e-12
        assert rel(_np(tf.gravity(q)), pin.computeGeneralizedGravity(m, d, q)) <= 1e-12
        assert rel(_np(tf.rnea(q, v, a)), pin.rnea(m, d, q, v, a)) <= 1e-12
        Y = pin.computeJointTorqueRegressor(m, d, q, v, a)
        assert rel(_np(tf.regressor(q, v, a)), Y) <= 1e-12
        T, V = (float(x) for x in tf.energy(q, v))
        assert T == pytest.approx(pin.computeKineticEnergy(m, d, q, v), rel=1e-12)
        assert V == pytest.approx(pin.computePotentialEnergy(m, d, q), rel=1e-12)
        p, J, gam = (_np(x) for x in tf.frame_kinematics(q, v))
        pin.forwardKinematics(m, d, q, v, np.zeros(m.nv))
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        for c, name in enumerate(tf.frames):
            fid = m.getFrameId(name)
            np.testing.assert_allclose(p[:, c], d.oMf[fid].translation, rtol=0, atol=1e-12)
            Jn = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            np.testing.assert_allclose(J[3 * c : 3 * c + 3], Jn, rtol=0, atol=1e-12)
            acc = pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED).linear
            np.testing.assert_allclose(gam[:, c], acc, rtol=0, atol=1e-12 * np.abs(v).max() ** 2)


def test_regressor_times_inertial_parameters_is_rnea(exact):
    """Y(q, v, a) π = rnea(q, v, a) with π the bodies' dynamic parameters (the use another
    issue has for the regressor)."""
    m, tf = exact.complete.model, exact.tree
    pi = np.concatenate([m.inertias[j].toDynamicParameters() for j in range(1, m.njoints)])
    rng = np.random.default_rng(2)
    q, v, a = _random_tree_state(m, rng)
    assert rel(_np(tf.regressor(q, v, a)) @ pi, _np(tf.rnea(q, v, a))) <= 1e-12


def test_frame_drift_is_the_derivative_of_the_frame_velocity(exact):
    m, tf = exact.complete.model, exact.tree
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(3):
        q, v, _ = _random_tree_state(m, rng)
        _, J, gam = (_np(x) for x in tf.frame_kinematics(q, v))
        Jp = _np(tf.frame_kinematics(pin.integrate(m, q, h * v), v)[1])
        Jm = _np(tf.frame_kinematics(pin.integrate(m, q, -h * v), v)[1])
        fd = (Jp - Jm) @ v / (2 * h)
        np.testing.assert_allclose(gam.T.ravel(), fd, rtol=0, atol=1e-7 * np.abs(fd).max())
        pp = _np(tf.frame_kinematics(pin.integrate(m, q, h * v), v)[0])
        pm = _np(tf.frame_kinematics(pin.integrate(m, q, -h * v), v)[0])
        dp = ((pp - pm) / (2 * h)).T.ravel()
        np.testing.assert_allclose(J @ v, dp, rtol=0, atol=1e-7 * np.abs(dp).max())


def test_tree_functions_are_cached_per_model_and_frames(exact, exact_lumped, monkeypatch):
    """A second request is a cache hit (the generator does not run again); another model
    (the lumped variant) is another artefact of the same generator (no new C++ build)."""
    m = exact.complete.model
    frames = list(exact.tree.frames)

    def no_run(*args, **kwargs):
        raise AssertionError("the generator must not run on a cache hit")

    monkeypatch.setattr(gen_mod, "run_compiler", no_run)
    again = tree_functions(m, frames)
    assert again.key == exact.tree.key and again.path == exact.tree.path
    assert exact_lumped.tree.key != exact.tree.key
    assert exact_lumped.tree.meta["generator_key"] == exact.tree.meta["generator_key"]
    assert sorted(again.functions) == sorted(TREE_FUNCTIONS)
    assert again.meta["n_instructions"]["tree_rnea"] == again.rnea.n_instructions()
    with pytest.raises(KeyError, match="no_such_frame"):
        tree_functions(m, ["no_such_frame"])


def test_generator_sidecar_records_its_build(tree_generator):
    meta = tree_generator.meta
    assert meta["compile_seconds"] > 0 and meta["compile_max_rss_mb"] > 0
    assert f"pinocchio {pin.__version__}" in meta["key_parts"]
    assert f"casadi {ca.__version__}" in meta["key_parts"]
    assert tree_generator.path.is_file()


# ----------------------------------------------------------------------------- the robot


def test_symbolic_configuration_is_the_numeric_assembly(exact, robot, cycle):
    """q(χ, θ) in CasADi equals CompleteModel's numpy assembly, and it closes every loop."""
    chi, th, _, _ = states(robot, cycle, 8, seed=4)
    chain = exact.chain
    for x, t in zip(chi, th):
        q = _np(exact.configuration(x, t))
        np.testing.assert_allclose(q, exact.complete._configuration(x, t), rtol=0, atol=1e-15)
        r = _np(chain.closure_kinematics(ca.DM(q), ca.DM.zeros(28))[0])
        assert np.abs(r).max() <= 1e-13  # metres; rods are ~0.4 m long


def test_velocity_maps_agree(exact, exact_closures, robot, cycle):
    """S and s from the assembly's tangent equal S and s from the closures; K S = 0."""
    chi, th, dth, _ = states(robot, cycle, 8, seed=5)
    for x, t, dt in zip(chi, th, dth):
        red_a = exact.reduced(ca.DM(x), ca.DM(t), ca.DM(dt))
        red_c = exact_closures.reduced(ca.DM(x), ca.DM(t), ca.DM(dt))
        Sa, Sc = _np(red_a.S), _np(red_c.S)
        assert rel(Sa, Sc) <= 1e-12
        assert rel(_np(red_a.s), _np(red_c.s)) <= 1e-12
        K = _np(exact.chain.closure_kinematics(red_a.q, ca.DM.zeros(28))[1])
        assert np.abs(K @ Sa).max() <= 1e-12 * np.abs(K).max() * np.abs(Sa).max()


def test_functions_have_the_simplified_models_interface(exact, params):
    ours, theirs = exact.functions(), SimplifiedModel(params).functions()
    assert set(INTERFACE) <= set(ours)
    for name in INTERFACE:
        f, g = ours[name], theirs[name]
        assert f.name() == g.name() == name
        assert f.name_in() == g.name_in() and f.name_out() == g.name_out(), name
        for i in range(f.n_in()):
            assert f.size_in(i) == g.size_in(i), (name, f.name_in(i))
        for i in range(f.n_out()):
            assert f.size_out(i) == g.size_out(i), (name, f.name_out(i))


def test_lumped_exact_model_is_the_simplified_model(exact_lumped, robot, cycle, params):
    """From the lumped URDF, Pinocchio's closed chain is the paper's simplified model."""
    ours, theirs = exact_lumped.functions(), SimplifiedModel(params).functions()
    chi, th, dth, ddth = states(robot, cycle, 16, seed=6)
    worst = 0.0
    potentials = []
    for x, t, dt, ddt in zip(chi, th, dth, ddth):
        for name, args in (
            ("mass_matrix", (x, t)),
            ("coriolis_dtheta", (x, t, dt)),
            ("gravity", (x, t)),
            ("inverse_dynamics", (x, t, dt, ddt)),
            ("forward_dynamics", (x, t, dt, ddt)),  # ddt used as a torque
        ):
            worst = max(worst, rel(_np(ours[name](*args)), _np(theirs[name](*args))))
        for a, b in zip(ours["model_terms"](x, t, dt), theirs["model_terms"](x, t, dt)):
            worst = max(worst, rel(_np(a), _np(b)))
        potentials.append(float(ours["potential"](x, t)) - float(theirs["potential"](x, t)))
    assert worst <= 1e-12
    # the potentials differ by a constant only (the heights of A_i, c_i and the shaft's centre)
    assert np.ptp(potentials) <= 1e-12 * abs(float(theirs["potential"](chi[0], th[0])))


@pytest.mark.parametrize("velocity_map", ["assembly", "closures"])
def test_exact_model_equals_numeric_complete_model(
    exact, exact_closures, velocity_map, robot, cycle, params
):
    em = exact if velocity_map == "assembly" else exact_closures
    fid = em.functions()["inverse_dynamics"]
    cm = CompleteModel(params)
    chi, th, dth, ddth = states(robot, cycle, 12, seed=7)
    ref = cm.inverse_dynamics(th, dth, ddth, chi=chi)
    got = np.array([_np(fid(*s)) for s in zip(chi, th, dth, ddth)])
    assert rel(got, ref) <= 1e-10
    for k in range(3):  # and the reduced terms
        asm = cm.assemble(th[k], dtheta=dth[k], chi=chi[k])
        M, h = cm.reduced_dynamics(asm)
        F = em.functions()
        assert rel(_np(F["mass_matrix"](chi[k], th[k])), M) <= 1e-10
        hh = _np(F["coriolis_dtheta"](chi[k], th[k], dth[k])) + _np(F["gravity"](chi[k], th[k]))
        assert rel(hh, h) <= 1e-10


def test_compiled_exact_dynamics_equals_numeric_along_the_cycle(dynamics, cycle, params, robot):
    """Along the paper's cycle (every 10th of 5001 samples against the numeric model), and
    as the robot's exact feedforward."""
    assert isinstance(dynamics, CompiledModel) and dynamics.library.compiled
    tr = cycle
    tau = dynamics.inverse_dynamics(tr.theta, tr.dtheta, tr.ddtheta, chi=tr.chi)
    np.testing.assert_array_equal(robot.feedforward(tr, model="complete"), tau)
    k = np.arange(0, len(tr.t), 10)
    ref = CompleteModel(params).inverse_dynamics(
        tr.theta[k], tr.dtheta[k], tr.ddtheta[k], chi=tr.chi[k]
    )
    assert rel(tau[k], ref) <= 1e-10
    # the pose from the robot's forward kinematics changes nothing beyond its tolerance
    chi = robot.forward_kinematics(tr.theta[k])
    again = dynamics.inverse_dynamics(tr.theta[k], tr.dtheta[k], tr.ddtheta[k], chi=chi)
    assert rel(again, tau[k]) <= 1e-10


def test_forward_dynamics_inverts_inverse_dynamics(dynamics, cycle, robot):
    tr = cycle
    tau = dynamics.inverse_dynamics(tr.theta, tr.dtheta, tr.ddtheta, chi=tr.chi)
    ddth = dynamics.forward_dynamics(tr.theta, tr.dtheta, tau, chi=tr.chi)
    assert rel(ddth, tr.ddtheta) <= 1e-10
    chi, th, dth, ddth = states(robot, tr, 20, seed=8)
    tau = dynamics.inverse_dynamics(th, dth, ddth, chi=chi)
    assert rel(dynamics.forward_dynamics(th, dth, tau, chi=chi), ddth) <= 1e-10


def test_mass_matrix_spd_and_kinetic_energy(exact, dynamics, robot, cycle):
    chi, th, dth, _ = states(robot, cycle, 20, seed=9)
    M = dynamics.mass_matrix(th, chi=chi)
    np.testing.assert_array_equal(M, np.swapaxes(M, 1, 2))
    assert np.all(np.linalg.eigvalsh(M) > 0)
    for k in range(5):
        red = exact.reduced(ca.DM(chi[k]), ca.DM(th[k]), ca.DM(dth[k]))
        T = float(ca.evalf(red.kinetic_energy()))
        assert 0.5 * dth[k] @ M[k] @ dth[k] == pytest.approx(T, rel=1e-12)


def test_gravity_is_the_gradient_of_the_potential(exact, robot, cycle):
    """G_red = dV/dθ along the manifold: ∂V/∂θ + ∂V/∂χ J with χ̇ = Jθ̇ (eq 5)."""
    x, t = exact.chi, exact.theta
    V = exact.potential(t, chi=x)
    dV = ca.jacobian(V, t) + ca.jacobian(V, x) @ exact.kin.jacobian(x, t)
    grad = ca.Function("dV", [x, t], [dV.T])
    G = exact.functions()["gravity"]
    chi, th, _, _ = states(robot, cycle, 8, seed=10)
    for a, b in zip(chi, th):
        assert rel(_np(G(a, b)), _np(grad(a, b))) <= 1e-12


# ----------------------------------------------------------------------------- numpy entry points


def test_exact_dynamics_shapes(dynamics, cycle):
    tr = cycle
    one = dynamics.inverse_dynamics(tr.theta[7], tr.dtheta[7], tr.ddtheta[7], chi=tr.chi[7])
    assert one.shape == (4,)
    batch = dynamics.inverse_dynamics(tr.theta[:9], tr.dtheta[:9], tr.ddtheta[:9], chi=tr.chi[:9])
    assert batch.shape == (9, 4)
    np.testing.assert_array_equal(batch[7], one)
    assert dynamics.mass_matrix(tr.theta[:3], chi=tr.chi[:3]).shape == (3, 4, 4)
    assert dynamics.gravity(tr.theta[3], chi=tr.chi[3]).shape == (4,)
    M, c, g = dynamics.terms(tr.theta[:3], tr.dtheta[:3], chi=tr.chi[:3])
    assert M.shape == (3, 4, 4) and c.shape == g.shape == (3, 4)
    with pytest.raises(ValueError, match="dtheta"):
        dynamics.inverse_dynamics(tr.theta[:3], tr.dtheta[:2], tr.ddtheta[:3], chi=tr.chi[:3])


def test_compiled_equals_symbolic(dynamics, params, cycle):
    sym = Robot(params, compiled=False).model("complete")
    assert not sym.library.compiled
    tr, k = cycle, slice(0, 5001, 500)
    a = dynamics.inverse_dynamics(tr.theta[k], tr.dtheta[k], tr.ddtheta[k], chi=tr.chi[k])
    b = sym.inverse_dynamics(tr.theta[k], tr.dtheta[k], tr.ddtheta[k], chi=tr.chi[k])
    assert rel(a, b) <= 1e-12


@pytest.mark.slow
def test_exported_c_library_of_the_exact_model_builds(exact, tmp_path):
    """The `par4 codegen` path: the exact model's functions as a standalone C library."""
    out = export_c_library(exact.functions(), tmp_path / "exact", name="par4_exact")
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler to build the exported library")
    env = {"CC": cc, "CFLAGS": "-O1", "PATH": "/usr/bin:/bin"}
    subprocess.run(["sh", "build.sh"], cwd=out, env=env, check=True, capture_output=True)
    assert (out / "libpar4_exact.so").is_file()


# ----------------------------------------------------------------------------- fallback


def _reset(monkeypatch):
    monkeypatch.setattr(models_mod, "_numeric_warned", set())


def _check_numeric_fallback(params, cycle, pattern: str, cache_dir) -> None:
    """In a cold cache (a warm one loads the compiled exact model by its source key without
    generating it, see the test below) the model falls back to numeric Pinocchio."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        first = Robot(params, cache_dir=cache_dir).model("complete")
        second = Robot(params, cache_dir=cache_dir).model("lumped")
    ours = [w for w in caught if issubclass(w.category, CodegenWarning)]
    assert len(ours) == 1, [str(w.message) for w in caught]
    assert "numeric" in str(ours[0].message) and pattern in str(ours[0].message)
    assert ours[0].filename == __file__  # points at the caller
    tr, k = cycle, [0, 2500]
    ref = CompleteModel(params).inverse_dynamics(
        tr.theta[k], tr.dtheta[k], tr.ddtheta[k], chi=tr.chi[k]
    )
    assert isinstance(first, NumericModel) and isinstance(second, NumericModel)
    got = first.inverse_dynamics(tr.theta[k], tr.dtheta[k], tr.ddtheta[k], chi=tr.chi[k])
    np.testing.assert_array_equal(got, ref)
    fd = first.forward_dynamics(tr.theta[k], tr.dtheta[k], ref, chi=tr.chi[k])
    assert rel(fd, tr.ddtheta[k]) <= 1e-9  # constraintDynamics' accuracy
    assert first.mass_matrix(tr.theta[0], chi=tr.chi[0]).shape == (4, 4)
    M, c, g = first.terms(tr.theta[k], tr.dtheta[k], chi=tr.chi[k])
    np.testing.assert_allclose(M @ tr.ddtheta[k][..., None], (ref - c - g)[..., None], atol=1e-9)


def test_no_cxx_compiler_gives_the_numeric_path_and_one_warning(
    params, cycle, tmp_path, monkeypatch
):
    _reset(monkeypatch)
    monkeypatch.setenv("CXX", str(tmp_path / "no" / "such-c++"))
    with pytest.raises(ToolchainUnavailableError, match="such-c"):
        ExactModel(params)
    _check_numeric_fallback(params, cycle, "such-c++", tmp_path / "cold")


def test_a_warm_cache_needs_no_generator(params, cycle, tmp_path, monkeypatch):
    """The compiled exact model loads by its source key: no C++ compiler is needed then."""
    warm = Robot(params).model("complete")  # builds or loads it (the session's cache)
    _reset(monkeypatch)
    monkeypatch.setenv("CXX", str(tmp_path / "no" / "such-c++"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", CodegenWarning)
        model = Robot(params).model("complete")
    assert isinstance(model, CompiledModel) and model.library.key == warm.library.key
    tr, k = cycle, [0, 2500]
    got = model.inverse_dynamics(tr.theta[k], tr.dtheta[k], tr.ddtheta[k], chi=tr.chi[k])
    want = warm.inverse_dynamics(tr.theta[k], tr.dtheta[k], tr.ddtheta[k], chi=tr.chi[k])
    np.testing.assert_array_equal(got, want)


def test_missing_headers_give_the_numeric_path(params, cycle, tmp_path, monkeypatch):
    _reset(monkeypatch)
    monkeypatch.setattr(gen_mod, "_cmeel_prefix", lambda: None)
    _check_numeric_fallback(params, cycle, "headers", tmp_path / "cold")


def test_par4_no_compile_gives_the_numeric_path(params, cycle, tmp_path, monkeypatch):
    _reset(monkeypatch)
    monkeypatch.setenv("PAR4_NO_COMPILE", "1")
    _check_numeric_fallback(params, cycle, "PAR4_NO_COMPILE", tmp_path / "cold")


def test_broken_generator_build_raises_with_the_compilers_stderr(params, tmp_path, monkeypatch):
    fake = tmp_path / "broken-c++"
    fake.write_text("#!/bin/sh\necho 'broken-c++: error: no such header' >&2\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CXX", str(fake))
    with pytest.raises(CodegenError, match="no such header") as info:
        ExactModel(params, cache_dir=tmp_path / "cache", show_progress=False)
    assert info.value.returncode == 1 and info.value.command[0] == str(fake)
    with pytest.raises(CodegenError):  # not a fallback: a broken build is an error
        Robot(params, cache_dir=tmp_path / "cache").model("complete")
    assert [p.suffix for p in (tmp_path / "cache").iterdir()] == [".lock"]  # no temp files
