"""Realtime scheduling (`iasbrr_common.sched`): who may use SCHED_FIFO, that every thread
of a process gets it, and the launcher's choice for the loop's nodes."""

import os
import resource
import subprocess
import sys
import textwrap

import pytest

from iasbrr_bringup import launcher
from iasbrr_bringup.launcher import Launch
from iasbrr_bringup.scenario import load_scenario
from iasbrr_common import sched
from iasbrr_common.sched import DEFAULT_PRIORITY, check_priority, fifo_unavailable, use_fifo

from _infra import ROOT

LAUNCH = str(ROOT / "scripts" / "launch_formation.py")


@pytest.mark.parametrize("priority", [1, DEFAULT_PRIORITY, 99])
def test_valid_priorities(priority):
    check_priority(priority)


@pytest.mark.parametrize("priority", [0, -1, 100])
def test_invalid_priorities(priority):
    with pytest.raises(ValueError, match=r"outside 1\.\.99"):
        check_priority(priority)
    with pytest.raises(ValueError, match=r"outside 1\.\.99"):
        use_fifo(priority)


@pytest.mark.parametrize("cap, rtprio, allowed", [
    (True, 0, True),                                # root, CAP_SYS_NICE
    (False, 0, False),                              # a plain user: the default limit
    (False, 49, False),
    (False, 50, True),                              # limits.conf rtprio >= priority
    (False, resource.RLIM_INFINITY, True),
])
def test_permission_from_capability_or_rlimit(monkeypatch, cap, rtprio, allowed):
    monkeypatch.setattr(sched, "_has_cap_sys_nice", lambda: cap)
    monkeypatch.setattr(sched.resource, "getrlimit", lambda which: (rtprio, rtprio))
    reason = fifo_unavailable(50)
    assert (reason is None) == allowed
    if not allowed:
        assert "CAP_SYS_NICE" in reason and "RLIMIT_RTPRIO" in reason and "limits.conf" in reason


# A process with one thread started before `use_fifo` and one after: both end up FIFO.
PROBE = textwrap.dedent("""
    import os, sys, threading
    from iasbrr_common.sched import fifo_unavailable, use_fifo
    if len(sys.argv) > 1:
        os.setuid(int(sys.argv[1]))
    print("unavailable:", fifo_unavailable(42))
    stop = threading.Event()
    early = threading.Thread(target=stop.wait); early.start()
    try:
        use_fifo(42)
    except PermissionError:
        print("refused"); stop.set(); sys.exit(0)
    late = threading.Thread(target=stop.wait); late.start()
    for tid in sorted(int(t) for t in os.listdir("/proc/self/task")):
        print(tid, os.sched_getscheduler(tid) == os.SCHED_FIFO,
              os.sched_getparam(tid).sched_priority)
    stop.set()
""")


def _probe(*args: str) -> list[str]:
    out = subprocess.run([sys.executable, "-c", PROBE, *args], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout.splitlines()


@pytest.mark.skipif(fifo_unavailable(42) is not None, reason="needs SCHED_FIFO permission")
def test_every_thread_runs_fifo_also_those_started_later():
    lines = _probe()
    assert lines[0] == "unavailable: None"
    threads = [line.split() for line in lines[1:]]
    assert len(threads) == 3                        # main, early, late
    assert all(fifo == "True" and prio == "42" for _, fifo, prio in threads)


@pytest.mark.skipif(os.geteuid() != 0, reason="needs root to drop to an unprivileged user")
def test_an_unprivileged_user_is_told_why_and_refused():
    lines = _probe("65534")                         # nobody: no capability, RLIMIT_RTPRIO 0
    assert lines[0].startswith("unavailable: SCHED_FIFO 42 needs CAP_SYS_NICE")
    assert lines[1] == "refused"


def _launch(tmp_path, mode="realtime", **kw) -> Launch:
    return Launch(load_scenario("p2p", {"duration": 1.0}), tmp_path, mode=mode,
                  domain_id=int(os.environ["ROS_DOMAIN_ID"]), **kw)


def test_launcher_puts_the_loop_but_not_the_recorder_under_fifo(monkeypatch, tmp_path):
    monkeypatch.setattr(launcher, "fifo_unavailable", lambda priority: None)
    launch = _launch(tmp_path)
    assert launch.scheduling == "SCHED_FIFO 50"
    prio = {s.key: s.params.get("rt_priority") for s in launch.specs}
    assert prio.pop("recorder") is None
    assert set(prio.values()) == {DEFAULT_PRIORITY} and len(prio) == 8
    assert {s.params["rt_priority"] for s in _launch(tmp_path / "b", rt_priority=70).specs
            if s.key != "recorder"} == {70}


def test_launcher_without_permission_runs_normally_and_says_why(monkeypatch, tmp_path):
    monkeypatch.setattr(launcher, "fifo_unavailable", lambda priority: "no permission here")
    launch = _launch(tmp_path)
    assert launch.scheduling == "normal (no permission here)"
    assert {s.params["rt_priority"] for s in launch.specs if s.key != "recorder"} == {0}


def test_launcher_scheduling_choices(tmp_path):
    assert _launch(tmp_path / "a", rt_priority=0).scheduling == "normal (--rt-priority 0)"
    lockstep = _launch(tmp_path / "b", mode="lockstep")
    assert lockstep.scheduling == "normal"
    assert {s.params["rt_priority"] for s in lockstep.specs if s.key != "recorder"} == {0}
    with pytest.raises(ValueError, match="--rt-priority: realtime scheduling is for"):
        _launch(tmp_path / "c", mode="lockstep", rt_priority=50)


def test_cli_rejects_a_bad_priority_in_one_line(tmp_path):
    out = subprocess.run([sys.executable, LAUNCH, "p2p", "--mode", "realtime", "--rt-priority",
                          "200", "--out", str(tmp_path / "run")], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 2
    assert out.stderr.strip() == ("error: --rt-priority: SCHED_FIFO priority 200 is outside "
                                  "1..99")
    assert not (tmp_path / "run" / "nodes").exists()      # no node started
