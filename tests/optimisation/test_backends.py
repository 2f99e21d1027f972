"""Evaluation backends: one interface, order preserved, chunking, bit-identical optimisation.

The Dask test starts a real ``dask scheduler`` and two ``dask worker`` processes (same venv,
cwd = repo root), runs against them over TCP and always shuts them down.
"""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import sys
import time
import types
from pathlib import Path

import numpy as np
import pytest

from par4_pino.errors import Par4Error
from par4_pino.optimisation import (
    BACKEND_NAMES,
    Backend,
    MissingDependencyError,
    OptimisationInputError,
    Pointwise,
    bat_optimize,
    differential_evolution,
    make_backend,
    nevergrad_optimize,
)
from par4_pino.optimisation.backends import ExecutorBackend, InlineExecutor
from par4_pino.optimisation.testfunctions import (
    ChunkSize,
    Raises,
    Rosenbrock,
    Slow,
    Sphere,
    WorkerPid,
    busy_rosenbrock,
)

REPO = Path(__file__).resolve().parents[2]
DASK = Path(sys.executable).with_name("dask")
X7 = np.arange(7 * 3, dtype=float).reshape(7, 3) / 10.0


class FirstCoordinate:
    def __call__(self, X):
        return np.asarray(X)[:, 0].copy()


@pytest.fixture(scope="module")
def process_backend():
    with make_backend("process", workers=2) as be:
        yield be


# --------------------------------------------------------------------------- interface


def test_unknown_backend_lists_allowed_names():
    with pytest.raises(ValueError, match="unknown backend 'ray'; allowed: serial, batched") as e:
        make_backend("ray")
    assert isinstance(e.value, OptimisationInputError) and isinstance(e.value, Par4Error)
    assert BACKEND_NAMES == ("serial", "batched", "process", "dask")


@pytest.mark.parametrize(
    ("name", "kwargs", "match"),
    [
        ("serial", {"workers": 2}, "workers applies"),
        ("batched", {"workers": 2}, "workers applies"),
        ("process", {"scheduler": "tcp://127.0.0.1:1"}, "scheduler applies"),
        ("process", {"workers": 0}, "positive integer"),
        ("process", {"workers": True}, "positive integer"),
        ("dask", {"workers": -1}, "positive integer"),
    ],
)
def test_bad_backend_arguments(name, kwargs, match):
    with pytest.raises(ValueError, match=match) as info:  # `except ValueError` keeps working
        make_backend(name, **kwargs)
    assert isinstance(info.value, OptimisationInputError) and isinstance(info.value, Par4Error)


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--backend", "batched", "--workers", "2"], "workers applies to 'process' and 'dask'"),
        (["--seed", "-1"], "seed must be an integer >= 0, got -1"),
    ],
)
def test_cli_turns_bad_optimisation_input_into_one_line(argv, fragment, tmp_path, capsys):
    from par4_pino.cli import main

    out = tmp_path / "w.json"
    status = main(["optimize", "--out", str(out), "--no-progress", *argv])
    captured = capsys.readouterr()
    assert status != 0 and captured.out == ""
    assert captured.err.count("\n") == 1 and fragment in captured.err, captured.err
    assert "Traceback" not in captured.err and not out.exists()


# --------------------------------------------------------------------------- optional packages


@pytest.mark.parametrize(
    ("blocked", "call", "package", "extra"),
    [
        (("distributed",), lambda: make_backend("dask"), "dask[distributed]", "distributed"),
        (
            ("nevergrad",),
            lambda: nevergrad_optimize(Sphere(), [0.0], [1.0], 10),
            "nevergrad",
            "optim",
        ),
        (
            ("scipy", "scipy.optimize"),
            lambda: differential_evolution(Sphere(), [0.0], [1.0], 40),
            "scipy",
            "optim",
        ),
    ],
    ids=["dask", "nevergrad", "scipy"],
)
def test_missing_optional_package_names_the_extra(monkeypatch, blocked, call, package, extra):
    for module in blocked:  # None in sys.modules: the next import raises ImportError
        monkeypatch.setitem(sys.modules, module, None)
    with pytest.raises(ImportError) as info:  # `except ImportError` keeps working
        call()
    err = info.value
    assert isinstance(err, MissingDependencyError) and isinstance(err, Par4Error)
    assert err.package == package and err.extra == extra and err.name == package
    assert f"pip install 'par4_pino[{extra}]'" in str(err) and package in str(err)
    assert isinstance(err.__cause__, ImportError)


