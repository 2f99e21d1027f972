"""Kinematics (eqs 1–12) against independent oracles: FK∘IK, rod lengths, finite differences,
automatic differentiation of eq (1), and the paper's check value.

Tolerances: central differences with step h have truncation error O(h²) and round-off
O(ε/h); h = 1e-6 rad or m gives ~1e-10 on these O(1) maps, so relative 1e-7 is safe.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from par4_pino.errors import ConvergenceError, SingularityError, WorkspaceError
from tests.conftest import workspace_sample

H = 1e-6


def test_check_value_of_the_issue(robot):
    theta = robot.inverse_kinematics(np.array([0.0, 0.0, -0.45, 0.0]))
    np.testing.assert_allclose(np.degrees(theta), [103.00, 69.03, -77.00, -110.97], atol=6e-3)


def test_single_and_batch_layouts(robot):
    chi, theta = workspace_sample(robot, 5)
    batch = robot.inverse_kinematics(chi)
    assert batch.shape == (5, 4)
    for k in range(5):
        np.testing.assert_array_equal(robot.inverse_kinematics(chi[k]), batch[k])
    assert robot.jacobian(theta, chi).shape == (5, 4, 4)
    assert robot.jacobian(theta[0]).shape == (4, 4)


def test_fk_inverts_ik_and_rods_have_length_l(robot):
    chi, theta = workspace_sample(robot, 300, seed=1)
    pts = robot.joint_positions(chi, theta)
    np.testing.assert_allclose(
        np.linalg.norm(pts.c - pts.b, axis=-1), robot.params.arms.rod_length, atol=1e-12
    )
    np.testing.assert_allclose(
        np.linalg.norm(pts.b - pts.a, axis=-1), robot.params.arms.inner_length, atol=1e-12
    )
    np.testing.assert_allclose(robot.forward_kinematics(theta), chi, atol=1e-11)
    # warm start from a nearby pose converges to the same pose
    np.testing.assert_allclose(robot.forward_kinematics(theta, guess=chi + 1e-3), chi, atol=1e-11)


def test_elbow_out_branch(robot):
    """The other IK root exists and puts the elbow nearer the base's vertical axis."""
    chi, theta = workspace_sample(robot, 50, seed=2)
    p = robot.params
    b_len, l_len = p.arms.inner_length, p.arms.rod_length
    c = robot.joint_positions(chi, theta).c
    for i in range(4):
        d = np.einsum("ji,nj->ni", p.R[i], c[:, i] - p.a[i])
        k = (np.sum(d**2, 1) + b_len**2 - l_len**2) / (2 * b_len)
        psi, rho = np.arctan2(d[:, 1], d[:, 0]), np.hypot(d[:, 0], d[:, 1])
        other = np.where(
            np.isclose(np.cos(theta[:, i] - psi - np.arccos(k / rho)), 1.0),
            psi - np.arccos(k / rho),
            psi + np.arccos(k / rho),
        )

        def arm(t, i=i):
            local = np.stack([b_len * np.cos(t), b_len * np.sin(t), 0 * t], 1)
            return p.a[i] + np.einsum("jk,nk->nj", p.R[i], local)

        assert np.all(
            np.linalg.norm(arm(theta[:, i])[:, :2], axis=1)
            >= np.linalg.norm(arm(other)[:, :2], axis=1) - 1e-12
        )
    assert np.all((theta > -np.pi) & (theta <= np.pi))


def test_jacobian_against_central_differences_of_ik(robot):
    chi, theta = workspace_sample(robot, 40, seed=3)
    J = robot.jacobian(theta, chi)
    for n in range(len(chi)):
        fd = np.empty((4, 4))
        for k in range(4):
            e = np.zeros(4)
            e[k] = H
            fd[:, k] = robot.inverse_kinematics(chi[n] + e) - robot.inverse_kinematics(chi[n] - e)
            fd[:, k] /= 2 * H
        inv = np.linalg.inv(J[n])  # dθ/dχ
        assert np.linalg.norm(fd - inv) <= 1e-7 * np.linalg.norm(inv)


def test_jdot_dtheta_against_finite_differences_of_j(robot):
    chi, theta = workspace_sample(robot, 30, seed=4)
    rng = np.random.default_rng(4)
    dtheta = rng.normal(size=theta.shape) * 3.0
    a = robot.jdot_dtheta(theta, dtheta, chi)
    for n in range(len(chi)):
        jp = robot.jacobian(theta[n] + H * dtheta[n])
        jm = robot.jacobian(theta[n] - H * dtheta[n])
        fd = (jp - jm) / (2 * H) @ dtheta[n]
        assert np.linalg.norm(fd - a[n]) <= 1e-6 * max(np.linalg.norm(a[n]), 1.0)


