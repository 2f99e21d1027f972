"""``par4 --payload KG``: the global option beside ``--robot``.

Oracles: the written MJCF (the payload body's mass as MuJoCo would read it), the robot of the
command's context, and the error contract (one line, exit 2, nothing written).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from par4_pino.cli import main
from par4_pino.cli._core import Context
from par4_pino.params import DEFAULT_ROBOT_FILE, load_robot


def _payload_mass(path) -> float | None:
    for body in ET.parse(path).getroot().iter("body"):
        if body.get("name") == "payload":
            return float(body.find("inertial").get("mass"))
    return None


@pytest.mark.slow
@pytest.mark.parametrize("where", ["before", "after"])
def test_payload_reaches_the_written_model(tmp_path, capsys, where):
    out = tmp_path / "m.xml"
    argv = ["--payload", "1.5", "mjcf", str(out)]
    if where == "after":
        argv = ["mjcf", str(out), "--payload", "1.5"]
    assert main(argv) == 0, capsys.readouterr().err
    assert _payload_mass(out) == 1.5
    assert main(["mjcf", str(out)]) == 0
    assert _payload_mass(out) is None  # no payload by default


def test_payload_replaces_the_files_mass_and_keeps_its_inertia(tmp_path):
    text = DEFAULT_ROBOT_FILE.read_text(encoding="utf-8")
    text = text.replace("mass = 0.0 ", "mass = 0.3 ").replace(
        "inertia_zz = 0.0 ", "inertia_zz = 1e-4 "
    )
    f = tmp_path / "r.toml"
    f.write_text(text, encoding="utf-8")
    assert load_robot(f).payload.mass == 0.3
    ctx = Context(f, payload=2.0)
    assert (ctx.robot.params.payload.mass, ctx.robot.params.payload.inertia_zz) == (2.0, 1e-4)
    assert ctx.parameters() == ctx.robot.params
    assert Context(f).robot.params.payload.mass == 0.3  # without --payload: the file's
    assert Context(payload=0.0).parameters() == load_robot()


@pytest.mark.parametrize(
    ("value", "reason"),
    [
        ("-1", "must not be negative"),
        ("nan", "must be finite"),
        ("inf", "must be finite"),
        ("1kg", "expected a mass in kg"),
        ("1e300", "must be at most"),
    ],
)
def test_bad_payloads_are_usage_errors(tmp_path, capsys, value, reason):
    out = tmp_path / "m.xml"
    assert main(["mjcf", str(out), "--payload", value]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("par4: error:"), err
    assert "--payload" in err and reason in err
    assert not out.exists()  # refused before any work


def test_help_documents_the_option(capsys):
    assert main(["--help"]) == 0
    text = capsys.readouterr().out
    assert "--payload KG" in text and "[kg]" in text


def test_a_bad_actuator_section_is_one_line_naming_the_field(tmp_path, capsys):
    text = DEFAULT_ROBOT_FILE.read_text(encoding="utf-8")
    f = tmp_path / "bad.toml"
    f.write_text(text.replace("peak_torque = 100.0", "peak_torque = [100, 100, -5, 100]"))
    out = tmp_path / "m.xml"
    assert main(["--robot", str(f), "mjcf", str(out)]) == 1  # a data error, as any bad file
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "actuators.peak_torque" in err and "(joint 3)" in err
    assert not out.exists()
