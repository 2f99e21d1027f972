"""MkDocs hook: the notebooks as pages, executed at build time, with their outputs.

Git keeps ``notebooks/*.ipynb`` without outputs (``tests/project/test_notebooks.py``); every build
runs each one top to bottom with nbclient (the ``python3`` kernel of the interpreter running
MkDocs, working directory ``notebooks/``) and turns it into a Markdown page
``notebooks/<stem>.md`` of the site: markdown cells as written (their maths typeset like
every page's), code cells as highlighted Python, text outputs as text blocks, figures as
embedded PNG (matplotlib's inline backend), Markdown outputs as Markdown. A failing cell
fails the build, naming the notebook and the cell.

The kernel inherits the environment: ``PAR4_FAST=1`` (set by ``tests/project/test_docs.py``) makes
the notebooks that support it run on fewer samples. Executed notebooks are kept in memory
by content, so ``mkdocs serve`` re-runs only the notebooks that changed.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File, Files

NOTEBOOK_DIR = Path(__file__).resolve().parents[2] / "notebooks"
#: Where the pages land in the site (``notebooks/01_kinematics.md`` ...).
PAGE_DIR = "notebooks"
CELL_TIMEOUT = 600  # [s]
_cache: dict[str, str] = {}


def _execute(path: Path):
    import nbformat
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    nb = nbformat.read(path, as_version=4)
    env_backup = os.environ.get("MPLBACKEND")
    os.environ["MPLBACKEND"] = "module://matplotlib_inline.backend_inline"  # PNG outputs
    # The kernel's own stderr (ipykernel's notices, e.g. about TCP on localhost) would land in
    # the build log, where --strict readers look for warnings: keep it, show it on failure.
    with tempfile.TemporaryFile(mode="w+") as kernel_log:
        try:
            NotebookClient(
                nb,
                timeout=CELL_TIMEOUT,
                kernel_name="python3",
                resources={"metadata": {"path": str(path.parent)}},
                allow_errors=False,
            ).execute(stderr=kernel_log)
        except (CellExecutionError, RuntimeError) as exc:
            kernel_log.seek(0)
            tail = kernel_log.read()[-2000:]
            raise PluginError(
                f"notebook {path.name} failed:\n{exc}\nkernel stderr:\n{tail}"
            ) from None
        finally:
            if env_backup is None:
                os.environ.pop("MPLBACKEND", None)
            else:
                os.environ["MPLBACKEND"] = env_backup
    return nb


def _fence(text: str, lang: str) -> str:
    ticks = "````" if "```" in text else "```"
    return f"{ticks}{lang}\n{text.rstrip()}\n{ticks}\n"


def _outputs(cell) -> list[str]:
    out: list[str] = []
    for o in cell.get("outputs", []):
        kind = o.output_type
        if kind == "stream":
            out.append(_fence(o.text, "text"))
        elif kind in ("execute_result", "display_data"):
            data = o.data
            if "image/png" in data:
                png = data["image/png"].replace("\n", "")
                out.append(f'<p><img alt="figure" src="data:image/png;base64,{png}"></p>\n')
            elif "text/markdown" in data:
                out.append(data["text/markdown"].rstrip() + "\n")
            elif "text/latex" in data:
                out.append(data["text/latex"].rstrip() + "\n")
            elif "text/plain" in data:
                out.append(_fence(data["text/plain"], "text"))
        elif kind == "error":  # allow_errors=False: not reached, kept for safety
            raise PluginError(f"a cell raised {o.ename}: {o.evalue}")
    return out


def notebook_markdown(path: Path) -> str:
    """The executed notebook ``path`` as a Markdown page."""
    nb = _execute(path)
    parts = [
        f"<!-- Generated at build time from notebooks/{path.name} (executed; "
        f"PAR4_FAST={os.environ.get('PAR4_FAST', '')!s}). -->\n"
    ]
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            parts.append(cell.source.rstrip() + "\n")
        elif cell.cell_type == "code" and cell.source.strip():
            parts.append(_fence(cell.source, "python"))
            parts.extend(_outputs(cell))
    parts.append(
        f"\n*Source: `notebooks/{path.name}` (committed without outputs; run it with "
        '`jupyter lab` after `pip install -e ".[notebooks]"`).*\n'
    )
    return "\n".join(parts)


def on_files(files: Files, config) -> Files:
    """MkDocs event: one generated page per notebook."""
    for path in sorted(NOTEBOOK_DIR.glob("*.ipynb")):
        key = hashlib.sha256(
            path.read_bytes() + os.environ.get("PAR4_FAST", "").encode()
        ).hexdigest()
        if key not in _cache:
            _cache[key] = notebook_markdown(path)
        uri = f"{PAGE_DIR}/{path.stem}.md"
        files.append(File.generated(config, uri, content=_cache[key]))
    return files