def test_optimisation_errors_pickle_with_their_evidence():
    """They cross process-pool and Dask boundaries like every Par4Error."""
    for err in (
        OptimisationInputError("seed must be an integer >= 0, got -1"),
        MissingDependencyError("nevergrad", "optim", "nevergrad_optimize", "No module named x"),
    ):
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is type(err) and str(back) == str(err)
        assert back.__dict__ == err.__dict__ and back.args == err.args
    assert back.name == "nevergrad"


# --------------------------------------------------------------------------- releasing resources


class _Log:
    """Records which fake resources were closed, in order."""

    def __init__(self):
        self.events: list[str] = []


def _fake_distributed(log: _Log, *, fail: str = "", close_fails: str = "") -> types.ModuleType:
    """A stand-in for ``distributed`` whose steps raise on request (``fail``: "cluster",
    "client", "nthreads", "executor"; ``close_fails``: "client", "cluster")."""

    def step(name):
        log.events.append(name)
        if fail == name:
            raise RuntimeError(f"{name} failed")

    def closer(name):
        def close():
            log.events.append(f"{name}.close")
            if close_fails == name:
                raise OSError(f"{name}.close failed")

        return close

    class LocalCluster:
        def __init__(self, **kwargs):
            step("cluster")
            self.close = closer("cluster")

    class Client:
        def __init__(self, address, timeout=None):
            step("client")
            self.close = closer("client")

        def nthreads(self):
            step("nthreads")
            return {"w0": 1, "w1": 1}

        def get_executor(self, pure):
            step("executor")
            return InlineExecutor()

    class Comm:
        async def close(self):
            pass

    async def connect(address, timeout=None):  # the handshake the backend probes first
        return Comm()

    mod = types.ModuleType("distributed")
    mod.LocalCluster, mod.Client = LocalCluster, Client
    mod.comm = types.ModuleType("distributed.comm")
    mod.comm.connect = connect
    return mod


@pytest.mark.parametrize(
    ("fail", "scheduler", "closed"),
    [
        ("cluster", None, []),
        ("client", None, ["cluster.close"]),
        ("nthreads", None, ["client.close", "cluster.close"]),
        ("executor", None, ["client.close", "cluster.close"]),
        ("client", "tcp://127.0.0.1:1", []),
        ("nthreads", "tcp://127.0.0.1:1", ["client.close"]),
    ],
)
def test_dask_setup_failure_releases_what_was_started(monkeypatch, fail, scheduler, closed):
    log = _Log()
    monkeypatch.setitem(sys.modules, "distributed", _fake_distributed(log, fail=fail))
    with pytest.raises(RuntimeError, match=f"^{fail} failed$"):
        make_backend("dask", scheduler=scheduler)
    assert [e for e in log.events if e.endswith(".close")] == closed


def test_dask_setup_failure_with_failing_cleanup_raises_the_original(monkeypatch):
    log = _Log()
    fake = _fake_distributed(log, fail="nthreads", close_fails="client")
    monkeypatch.setitem(sys.modules, "distributed", fake)
    with pytest.raises(RuntimeError, match="nthreads failed") as info:
        make_backend("dask")
    assert log.events[-2:] == ["client.close", "cluster.close"]  # the cluster despite it
    assert any("client.close failed" in note for note in info.value.__notes__)


def test_dask_close_releases_client_then_cluster_even_if_one_fails(monkeypatch):
    log = _Log()
    monkeypatch.setitem(sys.modules, "distributed", _fake_distributed(log, close_fails="client"))
    be = make_backend("dask")
    assert be.n_chunks == 2 and log.events == ["cluster", "client", "nthreads", "executor"]
    np.testing.assert_array_equal(be.evaluate(FirstCoordinate(), X7), X7[:, 0])
    with pytest.raises(OSError, match="client.close failed"):
        be.close()
    assert log.events[-2:] == ["client.close", "cluster.close"]
    be.close()  # idempotent: nothing runs twice
    assert log.events.count("cluster.close") == 1


def test_close_runs_every_closer_and_raises_the_first_error():
    calls: list[str] = []

    def ok(name):
        return lambda: calls.append(name)

    def bad(name):
        def fn():
            calls.append(name)
            raise RuntimeError(f"{name} broke")

        return fn

    be = ExecutorBackend(InlineExecutor(), "serial", None, on_close=[bad("a"), ok("b"), bad("c")])
    with pytest.raises(RuntimeError, match="^a broke") as info:
        be.close()
    assert calls == ["a", "b", "c"]
    assert info.value.__notes__ == ["also failed while closing: RuntimeError: c broke"]
    with pytest.raises(RuntimeError, match="closed"):
        be.evaluate(Sphere(), X7)


