"""The architecture, checked: layers import downward only, and no module imports itself back.

The layers follow the data flow (``docs/contributing.md``): parameters → kinematics →
simplified model → codegen → trajectory → complete model → planning → the Robot → control →
simulation → optimisation → analysis and viewer → report → CLI, over a base of leaf modules.
Every import counts, including those inside functions and under ``TYPE_CHECKING``: a lazy
import that runs upward is still a dependency that runs upward.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2] / "par4_pino"

#: Layers from the bottom up; a module may import its own layer and those below.
LAYERS = (
    (
        "errors",
        "_deps",
        "_version",
        "_versions",
        "_ops",
        "_io",
        "_proc",
        "_lazy",
        "_progress",
        "_checks",
        "_registry",
        "_model",
        "_source",
    ),
    ("_pretty",),
    ("params",),
    ("kinematics",),
    ("simplified",),
    ("codegen",),
    ("trajectory",),
    ("complete",),
    ("planning",),
    ("robot", "models"),
    ("control",),
    ("simulation",),
    ("optimisation",),
    ("analysis", "viewer", "identification"),
    ("report",),
    ("cli", "__main__", "__init__"),
)
LAYER = {name: k for k, names in enumerate(LAYERS) for name in names}


def _module(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {_module(p) for p in ROOT.rglob("*.py")}


def _imports(path: Path) -> set[str]:
    """Every par4_pino module ``path`` imports (absolute names)."""
    mod = _module(path)
    package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("par4_pino")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.startswith("par4_pino"):
                for a in node.names:  # "from .pkg import mod" names a module, else a name
                    sub = f"{target}.{a.name}"
                    out.add(sub if sub in MODULES else target)
    return {m for m in out if m in MODULES and m != mod}


def _layer(module: str) -> int:
    parts = module.split(".")
    key = parts[1] if len(parts) > 1 else "__init__"
    assert key in LAYER, f"{module} belongs to no layer: add it to LAYERS"
    return LAYER[key]


GRAPH = {_module(p): _imports(p) for p in sorted(ROOT.rglob("*.py"))}


@pytest.mark.parametrize("module", sorted(GRAPH))
def test_imports_run_downward(module):
    if module == "par4_pino":  # the package face gathers the public names of every layer
        return
    upward = [m for m in GRAPH[module] if _layer(m) > _layer(module) and m != "par4_pino"]
    assert not upward, f"{module} imports upward: {upward}"
    assert "par4_pino" not in GRAPH[module], f"{module} imports the package face"


def test_the_two_models_never_import_each_other():
    for module, deps in GRAPH.items():
        if module.startswith("par4_pino.simplified"):
            assert not [d for d in deps if d.startswith("par4_pino.complete")], module
        if module.startswith("par4_pino.complete"):
            assert not [d for d in deps if d.startswith("par4_pino.simplified")], module


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (module -> modules it imports), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                return stack[stack.index(d) :] + [d]
            if state.get(d) is None and (found := visit(d)):
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m)):
            return found
    return None


def test_no_import_circles():
    assert _cycle(GRAPH) is None, "import circle: " + " -> ".join(_cycle(GRAPH))
    planted = {k: set(v) for k, v in GRAPH.items()}  # the search finds one when there is one
    planted["par4_pino.params.robot"].add("par4_pino.robot")
    assert _cycle(planted) is not None
