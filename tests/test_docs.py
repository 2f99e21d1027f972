"""The documentation builds with ``mkdocs build --strict`` and says what the code says.

One build per session (module fixture) into a temporary directory; every warning (a broken
link, a missing page, a docstring mkdocstrings cannot render) fails it. Then the generated
pages are checked against their sources: the parameter tables against the TOML file, the CLI
reference against the parser, the API pages against the modules.
"""

from __future__ import annotations

import html
import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from par4_pino.params import DEFAULT_ROBOT_FILE

ROOT = Path(__file__).resolve().parents[1]
API_MODULES = {
    "robot": ("par4_pino.robot", ["Robot", "Robot.feedforward", "SingularityMeasures"]),
    "kinematics": ("par4_pino.kinematics.symbolic", ["KinematicModel", "KinematicModel.jac_chi"]),
    "simplified": ("par4_pino.simplified.model", ["SimplifiedModel", "SimplifiedModel.gravity"]),
    "trajectory": ("par4_pino.trajectory.pick_and_place", ["PickAndPlaceSpec", "poly4567"]),
    "params": ("par4_pino.params.robot", ["RobotParameters", "load_robot"]),
}
from par4_pino.cli import build_parser  # noqa: E402
from par4_pino.cli._core import REGISTRY  # noqa: E402

build_parser()  # registers every command module
CLI_COMMANDS = tuple(REGISTRY)  # every command the CLI has


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The docs built with --strict into a temporary directory."""
    out = tmp_path_factory.mktemp("site")
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", "mkdocs.yml", "-d", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"mkdocs build --strict failed:\n{log}"
    assert "WARNING" not in log, log
    return out


def page_text(site: Path, name: str) -> str:
    """The visible text of a built page (tags stripped, entities decoded)."""
    raw = (site / name / "index.html").read_text(encoding="utf-8")
    return html.unescape(re.sub(r"<[^>]+>", "", raw))


def test_every_nav_page_is_built(site):
    for name in ("install", "quickstart", "conventions", "theory", "parameters", "cli"):
        assert (site / name / "index.html").is_file(), name
    for name in ("performance", "paper-notes", *(f"api/{k}" for k in API_MODULES)):
        assert (site / name / "index.html").is_file(), name
    assert (site / "index.html").is_file()


def test_parameter_tables_match_the_toml(site):
    """Every key of the default robot's file appears with its value, as the hook writes it."""
    data = tomllib.loads(Path(DEFAULT_ROBOT_FILE).read_text(encoding="utf-8"))
    raw = html.unescape((site / "parameters" / "index.html").read_text(encoding="utf-8"))
    rows = {}
    for row in re.findall(r"<tr>(.*?)</tr>", raw, re.S):
        cells = [
            re.sub(r"<[^>]+>", "", c).strip() for c in re.findall(r"<td>(.*?)</td>", row, re.S)
        ]
        if len(cells) >= 2:
            rows[cells[0]] = cells[1]
    expected = {}
    for key, value in data.items():
        if isinstance(value, dict):
            expected.update({f"{key}.{k}": v for k, v in value.items()})
        else:
            expected[key] = value
    assert len(expected) >= 20
    for name, value in expected.items():
        assert name in rows, f"{name} missing from the parameters page"
        assert json.loads(rows[name]) == value, f"{name}: page {rows[name]!r} != file {value!r}"
    assert "<!-- PARAMETERS_TABLE -->" not in raw


def test_cli_reference_is_the_parsers_help(site):
    from par4_pino.cli import build_parser

    text = page_text(site, "cli")
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(getattr(a, "choices", None), dict))
    for name in CLI_COMMANDS:
        assert name in sub.choices, f"the CLI has no command {name!r}"
        assert f"usage: par4 {name}" in text, f"help of par4 {name} missing"
        # every option of the command is documented on the page
        for action in sub.choices[name]._actions:
            for flag in action.option_strings:
                assert flag in text, f"par4 {name} {flag} missing"


@pytest.mark.parametrize("page", sorted(API_MODULES))
def test_api_pages_render_the_docstrings(site, page):
    module, members = API_MODULES[page]
    raw = (site / "api" / page / "index.html").read_text(encoding="utf-8")
    assert f'id="{module}"' in raw, f"{module} not rendered"
    for member in members:
        assert f'id="{module}.{member}"' in raw, f"{module}.{member} not rendered"


def test_theory_covers_every_equation_so_far(site):
    text = page_text(site, "theory")
    missing = [n for n in range(1, 51) if f"({n})" not in text]
    assert not missing, f"equations {missing} are not on the theory page"


def test_paper_notes(site):
    text = page_text(site, "paper-notes")
    for item in "abcdefghijk":
        assert f"({item})" in text, f"paper note ({item}) missing"
    for section in (
        "Fuzzy gain tuner",
        "Bat algorithm",
        "complete multibody model",
        "Evaluation of the simplified dynamic model",
        "optimiser study",
        "sign conventions of eqs (27), (31) and (49)",
    ):
        assert section in text, f"paper notes: section {section!r} missing"


def test_performance_page_has_figures(site):
    text = page_text(site, "performance")
    assert "bench_kinematics.py" in text and "bench_feedforward.py" in text
    assert re.search(r"\d+(\.\d+)?\s*ms", text), "no measured figure"