@pytest.mark.parametrize("name", ["serial", "batched"])
def test_inprocess_backends_preserve_order_and_chunk(name):
    with make_backend(name) as be:
        assert isinstance(be, Backend) and be.name == name
        np.testing.assert_array_equal(be.evaluate(FirstCoordinate(), X7), X7[:, 0])
        sizes = be.evaluate(ChunkSize(), X7)
    np.testing.assert_array_equal(sizes, np.full(7, 1.0 if name == "serial" else 7.0))


def test_process_backend_order_chunks_and_workers(process_backend):
    be = process_backend
    assert be.name == "process"
    np.testing.assert_array_equal(be.evaluate(FirstCoordinate(), X7), X7[:, 0])
    # 7 rows in 2 groups (4 + 3), not one task per row
    np.testing.assert_array_equal(be.evaluate(ChunkSize(), X7), [4, 4, 4, 4, 3, 3, 3])
    pids = be.evaluate(Slow(WorkerPid(), 0.2), X7)
    assert os.getpid() not in pids
    assert len(set(pids[:4])) == 1 and len(set(pids[4:])) == 1  # a chunk stays together
    assert be.evaluate(FirstCoordinate(), X7[:1]).shape == (1,)  # fewer rows than workers
    assert be.evaluate(FirstCoordinate(), np.empty((0, 3))).shape == (0,)


class RowStats:
    """Several numbers per row (what a simulation study's metrics are)."""

    def __call__(self, X):
        X = np.asarray(X)
        return np.column_stack([X.sum(axis=1), X.max(axis=1), np.full(len(X), len(X))])


class Total:
    def __call__(self, X):
        return np.asarray(X).sum()


@pytest.mark.parametrize("name", ["serial", "batched", "process"])
def test_map_rows_keeps_row_order_and_every_column(name, process_backend):
    """map_rows splits the rows as evaluate does and returns (P, k) in row order."""
    want = np.column_stack([X7.sum(axis=1), X7.max(axis=1)])
    if name == "process":
        got = process_backend.map_rows(RowStats(), X7)
    else:
        with make_backend(name) as be:
            got = be.map_rows(RowStats(), X7)
    np.testing.assert_array_equal(got[:, :2], want)
    chunk = {"serial": [1] * 7, "batched": [7] * 7, "process": [4] * 4 + [3] * 3}[name]
    np.testing.assert_array_equal(got[:, 2], chunk)
    with make_backend("batched") as be:
        with pytest.raises(ValueError, match="returned shape"):
            be.map_rows(Total(), X7)  # one number for the whole chunk


def test_errors_propagate_and_shapes_are_checked(process_backend):
    with pytest.raises(RuntimeError, match="objective failed on 4 rows"):
        process_backend.evaluate(Raises(), X7)
    with make_backend("batched") as be:
        with pytest.raises(ValueError, match="population must have shape"):
            be.evaluate(Sphere(), np.zeros(3))


def test_closed_backend_refuses_work_and_close_is_idempotent():
    be = make_backend("process", workers=1)
    be.close()
    be.close()
    with pytest.raises(RuntimeError, match="closed"):
        be.evaluate(Sphere(), X7)


def test_pointwise_adapter_matches_and_pickles():
    pw = Pointwise(busy_rosenbrock)
    np.testing.assert_allclose(pw(X7), Rosenbrock()(X7), rtol=1e-12)
    again = pickle.loads(pickle.dumps(pw))
    np.testing.assert_array_equal(again(X7), pw(X7))
    assert "busy_rosenbrock" in pw.fingerprint()
    with pytest.raises(ValueError, match="callable"):
        Pointwise(3)


# --------------------------------------------------------------------------- bit-identity


def test_backends_agree_bit_for_bit(process_backend):
    kw = {"n_bats": 9, "n_iterations": 25, "seed": 123}
    lo, hi = -2.0 * np.ones(6), 2.0 * np.ones(6)
    results = {}
    for name in ("serial", "batched"):
        results[name] = bat_optimize(Rosenbrock(), lo, hi, backend=name, **kw)
    results["process"] = bat_optimize(Rosenbrock(), lo, hi, backend=process_backend, **kw)
    ref = results["serial"]
    for name, res in results.items():
        assert res.backend == name
        assert res.same_as(ref), name
        np.testing.assert_array_equal(res.evaluations, ref.evaluations)
        np.testing.assert_array_equal(res.values, ref.values)
        assert res.f == ref.f


