"""Fast when warm: compiled libraries keyed by their sources (no expression built on a warm
start), one robot per process, the engine that is ready, and ``par4 info`` importing only
what it needs.

A source key must change with any source that shapes the generated code, else a warm start
would load a stale library silently: tested by editing a copy of the package and by
changing the digest the key is made of.
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys
import uuid

import casadi as ca
import numpy as np
import pytest

import par4_pino._source as source
from par4_pino.codegen import cached_library, compile_functions
from par4_pino.robot import Robot
from par4_pino.simulation import ClosedLoop, simulate
from tests.conftest import REPO


def test_the_package_digest_changes_with_any_source(tmp_path):
    copy = tmp_path / "par4_pino"
    shutil.copytree(
        source.PACKAGE_ROOT, copy, ignore=shutil.ignore_patterns("__pycache__", "*.so", "*.pyc")
    )
    original = source.package_digest(copy)
    assert original == source.package_digest(source.PACKAGE_ROOT)  # paths are relative
    target = copy / "kinematics" / "symbolic.py"
    text = target.read_text(encoding="utf-8")
    target.write_text(text.replace("def ", "def  ", 1), encoding="utf-8")  # one byte more
    edited = source.package_digest(copy)
    assert edited != original
    (copy / "complete" / "pinocchio_casadi.cpp").write_text("// edited\n", encoding="utf-8")
    assert source.package_digest(copy) not in (edited, original)


def test_a_source_key_follows_the_package_digest(monkeypatch, robot):
    key = robot.source_key("par4_model_x")
    assert key == robot.source_key("par4_model_x")
    monkeypatch.setattr(source, "package_digest", lambda root=None: "an edited package")
    assert robot.source_key("par4_model_x") != key


def test_a_warm_robot_loads_its_library_without_building_expressions(monkeypatch, robot):
    first = robot.library
    assert first.compiled

    def no_expressions(self, *args, **kwargs):
        pytest.fail("the expressions were built on a warm start")

    monkeypatch.setattr(Robot, "symbolic_functions", no_expressions)
    again = Robot.default().library
    assert again.compiled and again.key == first.key and again.path == first.path
    monkeypatch.undo()
    # an edited package: the expressions are built once, and give the same content
    calls = []
    real = Robot.symbolic_functions

    def counted(self, *args, **kwargs):
        calls.append(1)
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Robot, "symbolic_functions", counted)
    edited_digest = f"an edited package {uuid.uuid4()}"  # never seen by the cache
    monkeypatch.setattr(source, "package_digest", lambda root=None: edited_digest)
    edited = Robot.default().library
    assert len(calls) == 1 and edited.key == first.key  # same content, so the same artefact


def test_cached_library_loads_only_what_is_cached(tmp_path):
    x = ca.SX.sym("x", 2)
    calls = []

    def functions():
        calls.append(1)
        return {"f": ca.Function("f", [x], [ca.sin(x) * 3])}

    assert cached_library("house_f", "k1", functions=functions, cache_dir=tmp_path) is None
    assert cached_library("house_f", "k1", functions=functions, cache_dir=tmp_path) is None
    assert len(calls) == 1  # the miss is recorded: no second build
    lib = compile_functions(functions, name="house_f", cache_dir=tmp_path, source_key="k1")
    assert len(calls) == 2 and lib.compiled
    hit = cached_library("house_f", "k1", functions=functions, cache_dir=tmp_path)
    assert hit is not None and hit.key == lib.key and len(calls) == 2
    np.testing.assert_array_equal(hit.evaluator("f")(np.array([0.1, 0.2])), 3 * np.sin([0.1, 0.2]))
    # another source key of the same content: found by content once, then by its key
    other = cached_library("house_f", "k2", functions=functions, cache_dir=tmp_path)
    assert other is not None and other.key == lib.key and len(calls) == 3
    assert cached_library("house_f", "k2", cache_dir=tmp_path) is not None


def test_simulate_shares_one_robot_and_one_reference():
    a, b = ClosedLoop("tfpd"), ClosedLoop("ctc")
    assert a.robot is b.robot is Robot.shared()
    assert a.trajectory is b.trajectory and not a.trajectory.theta.flags.writeable
    other = Robot.shared(dataclasses.replace(Robot.default().params, name="other"))
    assert other is not Robot.shared() and other is Robot.shared(other.params)


def test_auto_runs_the_compiled_loop_once_it_is_ready():
    pinocchio = ClosedLoop("tfpd", "pinocchio")
    assert pinocchio.auto_engine() == "reference"  # no compiled step
    loop = ClosedLoop("tfpd", "simplified")
    compiled = loop.run("compiled")  # compiles once if the cache is cold
    assert loop.auto_engine() == "compiled"
    auto = simulate("tfpd", "simplified")
    assert auto.settings["engine"] == "compiled"
    np.testing.assert_array_equal(auto.theta, compiled.theta)
    reference = loop.run("reference")
    assert np.max(np.abs(auto.theta - reference.theta)) <= 1e-9  # the engines' agreement


def test_par4_info_imports_no_loop_and_no_plotting():
    code = (
        "import sys; from par4_pino.cli import main; main(['info']); "
        "print(sorted(m for m in ('matplotlib', 'par4_pino.simulation', 'par4_pino.analysis',"
        " 'pinocchio') if m in sys.modules), file=sys.stderr)"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, run.stderr
    assert run.stderr.strip().splitlines()[-1] == "[]"
