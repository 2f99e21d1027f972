"""The simplified model (eqs 13–25) against independent oracles.

* M symmetric positive definite; θ̇ᵀ(Ṁ − 2C)θ̇ = 0 with Ṁ by central differences;
* G = ∂V/∂θ by central differences of the potential along the closed-chain manifold;
* τ equals Lagrange's equations derived independently: the Lagrangian of the lumped masses in
  the redundant coordinates q = (χ, θ), with eq (1) as holonomic constraints and multipliers,
  all by CasADi automatic differentiation (no Jacobian formula of the paper is used);
* eq (23) written literally with J_up, J_low of eq (11) equals the rearranged M;
* compiled equals symbolic.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from tests.conftest import workspace_sample

H = 1e-6


def _states(robot, n, seed):
    chi, theta = workspace_sample(robot, n, seed=seed)
    rng = np.random.default_rng(seed)
    return chi, theta, rng.normal(size=(n, 4)) * 4.0, rng.normal(size=(n, 4)) * 100.0


def test_mass_matrix_symmetric_positive_definite(robot):
    chi, theta = workspace_sample(robot, 300, seed=10)
    M = robot.mass_matrix(theta, chi)
    np.testing.assert_allclose(M, np.swapaxes(M, 1, 2), atol=1e-15)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    # lower bound: every arm carries at least I_b = m_b b²/3 + m_l b²
    assert np.all(np.linalg.eigvalsh(M)[:, 0] >= robot.simplified_model.i_b * (1 - 1e-12))


def test_eq_23_literal_equals_rearranged(robot):
    sm = robot.simplified_model
    x, t = sm.chi, sm.theta
    S = ca.diag(ca.DM([1, 1, 1, 0]))
    J_low, J_up = sm.kin.jac_sub(x, t, "low"), sm.kin.jac_sub(x, t, "up")
    literal = ca.Function(
        "M23",
        [x, t],
        [J_low.T @ (sm.m_low * S) @ J_low + J_up.T @ (sm.m_up * S) @ J_up + sm.i_b * ca.DM.eye(4)],
    )
    chi, theta = workspace_sample(robot, 20, seed=11)
    for n in range(len(chi)):
        np.testing.assert_allclose(
            robot.mass_matrix(theta[n], chi[n]), np.array(literal(chi[n], theta[n])), rtol=1e-12
        )


def test_skew_symmetry_identity(robot):
    chi, theta, dtheta, _ = _states(robot, 30, 12)
    C = robot.coriolis(theta, dtheta, chi)
    for n in range(len(chi)):
        mp = robot.mass_matrix(theta[n] + H * dtheta[n])
        mm = robot.mass_matrix(theta[n] - H * dtheta[n])
        mdot = (mp - mm) / (2 * H)
        v = dtheta[n]
        scale = abs(v @ mdot @ v) + abs(v @ C[n] @ v) + 1e-12
        assert abs(v @ (mdot - 2 * C[n]) @ v) <= 1e-7 * scale
        # and C θ̇ from the matrix (AD of J) equals the closed form J̇θ̇ used in τ
        np.testing.assert_allclose(
            C[n] @ v,
            robot.library.evaluator("coriolis_dtheta")(chi[n], theta[n], v),
            rtol=1e-11,
            atol=1e-12,
        )


def test_gravity_is_gradient_of_potential(robot):
    chi, theta = workspace_sample(robot, 30, seed=13)
    G = robot.gravity(theta, chi)
    for n in range(len(chi)):
        fd = np.empty(4)
        for k in range(4):
            e = np.zeros(4)
            e[k] = H
            vp = robot.library.evaluator("potential")(
                robot.forward_kinematics(theta[n] + e, chi[n]), theta[n] + e
            )
            vm = robot.library.evaluator("potential")(
                robot.forward_kinematics(theta[n] - e, chi[n]), theta[n] - e
            )
            fd[k] = (vp - vm) / (2 * H)
        np.testing.assert_allclose(G[n], fd, rtol=1e-6, atol=1e-8)


def _lagrange_oracle(robot):
    """τ from the constrained Lagrangian in q = (χ, θ), by automatic differentiation only."""
    p = robot.params
    km = robot.kinematic_model
    q, dq, ddq = ca.SX.sym("q", 8), ca.SX.sym("dq", 8), ca.SX.sym("ddq", 8)
    chi, theta = q[:4], q[4:]
    p_low, p_up = km.platform_centres(chi)
    elbows = km.elbows(theta)
    # kinetic energy of the lumped masses: platforms (with n_k m_l), arms (thin rods), elbows
    v_low = ca.jtimes(p_low, q, dq)
    v_up = ca.jtimes(p_up, q, dq)
    arms = p.arms
    i_arm = arms.inner_mass * arms.inner_length**2 / 3
    # the lumped masses from the parameters, not from the model under test: each limb leaves
    # m_l (two rods × m_l/2) at its sub-platform and m_l at its elbow
    n_up = sum(1 for k in p.platform.limb_platform if k == "upper")
    m_up = p.platform.upper_mass + n_up * p.arms.rod_mass
    m_low = p.platform.lower_mass + (4 - n_up) * p.arms.rod_mass
    kin = 0.5 * m_low * ca.sumsqr(v_low) + 0.5 * m_up * ca.sumsqr(v_up)
    kin += 0.5 * i_arm * ca.sumsqr(dq[4:])
    kin += 0.5 * arms.rod_mass * ca.sumsqr(ca.jtimes(ca.vec(elbows), q, dq))
    pot = p.gravity * (m_low * p_low[2] + m_up * p_up[2])
    pot += p.gravity * ca.sum2(
        (0.5 * arms.inner_mass * (elbows[2, :] + ca.DM(p.a.T)[2, :])) + arms.rod_mass * elbows[2, :]
    )
    lag = kin - pot
    dl_ddq = ca.gradient(lag, dq)
    ddt = ca.jtimes(dl_ddq, q, dq) + ca.jtimes(dl_ddq, dq, ddq)
    eom = ddt - ca.gradient(lag, q)  # = Q + Φ_qᵀ λ
    phi = km.constraints(chi, theta)
    phi_q = ca.jacobian(phi, q)
    return ca.Function("lagrange", [q, dq, ddq], [eom, phi_q])


def test_inverse_dynamics_equals_lagrange_equations(robot):
    oracle = _lagrange_oracle(robot)
    chi, theta, dtheta, ddtheta = _states(robot, 40, 14)
    tau = robot.inverse_dynamics(theta, dtheta, ddtheta, chi)
    km = robot.kinematic_model
    for n in range(len(chi)):
        # χ̇, χ̈ from the constraint's own derivatives (AD), not from eqs (3)–(5)
        x = ca.vertcat(km.chi, km.theta)
        phi = km.constraints(km.chi, km.theta)
        jac = ca.Function("j", [x], [ca.jacobian(phi, x)])
        q = np.concatenate([chi[n], theta[n]])
        A = np.array(jac(q))
        dchi = -np.linalg.solve(A[:, :4], A[:, 4:] @ dtheta[n])
        dq = np.concatenate([dchi, dtheta[n]])
        # second derivative of Φ along dq, by AD: d/dt(A dq) = (dA/dt) dq
        v = ca.SX.sym("v", 8)
        adot = ca.Function("adot", [x, v], [ca.jtimes(ca.jtimes(phi, x, v), x, v)])
        ddchi = -np.linalg.solve(A[:, :4], A[:, 4:] @ ddtheta[n] + np.array(adot(q, dq)).ravel())
        ddq = np.concatenate([ddchi, ddtheta[n]])
        eom, phi_q = (np.array(m) for m in oracle(q, dq, ddq))
        eom = eom.ravel()
        lam = np.linalg.solve(phi_q[:, :4].T, eom[:4])  # χ rows: no actuation
        tau_lagrange = eom[4:] - phi_q[:, 4:].T @ lam
        np.testing.assert_allclose(tau[n], tau_lagrange, rtol=1e-9, atol=1e-9)


def test_compiled_equals_symbolic(robot, symbolic_robot):
    assert robot.library.compiled
    chi, theta, dtheta, ddtheta = _states(robot, 200, 15)
    for name, args in [
        ("mass_matrix", (chi, theta)),
        ("coriolis", (chi, theta, dtheta)),
        ("gravity", (chi, theta)),
        ("inverse_dynamics", (chi, theta, dtheta, ddtheta)),
        ("forward_dynamics", (chi, theta, dtheta, ddtheta)),
        ("jacobian", (chi, theta)),
        ("jdot_dtheta", (chi, theta, dtheta)),
        ("ik", (chi,)),
        ("fk_newton", (chi + 1e-3, theta)),
    ]:
        a = robot.library.evaluator(name)(*args)
        b = symbolic_robot.library.evaluator(name)(*args)
        for x, y in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)):
            np.testing.assert_allclose(
                x, y, rtol=1e-12, atol=1e-12 * np.max(np.abs(y)), err_msg=name
            )


def test_forward_dynamics_inverts_inverse_dynamics(robot):
    chi, theta, dtheta, ddtheta = _states(robot, 50, 16)
    tau = robot.inverse_dynamics(theta, dtheta, ddtheta, chi)
    np.testing.assert_allclose(
        robot.forward_dynamics(theta, dtheta, tau, chi), ddtheta, rtol=1e-9, atol=1e-9
    )


def test_model_of_theta_alone_solves_fk(robot):
    chi, theta, dtheta, ddtheta = _states(robot, 5, 17)
    np.testing.assert_allclose(
        robot.inverse_dynamics(theta, dtheta, ddtheta),
        robot.inverse_dynamics(theta, dtheta, ddtheta, chi),
        rtol=1e-10,
        atol=1e-10,
    )


def test_plant_step_is_rk4_on_the_exact_closed_chain(robot):
    """One step of the compiled simplified plant against classical RK4 written here with
    exact forward kinematics (Robot.forward_kinematics, to 1e-12 m) at every stage; the
    difference is the plant's one-Newton-step stage poses, ≲ 1e-12 rad. A big step
    (1e-3 s) under a large torque makes the stage predictions far from the manifold."""
    chi, theta, dtheta, _ = _states(robot, 5, 18)
    tau = np.random.default_rng(18).normal(size=(5, 4)) * 20.0
    for h in (1e-4, 1e-3):
        for n in range(5):

            def rate(th, dth, n=n):
                c = robot.forward_kinematics(th, guess=chi[n])
                return dth, robot.forward_dynamics(th, dth, tau[n], chi=c)

            k1 = rate(theta[n], dtheta[n])
            k2 = rate(theta[n] + h / 2 * k1[0], dtheta[n] + h / 2 * k1[1])
            k3 = rate(theta[n] + h / 2 * k2[0], dtheta[n] + h / 2 * k2[1])
            k4 = rate(theta[n] + h * k3[0], dtheta[n] + h * k3[1])
            th = theta[n] + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            dth = dtheta[n] + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            th_p, dth_p, chi_p, err = robot.library.evaluator("plant_step")(
                chi[n], theta[n], dtheta[n], tau[n], h
            )
            tol = 1e-12 if h == 1e-4 else 1e-8
            np.testing.assert_allclose(th_p, th, atol=tol)
            np.testing.assert_allclose(dth_p, dth, atol=tol / h)
            np.testing.assert_allclose(
                chi_p, robot.forward_kinematics(th_p, guess=chi[n]), atol=1e-10
            )
            assert err <= 1e-9
