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

#: The tiny budget of these tests; the cycle-time section on two payloads (the default
#: robot's and one other, ~1 s per row) instead of four.
TINY = {"bats": 4, "iterations": 1, "cycle_time_payloads": (0.0, 1.0)}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, robot):
    out = tmp_path_factory.mktemp("repro")
    reproduce(out, ReproduceSettings(**TINY), robot=robot)
    return out


@pytest.mark.slow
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
        "cycle_time_payload.png",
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
    # the cycle-time section: real plans, TOPP shorter than the scaled law on every row
    rows = json.loads((run_dir / "cycle_time.json").read_text())
    fixed = {
        (m, c, meth) for m in (0.0, 1.0) for c in ("paper", "adept") for meth in ("scaled", "topp")
    }  # and the free-path OCP at the first payload
    assert {(r["payload"], r["cycle"], r["method"]) for r in rows} == fixed | {
        (0.0, "paper", "ocp"),
        (0.0, "adept", "ocp"),
    }
    by = {(r["payload"], r["cycle"], r["method"]): r["cycle_time"] for r in rows}
    for m in (0.0, 1.0):
        for c in ("paper", "adept"):
            assert 0 < by[m, c, "topp"] < by[m, c, "scaled"]
    for c in ("paper", "adept"):  # the free path can only gain on the fixed one
        assert by[0.0, c, "ocp"] < by[0.0, c, "topp"]
        assert by[1.0, "paper", "topp"] > by[0.0, "paper", "topp"]  # a payload slows it
    section = md.split("## Cycle time")[1].split("\n## ")[0]
    row = f"| 0 | paper | {by[0.0, 'paper', 'scaled']:.4f} s"
    assert f"{by[0.0, 'adept', 'ocp']:.4f} s" in section and "| 1 | adept |" in section
    assert row in section and "Quattro s650 0.26 s at 0.1 kg" in section
    assert "not ours" in section and "docs/cycle-time.md" in section
    html = (run_dir / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(figs)
    assert "http://" not in html and "https://" not in html  # opens offline
    for table in re.findall(r"<table>(.*?)</table>", html, flags=re.S):
        n_head = table.count("<th>")
        rows = re.findall(r"<tr>(.*?)</tr>", table.split("</thead>")[1], flags=re.S)
        assert rows and all(r.count("<td>") == n_head for r in rows)  # no cell split apart
    assert not list(run_dir.rglob(".*.tmp"))


@pytest.mark.slow
def test_rerun_into_the_same_directory_resumes_and_replaces(run_dir, robot):
    from par4_pino.report.reproduce import checkpoint_name

    settings = ReproduceSettings(**TINY)
    name = checkpoint_name(settings, robot.params.fingerprint())
    assert (run_dir / name).is_file()  # the name the docs give is the name written
    before = json.loads((run_dir / "widths.json").read_text())
    notes: list[str] = []
    reproduce(run_dir, settings, robot=robot, progress=notes.append)
    after = json.loads((run_dir / "widths.json").read_text())
    assert after["widths"] == before["widths"]  # resumed from the finished checkpoint
    reuse = [n for n in notes if "reusing checkpoint" in n]
    assert reuse and name in reuse[0] and "finished, not re-run" in reuse[0], notes
    assert not list(run_dir.rglob(".*.tmp"))


@pytest.mark.slow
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


@pytest.mark.slow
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


@pytest.mark.slow
def test_missing_compiler_is_one_visible_warning_not_an_error(tmp_path):
    r = _ik_with({"PAR4_NO_COMPILE": "1", "PAR4_CACHE_DIR": str(tmp_path)})
    assert r.returncode == 0, r.stderr
    assert r.stderr.lower().count("compil") >= 1 and "Traceback" not in r.stderr


@pytest.mark.slow
def test_report_paths_are_relative(run_dir):
    md = (run_dir / "report.md").read_text()
    images = re.findall(r"^!\[.*\]\((figures/[^)]+)\)$", md, flags=re.M)
    assert len(images) == len(list((run_dir / "figures").glob("*.png")))
    for rel in images:
        assert (run_dir / rel).exists()


#: What a Python repr looks like in text: a dict or list literal, a numpy scalar or array,
#: an object's default repr.
_REPR = re.compile(r"\{'|\['|\(np\.|np\.float|array\(|dtype=|<[\w.]+ object at 0x")


@pytest.mark.slow
def test_report_shows_no_python_reprs(run_dir):
    md = (run_dir / "report.md").read_text()
    html = (run_dir / "report.html").read_text()
    text = re.sub(r"<[^>]+>", " ", re.sub(r'src="data:[^"]+"', "", html))
    for name, doc in (("report.md", md), ("report.html", text)):
        found = _REPR.findall(doc)
        assert not found, f"{name}: {found[:5]}"
    # the paper's convergence times, once a dict in the text, now read as times
    assert "BA-TFFPD 5.6 ms, CTC 8.9 ms, TFPD 14.7 ms" in md
    assert "evaluation_s" not in md and "model evaluation" in md


@pytest.mark.slow
def test_report_figures_have_real_captions(run_dir):
    from par4_pino.report.reproduce import figure_caption

    html = (run_dir / "report.html").read_text()
    figures = re.findall(r"<figure>(.*?)</figure>", html, flags=re.S)
    pngs = sorted((run_dir / "figures").glob("*.png"))
    assert len(figures) == len(pngs)
    captions = [re.search(r"<figcaption>(.*?)</figcaption>", f).group(1) for f in figures]
    stems = {p.stem for p in pngs}
    for cap in captions:
        assert cap not in stems and len(cap) > 30, cap  # a sentence, not a file stem
        assert cap.startswith(("Fig. ", "Bat algorithm", "Cycle time")), cap
    assert len(set(captions)) == len(captions)  # each figure its own caption
    assert "complete plant" in figure_caption("fig15_error_complete.png")
    assert "simplified plant" in figure_caption("fig14_tracking_simplified.png")
    with pytest.raises(KeyError, match="no caption"):
        figure_caption("fig99_unknown.png")
    md = (run_dir / "report.md").read_text()
    for cap in captions:
        assert f"*{html_unescape(cap)}*" in md


def html_unescape(text: str) -> str:
    import html

    return html.unescape(text)


def test_checkpoint_notes(tmp_path):
    from par4_pino.report.reproduce import _checkpoint_note

    fresh = _checkpoint_note(tmp_path / "widths.checkpoint-x.npz", 3)
    assert "reusing" not in fresh and "widths.checkpoint-x.npz" in fresh
    (tmp_path / "bad.npz").write_text("not a checkpoint")
    assert "reusing checkpoint bad.npz" in _checkpoint_note(tmp_path / "bad.npz", 3)


@pytest.mark.slow
def test_report_page_renders_in_headless_chromium(run_dir):
    """The self-contained report opens from file:// with every figure decoded and visible,
    requests nothing but file: and data: URLs, and its screenshot is not blank."""
    from tests.browser import HeadlessChromium, find_chromium, image_stats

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


@pytest.mark.slow
def test_broken_compiler_is_one_line_and_non_zero(tmp_path):
    """A compiler that exists but fails is an error (CodegenError), reported in one line; a
    missing compiler is the visible fallback of the test above, not an error."""
    r = _ik_with({"CC": "/bin/false", "PAR4_CACHE_DIR": str(tmp_path)})
    assert r.returncode == 1
    assert "compiling library" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_fig15_curves_can_be_told_apart_and_share_one_legend(run_dir, tmp_path, monkeypatch):
    """Overlapping curves differ in dashes and markers (not only colour), and the figure has
    one legend for its four panels."""
    from par4_pino.analysis import comparison as cmp
    from par4_pino.analysis import figures
    from par4_pino.simulation import SimulationResult

    slug = {re.sub(r"[^a-z0-9]+", "-", k.lower()).strip("-"): k for k in cmp.CONTROLLER_SET}
    results = {}
    for f in sorted((run_dir / "raw").glob("*.npz")):
        label, plant = f.stem.rsplit("_", 1)
        results[(slug[label], plant)] = SimulationResult.load(f)
    drawn = {}
    real_save = figures.save_png

    def keep(fig, path, **kwargs):
        drawn[Path(path).name] = fig
        return real_save(fig, path, **kwargs)

    monkeypatch.setattr(figures, "save_png", keep)
    cmp.write_control_figures(cmp.ControllerComparison(results=results), tmp_path)
    for plant in ("simplified", "complete"):
        shown = {lab for lab, pl in results if pl == plant}
        assert len(shown) == (4 if plant == "simplified" else 6)  # + TFPD, CTC on the exact model
        for name in (f"fig15_error_{plant}.png", f"fig14_tracking_{plant}.png"):
            fig = drawn[name]
            assert len(fig.legends) == 1, name
            assert all(ax.get_legend() is None for ax in fig.axes), name
            labels = [t.get_text() for t in fig.legends[0].get_texts()]
            assert shown <= set(labels), labels
            for ax in fig.axes:
                lines = [ln for ln in ax.get_lines() if ln.get_label() in cmp.CONTROLLER_SET]
                assert len(lines) == len(shown)
                looks = {(str(ln.get_linestyle()), ln.get_marker()) for ln in lines}
                assert len(looks) == len(shown), looks  # pairwise different dashes and markers
                assert all(ln.get_marker() not in (None, "None", "") for ln in lines)
                assert len({ln.get_marker() for ln in lines}) == len(shown)
                starts = {ln.get_markevery()[0] for ln in lines}
                assert len(starts) == len(shown)  # markers staggered, not on the same samples


@pytest.mark.parametrize("mass", [-0.1, float("nan"), float("inf"), True, "1"])
def test_bad_cycle_time_payloads_are_refused_before_any_stage(mass, tmp_path):
    from par4_pino.errors import Par4Error

    with pytest.raises(ValueError, match="cycle_time_payloads") as err:
        ReproduceSettings(cycle_time_payloads=(0.0, mass))
    assert isinstance(err.value, Par4Error)
    assert ReproduceSettings(cycle_time_payloads=()).cycle_time_payloads == ()  # no section
