"""The documentation builds with ``mkdocs build --strict`` and says what the code says.

One build per session (module fixture) into a temporary directory, with ``PAR4_FAST=1`` for
the notebooks it executes; every warning (a broken link, a missing page, a docstring
mkdocstrings cannot render) fails it. Then the generated pages are checked against their
sources: the parameter tables against the TOML file, the CLI reference against the parser,
the API pages against the modules, the notebook pages against the notebooks; and the site
against the network: no page loads a script, stylesheet, font or image from outside it.
"""

from __future__ import annotations

import html
import json
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from par4_pino.params import DEFAULT_ROBOT_FILE

ROOT = Path(__file__).resolve().parents[2]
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
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
CHECK_DEG = (103.00, 69.03, -77.00, -110.97)  # θ at χ = (0, 0, −0.45, 0) [deg]
#: A Sphinx role or directive, as the docstrings write them (rendered by docs/_hooks).
SPHINX_MARKUP = re.compile(
    r":(?:py:)?(?:class|func|meth|data|attr|mod|exc|obj|const|math):`|\.\. math::"
)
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
        timeout=1200,
        env={**os.environ, "PAR4_FAST": "1", "MPLCONFIGDIR": str(out.parent / "mpl")},
    )
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"mkdocs build --strict failed:\n{log}"
    assert "WARNING" not in log, log
    return out


def page_text(site: Path, name: str) -> str:
    """The visible text of a built page (tags stripped, entities decoded)."""
    raw = (site / name / "index.html").read_text(encoding="utf-8")
    return html.unescape(re.sub(r"<[^>]+>", "", raw))


@pytest.mark.slow
def test_every_nav_page_is_built(site):
    for name in ("install", "quickstart", "conventions", "theory", "parameters", "cli"):
        assert (site / name / "index.html").is_file(), name
    for name in ("performance", "paper-notes", *(f"api/{k}" for k in API_MODULES)):
        assert (site / name / "index.html").is_file(), name
    for nb in NOTEBOOKS:
        assert (site / "notebooks" / nb.stem / "index.html").is_file(), nb.name
    assert (site / "index.html").is_file()


@pytest.mark.slow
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


@pytest.mark.slow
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


@pytest.mark.slow
@pytest.mark.parametrize("page", sorted(API_MODULES))
def test_api_pages_render_the_docstrings(site, page):
    module, members = API_MODULES[page]
    raw = (site / "api" / page / "index.html").read_text(encoding="utf-8")
    assert f'id="{module}"' in raw, f"{module} not rendered"
    for member in members:
        assert f'id="{module}.{member}"' in raw, f"{module}.{member} not rendered"


@pytest.mark.slow
def test_theory_covers_every_equation_so_far(site):
    text = page_text(site, "theory")
    missing = [n for n in range(1, 51) if f"({n})" not in text]
    assert not missing, f"equations {missing} are not on the theory page"


@pytest.mark.slow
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


@pytest.mark.slow
def test_performance_page_has_figures(site):
    text = page_text(site, "performance")
    assert "bench_kinematics.py" in text and "bench_feedforward.py" in text
    assert re.search(r"\d+(\.\d+)?\s*ms", text), "no measured figure"


def _html_pages(site: Path) -> list[Path]:
    return sorted(p for p in site.rglob("*.html") if "_assets" not in p.parts)


_RESOURCE = re.compile(
    r"<(?P<tag>script|link|img|iframe|source|video|audio|embed|object|track|input)\b"
    r"(?P<attrs>[^>]*)>",
    re.I,
)
_URL_ATTR = re.compile(
    r"\b(?:src|href|data|poster|srcset)\s*=\s*([\"'])(?P<url>.*?)\1", re.I | re.S
)
_REMOTE = re.compile(r"^\s*(?:https?:)?//", re.I)


@pytest.mark.slow
def test_no_page_loads_anything_from_the_network(site):
    """Scripts, stylesheets, fonts, images: all inside the site (links in text are fine)."""
    remote = []
    for page in _html_pages(site):
        for m in _RESOURCE.finditer(page.read_text(encoding="utf-8")):
            for u in _URL_ATTR.finditer(m["attrs"]):
                if _REMOTE.match(u["url"]):
                    remote.append(f"{page.relative_to(site)}: <{m['tag']} {u['url']}>")
    for css in site.rglob("*.css"):
        text = re.sub(
            r"/\*.*?\*/", "", css.read_text(encoding="utf-8", errors="replace"), flags=re.S
        )
        for u in re.findall(r"(?:url\(|@import)\s*['\"]?((?:https?:)?//[^'\")\s]+)", text):
            remote.append(f"{css.relative_to(site)}: {u}")
    assert not remote, "\n".join(remote[:20])
    # and what the pages do load is there: MathJax, its config, the highlighting styles
    raw = (site / "theory" / "index.html").read_text(encoding="utf-8")
    local = [u["url"] for m in _RESOURCE.finditer(raw) for u in _URL_ATTR.finditer(m["attrs"])]
    assert any(u.endswith("_assets/mathjax/tex-mml-svg.js") for u in local), local
    for url in local:
        if not url.startswith(("#", "data:")):
            target = (site / "theory" / url.split("#")[0].split("?")[0]).resolve()
            assert target.exists(), url
    assert (site / "_assets" / "mathjax" / "LICENSE").is_file()
    assert ".highlight .k" in (site / "_assets" / "pygments.css").read_text()


