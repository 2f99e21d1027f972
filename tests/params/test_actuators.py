"""``[actuators]`` and ``[payload]`` of the parameter file: parsing, validation, the envelope.

Oracles: the values written in the file (and the class defaults they document), the
torque-speed envelope computed by hand at chosen speeds (on the knee, between, at and beyond
the maximum, negative speeds), and the existing fingerprint of the default robot (the new
sections at their defaults must not change it, so every compiled cache stays valid).
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from par4_pino.errors import Par4Error, ParameterError
from par4_pino.params import (
    DEFAULT_ROBOT_FILE,
    ActuatorParameters,
    PayloadParameters,
    load_robot,
)
from par4_pino.params.robot import ACTUATOR_DEFAULTS, parameters_from_dict


def _data() -> dict:
    return tomllib.loads(DEFAULT_ROBOT_FILE.read_text(encoding="utf-8"))


def test_the_default_file_holds_the_documented_defaults():
    p = load_robot()
    assert p.actuators == ActuatorParameters()
    assert p.payload == PayloadParameters()
    assert p.actuators.peak_torque == (100.0,) * 4  # the paper's saturation, Fig. 12
    for key, value in ACTUATOR_DEFAULTS.items():
        expect = None if value is None else (float(value),) * 4
        assert getattr(p.actuators, key) == expect, key
    data = _data()
    assert set(data["actuators"]) == set(ACTUATOR_DEFAULTS) - {"knee_speed"}  # optional
    assert data["payload"] == {"mass": 0.0, "inertia_zz": 0.0}


def test_both_sections_are_optional_and_leave_the_fingerprint():
    data = _data()
    full = parameters_from_dict(data)
    del data["actuators"], data["payload"]
    bare = parameters_from_dict(data)
    assert bare == full
    # the fingerprint the default robot had before the sections existed (cache keys)
    assert bare.fingerprint() == full.fingerprint() == "6a5b87856d23d1d6"


def test_per_joint_lists_and_scalars(tmp_path):
    text = DEFAULT_ROBOT_FILE.read_text(encoding="utf-8")
    text = text.replace("peak_torque = 100.0", "peak_torque = [100, 90.5, 80, 70]")
    text = text.replace("# knee_speed = 20.0", "knee_speed = [20.0, 10, 5, 25]").replace(
        "gear_ratio = 1.0", "gear_ratio = 12"
    )
    text = text.replace("rotor_inertia = 0.0", "rotor_inertia = [1e-5, 2e-5, 0, 4e-5]")
    text = text.replace("mass = 0.0 ", "mass = 1.5 ")
    f = tmp_path / "r.toml"
    f.write_text(text, encoding="utf-8")
    p = load_robot(f)
    a = p.actuators
    assert a.peak_torque == (100.0, 90.5, 80.0, 70.0)
    assert a.knee_speed == (20.0, 10.0, 5.0, 25.0)
    assert a.gear_ratio == (12.0,) * 4
    np.testing.assert_allclose(a.reflected_inertia, 144 * np.array([1e-5, 2e-5, 0, 4e-5]))
    assert all(isinstance(v, float) for v in a.peak_torque + a.gear_ratio)
    assert p.payload == PayloadParameters(mass=1.5)
    assert p.fingerprint() != load_robot().fingerprint()


BAD = [
    ("peak_torque", 0.0, "must be positive"),
    ("peak_torque", -100.0, "must be positive"),
    ("peak_torque", math.nan, "must be finite"),
    ("peak_torque", [100, 100, math.inf, 100], "must be finite (joint 3)"),
    ("continuous_torque", 0.0, "must be positive"),
    ("continuous_torque", 150.0, "must not exceed actuators.peak_torque"),
    ("max_speed", -1.0, "must be positive"),
    ("max_speed", math.inf, "must be finite"),
    ("knee_speed", 30.0, "must be less than actuators.max_speed"),
    ("knee_speed", [1, 2, 3, 40], "joint 4: must be less than"),
    ("knee_speed", 0.0, "must be positive"),
    ("gear_ratio", 0.0, "must be positive"),
    ("gear_ratio", -3.0, "must be positive"),
    ("rotor_inertia", -1e-6, "must not be negative"),
    ("rotor_inertia", [0.0, 0.0, 0.0], "expected one number or 4 (one per joint), got 3"),
    ("peak_torque", [1, 2, 3, 4, 5], "got 5"),
    ("peak_torque", "100", "expected a number"),
    ("peak_torque", True, "expected a number"),
]


@pytest.mark.parametrize(("key", "value", "reason"), BAD)
def test_bad_actuator_values_name_the_field(key, value, reason):
    data = _data()
    data["actuators"][key] = value
    with pytest.raises(ParameterError) as info:
        parameters_from_dict(data, source="mine.toml")
    err = info.value
    assert err.field == f"actuators.{key}" and reason in err.reason, str(err)
    assert "mine.toml" in str(err) and isinstance(err, Par4Error | ValueError)
    with pytest.raises(ParameterError, match=f"actuators.{key}"):  # and built in Python
        ActuatorParameters(**{key: value})


@pytest.mark.parametrize(
    ("key", "value", "reason"),
    [
        ("mass", -0.1, "must not be negative"),
        ("mass", math.nan, "must be finite"),
        ("inertia_zz", -1e-4, "must not be negative"),
        ("inertia_zz", math.inf, "must be finite"),
        ("mass", 1e7, "must be at most"),
    ],
)
def test_bad_payloads_name_the_field(key, value, reason):
    data = _data()
    data["payload"][key] = value
    with pytest.raises(ParameterError) as info:
        parameters_from_dict(data)
    assert info.value.field == f"payload.{key}" and reason in info.value.reason
    with pytest.raises(ParameterError, match=f"payload.{key}"):
        load_robot().with_payload(**{"mass": 0.0, key: value})


def test_unknown_keys_and_non_tables_are_refused():
    data = _data()
    data["actuators"]["peak_torgue"] = 1.0
    with pytest.raises(ParameterError, match="actuators.peak_torgue.*unknown field"):
        parameters_from_dict(data)
    data = _data()
    data["payload"] = 2.0
    with pytest.raises(ParameterError, match="'payload'.*expected a table"):
        parameters_from_dict(data)


def test_with_payload_replaces_only_the_payload():
    p = load_robot()
    q = p.with_payload(1.0, 2e-4)
    assert q.payload == PayloadParameters(1.0, 2e-4)
    assert (q.base, q.arms, q.platform, q.actuators, q.gravity) == (
        p.base,
        p.arms,
        p.platform,
        p.actuators,
        p.gravity,
    )
    assert q.fingerprint() != p.fingerprint()
    assert p.with_payload(0.0) == p and p.with_payload(0.0).fingerprint() == p.fingerprint()


def test_flat_envelope():
    a = ActuatorParameters(peak_torque=[100, 90, 80, 70], max_speed=[30, 20, 10, 5])
    w = np.array([[0.0, 0.0, 0.0, 0.0], [30.0, -20.0, 10.0, -5.0], [30.01, 19.0, -10.5, 0.1]])
    np.testing.assert_array_equal(
        a.torque_limit(w), [[100, 90, 80, 70], [100, 90, 80, 70], [0, 90, 0, 70]]
    )


def test_knee_envelope_by_hand_and_symmetric_in_speed():
    a = ActuatorParameters(peak_torque=100.0, max_speed=30.0, knee_speed=[20.0, 10.0, 0.5, 29])
    # joint 1: knee 20, top 30: at 25 rad/s half the peak; joint 2: knee 10: at 25, 25 N m
    w = np.array([25.0, 25.0, 0.5, 29.5])
    expect = [50.0, 25.0, 100.0, 50.0]
    np.testing.assert_allclose(a.torque_limit(w), expect, rtol=1e-14)
    np.testing.assert_allclose(a.torque_limit(-w), expect, rtol=1e-14)
    np.testing.assert_array_equal(a.torque_limit(np.full(4, 30.0)), 0.0)  # 0 at max speed
    np.testing.assert_array_equal(a.torque_limit(np.full(4, -45.0)), 0.0)  # and beyond
    # a batch (N, 4), time first; continuous in speed (the knee and the top meet the lines)
    s = np.arange(-4000, 4001) * 0.01  # exactly symmetric about 0 [rad/s]
    lim = a.torque_limit(np.repeat(s[:, None], 4, axis=1))
    assert lim.shape == (8001, 4) and np.all(lim >= 0) and np.all(lim <= 100)
    assert np.max(np.abs(np.diff(lim, axis=0))) <= 100 / 0.5 * 0.01 + 1e-9  # no jumps
    np.testing.assert_array_equal(lim, lim[::-1])  # even in the speed


def test_envelope_refuses_a_wrong_shape():
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 4\)"):
        ActuatorParameters().torque_limit(np.zeros(3))
