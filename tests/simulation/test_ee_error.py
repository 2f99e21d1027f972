"""The end-effector tracking error of a run: the plant's pose against the reference's.

Oracle: the pose each engine records is the robot's forward kinematics of the recorded θ
(solved anew, warm-started at the reference pose: 1e-9 m or rad, FK's convergence), and the
metrics are the norms of its difference with χ_d, recomputed here.
"""

from __future__ import annotations

import numpy as np
import pytest

from par4_pino import simulate
from par4_pino.simulation import SimulationResult


@pytest.mark.parametrize("engine", ["reference", "compiled"])
def test_pose_is_fk_of_theta_and_metrics_are_its_error(robot, engine, tmp_path):
    r = simulate("tfpd", robot=robot, engine=engine)
    assert r.chi.shape == r.chi_d.shape == (len(r.t), 4)
    for k in (0, 7, 480, 2500, len(r.t) - 1):
        fk = robot.forward_kinematics(r.theta[k], guess=r.chi[k])
        np.testing.assert_allclose(r.chi[k], fk, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(r.chi_d, robot.trajectory().chi)
    m = r.metrics()
    dp = np.linalg.norm(r.chi[:, :3] - r.chi_d[:, :3], axis=1)
    dphi = r.chi[:, 3] - r.chi_d[:, 3]
    late = r.t >= m.settle_time
    assert m.ee_rms_position_mm == pytest.approx(1e3 * np.sqrt(np.mean(dp**2)), rel=1e-12)
    assert m.ee_max_position_mm_after == pytest.approx(1e3 * dp[late].max(), rel=1e-12)
    assert m.ee_max_rotation_mrad_after == pytest.approx(1e3 * np.abs(dphi[late]).max(), rel=1e-12)
    assert 0 < m.ee_max_position_mm_after < m.ee_rms_position_mm  # converged after the transient
    back = SimulationResult.load(r.save(tmp_path / "r.npz"))
    np.testing.assert_array_equal(back.chi, r.chi)
    assert back.metrics().to_dict() == m.to_dict()


def test_engines_record_the_same_pose(robot):
    a = simulate("tffpd", robot=robot, engine="reference")
    b = simulate("tffpd", robot=robot, engine="compiled")
    np.testing.assert_allclose(a.chi, b.chi, rtol=0, atol=1e-9)
