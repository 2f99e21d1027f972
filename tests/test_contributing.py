"""The worked example of ``docs/contributing.md`` runs as written: a new controller,
registered from outside the package, on both engines of the spine."""

from __future__ import annotations

import re
from pathlib import Path

from par4_pino.control import CONTROLLERS

PAGE = Path(__file__).resolve().parents[1] / "docs" / "contributing.md"


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", PAGE.read_text(encoding="utf-8"), re.S)


def test_the_worked_controller_runs_on_both_engines():
    blocks = _python_blocks()
    example = next(b for b in blocks if "class PDG" in b)
    check = next(b for b in blocks if 'simulate("pdg"' in b)
    assert len(example.strip().splitlines()) < 50  # "a new controller in under 50 lines"
    namespace: dict = {}
    try:
        exec(compile(example, "contributing-example", "exec"), namespace)  # noqa: S102
        assert CONTROLLERS["pdg"] is namespace["PDG"]
        exec(compile(check, "contributing-test", "exec"), namespace)  # noqa: S102
        ref = namespace["ref"]
        assert ref.controller["name"] == "pdg" and ref.plant == "simplified"
    finally:
        CONTROLLERS.unregister("pdg")


def test_the_spine_example_runs():
    block = next(b for b in _python_blocks() if "ClosedLoop(" in b)
    namespace: dict = {}
    exec(compile(block, "contributing-spine", "exec"), namespace)  # noqa: S102
    a, b, runs = namespace["a"], namespace["b"], namespace["runs"]
    assert abs(a.theta - b.theta).max() <= 1e-9
    assert runs.theta.shape == (3, len(a.t), 4) and runs.ok.all()
    assert abs(runs.theta[1] - b.theta).max() == 0.0


def test_the_worked_model_is_one_class_and_one_registration():
    from par4_pino.models import MODELS

    blocks = _python_blocks()
    example = next(b for b in blocks if "class QuasiStatic" in b)
    check = next(b for b in blocks if 'model="quasistatic"' in b)
    namespace: dict = {}
    try:
        exec(compile(example, "contributing-model", "exec"), namespace)  # noqa: S102
        assert MODELS["quasistatic"] is namespace["QuasiStatic"]
        exec(compile(check, "contributing-model-test", "exec"), namespace)  # noqa: S102
        robot = namespace["robot"]
        model = robot.model("quasistatic")
        assert model is robot.model("quasistatic")  # built once per robot
        with __import__("pytest").raises(ValueError, match="no CasADi form"):
            robot.symbolic_model("quasistatic")
    finally:
        MODELS.unregister("quasistatic")