@pytest.mark.slow
def test_dask_local_cluster_agrees():
    kw = {"n_bats": 6, "n_iterations": 8, "seed": 5}
    lo, hi = -np.ones(4), np.ones(4)
    ref = bat_optimize(Sphere(0.2), lo, hi, backend="serial", **kw)
    with make_backend("dask", workers=2) as be:
        assert be.name == "dask" and be.n_chunks == 2
        res = bat_optimize(Sphere(0.2), lo, hi, backend=be, **kw)
    assert res.same_as(ref) and res.backend == "dask"


# --------------------------------------------------------------------------- real dask cluster


def _stop(proc: subprocess.Popen) -> None:
    """Terminate a process group we started (SIGTERM, then SIGKILL)."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=15)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=15)


@pytest.fixture
def dask_cluster(tmp_path):
    """A real scheduler + two single-thread workers, as separate processes."""
    if not DASK.exists():  # pragma: no cover - dask[distributed] is a test dependency
        pytest.skip(f"no dask CLI at {DASK}")
    from par4_pino._proc import popen_tied_to_parent

    env = {**os.environ, "PYTHONPATH": str(REPO)}
    procs: list[subprocess.Popen] = []
    logs = []

    def start(name, args):
        log = open(tmp_path / f"{name}.log", "wb")  # noqa: SIM115 - closed in teardown
        logs.append(log)
        # SIGTERM to the process if pytest dies first (even SIGKILLed): no orphans
        p = popen_tied_to_parent(
            [str(DASK), *args],
            cwd=REPO,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        procs.append(p)
        return p

    sched_file = tmp_path / "scheduler.json"
    try:
        start(
            "scheduler",
            [
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(sched_file),
            ],
        )
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            assert procs[0].poll() is None, (tmp_path / "scheduler.log").read_text()
            time.sleep(0.05)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        workers = [
            start(
                f"worker{k}",
                [
                    "worker",
                    address,
                    "--nthreads",
                    "1",
                    "--no-nanny",
                    "--no-dashboard",
                    "--local-directory",
                    str(tmp_path / f"w{k}"),
                ],
            )
            for k in range(2)
        ]
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        yield address, [w.pid for w in workers]
    finally:
        for p in reversed(procs):
            _stop(p)
        for log in logs:
            log.close()
    assert all(p.poll() is not None for p in procs)  # no orphans


def test_dask_real_scheduler_agrees_bit_for_bit(dask_cluster):
    address, worker_pids = dask_cluster
    kw = {"n_bats": 8, "n_iterations": 10, "seed": 77}
    lo, hi = -2.0 * np.ones(5), 2.0 * np.ones(5)
    ref = bat_optimize(Rosenbrock(), lo, hi, backend="serial", **kw)
    with make_backend("dask", scheduler=address) as be:
        assert be.n_chunks == 2  # the cluster's two single-thread workers
        pids = be.evaluate(Slow(WorkerPid(), 0.3), np.zeros((8, 5)))
        res = bat_optimize(Rosenbrock(), lo, hi, backend=be, **kw)
    assert set(pids.tolist()) == {float(p) for p in worker_pids}  # ran on the remote workers
    assert res.backend == "dask"
    assert res.same_as(ref)
    np.testing.assert_array_equal(res.evaluations, ref.evaluations)


# --------------------------------------------------------------------------- unusable schedulers


class _Listener:
    """A TCP server on 127.0.0.1 that is not a Dask scheduler: ``silent`` accepts and never
    speaks, ``http`` is Python's HTTP server, ``garbage`` answers every connection with an
    HTTP error (the bytes a Dask client would read as an absurd frame length)."""

    def __init__(self, kind: str):
        import http.server
        import socket
        import threading

        self.kind = kind
        self._conns: list = []
        self._stop = threading.Event()
        if kind == "http":
            self._server = http.server.HTTPServer(
                ("127.0.0.1", 0), http.server.BaseHTTPRequestHandler
            )
            self.port = self._server.server_address[1]
            target = self._server.serve_forever
        else:
            self._sock = socket.socket()
            self._sock.bind(("127.0.0.1", 0))
            self._sock.listen(8)
            self._sock.settimeout(0.1)
            self.port = self._sock.getsockname()[1]
            target = self._accept
        self._thread = threading.Thread(target=target, daemon=True)
        self._thread.start()

    @property
    def address(self) -> str:
        return f"tcp://127.0.0.1:{self.port}"

    def _accept(self):

        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            if self.kind == "garbage":
                conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
                conn.close()
            else:
                self._conns.append(conn)  # held open, silent

    def close(self):
        self._stop.set()
        if self.kind == "http":
            self._server.shutdown()
            self._server.server_close()
        else:
            self._sock.close()
        for c in self._conns:
            c.close()
        self._thread.join(timeout=10)


@pytest.fixture
def listener(request):
    server = _Listener(request.param)
    yield server
    server.close()


@pytest.mark.parametrize(
    ("listener", "fragment"),
    [
        ("silent", "no Dask handshake within 1 s"),
        ("http", "no Dask handshake within 1 s"),
        ("garbage", "does not speak Dask's protocol"),
    ],
    indirect=["listener"],
)
def test_a_scheduler_that_is_not_dask_is_one_error_within_the_timeout(listener, fragment):
    from par4_pino.optimisation import SchedulerError

    with pytest.raises(SchedulerError, match=fragment) as info:
        make_backend("dask", scheduler=listener.address, timeout=1.0)
    assert info.value.address == listener.address and isinstance(info.value, ConnectionError)
    assert "\n" not in str(info.value)


def test_a_closed_port_and_a_bad_address_are_one_error():
    import socket

    from par4_pino.optimisation import SchedulerError

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    # refused, and retried until the timeout (the last try may be cut by the deadline)
    with pytest.raises(SchedulerError, match=r"cannot connect: .*(Connection refused|Timeout)"):
        make_backend("dask", scheduler=f"tcp://127.0.0.1:{port}", timeout=1.0)
    with pytest.raises(SchedulerError, match="cannot connect: invalid address"):
        make_backend("dask", scheduler="tcp://[nonsense", timeout=1.0)


@pytest.mark.parametrize("value", ["0", "-1", "soon", "nan"])
def test_a_bad_timeout_is_named(monkeypatch, value):
    from par4_pino.optimisation.backends import dask_connect_timeout

    monkeypatch.setenv("PAR4_DASK_TIMEOUT", value)
    with pytest.raises(OptimisationInputError, match="PAR4_DASK_TIMEOUT must be a positive"):
        dask_connect_timeout()
    monkeypatch.setenv("PAR4_DASK_TIMEOUT", "2.5")
    assert dask_connect_timeout() == 2.5 and dask_connect_timeout(0.5) == 0.5


@pytest.mark.parametrize("listener", ["silent", "http", "garbage"], indirect=True)
def test_cli_with_a_scheduler_that_is_not_dask_exits_with_one_line(listener, tmp_path):
    out = tmp_path / "w.json"
    proc = subprocess.run(
        [sys.executable, "-m", "par4_pino", "optimize", "--backend", "dask", "--scheduler",
         listener.address, "--no-progress", "--out", str(out)],
        cwd=REPO, capture_output=True, text=True, timeout=120,
        env={**os.environ, "PAR4_DASK_TIMEOUT": "1"},
    )  # fmt: skip
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f"par4: error: Dask scheduler {listener.address}"
    )
    assert proc.stdout == "" and sorted(p.name for p in tmp_path.iterdir()) == []


_INTERRUPTED = """
import os
import sys
import time
import numpy as np
from par4_pino.optimisation import make_backend