@pytest.mark.slow
def test_no_page_shows_sphinx_markup(site):
    shown = []
    for page in _html_pages(site):
        raw = page.read_text(encoding="utf-8")
        raw = re.sub(r"<(script|style)\b.*?</\1>", "", raw, flags=re.S | re.I)
        text = html.unescape(re.sub(r"<[^>]+>", "", raw))
        shown += [f"{page.relative_to(site)}: {m.group(0)}" for m in SPHINX_MARKUP.finditer(text)]
    assert not shown, "\n".join(shown[:20])


@pytest.mark.slow
def test_roles_become_cross_references(site):
    """A short name resolves to its full path (a link to its anchor), ``~`` shortens the
    title, functions get ``()``; a target no page renders stays code, unlinked."""
    raw = (site / "api" / "complete" / "index.html").read_text(encoding="utf-8")
    links = dict(
        re.findall(r'<a class="autorefs autorefs-internal"[^>]*href="([^"]+)"[^>]*>(.*?)</a>', raw)
    )
    # CompleteModel.__init__ docs: "lumped: ... (see :func:`generate_urdf`)"
    assert links.get("#par4_pino.complete.urdf.generate_urdf") == "<code>generate_urdf()</code>"
    # module docstring: ":mod:`par4_pino.complete.urdf`"
    assert links.get("#par4_pino.complete.urdf") == "<code>par4_pino.complete.urdf</code>"
    # ":class:`~par4_pino.complete.plant.CompletePlant`" in CompleteModel.plant
    assert links.get("#par4_pino.complete.plant.CompletePlant") == "<code>CompletePlant</code>"
    assert '<span title="numpy.ndarray">' in raw or "numpy" not in raw  # unlinked, no warning
    # maths of the docstrings: a display block for MathJax, not a literal directive
    assert raw.count('<div class="arithmatex">') >= 3
    # a role broken over two docstring lines still names one target
    for page in _html_pages(site):
        titles = re.findall(r'<span title="([^"]*)"><code>', page.read_text(encoding="utf-8"))
        assert not [t for t in titles if re.search(r"\s", t)], page


@pytest.mark.slow
def test_notebook_pages_show_the_executed_outputs(site):
    import nbformat

    for path in NOTEBOOKS:
        nb = nbformat.read(path, as_version=4)
        raw = (site / "notebooks" / path.stem / "index.html").read_text(encoding="utf-8")
        text = page_text(site, f"notebooks/{path.stem}")
        title = next(c for c in nb.cells if c.cell_type == "markdown").source.splitlines()[0]
        assert title.lstrip("# ").strip() in text, path.name
        n_code = sum(c.cell_type == "code" for c in nb.cells)
        assert raw.count('<div class="highlight">') >= n_code, path.name  # every code cell
        plots = sum("plt.subplots" in c.source or "plt.figure" in c.source for c in nb.cells)
        assert raw.count("data:image/png;base64,") >= plots, path.name
        assert "Traceback" not in text, path.name
    # a known printed value: the IK check of notebook 01 (θ(home) ≈ 103.00°, 69.03°, ...)
    m = re.search(
        r"θ\(home\) \[deg\] = \[\s*([-\d. ]+)\]", page_text(site, "notebooks/01_kinematics")
    )
    assert m, "notebook 01's IK output is not on its page"
    np.testing.assert_allclose([float(v) for v in m.group(1).split()], CHECK_DEG, atol=0.01)


def test_quickstart_and_install_pages_match_the_readme():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    block = re.search(r"## Quickstart\n\n```[a-z]*\n(.*?)```", readme, re.S).group(1)
    commands = block.strip().splitlines()
    assert commands == ["bash scripts/quickstart.sh run", "bash scripts/quickstart.sh test"]
    main_job = re.search(
        r"main_job\(\) \{ (.*?); \}", (ROOT / "scripts" / "quickstart.sh").read_text()
    )
    assert main_job, "scripts/quickstart.sh defines main_job"
    job = main_job.group(1).replace(' "$@"', "")
    assert f"`{job}`" in " ".join(readme.split())
    for page in ("quickstart.md", "install.md"):
        text = " ".join((ROOT / "docs" / page).read_text(encoding="utf-8").split())
        for cmd in commands:
            assert cmd in text, (page, cmd)
        assert job in text, (page, job)
        assert "par4 info" not in text, page  # the former main job
        assert "pip install" in text and "[notebooks]" in text, page


def test_checkpoint_names_in_the_docs_are_the_files_written(tmp_path):
    """docs/cli.md names the checkpoints of par4 optimize and par4 reproduce as written."""
    from par4_pino.cli import main
    from par4_pino.params import load_robot
    from par4_pino.report.reproduce import ReproduceSettings, checkpoint_name

    text = " ".join((ROOT / "docs" / "cli.md").read_text(encoding="utf-8").split())
    example = re.search(r"\(e\.g\. `(widths\.checkpoint-[^`]+\.npz)`\)", text).group(1)
    assert example == checkpoint_name(ReproduceSettings(), load_robot().fingerprint())
    m = re.search(r"\(`(\S+\.checkpoint\.npz)` for `--out (\S+)`\)", text)
    assert m, "docs/cli.md: the checkpoint of par4 optimize"
    out = tmp_path / m.group(2)
    argv = ["optimize", "--iterations", "0", "--bats", "2", "--no-progress", "--out", str(out)]
    assert main(argv) == 0
    assert (tmp_path / m.group(1)).is_file()
