"""The Meshcat viewer seen by a real headless Chromium (no mocks), its server's lifetime, the
self-contained export and ``par4 view``.

Browser checks go through the DevTools protocol (:mod:`tests.browser`):

* not blank: a screenshot with the robot differs from one with only the robot's group hidden
  in more than ``MIN_ROBOT_PIXELS`` of the pixels (so the robot itself is drawn, not only the
  background, the path or the error bars);
* bodies present: the page's three.js scene holds a mesh with vertices for every visual of
  the URDF, among them the four arms, eight rods, both sub-platforms and the shaft, plus the
  end-effector marker, visible and on screen;
* the animation is the model's: after seeking to a key frame, a body's pose in the page
  equals the Pinocchio placement of that frame's closed configuration;
* the exported page, opened from file://, renders the same way and requests nothing over
  http(s).
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from par4_pino.simulation import SimulationResult
from par4_pino.viewer import RobotViewer, ViewerError, animate_reference, animate_result
from par4_pino.viewer._server import MeshcatServer
from par4_pino.viewer.viewer import END_EFFECTOR_NODE, ERROR_NODE, PATH_NODE, frame_indices
from tests import probe
from tests.browser import (
    DEFAULT_CHROMIUM,
    BrowserError,
    HeadlessChromium,
    changed_fraction,
    image_stats,
)

#: Fraction of an 800 × 600 screenshot that must change when the robot is hidden (it covers
#: about 8–10 % of the view; a blank or robot-less page changes nothing).
MIN_ROBOT_PIXELS = 0.02
BODIES = (
    [f"arm{i}_0" for i in range(1, 5)]
    + [f"rod{i}_{s}_0" for i in range(1, 5) for s in ("plus", "minus")]
    + ["lower_platform_0", "upper_platform_0", "shaft_0"]
)
#: Addresses inside meshcat's script that the exported page never opens: XML namespace URIs
#: (identifiers) and the template of ``Viewer.connect()``, which only the live page calls.
INERT_URLS = re.compile(r"^(https?://www\.w3\.org/|ws://\$\{location\.host\}$)")


def _alive(pid: int) -> bool:
    """True if ``pid`` is a running (not zombie) process."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _meshcat_children() -> list[int]:
    """Running meshcat servers whose parent is this process."""
    out = []
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            cmd = (p / "cmdline").read_bytes()
            ppid = int((p / "stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        if ppid == os.getpid() and b"meshcat.servers.zmqserver" in cmd and _alive(int(p.name)):
            out.append(int(p.name))
    return out


@pytest.fixture(scope="module")
def reference(symbolic_robot):
    return symbolic_robot.trajectory()


@pytest.fixture(scope="module")
def error(reference):
    """A decaying tracking error (N, 4) [rad], different per joint."""
    return 0.05 * np.exp(-reference.t / 0.05)[:, None] * np.array([1.0, 0.8, 0.6, 0.4])


@pytest.fixture(scope="module")
def viewer(symbolic_robot, reference, error):
    """One viewer animating the reference cycle with an error, for the browser tests."""
    v = RobotViewer(symbolic_robot)
    try:
        v.info = v.animate(reference.t, reference.theta, chi=reference.chi, error=error)
        yield v
    finally:
        v.close()


@pytest.fixture(scope="module")
def browser():
    if not os.path.exists(DEFAULT_CHROMIUM):
        pytest.skip(
            f"{DEFAULT_CHROMIUM} does not exist (Debian package 'chromium'; CI installs it)"
        )
    b = HeadlessChromium(width=800, height=600, timeout=60.0)
    try:
        yield b
    finally:
        b.close()
        assert not _alive(b.pid)


@pytest.fixture(scope="module")
def exported(viewer, tmp_path_factory):
    return viewer.export_html(tmp_path_factory.mktemp("view") / "robot.html")


def _check_page(browser, viewer, url: str, shot: Path) -> dict:
    """Load ``url``; assert the robot renders and every body is there; return the bodies."""
    expected = {g.name for g in viewer.visual_model.geometryObjects}
    drawn = [
        f"{END_EFFECTOR_NODE}/axes",
        f"{END_EFFECTOR_NODE}/centre",
        f"{PATH_NODE}/line",
        f"{PATH_NODE}/tube",
        f"{ERROR_NODE}/theta4/bar",
    ]
    browser.navigate(url, timeout=60.0)
    browser.wait_for(probe.ready(sorted(expected), animated=True, drawn=drawn), timeout=60.0)
    browser.evaluate(probe.seek(0.25))
    with_robot = browser.screenshot(shot)
    browser.evaluate(probe.hide())
    without = browser.screenshot()
    browser.evaluate(probe.hide(visible=True))
    stats = image_stats(with_robot)
    assert (stats.width, stats.height) == (800, 600)
    frac = changed_fraction(with_robot, without)
    assert frac > MIN_ROBOT_PIXELS, f"robot covers only {frac:.2%} of {url} ({shot})"
    assert stats.std > 10.0

    found = browser.evaluate(probe.nodes())
    assert set(BODIES) <= expected
    assert set(found) == expected
    for name in expected:
        body = found[name]
        assert body is not None and body["type"] == "Mesh" and body["vertices"] > 0, name
        assert body["visible"], name
    for name in BODIES:  # the moving bodies are on screen
        x, y, z = found[name]["ndc"]
        assert -1 < x < 1 and -1 < y < 1 and z < 1, (name, found[name]["ndc"])
    marker = browser.evaluate(probe.nodes(END_EFFECTOR_NODE))
    assert marker["centre"]["type"] == "Mesh" and marker["axes"]["type"] == "LineSegments"
    path = browser.evaluate(probe.nodes(PATH_NODE))
    assert path["line"]["type"] == "Line" and path["line"]["vertices"] > 100
    assert path["tube"]["vertices"] > 100
    assert not browser.exceptions, browser.exceptions
    return found


def _expected_pose(viewer, theta, chi, name: str) -> np.ndarray:
    asm = viewer.complete.assemble(theta, chi=chi)
    m, d = viewer.complete.model, viewer.complete.model.createData()
    gd = pin.GeometryData(viewer.visual_model)
    pin.forwardKinematics(m, d, asm.q)
    pin.updateGeometryPlacements(m, d, viewer.visual_model, gd)
    return gd.oMg[viewer.visual_model.getGeometryId(name)].homogeneous


def _check_animation(browser, viewer, reference, error) -> None:
    """Key frame k of the page equals the model's closed configuration at that sample."""
    info = viewer.info
    duration = browser.evaluate(probe.seek(0.0))
    assert duration == pytest.approx(info.duration, abs=1e-6)
    assert browser.evaluate("viewer.animator.actions.length") == (
        len(viewer.visual_model.geometryObjects) + 1 + 4
    )
    for k in (0, info.frames // 2):
        i = info.indices[k]
        browser.evaluate(probe.seek(float(reference.t[i] - reference.t[0])))
        for name in ("rod3_minus_0", "upper_platform_0", "shaft_2"):
            got = browser.evaluate(probe.transform(f"par4/robot/visuals/{name}"))
            T = _expected_pose(viewer, reference.theta[i], reference.chi[i], name)
            np.testing.assert_allclose(got["position"], T[:3, 3], atol=2e-6)
            x, y, z, w = got["quaternion"]
            R = pin.Quaternion(w, x, y, z).toRotationMatrix()
            np.testing.assert_allclose(R, T[:3, :3], atol=2e-6)
        bar = browser.evaluate(probe.transform(f"{ERROR_NODE}/theta2"))
        want = abs(error[i, 1]) / np.abs(error).max()
        assert bar["scale"][2] == pytest.approx(max(want, 1e-3), abs=1e-6)
    # between key frames the robot moves: the shaft is elsewhere half a cycle later
    a = browser.evaluate(probe.transform("par4/robot/visuals/shaft_0"))
    browser.evaluate(probe.seek(0.0))
    b = browser.evaluate(probe.transform("par4/robot/visuals/shaft_0"))
    assert np.linalg.norm(np.subtract(a["position"], b["position"])) > 0.1


# ------------------------------------------------------------------------------ browser
@pytest.mark.slow
def test_live_page_renders_the_complete_robot(browser, viewer, reference, error, tmp_path):
    """(a) + (b): the server's page in Chromium shows every body, animated by the model."""
    assert viewer.url().startswith("http://127.0.0.1:")
    _check_page(browser, viewer, viewer.url(), tmp_path / "live.png")
    _check_animation(browser, viewer, reference, error)


@pytest.mark.slow
def test_exported_page_renders_offline(browser, viewer, exported, reference, error, tmp_path):
    """(c): the exported page from file:// renders the same robot and fetches nothing."""
    _check_page(browser, viewer, exported.as_uri(), tmp_path / "exported.png")
    _check_animation(browser, viewer, reference, error)
    network = [u for u in browser.requests if re.match(r"(?i)^(https?|wss?):", u)]
    assert not network, network
    assert all(re.match(r"^(file|data|blob):", u) for u in browser.requests), browser.requests


# ------------------------------------------------------------------------------ export
def test_exported_html_needs_no_network(viewer, exported):
    html = exported.read_text(encoding="utf-8")
    assert html == viewer.static_html()
    assert html.lstrip().lower().startswith("<!doctype html>")
    assert "new MeshCat.Viewer" in html
    refs = re.findall(r"(?i)(?:https?|wss?)://[^\s\"'`<>)\\]*", html)
    assert all(INERT_URLS.match(r) for r in refs), sorted(set(refs))
    assert not re.search(r"(?i)<(script|link|img|iframe)[^>]+(src|href)\s*=", html)
    assert not [p for p in exported.parent.iterdir() if p != exported]  # no temp file left


def test_export_to_a_missing_directory_names_the_path(viewer, tmp_path):
    target = tmp_path / "missing" / "robot.html"
    with pytest.raises(ViewerError, match=re.escape(str(target))):
        viewer.export_html(target)
    assert not (tmp_path / "missing").exists()


# ------------------------------------------------------------------------------ lifetime
def test_server_is_stopped_by_close_and_by_with(symbolic_robot, reference, error, tmp_path, capfd):
    """close() and leaving ``with`` (also on an exception) end the server; nothing prints."""
    v = RobotViewer(symbolic_robot)
    pid = v.server_pid
    assert pid is not None and _alive(pid) and v.server_running
    asm = v.display(reference.theta[0])
    np.testing.assert_allclose(asm.chi, reference.chi[0], atol=1e-9)
    animate_reference(symbolic_robot, viewer=v, trajectory=reference, fps=10, loop=False)
    v.export_html(tmp_path / "a.html")
    v.close()
    v.close()  # idempotent
    assert not _alive(pid) and not v.server_running and v.closed
    with pytest.raises(ViewerError, match="closed"):
        v.display(np.zeros(4))
    with pytest.raises(RuntimeError, match="boom"):
        with animate_result(_result(reference, error), robot=symbolic_robot, speed=0.5) as w:
            pid = w.server_pid
            assert _alive(pid)
            raise RuntimeError("boom")
    assert not _alive(pid)
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # library code never prints


def test_viewer_on_an_external_server_leaves_it_running(symbolic_robot):
    server = MeshcatServer()
    try:
        with RobotViewer(symbolic_robot, zmq_url=server.zmq_url) as v:
            assert v.server_pid is None and v.url() == server.web_url
            # the home pose's θ (θ = 0 is no working assembly: its sub-platforms touch)
            v.display(symbolic_robot.inverse_kinematics(np.array([0.0, 0.0, -0.45, 0.0])))
        assert server.running
    finally:
        server.stop()
    assert not _alive(server.pid)
    # The server is gone: a zmq REQ socket would wait for ever; the viewer gives up after its
    # time-out and says so (only the no-answer path words it this way), starting nothing.
    before = set(_meshcat_children())
    with pytest.raises(ViewerError) as info:
        RobotViewer(symbolic_robot, zmq_url=server.zmq_url, timeout=0.5)
    assert type(info.value) is ViewerError
    assert str(info.value) == (
        f"the meshcat server at {server.zmq_url} did not answer within 0.5 s"
    )
    assert info.value.__cause__ is None and info.value.__suppress_context__  # no zmq.Again
    assert set(_meshcat_children()) <= before


def _python(script: str) -> subprocess.Popen:
    """A Python child running ``script`` from the repository root, stdout piped."""
    root = str(Path(__file__).resolve().parents[2])
    return subprocess.Popen(
        [sys.executable, "-c", script], stdout=subprocess.PIPE, text=True, cwd=root
    )


def test_server_dies_with_its_process():
    """A server whose Python process is SIGKILLed (no atexit, no finaliser) exits too."""
    script = (
        "import sys, time\n"
        "from par4_pino.viewer._server import MeshcatServer\n"
        "s = MeshcatServer()\n"
        "sys.stdout.write(f'{s.pid}\\n'); sys.stdout.flush()\n"
        "time.sleep(60)\n"
    )
    proc = _python(script)
    pid = None
    try:
        pid = int(proc.stdout.readline())
        assert _alive(pid)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        deadline = time.monotonic() + 10
        while _alive(pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(pid), f"meshcat server {pid} outlived its process"
    finally:
        proc.kill()
        proc.wait()
        if pid is not None and _alive(pid):
            os.killpg(pid, signal.SIGKILL)


def _group(pgid: int) -> list[int]:
    """Running (not zombie) processes in process group ``pgid``."""
    out = []
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            fields = (p / "stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            out.append(int(p.name))
    return out


def test_missing_browser_is_a_browser_error(tmp_path, monkeypatch):
    """A Chromium path that does not exist fails at once, naming it; no profile is left."""
    exe = tmp_path / "no-such-chromium"
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))  # where the profile would go
    with pytest.raises(BrowserError, match=f"cannot start {re.escape(str(exe))}: .*No such file"):
        HeadlessChromium(executable=str(exe))
    assert not list(scratch.iterdir())


def test_browser_dies_with_its_process():
    """A Chromium whose Python process is SIGKILLed exits too, with all its renderers."""
    if not os.path.exists(DEFAULT_CHROMIUM):
        pytest.skip(f"{DEFAULT_CHROMIUM} does not exist (Debian package 'chromium')")
    script = (
        "import sys, time\n"
        "from tests.browser import HeadlessChromium\n"
        "b = HeadlessChromium(timeout=60.0)\n"
        "b.navigate('data:text/html,<p>hello</p>')\n"
        "assert b.evaluate('document.body.textContent') == 'hello'\n"
        "sys.stdout.write(f'{b.pid} {b._profile}\\n'); sys.stdout.flush()\n"
        "time.sleep(120)\n"
    )
    proc = _python(script)
    pid = profile = None
    try:
        line = proc.stdout.readline()
        assert line, "the child process could not start Chromium"
        first, profile = line.split(maxsplit=1)
        pid, profile = int(first), profile.strip()
        assert _alive(pid)
        group = _group(pid)
        assert pid in group and len(group) > 1  # the browser and its renderer/zygote/GPU
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        deadline = time.monotonic() + 30  # only bounds the wait; not asserted
        while _group(pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(pid), f"Chromium {pid} outlived its process"
        assert not _group(pid), f"Chromium's processes {_group(pid)} outlived its process"
    finally:
        proc.kill()
        proc.wait()
        if pid is not None and _group(pid):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(pid, signal.SIGKILL)
            deadline = time.monotonic() + 10
            while _group(pid) and time.monotonic() < deadline:
                time.sleep(0.05)
        if profile and Path(profile).name.startswith("par4-chromium-"):
            shutil.rmtree(profile, ignore_errors=True)  # its owner could not remove it


# ------------------------------------------------------------------------------ animate
def test_frames_are_thinned_to_the_frame_rate(reference):
    idx = frame_indices(reference.t, 30.0)
    assert idx[0] == 0 and idx[-1] == reference.t.size - 1
    assert np.all(np.diff(idx) > 0)
    assert idx.size == 16  # 0.5 s at 30 frames/s: 15 steps
    np.testing.assert_allclose(np.diff(reference.t[idx])[:-1], 1 / 30, atol=1e-4)
    assert frame_indices(reference.t[:1], 30.0).tolist() == [0]


def test_animate_rejects_bad_input(viewer, reference):
    t, th = reference.t, reference.theta
    with pytest.raises(ValueError, match="theta must have shape"):
        viewer.animate(t, th[:, :3])
    with pytest.raises(ValueError, match="strictly increasing"):
        viewer.animate(t[::-1], th)
    with pytest.raises(ValueError, match="fps"):
        viewer.animate(t, th, fps=0)
    with pytest.raises(ValueError, match="path"):
        viewer.animate(t, th, path=np.zeros((5, 2)))
    bad = th.copy()
    bad[1000:] = (3.0, 0.0, 0.0, 0.0)  # the loops cannot close from t = 0.1 s on
    with pytest.raises(ViewerError, match=r"cannot show the robot at t = 0\.1 s: .*limb"):
        viewer.animate(t, bad)


def _result(reference, error) -> SimulationResult:
    n = reference.t.size
    z = np.zeros((n, 4))
    return SimulationResult(
        t=reference.t,
        theta=reference.theta + error,
        dtheta=reference.dtheta,
        theta_d=reference.theta,
        dtheta_d=reference.dtheta,
        tau=z,
        tau_command=z,
        tau_d=z,
        disturbance=z,
        kp=z,
        kd=z,
        controller={"name": "test"},
        plant="simplified",
        settings={},
    )


# ------------------------------------------------------------------------------ CLI
def _par4(*argv: str) -> tuple[int, str, str]:
    import par4_pino.cli.view  # noqa: F401  (registers 'view' if the CLI does not list it)
    from par4_pino.cli import main

    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


@pytest.mark.slow
def test_cli_view_exports_and_serves_a_result(reference, error, tmp_path):
    before = set(_meshcat_children())
    saved = _result(reference, error).save(tmp_path / "run.npz")
    html = tmp_path / "run.html"
    rc, out, err = _par4("view", "--result", str(saved), "--html", str(html))
    assert rc == 0, err
    assert html.is_file() and "new MeshCat.Viewer" in html.read_text(encoding="utf-8")
    assert str(html) in err
    rc, out, err = _par4("view", "--result", str(saved), "--no-open", "--seconds", "0.5")
    assert rc == 0, err
    assert re.fullmatch(r"http://127\.0\.0\.1:\d+/static/\n", out)
    assert "stopped" in err
    assert set(_meshcat_children()) <= before  # both servers are gone


@pytest.mark.parametrize(
    ("argv", "rc", "message"),
    [
        (["--result", "missing.npz"], 1, "not a par4_pino simulation result"),  # data: 1
        (["--result", "run.h5"], 1, "read from .npz or .csv"),
        (["--html", "x.html", "--seconds", "2"], 2, "--seconds applies to the live viewer"),
        (["--seconds", "0"], 2, "must be positive"),
        (["--fps", "-3"], 2, "must be positive"),
    ],
)
def test_cli_view_user_errors_are_one_line(argv, rc, message, tmp_path):
    code, out, err = _par4("view", *argv)
    assert code == rc
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("par4: error:") and message in err
