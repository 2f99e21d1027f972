"""The worked example of ``docs/contributing.md`` runs as written: a new controller,
registered from outside the package, on both engines of the spine."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from par4_pino.control import CONTROLLERS

PAGE = Path(__file__).resolve().parents[2] / "docs" / "contributing.md"


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", PAGE.read_text(encoding="utf-8"), re.S)


def _run_worked_example(registry, name: str, cls_marker: str, check_marker: str) -> dict:
    """Run the page's example block (registering ``name`` in ``registry``), then its test
    block, in one namespace; the registration is undone afterwards."""
    blocks = _python_blocks()
    example = next(b for b in blocks if cls_marker in b)
    check = next(b for b in blocks if check_marker in b)
    assert len(example.strip().splitlines()) < 50  # "in under 50 lines"
    namespace: dict = {}
    try:
        exec(compile(example, f"contributing-{name}", "exec"), namespace)  # noqa: S102
        assert registry[name] is namespace[cls_marker.split()[1].split("(")[0]]
        exec(compile(check, f"contributing-{name}-test", "exec"), namespace)  # noqa: S102
        return namespace
    finally:
        registry.unregister(name)


@pytest.mark.slow
def test_the_worked_controller_runs_on_both_engines():
    namespace = _run_worked_example(CONTROLLERS, "pdg", "class PDG", 'simulate("pdg"')
    ref = namespace["ref"]
    assert ref.controller["name"] == "pdg" and ref.plant == "simplified"


@pytest.mark.slow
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

    namespace = _run_worked_example(
        MODELS, "quasistatic", "class QuasiStatic(ModelBase)", 'model="quasistatic"'
    )
    robot, run = namespace["robot"], namespace["run"]
    assert run.controller["model"] == "quasistatic"
    # unregistered now: the name is refused again, listing the built-in models
    with pytest.raises(ValueError, match="choose one of simplified, lumped, complete"):
        robot.model("other")
