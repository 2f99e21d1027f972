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
from pathlib import Path

import numpy as np
import pytest

from par4_pino.optimisation import BACKEND_NAMES, Backend, Pointwise, bat_optimize, make_backend
from par4_pino.optimisation.testfunctions import (
    ChunkSize,
    Raises,
    Rosenbrock,
    Slow,
    Sphere,
    WorkerPid,
    busy_rosenbrock,
)

REPO = Path(__file__).resolve().parents[1]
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
    with pytest.raises(ValueError, match="unknown backend 'ray'; allowed: serial, batched"):
        make_backend("ray")
    assert BACKEND_NAMES == ("serial", "batched", "process", "dask")


@pytest.mark.parametrize(
    ("name", "kwargs", "match"),
    [
        ("serial", {"workers": 2}, "workers applies"),
        ("batched", {"workers": 2}, "workers applies"),
        ("process", {"scheduler": "tcp://127.0.0.1:1"}, "scheduler applies"),
        ("process", {"workers": 0}, "positive integer"),
        ("process", {"workers": True}, "positive integer"),
    ],
)
def test_bad_backend_arguments(name, kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_backend(name, **kwargs)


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
