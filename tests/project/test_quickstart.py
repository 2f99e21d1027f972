"""scripts/quickstart.sh: what it runs and what it shows, with a stand-in venv.

The real install is what CI runs (``.ci/run`` calls ``quickstart.sh test``); here a fake
venv records the commands, so the test costs nothing and needs no network.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

_PYTHON = """#!/bin/sh
echo "$@" >> "$(dirname "$0")/pip.log"
echo "Collecting numpy (from par4_pino)"
echo "Successfully installed par4_pino-0.1.0"
"""
_PAR4 = """#!/bin/sh
echo "par4 $@"
"""


def test_run_shows_pip_progress_and_runs_the_main_job(tmp_path):
    venv = tmp_path / "venv"  # absolute PAR4_VENV
    (venv / "bin").mkdir(parents=True)
    for name, text in (("python", _PYTHON), ("par4", _PAR4)):
        (venv / "bin" / name).write_text(text)
        (venv / "bin" / name).chmod(0o755)
    env = {**os.environ, "PAR4_VENV": str(venv)}
    env.pop("PAR4_CACHE_DIR", None)
    proc = subprocess.run(
        ["bash", "scripts/quickstart.sh", "run", "--quick"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "par4 reproduce --out results --quick"
    assert "pip's progress follows" in proc.stderr
    assert "Collecting numpy" in proc.stderr  # pip's own lines are shown, on stderr
    assert "quickstart: installed in" in proc.stderr
    pip_args = (venv / "bin" / "pip.log").read_text().split()
    assert pip_args[:3] == ["-m", "pip", "install"] and "-e" in pip_args
    assert "--quiet" not in pip_args and "-q" not in pip_args


def test_unknown_mode_is_a_usage_error():
    proc = subprocess.run(
        ["bash", "scripts/quickstart.sh", "deploy"], cwd=ROOT, capture_output=True, text=True
    )
    assert proc.returncode == 2 and proc.stderr.startswith("usage: bash scripts/quickstart.sh")
