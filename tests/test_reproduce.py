"""``par4 reproduce`` end to end on a tiny budget, its files, atomic re-runs and CLI errors."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from par4_pino.cli import main
from par4_pino.report import ReproduceSettings, reproduce


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, robot):
    out = tmp_path_factory.mktemp("repro")
    reproduce(out, ReproduceSettings(bats=4, iterations=1), robot=robot)
    return out


def test_reproduce_writes_every_product(run_dir):
    for name in (
        "report.md",
        "report.html",
        "table3.md",
        "table3.csv",
        "table3.json",
        "widths.json",
        "widths.history.json",
    ):
        assert (run_dir / name).stat().st_size > 100, name
    figs = sorted(p.name for p in (run_dir / "figures").glob("*.png"))
    for expected in (
        "fig4_path.png",
        "fig7_torque_error.png",
        "fig13_uncertainty.png",
        "fig15_error_complete.png",
        "bat_convergence.png",
    ):
        assert expected in figs
    raw = sorted((run_dir / "raw").glob("*.npz"))
    assert len(raw) == 10  # 4 controllers × 2 plants + TFPD and CTC on the exact model
    doc = json.loads((run_dir / "widths.json").read_text())
    assert len(doc["widths"]) == 21 and np.isfinite(doc["objective"])
    assert doc["seed"] == 0 and "versions" in doc
    md = (run_dir / "report.md").read_text()
    # the paper's numbers stand beside ours: Table III's BA-TFFPD row, Fig. 7's errors
    assert "-0.41, +0.41, -0.44, +0.48" in md
    assert re.search(r"\| 1 \| [0-9.]+ \| 0\.8 \|", md) and re.search(
        r"\| 4 \| [0-9.]+ \| 2\.3 \|", md
    )
    html = (run_dir / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(figs)
    assert "http://" not in html and "https://" not in html  # opens offline
    for table in re.findall(r"<table>(.*?)</table>", html, flags=re.S):
        n_head = table.count("<th>")
        rows = re.findall(r"<tr>(.*?)</tr>", table.split("</thead>")[1], flags=re.S)
        assert rows and all(r.count("<td>") == n_head for r in rows)  # no cell split apart
    assert not list(run_dir.rglob(".*.tmp"))


def test_rerun_into_the_same_directory_resumes_and_replaces(run_dir, robot):
    before = json.loads((run_dir / "widths.json").read_text())
    reproduce(run_dir, ReproduceSettings(bats=4, iterations=1), robot=robot)
    after = json.loads((run_dir / "widths.json").read_text())
    assert after["widths"] == before["widths"]  # resumed from the finished checkpoint
    assert not list(run_dir.rglob(".*.tmp"))


def test_simulate_accepts_the_widths_file(run_dir, capsys):
    assert (
        main(
            [
                "simulate",
                "--controller",
                "tffpd",
                "--widths",
                str(run_dir / "widths.json"),
                "--json",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert (
        out["controller"]["widths"] == json.loads((run_dir / "widths.json").read_text())["widths"]
    )


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "par4_pino", *args], capture_output=True, text=True, timeout=300
    )


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["simulate", "--controller", "pid"], "unknown controller"),
        (["simulate", "--plant", "real"], "unknown plant"),
        (["optimize", "--backend", "gpu", "--out", "x.json"], "unknown backend"),
        (["optimize", "--bats", "0", "--out", "x.json"], "bats must be"),
    ],
)
def test_cli_user_errors_are_one_line(args, needle):
    r = _cli(*args)
    assert r.returncode != 0
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_bad_widths_file_and_unwritable_output(tmp_path):
    bad = tmp_path / "w.json"
    bad.write_text(json.dumps({"widths": [0.1] * 20}))
    r = _cli("simulate", "--widths", str(bad))
    assert r.returncode == 1 and "21" in r.stderr and "Traceback" not in r.stderr
    bad.write_text("{not json")
    r = _cli("simulate", "--widths", str(bad))
    assert r.returncode == 1 and "JSON" in r.stderr
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = _cli("reproduce", "--quick", "--out", str(blocker / "sub"))
    assert r.returncode == 1 and "cannot write" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = _cli("simulate", "--out", str(blocker / "run.npz"))
    assert r.returncode == 1 and "Traceback" not in r.stderr


def _ik_with(env: dict[str, str]) -> subprocess.CompletedProcess:
    """``par4 ik`` at the home pose in a fresh process with only ``env``."""
    return subprocess.run(
        [sys.executable, "-m", "par4_pino", "ik", "0", "0", "-0.45", "0"],
        capture_output=True,
        text=True,
        timeout=300,
        env={"PATH": "/usr/bin:/bin", **env},
    )


def test_missing_compiler_is_one_visible_warning_not_an_error(tmp_path):
    r = _ik_with({"PAR4_NO_COMPILE": "1", "PAR4_CACHE_DIR": str(tmp_path)})
    assert r.returncode == 0, r.stderr
    assert r.stderr.lower().count("compil") >= 1 and "Traceback" not in r.stderr


def test_report_paths_are_relative(run_dir):
    md = (run_dir / "report.md").read_text()
    for line in md.splitlines():
        if line.startswith("!["):
            assert (run_dir / line.split("(")[1].rstrip(")")).exists()
    assert Path(run_dir / "figures").is_dir()


def test_report_page_renders_in_headless_chromium(run_dir):
    """The self-contained report opens from file:// with every figure decoded and visible,
    requests nothing but file: and data: URLs, and its screenshot is not blank."""
    from .browser import HeadlessChromium, find_chromium, image_stats

    if find_chromium() is None:
        pytest.skip("no Chromium at /usr/bin/chromium (CI installs it with apt)")
    n_figs = len(list((run_dir / "figures").glob("*.png")))
    with HeadlessChromium(width=1100, height=900) as page:
        page.navigate((run_dir / "report.html").as_uri())
        page.wait_for("document.readyState === 'complete'")
        decoded = page.evaluate(
            "Array.from(document.images).filter(i => i.complete && i.naturalWidth > 100).length"
        )
        assert decoded == n_figs
        assert page.evaluate("document.querySelectorAll('table').length") >= 3
        assert all(u.startswith(("file:", "data:")) for u in page.requests), page.requests
        assert not page.exceptions
        stats = image_stats(page.screenshot())
        assert stats.std > 5 and stats.distinct > 50


def test_broken_compiler_is_one_line_and_non_zero(tmp_path):
    """A compiler that exists but fails is an error (CodegenError), reported in one line; a
    missing compiler is the visible fallback of the test above, not an error."""
    r = _ik_with({"CC": "/bin/false", "PAR4_CACHE_DIR": str(tmp_path)})
    assert r.returncode == 1
    assert "compiling library" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
