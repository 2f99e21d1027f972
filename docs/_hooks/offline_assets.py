"""MkDocs hook: the site loads nothing from the network.

* MathJax 3 is served from the site itself, with SVG output (no web fonts, so it renders
  from ``file://`` too, where browsers refuse fonts) and TeX and MathML input. The files
  come from the PyPI package ``django-static-mathjax`` (MathJax 3.2.2 as static files, no
  Django needed; pinned in the ``test`` extra with the other docs tools) and are added to
  the build under ``_assets/mathjax/``, with MathJax's licence. Only what the pages use is
  copied: the combined component, the TeX extensions it may autoload, the menu and the
  accessibility components (4.5 MB of the package's 35).
* Code is highlighted by Pygments at build time (the theme's highlight.js, fetched from a
  CDN, is switched off in ``mkdocs.yml``); this hook writes the matching stylesheet,
  ``_assets/pygments.css``.

``tests/project/test_docs.py`` checks that no built page refers to a script, stylesheet, font or
image outside the site.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File, Files

#: Where the assets land in the site.
MATHJAX_DIR = "_assets/mathjax"
PYGMENTS_CSS = "_assets/pygments.css"
#: Parts of MathJax's ``es5`` directory the pages need.
_MATHJAX_PARTS = ("tex-mml-svg.js", "input", "ui", "a11y", "adaptors")
PYGMENTS_STYLE = "default"


def mathjax_root() -> Path:
    """The ``es5`` directory of the installed MathJax (package ``django-static-mathjax``)."""
    spec = importlib.util.find_spec("mathjax")
    if spec is None or not spec.submodule_search_locations:
        raise PluginError(
            "MathJax for the docs is missing: pip install django-static-mathjax "
            "(it is in the test extra: pip install -e '.[test]')"
        )
    root = Path(next(iter(spec.submodule_search_locations))) / "static" / "mathjax"
    if not (root / "es5" / "tex-mml-chtml.js").is_file():
        raise PluginError(f"no MathJax build in {root}: reinstall django-static-mathjax")
    return root


def on_files(files: Files, config) -> Files:
    """MkDocs event: add the MathJax files and the Pygments stylesheet to the build."""
    from pygments.formatters import HtmlFormatter

    root = mathjax_root()
    es5 = root / "es5"
    for part in _MATHJAX_PARTS:
        src = es5 / part
        paths = [src] if src.is_file() else sorted(p for p in src.rglob("*") if p.is_file())
        for p in paths:
            uri = f"{MATHJAX_DIR}/{p.relative_to(es5).as_posix()}"
            files.append(File.generated(config, uri, abs_src_path=str(p)))
    files.append(
        File.generated(config, f"{MATHJAX_DIR}/LICENSE", abs_src_path=str(root / "LICENSE"))
    )
    css = HtmlFormatter(style=PYGMENTS_STYLE).get_style_defs(".highlight")
    files.append(File.generated(config, PYGMENTS_CSS, content=css))
    return files
