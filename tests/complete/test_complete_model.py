"""The complete (Pinocchio) model against independent oracles.

* Kinematics: frames of the assembled tree against the analytic points of eqs (1)–(12).
* Mobility: the 24 closure rows have rank 24 in a 28-DoF tree, and K S = 0.
* Velocity/acceleration: χ̇ from the tree against χ̇ = J θ̇ (kinematics package); the
  tree acceleration against a central difference of assembled velocities.
* Dynamics: τ from :meth:`inverse_dynamics` fed to ``constraintDynamics`` reproduces θ̈; the
  lumped variant reproduces the simplified model (the same physics, so to round-off);
  energy conservation of the plant with its second-order rate.

Tolerances are stated where used, with their reason.
"""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import par4_pino
from par4_pino.complete import (
    AssemblyError,
    CompleteModel,
    CompletePlant,
    DriftError,
)
from par4_pino.complete.constraints import LoopClosures
from par4_pino.complete.urdf import closure_pairs
from par4_pino.errors import ConvergenceError, ForwardKinematicsError, Par4Error
from par4_pino.kinematics import KinematicModel
from par4_pino.params import load_robot
from par4_pino.simplified import SimplifiedModel

HOME = np.array([0.0, 0.0, -0.45, 0.0])


@pytest.fixture(scope="module")
def params():
    return load_robot()


@pytest.fixture(scope="module")
def kin(params):
    return KinematicModel(params).functions()


@pytest.fixture(scope="module")
def complete(params):
    return CompleteModel(params)


@pytest.fixture(scope="module")
def lumped(params):
    return CompleteModel(params, lumped=True)


def _vec(x) -> np.ndarray:
    return np.array(x).ravel()


def random_states(kin, n: int, seed: int, scale: float = 1.0):
    """n reachable, well-conditioned states (χ, χ̇, χ̈, θ, θ̇, θ̈) around (0, 0, −0.45, φ).

    θ̇ = J⁻¹χ̇ and θ̈ = J⁻¹(χ̈ − J̇θ̇) via the kinematics' ``joint_motion``. Poses with a
    reach margin < 1e-3 or a normalised condition number > 100 are skipped.
    """
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        chi = HOME + rng.uniform(-1, 1, 4) * [0.1, 0.08, 0.04, np.pi]
        dchi = scale * rng.normal(size=4) * [0.8, 0.8, 0.4, 6.0]
        ddchi = scale * rng.normal(size=4) * [10.0, 10.0, 5.0, 60.0]
        th, dth, ddth, margin = (_vec(x) for x in kin["joint_motion"](chi, dchi, ddchi))
        Jc, w = kin["normalized_jac"](chi, th)
        w = np.abs(_vec(w))
        if margin.min() < 1e-3 or np.linalg.cond(np.array(Jc)) > 100 or w.max() / w.min() > 100:
            continue
        out.append((chi, dchi, ddchi, th, dth, ddth))
    return out


# ----------------------------------------------------------------------------- structure


