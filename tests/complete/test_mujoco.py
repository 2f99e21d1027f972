"""The MJCF of :mod:`par4_pino.complete.mjcf` in MuJoCo against the Pinocchio complete model.

Oracles: the URDF's inertial elements (bodies and inertias, compared exactly: the converter
copies the shortest round-trip float text), Pinocchio's frame placements (kinematics to
1e-12 m, a dozen 4×4 products of O(1) entries), and :class:`CompletePlant` (dynamics).

Dynamics tolerance. Both simulators start from one :meth:`CompleteModel.assemble` state at
mid-cycle (θ̇ up to ~6 rad/s) and get the same feedforward torque sequence, each row held
for 1e-4 s, for 0.1 s. Measured: max |Δθ| = 8e-9 rad (MuJoCo RK4 at 1e-4 s against our
velocity Verlet at 1e-4 s, whose own error is ~1e-8). The bound 1e-6 rad is 100× that and
1000× tighter than the 1e-3 rad asked of it; with MuJoCo's default (soft) equality settings
the same run misses by 1e-2 rad, so the bound does discriminate.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from par4_pino.complete import urdf as gen
from par4_pino.complete.mjcf import (
    MjcfLayout,
    generate_mjcf,
    mujoco_state,
    mujoco_theta,
    write_mjcf,
)
from par4_pino.complete.model import CompleteModel

mujoco = pytest.importorskip("mujoco", reason="mujoco is in the test extra")

DT = 1e-4  # the control sample [s]
DURATION = 0.1  # [s]
K0 = 2000  # start at t = 0.2 s, mid-cycle, where the joints move fastest
THETA_TOL = 1e-6  # [rad], see the module docstring


@pytest.fixture(scope="module")
def cm(robot):
    return CompleteModel(robot.params)


@pytest.fixture(scope="module")
def mjcf_file(robot, tmp_path_factory):
    return write_mjcf(tmp_path_factory.mktemp("mjcf") / "par4_pino.xml", robot.params)


@pytest.fixture(scope="module")
def mj(mjcf_file):
    return mujoco.MjModel.from_xml_path(str(mjcf_file))


def test_same_bodies_and_inertias_as_the_urdf(robot, mj):
    root = ET.fromstring(gen.generate_urdf(robot.params))
    n_massive = 0
    for link in root.iter("link"):
        ine = link.find("inertial")
        if ine is None:
            continue
        n_massive += 1
        body = mj.body(link.get("name"))
        a = {k: float(v) for k, v in ine.find("inertia").attrib.items()}
        assert body.mass[0] == float(ine.find("mass").get("value")), link.get("name")
        com = [float(x) for x in ine.find("origin").get("xyz").split()]
        np.testing.assert_array_equal(body.ipos, com)
        np.testing.assert_array_equal(body.inertia, [a["ixx"], a["iyy"], a["izz"]])
        np.testing.assert_array_equal(body.iquat, [1, 0, 0, 0])
    # nothing else carries mass
    moving_mass = mj.body_mass[mj.body_dofnum > 0]
    assert np.count_nonzero(mj.body_mass) == n_massive == np.count_nonzero(moving_mass) == 15
    assert mj.body_mass.sum() == pytest.approx(4 * 0.073 + 8 * 0.421 + 0.955 + 1.180, rel=1e-14)
    assert mj.opt.gravity[2] == -robot.params.gravity


def test_constraints_actuators_and_options(robot, mj):
    eq = {mj.equality(i).name: i for i in range(mj.neq)}
    for f1, f2 in gen.closure_pairs():
        e = mj.equality(f"{f1}={f2}")
        assert e.type[0] == mujoco.mjtEq.mjEQ_CONNECT
        assert mj.eq_objtype[e.id] == mujoco.mjtObj.mjOBJ_SITE
        assert (mj.site(int(e.obj1id[0])).name, mj.site(int(e.obj2id[0])).name) == (f1, f2)
    helix = mj.equality("helix_lift=mimic(helix)")
    assert helix.type[0] == mujoco.mjtEq.mjEQ_JOINT and len(eq) == 9
    assert mj.joint(int(helix.obj1id[0])).name == "helix_lift"
    assert mj.joint(int(helix.obj2id[0])).name == "helix"
    np.testing.assert_array_equal(helix.data[:5], [0, -robot.params.pitch, 0, 0, 0])
    assert [mj.joint(int(mj.actuator(k).trnid[0])).name for k in range(mj.nu)] == list(
        gen.ACTUATED_JOINTS
    )
    assert mj.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 and mj.opt.timestep == DT
    assert mj.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    # 4 + 16 hinges, free joint (6), phi, helix + helix_lift; 24 + 1 constraint rows
    assert (mj.nq, mj.nv, mj.nu) == (30, 29, 4)
    assert set(gen.frame_names()) <= {mj.site(i).name for i in range(mj.nsite)}


def test_layout_without_mujoco_matches_mujoco(mjcf_file, mj):
    layout = MjcfLayout(mjcf_file.read_text(encoding="utf-8"))
    assert (layout.nq, layout.nv) == (mj.nq, mj.nv)
    for j in range(mj.njnt):
        name = mj.joint(j).name
        assert layout.joint(name).qposadr[0] == mj.jnt_qposadr[j], name
        assert layout.joint(name).dofadr[0] == mj.jnt_dofadr[j], name
    with pytest.raises(KeyError, match="no joint 'nope'"):
        layout.joint("nope")


def test_home_keyframe_is_assembled(mj):
    d = mujoco.MjData(mj)
    mujoco.mj_resetDataKeyframe(mj, d, mj.key("home").id)
    mujoco.mj_forward(mj, d)
    assert d.nefc == 25
    assert np.max(np.abs(d.efc_pos)) < 1e-12  # [m] and [m] of the screw


def test_sites_are_pinocchios_frames(robot, cm, mj):
    d = mujoco.MjData(mj)
    names = list(gen.frame_names())
    rng = np.random.default_rng(5)
    for _ in range(3):
        chi = np.array([0, 0, -0.45, 0]) + rng.uniform(-1, 1, 4) * [0.1, 0.08, 0.04, 3.0]
        theta = robot.inverse_kinematics(chi)
        asm = cm.assemble(theta, dtheta=rng.uniform(-3, 3, 4), chi=chi)
        d.qpos[:], d.qvel[:] = mujoco_state(mj, cm, asm.q, asm.v)
        mujoco.mj_forward(mj, d)
        sites = np.array([d.site(n).xpos for n in names])
        np.testing.assert_allclose(sites, cm.frame_positions(asm.q, names), rtol=0, atol=1e-12)
        np.testing.assert_array_equal(mujoco_theta(mj, d.qpos), theta)
        # the velocity map is consistent too: MuJoCo's constraint velocities vanish
        assert np.max(np.abs(d.efc_vel)) < 1e-11


def _run_both(robot, cm, mj):
    traj = robot.trajectory()
    n = int(round(DURATION / DT))
    tau = robot.feedforward(traj)[K0 : K0 + n]
    plant = cm.plant(traj.theta[K0], traj.dtheta[K0])
    asm = cm.assemble(traj.theta[K0], dtheta=traj.dtheta[K0])
    d = mujoco.MjData(mj)
    d.qpos[:], d.qvel[:] = mujoco_state(mj, cm, asm.q, asm.v)
    ours, theirs = plant.run(tau, DT), np.empty((n, 4))
    for k in range(n):
        d.ctrl[:] = tau[k]
        mujoco.mj_step(mj, d)
        theirs[k] = mujoco_theta(mj, d.qpos)
    return ours, theirs, d


def test_mujoco_follows_the_complete_plant(robot, cm, mj):
    ours, theirs, d = _run_both(robot, cm, mj)
    assert np.min(np.ptp(ours, axis=0)) > 0.1  # a real motion, not a standstill [rad]
    err = np.max(np.abs(ours - theirs))
    assert err <= THETA_TOL, f"max |theta_mujoco - theta_ours| = {err:.3g} rad"
    assert np.max(np.abs(d.efc_pos)) < 1e-6  # MuJoCo's loops stay closed [m]


def test_default_soft_equalities_would_miss(robot, cm, mjcf_file):
    """The tolerance discriminates: MuJoCo's default solref/solimp drift by ~1e-2 rad."""
    soft = mujoco.MjModel.from_xml_path(str(mjcf_file))
    soft.eq_solref[:] = (0.02, 1.0)
    soft.eq_solimp[:] = (0.9, 0.95, 0.001, 0.5, 2.0)
    ours, theirs, _ = _run_both(robot, cm, soft)
    assert np.max(np.abs(ours - theirs)) > 100 * THETA_TOL


def test_generation_is_deterministic(robot):
    assert generate_mjcf(robot.params) == generate_mjcf(robot.params)


def test_par4_mjcf_writes_the_model_and_refuses_an_unreachable_home(tmp_path, capsys):
    from par4_pino.cli import main

    path = tmp_path / "robot.xml"
    assert main(["mjcf", str(path), "--home", "0.05", "0.02", "-0.44", "0.5"]) == 0
    assert str(path) in capsys.readouterr().out
    mj = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(mj)
    mujoco.mj_resetDataKeyframe(mj, d, 0)
    mujoco.mj_forward(mj, d)
    assert np.max(np.abs(d.efc_pos)) < 1e-12
    np.testing.assert_allclose(d.body("lower_platform").xpos, [0.05, 0.02, -0.44], atol=1e-12)
    before = path.read_bytes()
    assert main(["mjcf", str(path), "--home", "1", "0", "-0.45", "0"]) == 1
    _, err = capsys.readouterr()
    assert err.count("\n") == 1 and "cannot reach pose" in err and err.startswith("par4: error:")
    assert path.read_bytes() == before  # the old file is left as it was