class Started:
    \"\"\"Marks its chunk as running (a file per chunk), then works for 30 s.\"\"\"

    def __init__(self, marks):
        self.marks = marks

    def __call__(self, X):
        open(os.path.join(self.marks, f"chunk-{int(X[0, 0])}"), "w").close()
        time.sleep(30.0)
        return np.zeros(len(X))


if __name__ == "__main__":
    backend = make_backend("dask", workers=2)
    print("ready", flush=True)
    try:
        backend.evaluate(Started(sys.argv[1]), np.arange(4.0)[:, None] * np.ones((4, 3)))
    except KeyboardInterrupt:
        backend.close()
        print("interrupted", flush=True)
        sys.exit(130)
"""


@pytest.mark.slow
def test_ctrl_c_during_a_local_dask_run_prints_no_worker_traceback(tmp_path):
    script = tmp_path / "interrupted.py"
    script.write_text(_INTERRUPTED)
    marks = tmp_path / "marks"
    marks.mkdir()
    proc = subprocess.Popen(
        [sys.executable, str(script), str(marks)],
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group: the terminal's Ctrl-C, for it alone
        # a terminal's SIGINT: a suite started in the background (nohup CMD &) hands its
        # children SIGINT ignored, and Python then never installs its handler (exit 0)
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        assert proc.stdout.readline().strip() == "ready"
        deadline = time.monotonic() + 60.0  # both chunks running on the workers, not a guess
        while len(list(marks.iterdir())) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(list(marks.iterdir())) == 2, "the chunks never started"
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C sends: the whole foreground group
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    assert proc.returncode == 130, err
    assert out.strip() == "interrupted"
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err == "", err