def _imports_of(path: Path, module: str) -> set[str]:
    """par4_pino modules imported by the source file of ``module`` (absolute names)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    pkg = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = pkg.split(".")
            if node.level:
                base = base[: len(base) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module
            out.add(name)
            out |= {f"{name}.{a.name}" for a in node.names}
    return {m for m in out if m.startswith("par4_pino")}


def test_complete_model_does_not_import_the_simplified_model():
    """Layering: the import graph from par4_pino.complete (the top-level package's facade
    ``__init__``, which gathers everything for users, excluded) never reaches
    par4_pino.simplified. Static, so it holds whatever the facade imports."""
    root = Path(par4_pino.__file__).parent.parent

    def source(mod: str) -> Path | None:
        p = root.joinpath(*mod.split("."))
        for cand in (p.with_suffix(".py"), p / "__init__.py"):
            if cand.is_file():
                return cand
        return None

    todo = [f"par4_pino.complete.{f.stem}" for f in (root / "par4_pino/complete").glob("*.py")]
    todo = [m.removesuffix(".__init__") for m in todo]
    seen: set[str] = set()
    while todo:
        mod = todo.pop()
        if mod in seen or mod == "par4_pino":
            continue
        seen.add(mod)
        path = source(mod)
        if path is not None:
            todo += sorted(_imports_of(path, mod))
    assert "par4_pino.kinematics" in seen  # the walk does follow imports
    assert not any(m.startswith("par4_pino.simplified") for m in seen), sorted(seen)


def test_tree_structure_and_ordering(complete):
    m = complete.model
    assert complete.n_tree_dofs == m.nv == 28 and m.nq == 29
    assert complete.closures.size == 24
    names = [m.names[j] for j in range(1, m.njoints)]
    assert names[20:] == ["platform_free", "phi", "helix"]
    assert [names[5 * k] for k in range(4)] == ["theta1", "theta2", "theta3", "theta4"]
    assert isinstance(m.joints[m.getJointId("helix")].extract(), pin.JointModelHZ)
    np.testing.assert_array_equal(complete.idx_theta_v, [0, 5, 10, 15])
    assert m.gravity.linear[2] == -9.81


def test_helix_joint_realises_the_screw(complete, params):
    """Turning the shaft by φ with the upper platform held (ψ = −φ) lifts it by (h/2π)φ."""
    q = complete._configuration(HOME, _vec(KinematicModel(params).functions()["ik"](HOME)[0]))
    for phi in (-2.0, 0.7, 5.0):
        q[complete.idx_phi_q], q[complete.idx_helix_q] = phi, -phi
        p = complete.frame_positions(q, ["upper_centre", "lower_centre"])
        assert p[0, 2] - p[1, 2] == pytest.approx(
            params.platform.height_offset + params.pitch * phi, abs=1e-15
        )


# ----------------------------------------------------------------------------- kinematics


def test_check_value_of_the_issue(complete):
    asm = complete.assemble(np.radians([103.00, 69.03, -77.00, -110.97]))
    # θ is given to 0.005°: b δθ ≈ 3e-5 m in position, and φ = Δz/(h/2π) amplifies it ~150×
    np.testing.assert_allclose(asm.chi[:3], HOME[:3], atol=1e-4)
    assert abs(asm.chi[3]) < 1e-2


@pytest.mark.parametrize("which", ["complete", "lumped"])
def test_pinocchio_frames_match_the_analytic_kinematics(request, which, kin, params):
    """Every named point of the assembled tree where eqs (1)–(12) put it, ≤ 1e-12 m."""
    cm = request.getfixturevalue(which)
    m, d = cm.model, cm.model.createData()
    w, u, dz0, p = params.arms.rod_spacing, params.u, params.platform.height_offset, params.pitch
    for chi, *_ in random_states(kin, 6, seed=11):
        theta = _vec(kin["ik"](chi)[0])
        asm = cm.assemble(theta)  # through forward kinematics
        np.testing.assert_allclose(asm.chi, chi, atol=1e-11)
        a, b, c = (np.array(x) for x in kin["points"](chi, theta))
        pin.framesForwardKinematics(m, d, asm.q)

        def pos(name):
            return d.oMf[m.getFrameId(name)].translation

        def rot(name):
            return d.oMf[m.getFrameId(name)].rotation

        for k, i in enumerate(range(1, 5)):
            for name, want in [
                (f"A{i}", a[k]),
                (f"B{i}", b[k]),
                (f"B{i}_plus", b[k] + w / 2 * u[k]),
                (f"B{i}_minus", b[k] - w / 2 * u[k]),
                (f"C{i}", c[k]),
                (f"C{i}_plus", c[k] + w / 2 * u[k]),
                (f"C{i}_minus", c[k] - w / 2 * u[k]),
                (f"rod{i}_plus_end", c[k] + w / 2 * u[k]),
                (f"rod{i}_minus_end", c[k] - w / 2 * u[k]),
            ]:
                np.testing.assert_allclose(pos(name), want, rtol=0, atol=1e-12, err_msg=name)
            np.testing.assert_allclose(rot(f"A{i}"), params.R[k], atol=1e-15)
        np.testing.assert_allclose(pos("lower_centre"), chi[:3], rtol=0, atol=1e-12)
        up = chi[:3] + [0, 0, dz0 + p * chi[3]]
        np.testing.assert_allclose(pos("upper_centre"), up, rtol=0, atol=1e-12)
        np.testing.assert_allclose(pos("end_effector"), chi[:3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(rot("lower_centre"), np.eye(3), atol=1e-12)
        np.testing.assert_allclose(rot("upper_centre"), np.eye(3), atol=1e-12)
        cphi, sphi = np.cos(chi[3]), np.sin(chi[3])
        np.testing.assert_allclose(
            rot("end_effector"), [[cphi, -sphi, 0], [sphi, cphi, 0], [0, 0, 1]], atol=1e-12
        )


def test_constraint_jacobian_leaves_mobility_four(complete, kin):
    """rank K = 24 of 28 columns: 4 DoF. Rank decided by a clear singular-value gap."""
    for chi, *_ in random_states(kin, 8, seed=5):
        asm = complete.assemble(_vec(kin["ik"](chi)[0]), chi=chi)
        K = complete.constraint_jacobian(asm.q)
        assert K.shape == (24, 28)
        s = np.linalg.svd(K, compute_uv=False)
        assert s[-1] / s[0] > 1e-4  # full row rank, well away from round-off (~1e-16)
        assert 28 - np.linalg.matrix_rank(K) == 4
        np.testing.assert_allclose(K @ asm.S, 0, atol=1e-13)  # S spans the null space


def test_constraint_jacobian_is_the_residual_derivative(complete, kin):
    """Central differences of the closure residual along random tree directions (step 1e-6:
    truncation O(1e-12), round-off O(1e-10) relative to |K dq| ~ 1)."""
    rng = np.random.default_rng(2)
    chi = random_states(kin, 1, seed=8)[0][0]
    q = complete.assemble(_vec(kin["ik"](chi)[0]), chi=chi).q
    K = complete.constraint_jacobian(q)
    cl, d, h = complete.closures, complete.model.createData(), 1e-6
    for _ in range(3):
        dq = rng.normal(size=28)
        rp = cl.residual(d, pin.integrate(complete.model, q, h * dq))
        rm = cl.residual(d, pin.integrate(complete.model, q, -h * dq))
        np.testing.assert_allclose((rp - rm) / (2 * h), K @ dq, atol=1e-8 * np.abs(K @ dq).max())


def test_assembly_residual_velocity_and_acceleration(complete, kin):
    """Residual ≤ 1e-10 m; tree χ̇ = J θ̇; a = d v/dt along a curve (central difference with
    step 1e-5 s: truncation ~1e-10·|v'''|, round-off ~1e-16/1e-5 ⇒ 1e-6 relative is safe)."""
    for chi, dchi, ddchi, th, dth, ddth in random_states(kin, 5, seed=7):
        asm = complete.assemble(th, dtheta=dth, ddtheta=ddth)
        assert asm.residual <= 1e-10
        f = complete.idx_ff_q
        v = asm.v
        ff_v = v[complete.model.idx_vs[complete.model.getJointId("platform_free")] :][:6]
        np.testing.assert_allclose(ff_v[:3], dchi[:3], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(ff_v[3:], 0, atol=1e-12)  # lower platform translates
        phi_v = complete.model.idx_vs[complete.model.getJointId("phi")]
        assert v[phi_v] == pytest.approx(dchi[3], rel=1e-10)
        np.testing.assert_allclose(asm.q[f : f + 3], chi[:3], atol=1e-12)
        eps = 1e-5
        vs = []
        for s in (-1, 1):
            t_chi = chi + s * eps * dchi + 0.5 * eps**2 * ddchi
            t_dchi = dchi + s * eps * ddchi
            th_s, dth_s, *_ = (_vec(x) for x in kin["joint_motion"](t_chi, t_dchi, ddchi))
            vs.append(complete.assemble(th_s, dtheta=dth_s, chi=t_chi).v)
        fd = (vs[1] - vs[0]) / (2 * eps)
        np.testing.assert_allclose(asm.a, fd, atol=1e-6 * np.abs(asm.a).max())
        np.testing.assert_allclose(asm.a[complete.idx_theta_v], ddth, rtol=1e-14)


# ----------------------------------------------------------------------------- dynamics


def test_inverse_dynamics_reproduces_constraint_dynamics(complete, kin):
    """τ = Sᵀ(Ma + b) applied in ``constraintDynamics`` (no Baumgarte) gives back θ̈; the
    constraint solve is exact up to its proximal accuracy 1e-14, hence 1e-9 relative."""
    m = complete.model
    d = m.createData()
    cl = LoopClosures(m, closure_pairs())
    cl.init(d)
    for chi, _, _, th, dth, ddth in random_states(kin, 6, seed=13):
        tau = complete.inverse_dynamics(th, dth, ddth, chi=chi)
        asm = complete.assemble(th, dtheta=dth, chi=chi)
        tau_full = np.zeros(m.nv)
        tau_full[complete.idx_theta_v] = tau
        a = cl.dynamics(d, asm.q, asm.v, tau_full)
        np.testing.assert_allclose(
            a[complete.idx_theta_v], ddth, rtol=0, atol=1e-9 * np.abs(ddth).max()
        )
        Mr, h = complete.reduced_dynamics(asm)
        np.testing.assert_allclose(Mr, Mr.T, atol=1e-15)
        assert np.linalg.eigvalsh(Mr).min() > 0
        np.testing.assert_allclose(Mr @ ddth + h, tau, rtol=0, atol=1e-10 * np.abs(tau).max())


def test_inverse_dynamics_batch_layout_and_warm_start(complete, kin):
    states = random_states(kin, 4, seed=17)
    chi, th, dth, ddth = (np.array([s[k] for s in states]) for k in (0, 3, 4, 5))
    batch = complete.inverse_dynamics(th, dth, ddth)  # forward kinematics, warm-started
    assert batch.shape == (4, 4)
    with_chi = complete.inverse_dynamics(th, dth, ddth, chi=chi)
    np.testing.assert_allclose(batch, with_chi, rtol=0, atol=1e-11 * np.abs(batch).max())
    for k in range(4):
        single = complete.inverse_dynamics(th[k], dth[k], ddth[k], chi=chi[k])
        assert single.shape == (4,)
        np.testing.assert_array_equal(single, with_chi[k])


def test_lumped_complete_model_equals_the_simplified_model(lumped, complete, kin, params):
    """Both are the same physics (rods = end point masses, thin arms, translating platforms,
    no shaft inertia), so they agree to round-off: measured ~2e-14 relative; the test holds
    1e-12 (the issue's bound is 1e-8)."""
    sid = SimplifiedModel(params).functions()["inverse_dynamics"]
    worst = 0.0
    states = random_states(kin, 20, seed=23)
    for chi, _, _, th, dth, ddth in states:
        ref = _vec(sid(chi, th, dth, ddth))
        tau = lumped.inverse_dynamics(th, dth, ddth, chi=chi)
        worst = max(worst, np.abs(tau - ref).max() / np.abs(ref).max())
    assert worst <= 1e-12
    # and the complete model is measurably different (rod inertia, arm radius, shaft)
    chi, _, _, th, dth, ddth = states[0]
    ref = _vec(sid(chi, th, dth, ddth))
    diff = np.abs(complete.inverse_dynamics(th, dth, ddth, chi=chi) - ref).max()
    assert diff > 1e-3 * np.abs(ref).max()


def test_lumped_equivalence_at_rest_is_gravity(lumped, kin, params):
    sm = SimplifiedModel(params).functions()
    th = _vec(kin["ik"](HOME)[0])
    tau = lumped.inverse_dynamics(th, np.zeros(4), np.zeros(4), chi=HOME)
    np.testing.assert_allclose(tau, _vec(sm["gravity"](HOME, th)), rtol=1e-12, atol=1e-14)


# ----------------------------------------------------------------------------- simulation


def _energy_run(cm, theta, dtheta, dt, T):
    plant = cm.plant(theta, dtheta)
    e0, err = plant.energy, 0.0
    for _ in range(int(round(T / dt))):
        plant.step(np.zeros(4), dt)
        err = max(err, abs(plant.energy - e0))
    return err / e0, plant


def test_energy_is_conserved_without_gravity_and_torque(params, kin):
    """Velocity Verlet is second order: halving h divides the energy error by ≈ 4.

    Measured: ~5e-11 relative at h = 1e-4 s over 0.2 s; the bound 1e-8 leaves a margin of
    ~200 for other states while a first-order method (semi-implicit Euler, ~1e-5) fails it.
    """
    cm = CompleteModel(dataclasses.replace(params, gravity=0.0))
    chi, _, _, th, dth, _ = random_states(kin, 1, seed=29)[0]
    err, plant = _energy_run(cm, th, dth, 1e-4, 0.2)
    assert err <= 1e-8
    assert plant.t == pytest.approx(0.2, abs=1e-12)
    assert plant.drift <= 1e-8
    err2, _ = _energy_run(cm, th, dth, 2e-4, 0.2)
    assert 3.0 < err2 / err < 5.0


def test_platforms_translate_and_screw_relation_holds_along_a_simulation(complete, params, kin):
    """Under gravity and a PD law, the sub-platforms stay level and
    z_up − z_low = Δz0 + (h/2π)φ; both are limited by the loop drift (≤ 1e-8 m measured),
    so 1e-7 (rad, m) is a real bound."""
    th0 = _vec(kin["ik"](HOME + [0.02, -0.01, 0.0, 0.5])[0])
    target = _vec(kin["ik"](HOME + [-0.03, 0.02, -0.02, -0.5])[0])
    plant = complete.plant(th0, np.zeros(4))
    m, d = complete.model, complete.model.createData()
    dz0, p = params.platform.height_offset, params.pitch
    kp, kd = 300.0, 8.0
    for k in range(1500):
        plant.step(kp * (target - plant.theta) - kd * plant.dtheta, 1e-4)
        if k % 100 == 99:
            pin.framesForwardKinematics(m, d, plant.q)
            up, low = (d.oMf[m.getFrameId(n)] for n in ("upper_centre", "lower_centre"))
            np.testing.assert_allclose(up.rotation, np.eye(3), atol=1e-7)
            np.testing.assert_allclose(low.rotation, np.eye(3), atol=1e-7)
            phi = plant.chi[3]
            assert abs(up.translation[2] - low.translation[2] - dz0 - p * phi) < 1e-7
            assert plant.last_drift < 1e-7
    assert np.abs(plant.theta - th0).max() > 0.05  # it really moved


def test_plant_follows_its_own_inverse_dynamics_open_loop(complete, kin):
    """Feeding τ_k = ID(θ_d, θ̇_d, θ̈_d)(t_k), held for 1e-4 s, the plant follows a smooth
    reference open loop: measured 3e-8 rad after 20 ms; a torque 1 % off gives 7e-5 rad and
    no torque 7e-3 rad (it falls), so 1e-6 rad checks that τ acts exactly as computed."""
    dt, n = 1e-4, 200
    t = np.arange(n + 1) * dt
    w = 2 * np.pi * 4.0
    amp = np.array([0.03, -0.02, 0.01, 1.0])
    chi = HOME + np.outer(np.sin(w * t), amp)
    dchi = np.outer(w * np.cos(w * t), amp)
    ddchi = np.outer(-(w**2) * np.sin(w * t), amp)
    fn = kin["joint_motion"].map(n + 1)
    th, dth, ddth, _ = (np.array(x).T for x in fn(chi.T, dchi.T, ddchi.T))
    # the torque held over [t_k, t_k + dt) is the reference's at mid-step (ZOH centred)
    mid = [(x[:-1] + x[1:]) / 2 for x in (th, dth, ddth)]
    tau = complete.inverse_dynamics(*mid)
    plant = complete.plant(th[0], dth[0], chi0=chi[0])
    for k in range(n):
        plant.step(tau[k], dt)
    assert np.abs(plant.theta - th[-1]).max() < 1e-6
    assert np.abs(plant.dtheta - dth[-1]).max() < 1e-4


def test_held_torque_changes_keep_second_order(complete, kin):
    """Torques switched every 1 ms (zero-order hold) and integrated with 1, 2, 4 substeps of
    1e-4 s: the error against an 8-substep reference falls by ≈ 4 per halving, so the
    exact update of the stored acceleration at a torque change is right."""
    th0 = _vec(kin["ik"](HOME)[0])
    rng = np.random.default_rng(31)
    taus = rng.normal(size=(40, 4)) * 2.0

    def run(sub):
        plant = complete.plant(th0, np.zeros(4), substeps=sub)
        for tau in taus:
            plant.step(tau, 1e-3)  # one controller sample of 1 ms
        return plant.theta

    ref = run(80)  # h = 1e-3 / substeps
    errs = [np.abs(run(s) - ref).max() for s in (10, 20, 40)]
    assert errs[0] / errs[1] > 3.0 and errs[1] / errs[2] > 3.0


def test_run_equals_stepping_and_state_properties(complete, kin):
    th0 = _vec(kin["ik"](HOME)[0])
    taus = np.random.default_rng(37).normal(size=(30, 4))
    a, b = complete.plant(th0), complete.plant(th0)
    traj = a.run(taus, 1e-4)
    for tau in taus:
        b.step(tau, 1e-4)
    assert traj.shape == (30, 4)
    np.testing.assert_array_equal(traj[-1], b.theta)
    np.testing.assert_array_equal(a.q, b.q)
    assert a.t == pytest.approx(30e-4, abs=1e-15)
    np.testing.assert_array_equal(a.theta, a.q[complete.idx_theta_q])
    np.testing.assert_array_equal(a.dtheta, a.v[complete.idx_theta_v])
    assert a.drift == pytest.approx(a.last_drift, rel=1e-6, abs=1e-15)
    with pytest.raises(ValueError):
        a.run(np.zeros(4), 1e-4)


# ----------------------------------------------------------------------------- bad inputs


def test_unreachable_joint_angles_raise_the_forward_kinematics_error(complete, kin, robot):
    """The screw absorbs any height difference of the sub-platforms (φ is unbounded), so an
    unclosable θ needs limbs that cannot meet: here elbows 2 and 4 swung apart. The complete
    model and the Robot raise the same error type for it (one failure vocabulary)."""
    th = _vec(kin["ik"](HOME)[0])
    th[1], th[3] = -np.pi / 2, 0.0
    with pytest.raises(ForwardKinematicsError) as info:
        complete.assemble(th)
    err = info.value
    assert isinstance(err, Par4Error) and isinstance(err, ValueError)
    assert isinstance(err, ConvergenceError)
    assert err.theta == tuple(th) and err.residual > 1e-6
    assert "theta" in str(err) and err.limb in (1, 2, 3, 4)
    with pytest.raises(ForwardKinematicsError) as again:
        robot.forward_kinematics(th)
    assert again.value.theta == err.theta and again.value.limb in (1, 2, 3, 4)
    with pytest.raises(AssemblyError, match="chi"):
        complete.assemble(_vec(kin["ik"](HOME)[0]), chi=HOME + [0.01, 0, 0, 0])
    with pytest.raises(ForwardKinematicsError):
        complete.inverse_dynamics(th, np.zeros(4), np.zeros(4))


def test_bad_shapes_and_values(complete, kin):
    th = _vec(kin["ik"](HOME)[0])
    with pytest.raises(ValueError):
        complete.assemble(th[:3])
    with pytest.raises(ValueError):
        complete.assemble(np.array([np.nan, 0, 0, 0]))
    with pytest.raises(ValueError):
        complete.inverse_dynamics(np.tile(th, (3, 1)), np.zeros((2, 4)), np.zeros((3, 4)))
    with pytest.raises(ValueError):
        complete.inverse_dynamics(th, np.zeros(4), np.full(4, np.inf))
    plant = complete.plant(th)
    for bad in (np.zeros(3), np.array([0, np.nan, 0, 0]), np.zeros((4, 1))):
        with pytest.raises(ValueError):
            plant.step(bad, 1e-4)
    with pytest.raises(ValueError):
        plant.step(np.zeros(4), 0.0)
    assert plant.t == 0.0  # rejected steps do not advance
    with pytest.raises(ValueError):
        CompletePlant(complete, th, substeps=0)


def test_drift_beyond_tolerance_raises(complete, kin):
    th = _vec(kin["ik"](HOME)[0])
    plant = complete.plant(th, np.ones(4) * 3.0, drift_tol=1e-14)
    with pytest.raises(DriftError) as info:
        for _ in range(100):
            plant.step(np.zeros(4), 1e-4)
    err = info.value
    assert isinstance(err, Par4Error) and isinstance(err, RuntimeError)
    assert err.residual > err.tolerance == 1e-14
    assert "=" in err.closure and "drift" in str(err)
