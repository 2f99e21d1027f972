"""The wheel, installed into a clean venv, carries the robot files and works outside the repo.

``pip wheel --no-deps`` builds the wheel from a copy of the sources (the checkout is left
alone); a venv without system site packages gets the wheel and its declared dependencies
from the package index (pip's cache makes a re-run cheap: ~35 s here, mostly unpacking
casadi and pin). Every command then runs from a directory outside the checkout with
``PYTHONPATH`` unset, so only the installed package can answer.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from par4_pino.complete import urdf as gen

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow

_LOAD = textwrap.dedent(
    """
    import json, sys
    from importlib.resources import files
    import pinocchio as pin
    import yourdfpy
    import par4_pino

    here = files("par4_pino") / "urdf"
    assert "site-packages" in str(here), here
    out = {"dir": str(here)}
    for name in ("par4_pino.urdf", "par4_pino_lumped.urdf"):
        model = pin.buildModelFromUrdf(str(here / name))
        robot = yourdfpy.URDF.load(str(here / name), build_scene_graph=True, load_meshes=False)
        out[name] = {
            "nv": model.nv,
            "mass": pin.computeTotalMass(model),
            "valid": bool(robot.validate()),
            "links": sorted(robot.link_map),
            "frames": [model.frames[k].name for k in range(model.nframes)],
        }
    out["closures"] = json.loads((here / "par4_pino.closures.json").read_text())
    json.dump(out, sys.stdout)
    """
)


def _clean_env(venv: Path) -> dict[str, str]:
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME") and not k.startswith("PAR4_")
    }
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["PAR4_NO_COMPILE"] = "1"  # nothing here needs a compiled model
    return env


def _run(args, cwd: Path, env: dict, timeout: float = 900) -> subprocess.CompletedProcess:
    proc = subprocess.run(
        [str(a) for a in args], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )
    return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv, wheel, env) of the wheel installed in a fresh venv; removed afterwards."""
    base = tmp_path_factory.mktemp("wheel")
    src = base / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    shutil.copytree(
        ROOT / "par4_pino", src / "par4_pino", ignore=shutil.ignore_patterns("__pycache__")
    )
    dist = base / "dist"
    proc = _run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", dist, src],
        base,
        dict(os.environ),
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (wheel,) = dist.glob("par4_pino-*.whl")
    venv = base / "venv"
    proc = _run([sys.executable, "-m", "venv", venv], base, dict(os.environ))
    assert proc.returncode == 0, proc.stderr
    assert not (venv / "pyvenv.cfg").read_text().count("include-system-site-packages = true")
    env = _clean_env(venv)
    proc = _run([venv / "bin" / "python", "-m", "pip", "install", "-q", wheel], base, env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    work = base / "work"  # outside the checkout
    work.mkdir()
    try:
        yield venv, work, env
    finally:
        shutil.rmtree(venv, ignore_errors=True)  # ~1 GB


def test_the_wheel_loads_in_pinocchio_and_yourdfpy(installed):
    venv, work, env = installed
    proc = _run([venv / "bin" / "python", "-c", _LOAD], work, env)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    assert Path(got["dir"]).is_relative_to(venv)
    for name in (gen.URDF_FILE, gen.URDF_LUMPED_FILE):
        r = got[name]
        assert r["nv"] == 29 and r["valid"], name
        assert r["mass"] == pytest.approx(4 * 0.073 + 8 * 0.421 + 0.955 + 1.180, rel=1e-14)
        assert set(gen.frame_names()) <= set(r["links"]) and set(gen.frame_names()) <= set(
            r["frames"]
        )
    closures = got["closures"]
    pairs = [(c["frame1"], c["frame2"]) for c in closures["closed_loop"]]
    assert pairs == list(gen.closure_pairs()) and closures["actuated"] == list(gen.ACTUATED_JOINTS)
    # the shipped files are the committed ones, byte for byte
    for fname in gen.generated_files(gen.load_robot()):
        shipped = (Path(got["dir"]) / fname).read_bytes()
        assert shipped == (gen.URDF_DIR / fname).read_bytes(), fname


def test_par4_urdf_and_the_module_cli_from_the_installed_package(installed):
    venv, work, env = installed
    proc = _run([venv / "bin" / "par4", "urdf", work / "out"], work, env)
    assert proc.returncode == 0, proc.stderr
    for fname in gen.generated_files(gen.load_robot()):
        assert (work / "out" / fname).read_bytes() == (gen.URDF_DIR / fname).read_bytes()
    site = next((venv / "lib").glob("python3*/site-packages/par4_pino/urdf"))
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in site.iterdir()}
    proc = _run([venv / "bin" / "python", "-m", "par4_pino.complete.urdf"], work, env)
    assert proc.returncode == 1
    assert proc.stderr.count("\n") == 1 and "not a source checkout" in proc.stderr, proc.stderr
    after = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in site.iterdir()}
    assert after == before  # the installation was not written into
    proc = _run([venv / "bin" / "python", "-m", "par4_pino.complete.urdf", "--check"], work, env)
    assert proc.returncode == 0, proc.stderr  # the shipped files are in sync
