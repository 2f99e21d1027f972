"""``Robot.reach``: the closed-form IK without its checks, for sampling a workspace.

Oracles: the numpy closed form of the reach margin (:func:`par4_pino.params.robot.home_reach`,
written apart from the CasADi one), eq (1) itself (the rod lengths at the returned θ) and the
checked :meth:`Robot.inverse_kinematics`. Tolerances: 1e-12 (round-off of the same closed
form); rod lengths to 1e-12 m.
"""

from __future__ import annotations

import numpy as np
import pytest

from par4_pino.errors import WorkspaceError
from par4_pino.params.robot import HOME_POSE, home_reach


def _poses(n: int, seed: int) -> np.ndarray:
    """Poses from a box wider than the workspace, so both kinds are drawn."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array([-0.4, -0.4, -0.9, -7.0]), np.array([0.4, 0.4, 0.0, 7.0])
    return lo + (hi - lo) * rng.random((n, 4))


def test_reach_at_home_is_the_checked_inverse_kinematics(robot):
    r = robot.reach(np.array(HOME_POSE))
    assert r.theta.shape == r.margin.shape == (4,) and r.reachable
    np.testing.assert_array_equal(r.theta, robot.inverse_kinematics(np.array(HOME_POSE)))


def test_margins_are_the_numpy_closed_form_and_never_raise(robot):
    chis = _poses(300, seed=3)
    r = robot.reach(chis)  # unreachable poses included: no exception
    ours = np.array([home_reach(robot.params, c) for c in chis])
    np.testing.assert_allclose(r.margin, ours, rtol=1e-12, atol=1e-12)
    assert r.reachable.shape == (300,)
    assert r.reachable.any() and (~r.reachable).any()  # both kinds were drawn
    np.testing.assert_array_equal(r.reachable, np.all(ours >= 0, axis=1))


def test_a_reached_pose_closes_every_rod_and_an_unreached_one_is_refused(robot):
    chis = _poses(200, seed=4)
    r = robot.reach(chis)
    ok = r.reachable
    assert np.max(robot.rod_residual(chis[ok], r.theta[ok])) <= 1e-12  # [m], eq (1)
    for chi, margin in zip(chis[~ok][:5], r.margin[~ok][:5], strict=True):
        with pytest.raises(WorkspaceError) as info:
            robot.inverse_kinematics(chi)
        # refused for its mode (checked first) or for the first limb that cannot reach it
        assert info.value.mode is not None or info.value.limb == int(np.argmax(margin < 0)) + 1