def test_closed_forms_3_4_against_automatic_differentiation(robot):
    """J_χ = ½ ∂r/∂χ and J_θ = −½ ∂r/∂θ for r the residual of eq (1)."""
    km = robot.kinematic_model
    x, t = km.chi, km.theta
    r = km.constraints(x, t)
    ad = ca.Function("ad", [x, t], [0.5 * ca.jacobian(r, x), -0.5 * ca.jacobian(r, t)])
    F = km.functions()
    chi, theta = workspace_sample(robot, 20, seed=5)
    for n in range(len(chi)):
        jx, jt = (np.array(v) for v in ad(chi[n], theta[n]))
        np.testing.assert_allclose(np.array(F["jac_chi"](chi[n], theta[n])), jx, atol=1e-14)
        np.testing.assert_allclose(np.array(F["jac_theta"](chi[n], theta[n])), jt, atol=1e-14)


def test_sub_platform_jacobians_eqs_6_to_12(robot):
    """J_low and J_up (eq 11) give the sub-platform velocities, checked by differences of the
    platform centres along a motion; and S J_up = T_up J, J_low = J (eqs 6, 7)."""
    km = robot.kinematic_model
    centres = ca.Function("c", [km.chi], list(km.platform_centres(km.chi)))
    chi, theta = workspace_sample(robot, 20, seed=6)
    T_up, T_low = np.array(km.t_up()), np.array(km.t_low())
    rng = np.random.default_rng(6)
    for n in range(len(chi)):
        jac = robot.jacobians(theta[n], chi[n])
        dth = rng.normal(size=4)
        chi_p = robot.forward_kinematics(theta[n] + H * dth, guess=chi[n])
        chi_m = robot.forward_kinematics(theta[n] - H * dth, guess=chi[n])
        (lp, up), (lm, um) = centres(chi_p), centres(chi_m)
        v_low = np.array(lp - lm).ravel() / (2 * H)
        v_up = np.array(up - um).ravel() / (2 * H)
        np.testing.assert_allclose((jac["J_low"] @ dth)[:3], v_low, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose((jac["J_up"] @ dth)[:3], v_up, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose((T_up @ jac["J"])[:3], jac["J_up"][:3], atol=1e-12)
        np.testing.assert_allclose((T_low @ jac["J"])[:3], jac["J_low"][:3], atol=1e-12)
        np.testing.assert_allclose(jac["J_up"][3], jac["J"][3], atol=1e-12)  # φ̇ row


reachable = st.tuples(
    st.floats(-0.15, 0.15), st.floats(-0.08, 0.08), st.floats(-0.50, -0.40), st.floats(-7, 7)
)


@settings(max_examples=60, deadline=None)
@given(reachable)
def test_property_fk_ik_roundtrip(robot, pose):
    chi = np.array(pose)
    reach = robot.reach(chi)
    theta, margin = reach.theta, reach.margin
    if np.min(margin) < 0:
        with pytest.raises(WorkspaceError):
            robot.inverse_kinematics(chi)
        return
    if np.min(margin) <= 1e-6:  # reachable but at the serial singularity: FK is ill-posed
        return
    np.testing.assert_allclose(robot.forward_kinematics(theta, guess=chi + 1e-4), chi, atol=1e-10)
    pts = robot.joint_positions(chi, theta)
    np.testing.assert_allclose(np.linalg.norm(pts.c - pts.b, axis=-1), 0.55, atol=1e-12)


def test_unreachable_pose_names_limb_and_pose(robot):
    with pytest.raises(WorkspaceError) as exc:
        robot.inverse_kinematics(np.array([0.0, 0.0, -1.2, 0.0]))
    assert exc.value.limb in (1, 2, 3, 4)
    assert "-1.2" in str(exc.value)
    with pytest.raises(WorkspaceError) as exc:
        robot.inverse_kinematics(np.array([[0.0, 0.0, -0.45, 0.0], [0.9, 0.0, -0.45, 0.0]]))
    assert exc.value.pose[0] == 0.9


@pytest.mark.parametrize("bad", [[np.nan, 0, -0.45, 0], [0, np.inf, -0.45, 0]])
def test_non_finite_input_raises_value_error(robot, bad):
    with pytest.raises(ValueError, match="chi"):
        robot.inverse_kinematics(np.array(bad, dtype=float))


@pytest.mark.parametrize("shape", [(3,), (5,), (2, 3), (2, 2, 4)])
def test_wrong_shape_raises_value_error(robot, shape):
    with pytest.raises(ValueError):
        robot.inverse_kinematics(np.zeros(shape))
    with pytest.raises(ValueError):
        robot.forward_kinematics(np.zeros(shape))


def test_serial_singularity_at_the_workspace_boundary(robot):
    """Lower the platform until a limb stretches out: there w_i → 0 and J_θ is singular."""
    lo, hi = -0.45, -1.0  # reachable, unreachable
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        margin = robot.reach(np.array([0.0, 0.0, mid, 0.0])).margin
        lo, hi = (mid, hi) if np.min(margin) > 0 else (lo, mid)
    chi = np.array([0.0, 0.0, lo, 0.0])
    theta = robot.inverse_kinematics(chi)
    with pytest.raises(SingularityError) as exc:
        robot.jacobian(theta, chi)
    assert exc.value.which == "J_theta" and exc.value.limb in (1, 2, 3, 4)


def test_fk_of_unreachable_theta_fails_loudly(robot):
    """With 0.2 m rods, arms 1 and 3 pointing apart leave their elbows ~1.2 m apart: farther
    than two rods plus the attachment spacing (0.6 m), so eq (1) has no solution."""
    from dataclasses import replace

    from par4_pino.robot import Robot

    p = robot.params
    short = Robot(replace(p, arms=replace(p.arms, rod_length=0.2)), compiled=False)
    outward = np.arctan2(p.a[:, 1], p.a[:, 0])  # arm direction in the base frame ≈ radial
    theta = np.array(
        [
            np.arctan2(*(p.R[i].T @ [np.cos(outward[i]), np.sin(outward[i]), 0])[[1, 0]])
            for i in range(4)
        ]
    )
    b = short.joint_positions(np.zeros(4), theta).b
    assert np.linalg.norm(b[0] - b[2]) > 2 * 0.2 + 0.2
    with pytest.raises(ConvergenceError, match="forward kinematics"):
        short.forward_kinematics(theta)


def test_path_across_the_branch_switch_is_refused(robot):
    """Near |y| ≈ 0.23 m at z = −0.45 limb 3's two IK roots put the elbow equally far from
    the base axis: a path across it would make θ jump while χ moves smoothly."""
    from par4_pino.errors import BranchSwitchError

    with pytest.raises(BranchSwitchError) as exc:
        robot.trajectory(start=(0, 0.15, -0.45), end=(0, 0.3, -0.45), lift=0.0, rotation=0.0)
    assert exc.value.limb in (1, 2, 3, 4) and 0 < exc.value.time < 0.5
    assert abs(exc.value.jump) > 0.5
    assert isinstance(exc.value, WorkspaceError)  # a workspace problem for callers


def test_every_limb_singular_at_once_is_detected(robot):
    """x = y = 0 with both sub-platforms at one height (φ = −Δz0/p) is symmetric: lowering the
    platform stretches all four limbs together, every w̃_i → 0 at once. The ratio
    max|w̃|/min|w̃| stays ~1 there; the measure 1/min|w̃| does not."""
    p = robot.params
    phi = -p.platform.height_offset / p.pitch
    lo, hi = -0.45, -1.2
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        margin = robot.reach(np.array([0.0, 0.0, mid, phi])).margin
        lo, hi = (mid, hi) if np.min(margin) > 0 else (lo, mid)
    chi = np.array([0.0, 0.0, lo, phi])
    theta = robot.reach(chi).theta  # touching sub-platforms: not the working mode...
    s = robot.singularity(theta, chi)  # ...but the measure applies to any configuration
    assert np.all(np.abs(s.w) < 1e-3)  # all four limbs stretched
    assert np.max(np.abs(s.w)) / np.min(np.abs(s.w)) < 10  # what the ratio would have said
    with pytest.raises(SingularityError) as exc:
        s.check(robot.singularity_limit)
    assert exc.value.which == "J_theta"
    with pytest.raises(WorkspaceError, match="sub-platforms too close"):
        robot.jacobian(theta, chi)


def test_a_given_chi_is_checked_against_theta(robot):
    chi, theta = workspace_sample(robot, 3, seed=21)
    with pytest.raises(ValueError, match="shape of theta"):
        robot.mass_matrix(theta, chi=chi[0])
    with pytest.raises(ValueError, match="does not close"):
        robot.gravity(theta[0], chi=chi[1])
    np.testing.assert_allclose(robot.gravity(theta, chi=chi), robot.gravity(theta), atol=1e-9)


def test_bad_robot_options():
    from par4_pino.robot import Robot

    for limit in (float("nan"), 1.0, -5.0):
        with pytest.raises(ValueError, match="singularity_limit"):
            Robot(singularity_limit=limit)
    km = Robot(compiled=False).kinematic_model
    with pytest.raises(ValueError, match="'up' or 'low'"):
        km.jac_sub(km.chi, km.theta, "middle")
