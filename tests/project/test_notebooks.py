"""Every notebook runs top to bottom, headless, and is committed without outputs.

Each ``notebooks/*.ipynb`` is executed with nbclient in a kernel of the interpreter running the
tests (the ``python3`` kernel spec; jupyter_client launches it with ``sys.executable``), with a
per-cell timeout. The environment of the kernel sets:

* ``PAR4_FAST=1``: notebooks that support a fast mode (fewer random samples, coarser grids)
  use it; the asserts in the notebooks are the same in both modes. Notebooks that ignore it
  run in full.
* ``MPLBACKEND=Agg``: no display, no inline PNG rendering.

Any exception in a cell (a failing ``assert`` included) fails the test with the cell's
traceback.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

NOTEBOOK_DIR = Path(__file__).resolve().parents[2] / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
CELL_TIMEOUT = 300  # [s] per cell


def test_notebooks_present():
    """The course starts with the kinematics and simplified-dynamics notebooks."""
    names = {p.name for p in NOTEBOOKS}
    assert {"01_kinematics.ipynb", "02_simplified_dynamics.ipynb"} <= names


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_committed_without_outputs(path: Path):
    """Committed notebooks carry no outputs or execution counts (diffs stay reviewable)."""
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    dirty = [
        i
        for i, cell in enumerate(nb.cells)
        if cell.cell_type == "code" and (cell.outputs or cell.execution_count is not None)
    ]
    assert not dirty, f"{path.name}: cells {dirty} have outputs; strip them before committing"


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path: Path, monkeypatch, tmp_path):
    """Run every cell in order; any error fails the test."""
    monkeypatch.setenv("PAR4_FAST", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("MPLCONFIGDIR", str(tmp_path / "mpl"))
    nb = nbformat.read(path, as_version=4)
    assert any(c.cell_type == "code" for c in nb.cells), f"{path.name} has no code"
    client = NotebookClient(
        nb,
        timeout=CELL_TIMEOUT,
        kernel_name="python3",
        resources={"metadata": {"path": str(NOTEBOOK_DIR)}},
        allow_errors=False,
    )
    try:
        client.execute()
    except CellExecutionError as exc:  # the message holds the cell source and traceback
        pytest.fail(f"{path.name} failed:\n{exc}", pytrace=False)
    # Every code cell ran (nothing was skipped after an error swallowed somewhere).
    counts = [c.execution_count for c in nb.cells if c.cell_type == "code"]
    assert all(n is not None for n in counts), f"{path.name}: unexecuted cells"
    errors = [
        o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"
    ]
    assert not errors
