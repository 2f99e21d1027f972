"""Cached C++ programs (par4_pino.codegen.program) and the toolchain helpers.

A one-line C++ program stands in for the Pinocchio generator (which takes minutes): the
cache, lock, atomic install, sidecar, progress display and error paths are the same code.
"""

from __future__ import annotations

import io
import json
import os
import subprocess
import textwrap
from pathlib import Path

import pytest

import par4_pino.codegen.program as prog_mod
import par4_pino.codegen.toolchain as tc
from par4_pino.codegen import CodegenError, ToolchainUnavailableError, build_program
from tests.conftest import racing_children

HELLO = '#include <iostream>\nint main() { std::cout << "hello " << GREETING << std::endl; }\n'


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch):
    for var in ("PAR4_NO_COMPILE", "PAR4_CACHE_DIR", "CXX"):
        monkeypatch.delenv(var, raising=False)


@pytest.fixture
def source(tmp_path) -> Path:
    src = tmp_path / "hello.cpp"
    src.write_text(HELLO)
    return src


def _build(source, cache, **kw):
    kw.setdefault("flags", ("-O0", "-DGREETING=42"))
    return build_program(source, name="hello", cache_dir=cache, show_progress=False, **kw)


def test_build_runs_is_cached_and_records_its_build(source, tmp_path, monkeypatch):
    try:
        prog = _build(source, tmp_path / "c")
    except ToolchainUnavailableError as exc:
        pytest.skip(f"no C++ compiler: {exc}")
    out = subprocess.run([str(prog.path)], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "hello 42"
    meta = json.loads((prog.path.parent / f"{prog.path.name}.json").read_text())
    assert meta == prog.meta and meta["key"] == prog.key
    assert meta["compile_seconds"] > 0 and meta["compile_max_rss_mb"] > 1
    names = sorted(p.name for p in (tmp_path / "c").iterdir())
    assert names == sorted([prog.path.name, prog.path.name + ".json", prog.path.name + ".lock"])

    def no_compile(*a, **k):
        raise AssertionError("the compiler must not run on a cache hit")

    monkeypatch.setattr(prog_mod, "run_compiler", no_compile)
    assert _build(source, tmp_path / "c").path == prog.path
    # the key covers the flags and the source
    monkeypatch.undo()
    other = _build(source, tmp_path / "c", flags=("-O0", "-DGREETING=7"))
    assert other.key != prog.key
    source.write_text(HELLO + "// changed\n")
    assert _build(source, tmp_path / "c").key not in (prog.key, other.key)


def test_corrupt_program_is_rebuilt(source, tmp_path):
    try:
        prog = _build(source, tmp_path)
    except ToolchainUnavailableError as exc:
        pytest.skip(f"no C++ compiler: {exc}")
    prog.path.write_bytes(prog.path.read_bytes()[:100])
    again = _build(source, tmp_path)
    assert again.path == prog.path and again.meta["built_at"]
    assert subprocess.run([str(again.path)], capture_output=True).returncode == 0


def test_failing_compiler_raises_with_stderr_and_leaves_no_temp_files(
    source, tmp_path, monkeypatch
):
    fake = tmp_path / "fake-c++"
    fake.write_text("#!/bin/sh\necho 'fake-c++: fatal error: pinocchio.hpp missing' >&2\nexit 4\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CXX", str(fake))
    with pytest.raises(CodegenError, match="pinocchio.hpp missing") as info:
        _build(source, tmp_path / "c")
    assert info.value.returncode == 4 and info.value.command[0] == str(fake)
    assert [p.suffix for p in (tmp_path / "c").iterdir()] == [".lock"]


def test_hung_compiler_is_killed(source, tmp_path, monkeypatch):
    fake = tmp_path / "slow-c++"
    fake.write_text('#!/bin/sh\nif [ "$1" = --version ]; then echo slow; exit 0; fi\nsleep 30\n')
    fake.chmod(0o755)
    monkeypatch.setenv("CXX", str(fake))
    monkeypatch.setattr(prog_mod, "PROGRAM_TIMEOUT", 0.5)
    with pytest.raises(CodegenError, match="took more than"):
        _build(source, tmp_path / "c")


def test_no_compiler_or_no_compile_is_a_clear_signal(source, tmp_path, monkeypatch):
    monkeypatch.setenv("CXX", str(tmp_path / "missing-c++"))
    with pytest.raises(ToolchainUnavailableError, match="missing-c\\+\\+.*not found"):
        _build(source, tmp_path / "c")
    monkeypatch.delenv("CXX")
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    with pytest.raises(ToolchainUnavailableError, match="no C\\+\\+ compiler found"):
        _build(source, tmp_path / "c")
    monkeypatch.setenv("PAR4_NO_COMPILE", "1")
    with pytest.raises(ToolchainUnavailableError, match="PAR4_NO_COMPILE"):
        _build(source, tmp_path / "c")


class _Stream(io.StringIO):
    def __init__(self, tty: bool):
        super().__init__()
        self._tty = tty

    def isatty(self) -> bool:
        return self._tty


@pytest.mark.parametrize("tty", [False, True])
def test_progress_display(tty, monkeypatch):
    """Lines (no carriage returns) when stderr is not a terminal; a rewritten status line on
    a terminal; both end with the total time."""
    stream = _Stream(tty)
    monkeypatch.setattr(tc.sys, "stderr", stream)
    monkeypatch.setattr(tc, "PROGRESS_LINE_INTERVAL", 0.05)
    with tc.progress("building thing"):
        import time

        time.sleep(0.3)
    text = stream.getvalue()
    assert text.rstrip("\n").endswith("building thing: done in 0:00")
    if tty:
        assert "\r" in text
    else:
        assert "\r" not in text
        lines = text.splitlines()
        assert lines[0] == "building thing ..." and len(lines) >= 3
        assert all(line.startswith("building thing") for line in lines)


_CHILD = textwrap.dedent(
    """
    import json, logging, os, sys, time
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(message)s")
    from par4_pino.codegen import build_program
    src, cache, me, other = sys.argv[1:5]
    open(os.path.join(cache + ".flags", me), "w").close()
    while not os.path.exists(os.path.join(cache + ".flags", other)):  # start together
        time.sleep(0.001)
    p = build_program(src, name="hello", cache_dir=cache, flags=("-O0", "-DGREETING=1"))
    print(json.dumps({"path": str(p.path), "key": p.key}))
    """
)


def test_concurrent_builds_compile_once(source, tmp_path):
    """Two processes asking at once: one compiles (progress on stderr), the other waits on
    the lock and reuses the artefact."""
    cache = tmp_path / "cache"
    (tmp_path / "cache.flags").mkdir()
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    env.pop("PAR4_NO_COMPILE", None)
    procs = racing_children(_CHILD, str(source), str(cache), env=env)
    outs = [p.communicate(timeout=300) for p in procs]
    if any("no C++ compiler" in err for _, err in outs):
        pytest.skip("no C++ compiler")
    for p, (_, err) in zip(procs, outs, strict=True):
        assert p.returncode == 0, err
    results = [json.loads(out) for out, _ in outs]
    assert results[0] == results[1]
    logs = "".join(err for _, err in outs)
    assert logs.count("compiling program 'hello'") == 1, logs
    assert "par4_pino: compiling hello" in logs  # the progress lines of the builder
