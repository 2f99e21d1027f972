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

#: command -> (bad usage argv, fragment; bad data argv, fragment). {bad} is a robot file with
#: a negative mass, {run} a run file with an unknown key, {csv} a CSV that is not a result,
#: {json} an identification file that is not one, {missing} a file that does not exist.
CASES: dict[str, tuple[str, str, str, str]] = {
    "info": ("info --bogus", "unrecognized arguments", "--robot {bad} info", "must be positive"),
    "ik": ("ik 0 0 nan 0", "must be a finite number", "--robot {bad} ik 0 0 -0.45 0", "rod_mass"),
    "fk": ("fk 0.1 0.2 0.3", "required: T4", "--robot {bad} fk 1 1 -1 -1", "rod_mass"),
    "trajectory": ("trajectory --dt 0", "dt must be in", "--robot {bad} trajectory", "rod_mass"),
    "feedforward": (
        "feedforward --duration 1e5",
        "MAX_SAMPLES",
        "feedforward --model {missing}.json",
        "cannot read",
    ),
    "codegen": ("codegen out --name main", "main.c", "--robot {bad} codegen out", "rod_mass"),
    "urdf": ("urdf", "required: OUTDIR", "--robot {bad} urdf out", "rod_mass"),
    "mjcf": ("mjcf m.xml --home 0 0", "--home", "--robot {bad} mjcf m.xml", "rod_mass"),
    "evaluate": ("evaluate --bogus", "unrecognized", "--robot {bad} evaluate --out d", "rod_mass"),
    "simulate": (
        "simulate --out r.h5",
        "unknown result format '.h5'",
        "simulate --config {run}",
        "run file key 'speed'",
    ),
    "optimize": (
        "optimize --bats 0 --out w.json",
        "bats must be",
        "optimize --config {run} --out w.json",
        "run file key 'speed'",
    ),
    "compare-optimizers": (
        "compare-optimizers --population 0",
        "population",
        "--robot {bad} compare-optimizers --out d",
        "rod_mass",
    ),
    "excite": (
        "excite --out e.csv --periods 0",
        "--periods",
        "--robot {bad} excite --out e.csv",
        "rod_mass",
    ),
    "identify": ("identify --out d", "give DATA.csv", "identify {missing} --out d", "cannot"),
    "reproduce": ("reproduce --seed -5", "seed", "--robot {bad} reproduce --out d", "rod_mass"),
    "study": ("study nope", "unknown study", "--robot {bad} study inertia --out d", "rod_mass"),
    "view": ("view --fps -3", "must be positive", "view --result {csv} --html v.html", "CSV"),
    "plot": ("plot", "required", "plot {csv} --out d", "not a simulation result CSV"),
    "plan": ("plan --margin 2 --out d", "must be in (0, 1]", "plan --cycle {csv} --out d", "lacks"),
}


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
    assert set(CASES) == set(REGISTRY), set(REGISTRY) ^ set(CASES)


@pytest.mark.parametrize(
    ("argv", "status", "fragment"),
    [(c[0], 2, c[1]) for c in CASES.values()] + [(c[2], 1, c[3]) for c in CASES.values()],
    ids=[f"usage-{n}" for n in CASES] + [f"data-{n}" for n in CASES],
)
def test_exit_status(argv, status, fragment, files, tmp_path, monkeypatch, capsys):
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
