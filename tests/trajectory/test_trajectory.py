"""The pick-and-place cycle (§III-C, Figs 4–5): the 4-5-6-7 polynomial, the task-space path,
its joint-space image, the spec's validation and the reach and singularity checks.

Finite-difference rule: a central difference with step h has truncation error
h²/6·max|f'''| plus round-off ε·max|f|/h. Each tolerance below is stated against the
magnitude of the compared quantity and is at least 20 times the error that rule predicts.
"""

from __future__ import annotations

import math
from dataclasses import fields, replace

import numpy as np
import pytest

from par4_pino.errors import SingularityError, WorkspaceError
from par4_pino.trajectory import PickAndPlaceSpec, Trajectory
from par4_pino.trajectory.pick_and_place import poly4567

DEFAULT = PickAndPlaceSpec()
#: A cycle that reaches up and out towards a parallel (J_chi) singularity, every sample of
#: which the IK can reach (found by sampling the workspace for large cond(J_chi)).
# Straight down towards the workspace boundary (reached at z ≈ −0.7543 m): reachable all the
# way, but the rods straighten and the Jacobians become singular before the end.
SINGULAR = dict(start=(0.0, 0.0, -0.45), end=(0.0, 0.0, -0.754286), rotation=0.0, lift=0.0)


def central(f, x, h):
    return (f(x + h) - f(x - h)) / (2 * h)


# ---------------------------------------------------------------------------------- s(τ)
def test_poly4567_derivatives_against_central_differences():
    tau = np.linspace(0.01, 0.99, 99)
    h = 1e-5
    derivs = poly4567(tau)
    # |s^(k)| <= ~1e4 for k <= 6 on [0, 1]: truncation <= 1e-10 * 1e4 / 6, round-off <= 1e-11.
    for k in range(3):
        fd = central(lambda x, k=k: poly4567(x)[k], tau, h)
        exact = derivs[k + 1]
        assert np.abs(exact).max() > 1.0  # a non-trivial derivative
        np.testing.assert_allclose(fd, exact, atol=1e-7 * np.abs(exact).max())


def test_poly4567_boundary_conditions_and_symmetry():
    s0 = poly4567(np.array(0.0))
    s1 = poly4567(np.array(1.0))
    assert [float(v) for v in s0] == [0.0, 0.0, 0.0, 0.0]
    assert float(s1[0]) == pytest.approx(1.0, abs=1e-14)
    for v in s1[1:]:
        assert float(v) == pytest.approx(0.0, abs=1e-11)
    tau = np.linspace(0, 1, 101)
    np.testing.assert_allclose(poly4567(tau)[0] + poly4567(1 - tau)[0], 1.0, atol=1e-14)
    assert float(poly4567(np.array(0.5))[0]) == pytest.approx(0.5, abs=1e-15)
    assert np.all(np.diff(poly4567(tau)[0]) > 0)  # monotone: no overshoot


# ---------------------------------------------------------------------------------- task space
@pytest.mark.parametrize(
    "spec",
    [
        DEFAULT,
        PickAndPlaceSpec(
            start=(0.05, -0.03, -0.47), end=(-0.08, 0.04, -0.42), lift=-0.01, rotation=-1.3,
            phi0=0.4, duration=0.8, dt=1e-3,
        ),
    ],
    ids=["default", "custom"],
)  # fmt: skip
def test_task_motion_derivatives_against_central_differences(spec):
    rng = np.random.default_rng(7)
    t = np.concatenate([rng.uniform(1e-3, spec.duration - 1e-3, 200), [spec.duration / 2]])
    h = 1e-6
    chi, dchi, ddchi, jerk = spec.task_motion(t)
    for k, value in enumerate((dchi, ddchi, jerk)):
        fd = central(lambda x, k=k: spec.task_motion(x)[k], t, h)
        scale = np.abs(value).max(axis=0) + 1e-12
        # truncation ≈ 1e-12/6 * |d³|, round-off ≈ 1e-16 * |f| / 1e-6: < 1e-8 of the scale
        np.testing.assert_allclose(fd / scale, value / scale, atol=1e-6, err_msg=f"order {k + 1}")


