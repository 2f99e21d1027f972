"""The parameter file: the default robot, and a ParameterError for every kind of bad file."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from par4_pino.errors import ParameterError
from par4_pino.params import DEFAULT_ROBOT_FILE, load_robot
from par4_pino.params.robot import parameters_from_dict


def test_default_robot_matches_table_1_and_issue_geometry():
    p = load_robot()
    assert p.arms.inner_mass == 0.073 and p.arms.rod_mass == 0.421
    assert p.platform.upper_mass == 0.955 and p.platform.lower_mass == 1.180
    assert p.arms.inner_length == 0.300 and p.arms.rod_length == 0.550
    np.testing.assert_allclose(p.a[0], [0.280, 0.114, 0.0])
    np.testing.assert_allclose(np.linalg.norm(p.u, axis=1), 1.0, atol=1e-15)
    # u_i = Rz(α) Ry(β) e_z = (cos α sin β, sin α sin β, cos β)
    al, be = np.radians([-15.0, 15, -15, 15]), np.radians([-45.0, 45, 45, -45])
    np.testing.assert_allclose(
        p.u,
        np.stack([np.cos(al) * np.sin(be), np.sin(al) * np.sin(be), np.cos(be)], 1),
        atol=1e-15,
    )
    assert p.on_upper.tolist() == [1.0, 0.0, 1.0, 0.0]
    assert math.isclose(p.pitch, 0.04 / (2 * math.pi))


def test_parameters_are_frozen_and_fingerprinted():
    p = load_robot()
    with pytest.raises(AttributeError):
        p.gravity = 1.0  # type: ignore[misc]
    assert p.fingerprint() == load_robot(DEFAULT_ROBOT_FILE).fingerprint()


def _data():
    return tomllib.loads(DEFAULT_ROBOT_FILE.read_text())


@pytest.mark.parametrize(
    ("edit", "field", "reason"),
    [
        (lambda d: d["arms"].pop("rod_mass"), "arms.rod_mass", "missing"),
        (lambda d: d.pop("platform"), "platform", "missing"),
        (lambda d: d["arms"].__setitem__("rod_colour", 1.0), "arms.rod_colour", "unknown"),
        (lambda d: d.__setitem__("extra", {}), "extra", "unknown"),
        (lambda d: d["arms"].__setitem__("rod_length", float("nan")), "arms.rod_length", "finite"),
        (lambda d: d["arms"].__setitem__("inner_mass", -0.1), "arms.inner_mass", "positive"),
        (lambda d: d["arms"].__setitem__("inner_length", 0.0), "arms.inner_length", "positive"),
        (lambda d: d["arms"].__setitem__("rod_spacing", -0.01), "arms.rod_spacing", "negative"),
        (lambda d: d["base"]["alpha_deg"].pop(), "base.alpha_deg", "4 entries"),
        (lambda d: d["base"]["joint_centres"].append([0, 0, 0]), "base.joint_centres", "4 entries"),
        (
            lambda d: d["platform"].__setitem__("limb_platform", ["upper"] * 4),
            "platform.limb_platform",
            "each sub-platform",
        ),
        (
            lambda d: d["platform"]["limb_platform"].__setitem__(0, "middle"),
            "platform.limb_platform",
            "'upper' or 'lower'",
        ),
        (lambda d: d["arms"].__setitem__("rod_mass", "heavy"), "arms.rod_mass", "number"),
        (lambda d: d["platform"].__setitem__("shaft_mass", 2.0), "platform.shaft_mass", "less"),
    ],
)
def test_bad_parameters_name_the_field_and_reason(edit, field, reason):
    d = _data()
    edit(d)
    with pytest.raises(ParameterError) as exc:
        parameters_from_dict(d, source="test.toml")
    assert exc.value.field == field
    assert reason in str(exc.value)
    assert "test.toml" in str(exc.value)


def test_bad_files(tmp_path):
    with pytest.raises(ParameterError, match="cannot read"):
        load_robot(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("this is = = not toml")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_robot(bad)
    assert isinstance(ParameterError("x", "y"), ValueError)


def test_every_error_pickles_with_its_evidence():
    """Errors cross process-pool and Dask boundaries: they must unpickle intact."""
    import pickle

    from par4_pino.errors import (
        BranchSwitchError,
        ConvergenceError,
        DriftError,
        ForwardKinematicsError,
        OutputError,
        SingularityError,
        WorkspaceError,
    )

    errors = [
        ParameterError("arms.rod_mass", "must be positive", "x.toml"),
        WorkspaceError(2, (0.0, 0.1, -0.9, 0.0), time=0.25),
        SingularityError("J_theta", 2e3, 1e3, limb=3, time=0.1, pose=(0, 0, -0.7, 0)),
        ConvergenceError("forward kinematics", 1e-3, 48),
        ForwardKinematicsError((0.1, 0.2, 0.3, 0.4), 1e-3, 48, limb=2, sample=7),
        DriftError(2e-6, 1e-6, 0.25, "closure rod1_plus_end=C1_plus", "reduce dt"),
        BranchSwitchError(3, (0.0, 0.23, -0.45, 0.0), 0.26, 2.6),
        OutputError("/x/y", "no such directory"),
    ]
    for err in errors:
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is type(err) and str(back) == str(err)
        assert back.__dict__ == err.__dict__
