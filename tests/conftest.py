"""Shared fixtures: one robot per session, seeded workspace samples."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from par4_pino.robot import Robot


@pytest.fixture(scope="session")
def robot() -> Robot:
    """The default robot, compiled (cached in ``PAR4_CACHE_DIR``, or ~/.cache/par4_pino)."""
    return Robot.default()


@pytest.fixture(scope="session")
def symbolic_robot() -> Robot:
    """The default robot evaluated in CasADi's virtual machine (no compilation)."""
    return Robot.default(compiled=False)


#: The repository root (the checkout the tests run from).
REPO = Path(__file__).resolve().parents[1]


def python_child(*args: str, **kwargs) -> subprocess.Popen:
    """``python ARGS`` as a child process, from the repository root unless ``cwd`` is given."""
    kwargs.setdefault("cwd", REPO)
    return subprocess.Popen([sys.executable, *args], **kwargs)


def racing_children(script: str, *args: str, names=("a", "b"), **kwargs) -> list:
    """Two children ``python -c script ARGS ME OTHER`` started together (race tests), each
    told its own name and the other's; stdout and stderr piped as text."""
    a, b = names
    pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True, **kwargs}
    return [python_child("-c", script, *args, me, other, **pipes) for me, other in ((a, b), (b, a))]


def workspace_sample(robot: Robot, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """n reachable, well-conditioned poses χ (n, 4) and their θ, from a seeded box.

    The box spans the paper's cycle (|x| ≤ 0.16 m, |y| ≤ 0.1 m, z ∈ [−0.50, −0.40] m,
    φ ∈ [−2π, 2π]); poses a limb cannot reach or with cond > 100 are dropped.
    """
    rng = np.random.default_rng(seed)
    lo = np.array([-0.16, -0.10, -0.50, -2 * np.pi])
    hi = np.array([0.16, 0.10, -0.40, 2 * np.pi])
    chi = lo + (hi - lo) * rng.random((4 * n, 4))
    reach = robot.reach(chi)
    theta, ok = reach.theta, np.all(reach.margin > 1e-3, axis=1)
    chi, theta = chi[ok], theta[ok]
    s = robot.singularity(theta, chi)
    ok = (s.cond_chi < 100) & (s.cond_theta < 100)
    assert ok.sum() >= n, "workspace sample too small"
    return chi[ok][:n], theta[ok][:n]


@pytest.fixture(scope="session")
def tree_generator():
    """The Pinocchio-CasADi generator program, compiled at most once per session.

    Cached on disk like every compiled artefact (``PAR4_CACHE_DIR`` or ~/.cache/par4_pino):
    on a cold cache the first request compiles it (~2-3 min, ~4.4 GB on 2 cores) under a lock,
    later requests and processes reuse it. Tests needing it skip only when the machine truly
    has no C++ compiler or no Pinocchio/CasADi headers; a failing build fails them.
    """
    from par4_pino.codegen import ToolchainUnavailableError
    from par4_pino.complete.generator import generator

    try:
        return generator()
    except ToolchainUnavailableError as exc:
        pytest.skip(f"no C++ toolchain for the Pinocchio-CasADi generator: {exc}")


def other_robot(tmp_path: Path) -> Robot:
    """A robot that is not the default: other arm and rod lengths and masses, axis angles and
    attachment angles without symmetry, a finer screw and a 40× heavier end-effector."""
    from par4_pino.params import DEFAULT_ROBOT_FILE, load_robot

    text = DEFAULT_ROBOT_FILE.read_text()
    for old, new in [
        ("inner_length = 0.300", "inner_length = 0.330"),
        ("rod_length = 0.550", "rod_length = 0.600"),
        ("rod_mass = 0.421", "rod_mass = 0.300"),
        ("upper_mass = 0.955", "upper_mass = 0.700"),
        ("screw_lead = 0.040", "screw_lead = 0.030"),
        ("shaft_inertia = 5.0e-6", "shaft_inertia = 2.0e-4"),
        ("alpha_deg = [-15.0, 15.0, -15.0, 15.0]", "alpha_deg = [-10.0, 20.0, -12.0, 18.0]"),
        ("[30.0, 150.0, 210.0, 330.0]", "[25.0, 155.0, 205.0, 335.0]"),
    ]:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "other.toml"
    path.write_text(text)
    return Robot(load_robot(path))