def test_cycle_boundary_conditions():
    spec = PickAndPlaceSpec(start=(-0.1, 0.02, -0.46), end=(0.12, -0.03, -0.46), lift=0.04,
                            rotation=1.1, phi0=-0.3)  # fmt: skip
    chi, dchi, ddchi, jerk = spec.task_motion(np.array([0.0, spec.duration]))
    np.testing.assert_allclose(chi[0], [*spec.start, spec.phi0], atol=1e-15)
    np.testing.assert_allclose(chi[1], [*spec.end, spec.phi0 + spec.rotation], atol=1e-14)
    for name, d in (("velocity", dchi), ("acceleration", ddchi), ("jerk", jerk)):
        np.testing.assert_allclose(d, 0.0, atol=1e-9, err_msg=f"{name} at rest")
    mid = spec.task_motion(np.array([spec.duration / 2]))[0][0]
    assert mid[2] == pytest.approx(-0.46 + spec.lift, abs=1e-15)  # the bump's top = lift
    np.testing.assert_allclose(mid[:2], (np.array(spec.start[:2]) + spec.end[:2]) / 2, atol=1e-15)
    z = spec.task_motion(spec.times())[0][:, 2]
    assert z.max() == pytest.approx(-0.46 + spec.lift, abs=1e-15)
    assert z.min() == pytest.approx(-0.46, abs=1e-15)


def test_default_cycle_numbers(robot):
    tr = robot.trajectory()
    assert isinstance(tr, Trajectory) and tr.spec == DEFAULT
    assert len(tr) == 5001 == DEFAULT.n_samples
    np.testing.assert_allclose(np.diff(tr.t), 1e-4, rtol=1e-9)
    assert tr.t[0] == 0.0 and tr.t[-1] == pytest.approx(0.5, abs=1e-15)
    assert tr.chi[0, 0] == -0.1525 and tr.chi[-1, 0] == pytest.approx(0.1525, abs=1e-15)
    np.testing.assert_array_equal(tr.chi[:, 1], 0.0)
    assert tr.chi[0, 2] == -0.45 and tr.chi[-1, 2] == pytest.approx(-0.45, abs=1e-15)
    assert tr.chi[2500, 2] == pytest.approx(-0.45 + 0.025, abs=1e-15)
    assert tr.chi[0, 3] == 0.0 and tr.chi[-1, 3] == pytest.approx(2 * math.pi, abs=1e-14)
    for arr in (tr.chi, tr.dchi, tr.ddchi, tr.jerk, tr.theta, tr.dtheta, tr.ddtheta):
        assert arr.shape == (5001, 4) and np.all(np.isfinite(arr))
    np.testing.assert_array_equal(tr.theta, robot.inverse_kinematics(tr.chi))
    d = tr.to_dict()
    assert len(d["t"]) == 5001 and d["spec"]["rotation"] == 2 * math.pi


# ---------------------------------------------------------------------------------- joint space
def test_joint_derivatives_against_differences_of_theta(robot):
    """θ̇ vs central differences of θ, θ̈ vs those of θ̇, on the default cycle at dt = 1e-5.

    Predicted truncation at h = 1e-5: ≈ 2e-7 rad/s for θ̇ (peak ≈ 3.5) and ≈ 2e-6 rad/s² for
    θ̈ (peak ≈ 40), i.e. ≤ 5e-8 of the peak; the tolerance is 1e-6 of the peak.
    """
    h = 1e-5
    tr = robot.trajectory(dt=h)
    for value, integral in ((tr.dtheta, tr.theta), (tr.ddtheta, tr.dtheta)):
        fd = (integral[2:] - integral[:-2]) / (2 * h)
        peak = np.abs(value).max()
        assert peak > 1.0
        np.testing.assert_allclose(fd, value[1:-1], atol=1e-6 * peak)
    for arr in (tr.dtheta, tr.ddtheta):  # at rest at both ends
        np.testing.assert_allclose(arr[[0, -1]], 0.0, atol=1e-9)


def test_joint_velocity_against_the_jacobian(robot):
    """θ̇ = J⁻¹ χ̇ with the Jacobian of eq (5), at seeded samples of the default cycle."""
    tr = robot.trajectory()
    k = np.random.default_rng(3).choice(len(tr), 40, replace=False)
    J = robot.jacobian(tr.theta[k], chi=tr.chi[k])
    np.testing.assert_allclose(
        np.einsum("nij,nj->ni", J, tr.dtheta[k]), tr.dchi[k], rtol=0, atol=1e-10
    )


