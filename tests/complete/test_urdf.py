"""The generated URDF: in sync with the parameters, loadable, physically valid, and consistent
between Pinocchio and yourdfpy.

Tolerances: forward kinematics compares products of a dozen 4×4 transforms of O(1) entries,
so agreement to 1e-12 m (≈ 10⁴ ε) is a real test; masses and inertias are written with
shortest round-trip float text and compared exactly or to 1e-15 relative.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from par4_pino._io import OutputError
from par4_pino.complete import urdf as gen
from par4_pino.complete.model import CompleteModel
from par4_pino.kinematics import KinematicModel
from par4_pino.params import load_robot

VARIANTS = [False, True]


@pytest.fixture(scope="module")
def params():
    return load_robot()


@pytest.fixture(scope="module")
def texts(params):
    return {lumped: gen.generate_urdf(params, lumped=lumped) for lumped in VARIANTS}


def _inertials(text: str) -> dict[str, tuple[float, np.ndarray, np.ndarray]]:
    """link -> (mass, com, 3×3 inertia) parsed from URDF text."""
    out = {}
    for link in ET.fromstring(text).iter("link"):
        ine = link.find("inertial")
        if ine is None:
            continue
        com = np.array([float(x) for x in ine.find("origin").get("xyz").split()])
        a = {k: float(v) for k, v in ine.find("inertia").attrib.items()}
        inertia = np.array(
            [
                [a["ixx"], a["ixy"], a["ixz"]],
                [a["ixy"], a["iyy"], a["iyz"]],
                [a["ixz"], a["iyz"], a["izz"]],
            ]
        )
        out[link.get("name")] = (float(ine.find("mass").get("value")), com, inertia)
    return out


# ----------------------------------------------------------------------------- sync


def test_committed_files_equal_fresh_generation(params):
    assert gen.stale_files(params) == [], "run `python -m par4_pino.complete.urdf` and commit"


def test_generation_is_deterministic_and_cli_writes_and_checks(params, tmp_path):
    assert gen.generate_urdf(params) == gen.generate_urdf(params)
    assert gen.main(["--out", str(tmp_path)]) == 0
    for name, text in gen.generated_files(params).items():
        assert (tmp_path / name).read_text(encoding="utf-8") == text
    assert gen.main(["--out", str(tmp_path), "--check"]) == 0
    (tmp_path / gen.URDF_LUMPED_FILE).write_text("<robot/>", encoding="utf-8")
    assert gen.main(["--out", str(tmp_path), "--check"]) == 1
    assert gen.stale_files(params, tmp_path) == [gen.URDF_LUMPED_FILE]


def test_files_ship_inside_the_package():
    """The committed files are package data (a wheel carries them, see test_wheel.py)."""
    import tomllib
    from pathlib import Path

    import par4_pino

    assert gen.URDF_DIR == Path(par4_pino.__file__).parent / "urdf"
    root = Path(par4_pino.__file__).parents[1]
    data = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))
    patterns = data["tool"]["setuptools"]["package-data"]["par4_pino"]
    for fname in gen.generated_files(load_robot()):
        assert any(Path("urdf", fname).match(p) for p in patterns), fname


def test_regeneration_never_writes_into_an_installed_package(tmp_path, monkeypatch, capsys):
    """Without --out, `python -m par4_pino.complete.urdf` writes only into a source checkout."""
    installed = tmp_path / "site-packages" / "par4_pino" / "urdf"
    installed.mkdir(parents=True)
    monkeypatch.setattr(gen, "URDF_DIR", installed)
    assert gen.main([]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a source checkout" in err and str(installed) in err
    assert not any(installed.iterdir())
    with pytest.raises(OutputError, match="not a source checkout"):
        gen.write_urdf()
    assert gen.main(["--out", str(tmp_path / "out")]) == 0  # an explicit directory is fine
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(
        gen.generated_files(load_robot())
    )


def test_par4_urdf_writes_the_files_of_any_robot(tmp_path, capsys):
    from par4_pino.cli import main
    from par4_pino.params import DEFAULT_ROBOT_FILE

    text = DEFAULT_ROBOT_FILE.read_text(encoding="utf-8")
    assert "rod_length = 0.550" in text
    other = tmp_path / "longer.toml"
    other.write_text(text.replace("rod_length = 0.550", "rod_length = 0.600"), encoding="utf-8")
    assert main(["urdf", str(tmp_path / "out"), "--robot", str(other)]) == 0
    out = capsys.readouterr().out
    params = load_robot(other)
    for fname, content in gen.generated_files(params).items():
        assert (tmp_path / "out" / fname).read_text(encoding="utf-8") == content
        assert fname in out
    model = pin.buildModelFromUrdf(str(tmp_path / "out" / gen.URDF_FILE))
    rod = model.frames[model.getFrameId("rod1_plus_end")].placement.translation
    np.testing.assert_allclose(rod, [0.600, 0, 0], rtol=0, atol=1e-15)
    assert gen.stale_files(params, tmp_path / "out") == []
    assert gen.stale_files(load_robot(), tmp_path / "out") != []  # another robot's files


def test_variants_differ_only_in_mass_distribution(texts):
    a, b = (ET.fromstring(texts[v]) for v in VARIANTS)
    for tag in ("joint", "link"):
        assert [e.get("name") for e in a.iter(tag)] == [e.get("name") for e in b.iter(tag)]
    strip = [ET.tostring(j) for j in a.iter("joint")], [ET.tostring(j) for j in b.iter("joint")]
    assert strip[0] == strip[1]


# ----------------------------------------------------------------------------- loading


@pytest.mark.parametrize("fname", [gen.URDF_FILE, gen.URDF_LUMPED_FILE])
def test_loads_in_pinocchio_and_yourdfpy(fname):
    path = gen.URDF_DIR / fname
    raw = pin.buildModelFromUrdf(str(path))
    # 20 limb joints + free-flyer (nv 6) + phi + helix + helix_lift (mimic parsed as a joint)
    assert (raw.nv, raw.njoints) == (29, 25)
    robot = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)
    assert robot.validate()
    assert robot.joint_map["helix_lift"].mimic.joint == "helix"
    assert set(gen.frame_names()) <= set(robot.link_map)


def test_sidecar_names_existing_joints_and_frames(params):
    spec = json.loads((gen.URDF_DIR / gen.CLOSURES_FILE).read_text(encoding="utf-8"))
    model = CompleteModel(params).model
    assert spec["actuated"] == ["theta1", "theta2", "theta3", "theta4"]
    for name in spec["actuated"]:
        assert model.existJointName(name)
    pairs = [(c["frame1"], c["frame2"]) for c in spec["closed_loop"]]
    assert pairs == list(gen.closure_pairs()) and len(pairs) == 8
    assert all(c["type"] == "3D" for c in spec["closed_loop"])
    for f1, f2 in pairs:
        assert model.existFrame(f1) and model.existFrame(f2)
    assert spec["helical"]["pitch_m_per_rad"] == pytest.approx(-params.pitch, rel=1e-15)
    assert spec["frames"] == list(gen.frame_names())


# ----------------------------------------------------------------------------- mass properties


@pytest.mark.parametrize("lumped", VARIANTS)
def test_link_masses_are_those_of_table_1(params, texts, lumped):
    ine = _inertials(texts[lumped])
    arms, plat = params.arms, params.platform
    for i in gen.LIMBS:
        assert ine[f"arm{i}"][0] == arms.inner_mass == 0.073
        for s in gen.SIDES:
            assert ine[f"rod{i}_{s}"][0] == arms.rod_mass == 0.421
    assert ine["upper_platform"][0] == plat.upper_mass == 0.955
    low = ine["lower_platform"][0] + ine["shaft"][0]
    assert low == pytest.approx(plat.lower_mass, rel=1e-15) and plat.lower_mass == 1.180
    assert ine["shaft"][0] == plat.shaft_mass
    assert len(ine) == 4 + 8 + 3  # nothing else carries mass
    model = CompleteModel(params, lumped=lumped).model
    total = 4 * 0.073 + 8 * 0.421 + 0.955 + 1.180
    assert pin.computeTotalMass(model) == pytest.approx(total, rel=1e-14)


@pytest.mark.parametrize("lumped", VARIANTS)
def test_every_inertia_is_physical(texts, lumped):
    for name, (mass, com, inertia) in _inertials(texts[lumped]).items():
        assert mass > 0 and np.all(np.isfinite(com)) and np.all(np.isfinite(inertia)), name
        np.testing.assert_array_equal(inertia, inertia.T)
        ev = np.linalg.eigvalsh(inertia)
        semidefinite_ok = lumped and (name.startswith(("rod", "arm")) or name == "shaft")
        if semidefinite_ok:
            assert ev.min() >= 0.0, name
        else:
            assert ev.min() > 0.0, name
        # triangle inequality of the principal moments; thin discs reach equality exactly
        # (m R²/4 + m R²/4 = m R²/2), hence a slack of a few ulps of the trace
        slack = 1e-12 * ev.sum()
        assert ev[0] + ev[1] >= ev[2] - slack, name


def test_lumped_mass_distribution_is_the_simplified_models(params, texts):
    ine = _inertials(texts[True])
    b, l = params.arms.inner_length, params.arms.rod_length
    m_b, m_l = params.arms.inner_mass, params.arms.rod_mass
    for i in gen.LIMBS:
        m, com, inertia = ine[f"arm{i}"]
        # about the actuated axis (link z) through A_i: parallel-axis theorem
        assert inertia[2, 2] + m * (com[0] ** 2 + com[1] ** 2) == pytest.approx(
            m_b * b**2 / 3, rel=1e-15
        )
        for s in gen.SIDES:
            m, com, inertia = ine[f"rod{i}_{s}"]
            np.testing.assert_allclose(com, [l / 2, 0, 0], rtol=0, atol=0)
            assert inertia[0, 0] == 0.0  # axial
            assert inertia[1, 1] == inertia[2, 2] == pytest.approx(m_l * l**2 / 4, rel=1e-15)
    assert not np.any(ine["shaft"][2])
    # the complete variant is really different (solid rods: m(3r² + l²)/12)
    rod = _inertials(texts[False])["rod1_plus"][2]
    r = params.arms.rod_radius
    assert rod[1, 1] == pytest.approx(m_l * (3 * r**2 + l**2) / 12, rel=1e-15)
    assert _inertials(texts[False])["shaft"][2][2, 2] == pytest.approx(
        params.platform.shaft_inertia, rel=1e-12
    )


def test_every_body_has_visual_geometry(texts):
    root = ET.fromstring(texts[False])
    materials = {m.get("name") for m in root.findall("material")}
    for link in root.iter("link"):
        if link.find("inertial") is not None or link.get("name") in ("base",):
            visuals = link.findall("visual")
            assert visuals, link.get("name")
            for v in visuals:
                assert v.find("material").get("name") in materials


# ----------------------------------------------------------------------------- kinematics


def _sample_states(params, n, seed):
    F = KinematicModel(params).functions()
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        chi = np.array([0, 0, -0.45, 0]) + rng.uniform(-1, 1, 4) * [0.1, 0.08, 0.04, np.pi]
        theta, margin = (np.array(x).ravel() for x in F["ik"](chi))
        if margin.min() > 1e-3:
            out.append((chi, theta))
    return out


def _yourdfpy_cfg(model: pin.Model, q: np.ndarray, robot: yourdfpy.URDF) -> dict[str, float]:
    cfg = {}
    for name in robot.actuated_joint_names:
        if name == gen.FREE_FLYER_JOINT:
            continue
        j = model.getJointId(name)
        cfg[name] = float(q[model.idx_qs[j]])
    return cfg


@pytest.mark.parametrize("lumped", VARIANTS)
def test_yourdfpy_kinematics_agrees_with_pinocchio(params, lumped):
    """yourdfpy ignores a floating joint's configuration (it uses only <origin>), so frames
    behind the free-flyer are compared as T_world = T_ff(q) · T_lower_platform→frame from
    yourdfpy; the mimic helix_lift is evaluated by yourdfpy itself (written after the
    floating joint so its DoF index is right)."""
    cm = CompleteModel(params, lumped=lumped)
    m, d = cm.model, cm.model.createData()
    fname = gen.URDF_LUMPED_FILE if lumped else gen.URDF_FILE
    robot = yourdfpy.URDF.load(str(gen.URDF_DIR / fname), build_scene_graph=True, load_meshes=False)
    ff = m.getJointId(gen.FREE_FLYER_JOINT)
    behind = set()
    for f in m.frames:
        if f.parentJoint >= ff:
            behind.add(f.name)
    for chi, theta in _sample_states(params, 4, seed=3):
        q = cm.assemble(theta, chi=chi).q
        robot.update_cfg(_yourdfpy_cfg(m, q, robot))
        pin.framesForwardKinematics(m, d, q)
        T_ff = d.oMi[ff].homogeneous
        for name in gen.frame_names() + ("upper_platform", "shaft", "rod2_minus", "arm3"):
            T_pin = d.oMf[m.getFrameId(name)].homogeneous
            if name in behind:
                T_y = T_ff @ robot.get_transform(name, "lower_platform")
            else:
                T_y = robot.get_transform(name, "base")
            np.testing.assert_allclose(T_y, T_pin, rtol=0, atol=1e-12, err_msg=name)
