"""The study engine (`iasbrr_studies.engine`): Dask runs equal serial runs, and the cache.

(a) a small learning-study grid on a local cluster of two workers equals the serial rows bit for
bit, and the cluster listens on loopback only; (b) a ``dask scheduler`` and two ``dask worker``
processes on 127.0.0.1 run a robustness study through ``--scheduler`` with the serial result;
(c) the result cache: a hit skips the run, a changed item or code version recomputes, and a
study run again from its cache gives the same rows. Short runs only (0.2-0.5 s).
"""

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
from distributed import Client

from iasbrr_studies import engine as eng
from iasbrr_studies.engine import Engine, EngineConfig, map_runs
from iasbrr_studies.learning_study import Case, run_study

from _infra import ROOT, alive

ROBUST = str(ROOT / "scripts" / "robustness.py")
DASK = str(Path(sys.executable).parent / "dask")
GRID = [Case("p2p", "ihsmc", "learning", float("nan"), 0.001, "shipped"),
        Case("p2p", "orfbls_ihsmc", "learning", 1000.0, 0.001, "shipped"),
        Case("p2p", "orfbls_ihsmc", "learning", 100.0, 0.1, "all"),
        Case("p2p", "orfbls_ihsmc", "paper", 1.0, 1.0, "mass_+50")]
CALLS = []


def _counted(x):
    CALLS.append(x)
    return {"x": x, "square": x * x}


def test_local_cluster_of_two_workers_equals_the_serial_run_and_stays_on_loopback():
    serial = run_study(GRID, duration=0.3)
    with Engine(EngineConfig(jobs=2, progress=False)) as engine:
        parallel = run_study(GRID, duration=0.3, engine=engine)
        assert not engine.serial and len(engine._client.scheduler_info()["workers"]) == 2
        listening = [c.laddr.ip for p in [psutil.Process(), *psutil.Process().children(True)]
                     for c in p.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN]
    assert repr(parallel) == repr(serial)            # every float the same (nan included)
    assert listening and set(listening) == {"127.0.0.1"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_port(port: int, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, "dask scheduler exited"
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise AssertionError(f"no scheduler on port {port} after {timeout} s")


@pytest.fixture
def dask_cluster(tmp_path):
    """A ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1; its address."""
    port, dash = _free_port(), _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = []

    def start(*args, name):
        log = open(tmp_path / f"{name}.log", "w")
        procs.append(subprocess.Popen([DASK, *args], stdout=log, stderr=subprocess.STDOUT,
                                      cwd=tmp_path))
        log.close()
        return procs[-1]

    try:
        sched = start("scheduler", "--host", "127.0.0.1", "--port", str(port),
                      "--dashboard-address", f"127.0.0.1:{dash}", name="scheduler")
        _wait_for_port(port, sched)
        for k in range(2):
            start("worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--no-nanny",
                  "--dashboard-address", "127.0.0.1:0", "--name", f"w{k}", name=f"worker{k}")
        with Client(address, timeout=120) as client:
            client.wait_for_workers(2, timeout=300)
        yield address, procs
    finally:
        for proc in reversed(procs):                 # by their PIDs: workers, then scheduler
            proc.terminate()
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=30)
        assert not any(alive(p.pid) for p in procs)


def test_a_study_through_a_scheduler_and_two_worker_processes_equals_the_serial_run(
        dask_cluster, tmp_path):
    address, procs = dask_cluster
    study = ["--json", "--tasks", "p2p", "--cases", "nominal,noise,mass_+30",
             "--controllers", "ihsmc,bsmc", "--duration", "0.5", "--no-cache", "--quiet"]
    remote = subprocess.run([sys.executable, ROBUST, *study, "--out", str(tmp_path / "r"),
                             "--scheduler", address], capture_output=True, text=True,
                            timeout=600)
    assert remote.returncode == 0, remote.stderr
    serial = subprocess.run([sys.executable, ROBUST, *study, "--out", str(tmp_path / "s"),
                             "--jobs", "1"], capture_output=True, text=True, timeout=600)
    assert serial.returncode == 0, serial.stderr
    rows = json.loads(remote.stdout)["rows"]
    assert len(rows) == 6 and rows == json.loads(serial.stdout)["rows"]
    assert all(p.poll() is None for p in procs)      # the cluster outlives its client
    listening = {c.laddr.ip for p in procs for c in psutil.Process(p.pid).net_connections("inet")
                 if c.status == psutil.CONN_LISTEN}
    assert listening == {"127.0.0.1"}


def test_cache_hit_skips_the_run_and_a_changed_key_or_code_recomputes(tmp_path, monkeypatch):
    config = EngineConfig(jobs=1, cache=tmp_path, progress=False)
    CALLS.clear()
    first = map_runs(_counted, [1, 2, 3], config=config)
    assert CALLS == [1, 2, 3]
    assert map_runs(_counted, [3, 1, 2], config=config) == [first[2], first[0], first[1]]
    assert CALLS == [1, 2, 3]                        # all three from the cache
    assert map_runs(_counted, [1, 4], config=config)[1] == {"x": 4, "square": 16}
    assert CALLS == [1, 2, 3, 4]                     # only the new item ran
    assert map_runs(_counted, [1, 2], config=config, key=lambda x: {"x": x, "v": 2})
    assert CALLS == [1, 2, 3, 4, 1, 2]               # another key: recomputed
    monkeypatch.setattr(eng, "_CODE_VERSION", "another-code")
    map_runs(_counted, [1], config=config)
    assert CALLS[-1:] == [1] and len(CALLS) == 7     # another code version: recomputed
    assert len(list(tmp_path.glob("*/*.pkl"))) == 7 and not list(tmp_path.glob("*/*.tmp"))


def test_a_study_resumes_from_its_cache_and_a_changed_scenario_recomputes(tmp_path):
    config = EngineConfig(jobs=1, cache=tmp_path, progress=False)
    with Engine(config) as engine:
        rows = run_study(GRID[:2], duration=0.2, engine=engine)
        assert engine.tally.cached == 0
    with Engine(config) as engine:
        again = run_study(GRID[:2], duration=0.2, engine=engine)
        assert engine.tally.cached == 2
        assert repr(again) == repr(rows)
        longer = run_study(GRID[:2], duration=0.25, engine=engine)
        assert engine.tally.cached == 2 and engine.tally.done == 4
    assert longer[1]["ITAE"] != rows[1]["ITAE"]


def test_progress_counts_runs_and_cache_hits_on_stderr(tmp_path, capsys):
    config = EngineConfig(jobs=1, cache=tmp_path, progress=True)
    map_runs(_counted, [5], config=config)
    map_runs(_counted, [5, 6], config=config, describe=lambda x, r: f"x={x}: {r['square']}")
    err = capsys.readouterr().err.splitlines()
    assert "(cached) x=5: 25" in err and "x=6: 36" in err
    assert err[-1].startswith("runs: 2/2 done (1 from the cache)")
