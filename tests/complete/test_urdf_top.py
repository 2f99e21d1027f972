"""``urdf/`` at the repository's top: the default robot's generated URDF files and closures
sidecar, committed, in sync with a fresh generation and with the package's copy (the one a
wheel carries)."""

from __future__ import annotations

import shutil

import par4_pino.complete.urdf as gen
from par4_pino.params import load_robot
from tests.conftest import REPO


def test_the_top_level_urdf_equals_a_fresh_generation_and_the_package_copy():
    assert gen.TOP_URDF_DIR == REPO / "urdf"
    files = gen.generated_files(load_robot())
    assert sorted(p.name for p in gen.TOP_URDF_DIR.iterdir()) == sorted(files)
    assert gen.stale_files(directory=gen.TOP_URDF_DIR) == [], (
        "run `python -m par4_pino.complete.urdf` and commit"
    )
    for fname in files:
        top = (gen.TOP_URDF_DIR / fname).read_bytes()
        assert top == (gen.URDF_DIR / fname).read_bytes(), fname


def test_the_check_sees_a_stale_top_level_copy(tmp_path, monkeypatch, capsys):
    top = tmp_path / "urdf"
    shutil.copytree(gen.TOP_URDF_DIR, top)
    monkeypatch.setattr(gen, "TOP_URDF_DIR", top)
    assert gen.main(["--check"]) == 0
    (top / gen.URDF_FILE).write_text("<robot/>\n", encoding="utf-8")
    assert gen.main(["--check"]) == 1
    assert f"urdf/{gen.URDF_FILE}" in capsys.readouterr().err
