"""The exit-status contract of every ``par4`` command (docs/cli.md): 2 for a usage error found
before any work, 1 for a data or run error; one ``par4: error:`` line, nothing on stdout, no
file left behind. One bad-usage and one bad-data case per command, all fast (no run of a
plant: each fails before its work starts)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from par4_pino.cli import build_parser, main
from par4_pino.cli._core import REGISTRY

#: (command, exit status, argv, fragment of the message): one usage error (2) and one data or
#: run error (1) per command. {bad} is a robot file with a negative mass, {run} a run file
#: with an unknown key, {csv} a CSV that is not a result, {json} an identification file that
#: is not one, {missing} a file that does not exist.
CASES: list[tuple[str, int, str, str]] = [
    ("info", 2, "info --bogus", "unrecognized arguments"),
    ("ik", 2, "ik 0 0 nan 0", "must be a finite number"),
    ("fk", 2, "fk 0.1 0.2 0.3", "required: T4"),
    ("trajectory", 2, "trajectory --dt 0", "dt must be in"),
    ("feedforward", 2, "feedforward --duration 1e5", "MAX_SAMPLES"),
    ("codegen", 2, "codegen out --name main", "main.c"),
    ("urdf", 2, "urdf", "required: OUTDIR"),
    ("mjcf", 2, "mjcf m.xml --home 0 0", "--home"),
    ("evaluate", 2, "evaluate --bogus", "unrecognized"),
    ("simulate", 2, "simulate --out r.h5", "unknown result format '.h5'"),
    ("optimize", 2, "optimize --bats 0 --out w.json", "bats must be"),
    ("compare-optimizers", 2, "compare-optimizers --population 0", "population"),
    ("excite", 2, "excite --out e.csv --periods 0", "--periods"),
    ("identify", 2, "identify --out d", "give DATA.csv"),
    ("reproduce", 2, "reproduce --seed -5", "seed"),
    ("study", 2, "study nope", "unknown study"),
    ("view", 2, "view --fps -3", "must be positive"),
    ("plot", 2, "plot", "required"),
    ("plan", 2, "plan --margin 2 --out d", "must be in (0, 1]"),
    ("info", 1, "--robot {bad} info", "must be positive"),
    ("ik", 1, "--robot {bad} ik 0 0 -0.45 0", "rod_mass"),
    ("fk", 1, "--robot {bad} fk 1 1 -1 -1", "rod_mass"),
    ("trajectory", 1, "--robot {bad} trajectory", "rod_mass"),
    ("feedforward", 1, "feedforward --model {missing}.json", "cannot read"),
    ("codegen", 1, "--robot {bad} codegen out", "rod_mass"),
    ("urdf", 1, "--robot {bad} urdf out", "rod_mass"),
    ("mjcf", 1, "--robot {bad} mjcf m.xml", "rod_mass"),
    ("evaluate", 1, "--robot {bad} evaluate --out d", "rod_mass"),
    ("simulate", 1, "simulate --config {run}", "run file key 'speed'"),
    ("optimize", 1, "optimize --config {run} --out w.json", "run file key 'speed'"),
    ("compare-optimizers", 1, "--robot {bad} compare-optimizers --out d", "rod_mass"),
    ("excite", 1, "--robot {bad} excite --out e.csv", "rod_mass"),
    ("identify", 1, "identify {missing} --out d", "cannot"),
    ("reproduce", 1, "--robot {bad} reproduce --out d", "rod_mass"),
    ("study", 1, "--robot {bad} study inertia --out d", "rod_mass"),
    ("view", 1, "view --result {csv} --html v.html", "CSV"),
    ("plot", 1, "plot {csv} --out d", "not a simulation result CSV"),
    ("plan", 1, "plan --cycle {csv} --out d", "lacks"),
]


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, str]:
    from par4_pino.params.robot import DEFAULT_ROBOT_FILE

    d = tmp_path_factory.mktemp("contract-inputs")
    text = DEFAULT_ROBOT_FILE.read_text(encoding="utf-8")
    assert "rod_mass = 0.421" in text
    (d / "bad.toml").write_text(text.replace("rod_mass = 0.421", "rod_mass = -0.421"))
    (d / "run.toml").write_text("speed = 3\n")
    (d / "notresult.csv").write_text("a,b\n1,2\n3,4\n")
    (d / "ident.json").write_text(json.dumps({"kind": "something else"}))
    return {
        "bad": str(d / "bad.toml"),
        "run": str(d / "run.toml"),
        "csv": str(d / "notresult.csv"),
        "json": str(d / "ident.json"),
        "missing": str(d / "missing"),
    }


def test_every_command_has_its_cases():
    build_parser()  # registers every command
    for status in (2, 1):
        commands = [c[0] for c in CASES if c[1] == status]
        assert sorted(commands) == sorted(REGISTRY), set(REGISTRY) ^ set(commands)


@pytest.mark.parametrize(
    ("status", "argv", "fragment"),
    [c[1:] for c in CASES],
    ids=[f"{'usage' if c[1] == 2 else 'data'}-{c[0]}" for c in CASES],
)
def test_exit_status(status, argv, fragment, files, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    rc = main([a.format(**files) for a in argv.split()])
    out, err = capsys.readouterr()
    assert rc == status, err
    assert out == "" and "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("par4: error: "), err
    assert fragment in lines[0], lines[0]
    if status == 2:
        assert "--help" in lines[0]  # a usage error points at the help
    assert sorted(Path(tmp_path).iterdir()) == []  # nothing created, nothing half-written