# ---------------------------------------------------------------------------------- the spec
@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("start", (-0.12, 0.03, -0.47)),
        ("end", (0.1, -0.02, -0.43)),
        ("lift", 0.04),
        ("rotation", -math.pi),
        ("phi0", 0.7),
        ("duration", 0.35),
        ("dt", 5e-4),
    ],
)
def test_every_spec_field_is_configurable(robot, field, value):
    tr = robot.trajectory(**{field: value})
    assert getattr(tr.spec, field) == value
    assert tr.spec == replace(DEFAULT, **{field: value})
    spec = tr.spec
    assert len(tr) == int(round(spec.duration / spec.dt)) + 1
    assert tr.t[-1] == pytest.approx(spec.duration, abs=1e-12)
    np.testing.assert_allclose(tr.chi[0], [*spec.start, spec.phi0], atol=1e-15)
    np.testing.assert_allclose(tr.chi[-1], [*spec.end, spec.phi0 + spec.rotation], atol=1e-12)
    if field == "lift":
        assert tr.chi[:, 2].max() == pytest.approx(-0.45 + value, abs=1e-15)
    # the same trajectory from the spec object, and a spec overridden by keywords
    np.testing.assert_array_equal(robot.trajectory(spec).theta, tr.theta)
    np.testing.assert_array_equal(robot.trajectory(DEFAULT, **{field: value}).chi, tr.chi)
    assert {f.name for f in fields(PickAndPlaceSpec)} == {
        "start", "end", "lift", "rotation", "phi0", "duration", "dt"
    }  # fmt: skip


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"duration": -0.5}, "duration"),
        ({"duration": 0.0}, "duration"),
        ({"dt": 0.0}, "dt"),
        ({"dt": -1e-4}, "dt"),
        ({"dt": 0.6}, "dt"),
        ({"duration": 0.1, "dt": 0.2}, "dt"),
        ({"start": (float("nan"), 0.0, -0.45)}, "start"),
        ({"end": (0.1, float("inf"), -0.45)}, "end"),
        ({"start": (0.0, -0.45)}, "start"),
        ({"end": (0.0, 0.0, -0.45, 0.0)}, "end"),
        ({"lift": float("nan")}, "lift"),
        ({"rotation": float("inf")}, "rotation"),
        ({"phi0": float("nan")}, "phi0"),
        ({"duration": float("inf")}, "duration"),
    ],
)
def test_bad_spec_raises_value_error_naming_the_field(robot, changes, field):
    with pytest.raises(ValueError, match=rf"trajectory {field}\b"):
        PickAndPlaceSpec(**changes)
    with pytest.raises(ValueError, match=rf"trajectory {field}\b"):
        robot.trajectory(**changes)


# ---------------------------------------------------------------------------------- checks
@pytest.mark.parametrize(
    "changes",
    [{"lift": 1.0}, {"start": (0.6, 0.0, -0.45)}, {"end": (0.0, 0.0, -0.9)}],
    ids=["lift", "start", "end"],
)
def test_unreachable_trajectory_names_the_first_time_and_limb(robot, changes):
    spec = PickAndPlaceSpec(**changes)
    with pytest.raises(WorkspaceError) as info:
        robot.trajectory(spec)
    err = info.value
    assert err.time is not None and 1 <= err.limb <= 4
    assert f"limb {err.limb}" in str(err) and f"t = {err.time:.6g} s" in str(err)
    # independently: every sample before err.time is reachable, the one at err.time is not
    t = spec.times()
    k = int(np.argmin(np.abs(t - err.time)))
    chi = spec.task_motion(t)[0]
    np.testing.assert_allclose(err.pose, chi[k], atol=1e-15)
    if k:
        robot.inverse_kinematics(chi[:k])
    with pytest.raises(WorkspaceError) as single:
        robot.inverse_kinematics(chi[k])
    assert single.value.limb == err.limb


def test_singular_trajectory_raises_singularity_error(robot):
    spec = PickAndPlaceSpec(**SINGULAR)
    t = spec.times()
    chi = spec.task_motion(t)[0]
    theta = robot.inverse_kinematics(chi)  # reachable all along: no WorkspaceError
    with pytest.raises(SingularityError) as info:
        robot.trajectory(spec)
    err = info.value
    assert err.which in ("J_chi", "J_theta") and err.time is not None
    assert err.condition > robot.singularity_limit
    assert f"t = {err.time:.6g} s" in str(err)
    # independently: the first sample past the limit is the one reported
    s = robot.singularity(theta, chi)
    worst = np.maximum(s.cond_chi, s.cond_theta)
    k = int(np.argmax(worst > robot.singularity_limit))
    assert worst[k] > robot.singularity_limit and np.all(worst[:k] <= robot.singularity_limit)
    assert t[k] == err.time
    # a robot that accepts a larger condition number follows the same path further
    from par4_pino.robot import Robot

    lenient = Robot(robot.params, singularity_limit=10 * worst.max())
    assert len(lenient.trajectory(spec)) == len(t)


def test_dt_must_divide_the_duration():
    with pytest.raises(ValueError, match="must divide"):
        PickAndPlaceSpec(duration=0.5, dt=0.3)
    assert PickAndPlaceSpec(duration=0.5, dt=0.1).times()[-1] == pytest.approx(0.5)
