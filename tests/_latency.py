"""Judge a realtime test by the machine it ran on.

A probe runs beside the test in its own process: one priority above the nodes' SCHED_FIFO
priority where permitted (so that the nodes themselves cannot delay it), or normally scheduled
for tests whose processes are. It measures two things:

* the machine's speed: a fixed pure-Python loop, timed at the start and at the end, scaled to
  the 10-million-iteration loop the realtime figures are quoted against (0.68 s on the
  machine the README's figures come from; a machine 2.5x slower takes 1.7 s and misses ~10 %
  of the node-periods at 200 Hz);
* how late it wakes when it sleeps to every control period (a cyclictest in miniature): the
  kernel work, other realtime load and VM stalls that no priority outruns.

A test that fails while the probe measured a machine too slow (loop above `SLOW_LOOP_S`) or
unable to keep time (p99 lateness above one period, or a wake-up more than four periods late)
is skipped, and the reason gives the figures; on a machine that kept time at normal speed the
failure stands, so a slower controller or node is still caught.

What a slow machine cannot excuse is asserted before the skip (`Judge.held`): the failure is an
assertion, a node that stopped or a timeout (not an error of the test's own code); and for
every run the test handed to `Judge.watch`, no node log holds a traceback, no node stopped
other than by a fall, and a recorded bag was finalised and holds every message the nodes
published. The skip reason starts with `MACHINE_SKIP`, which the suite's closing lines count
(tests/conftest.py).
"""

import json
import os
import signal
import subprocess
import sys
from contextlib import contextmanager
from dataclasses import dataclass

import pytest

from iasbrr_bringup.launcher import Launch, NodeFailed
from iasbrr_bringup.run_logs import lost_messages
from iasbrr_common.sched import DEFAULT_PRIORITY, fifo_unavailable

MACHINE_SKIP = "judged by the machine: "    # how every skip of `judged_by_the_machine` starts
JUDGED: set[str] = set()                    # the tests that ran under it (their pytest ids)

REFERENCE_LOOP_S = 0.68     # 10^7 iterations on the machine of the README's realtime figures
SLOW_LOOP_S = 1.0           # above this the nodes' CPU per period is too much for 200 Hz
MAX_LATE_PERIODS = 4.0
P99_LATE_PERIODS = 1.0

_PROBE = r"""
import json, os, signal, sys, time
period, priority = float(sys.argv[1]), int(sys.argv[2])
if priority:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
def loop_s():
    t = time.perf_counter()
    x = 0
    for i in range(1_000_000):
        x += i
    return 10 * (time.perf_counter() - t)     # scaled to 10^7 iterations
speed = [loop_s()]
late = []
stop = False
def on_term(signum, frame):
    global stop
    stop = True
signal.signal(signal.SIGTERM, on_term)
print("ready", flush=True)
target = time.monotonic() + period
while not stop:
    delay = target - time.monotonic()
    if delay > 0:
        time.sleep(delay)
    now = time.monotonic()
    late.append(now - target)
    target = max(target + period, now)       # a missed period is counted once, not caught up
speed.append(loop_s())
late.sort()
n = len(late)
print(json.dumps({"loop_s": max(speed), "n": n, "p50": late[n // 2] if n else 0.0,
                  "p99": late[min(n - 1, int(0.99 * n))] if n else 0.0,
                  "max": late[-1] if n else 0.0}), flush=True)
"""


@dataclass(frozen=True)
class Lateness:
    """The machine during a test: its speed (``loop_s``: seconds for 10^7 loop iterations,
    the slower of two samples) and how late the probe woke [s] over ``n`` periods."""

    period: float
    loop_s: float
    n: int
    p50: float
    p99: float
    max: float

    def reason(self) -> str | None:
        """Why this machine could not run the test's loop on time (None: it could)."""
        if self.loop_s > SLOW_LOOP_S:
            return (f"this machine is too slow for realtime at {1 / self.period:g} Hz: a "
                    f"10-million-iteration Python loop took {self.loop_s:.2f} s during the "
                    f"test ({self.loop_s / REFERENCE_LOOP_S:.1f}x the {REFERENCE_LOOP_S} s of "
                    f"the machine the README's figures come from; limit {SLOW_LOOP_S} s)")
        if self.max > MAX_LATE_PERIODS * self.period or self.p99 > P99_LATE_PERIODS * self.period:
            return (f"this machine could not keep time at {1 / self.period:g} Hz during the "
                    f"test: a probe woken every period above the nodes' priority was late by "
                    f"p50 {self.p50 * 1e3:.2f} ms, p99 {self.p99 * 1e3:.2f} ms, max "
                    f"{self.max * 1e3:.1f} ms over {self.n} periods (limits: p99 "
                    f"{P99_LATE_PERIODS:g}, max {MAX_LATE_PERIODS:g} periods)")
        return None


class LatencyProbe:
    """The probe process: one priority above the nodes' SCHED_FIFO priority (``fifo``, where
    permitted), or normally scheduled, like the processes of a test that runs without one."""

    def __init__(self, period: float, fifo: bool = True) -> None:
        self.period = period
        priority = (DEFAULT_PRIORITY + 1
                    if fifo and fifo_unavailable(DEFAULT_PRIORITY + 1) is None else 0)
        self.proc = subprocess.Popen([sys.executable, "-c", _PROBE, repr(period), str(priority)],
                                     stdout=subprocess.PIPE, text=True)
        assert self.proc.stdout.readline() == "ready\n"     # it can be stopped from here on
        self.result: Lateness | None = None

    def stop(self) -> Lateness:
        if self.result is None:
            os.kill(self.proc.pid, signal.SIGTERM)
            out, _ = self.proc.communicate(timeout=60)
            self.result = Lateness(self.period, **json.loads(out))
        return self.result


# Failures a slow machine can cause: an assertion on timing or tracking, a node that stopped
# (a robot that fell), a run or a process that did not finish in time.
MACHINE_FAILURES = (AssertionError, NodeFailed, subprocess.TimeoutExpired, TimeoutError)


def launch_held(launch: Launch, exc: BaseException) -> None:
    """Assert what a slow machine cannot excuse in a failed realtime ``launch``: no traceback
    in any node log, no node stopped other than by a fall, and a recorded bag finalised and
    complete for what the nodes published."""
    for child in launch.children:
        log = child.log_path.read_text(errors="replace") if child.log_path.exists() else ""
        assert "Traceback" not in log, f"{child.label} raised; its log {child.log_path}"
    if isinstance(exc, NodeFailed):
        first = str(exc).splitlines()[0]
        assert "(the robot fell" in first or first.startswith("run not finished"), first
    if launch.record and launch.children:
        assert launch.bag_finalised, f"the bag in {launch.bag_dir} was not finalised"
        lost = lost_messages(launch.bag_topics())
        assert not lost, f"the bag lacks messages the nodes published: {lost}"


class Judge:
    """What `judged_by_the_machine` yields: the probe, and the runs whose machine-independent
    outcome is asserted before a failure may become a skip."""

    def __init__(self, probe: LatencyProbe) -> None:
        self.probe = probe
        self.launches: list[Launch] = []

    def watch(self, launch: Launch) -> Launch:
        """Check ``launch`` with `launch_held` should the test fail; return it."""
        self.launches.append(launch)
        return launch

    def held(self, exc: BaseException) -> None:
        """Raise unless a slow machine can explain ``exc`` (see the module docstring)."""
        if not isinstance(exc, MACHINE_FAILURES):
            raise exc
        for launch in self.launches:
            launch_held(launch, exc)


@contextmanager
def judged_by_the_machine(period: float, fifo: bool = True):
    """Run a realtime test's body (its run and its assertions) beside a `LatencyProbe`; a
    failure (an assertion, or a node that stopped, e.g. a robot that fell) is a skip when the
    probe says the machine was too slow or could not keep time, with the figures, and once
    what the machine cannot excuse held (`Judge.held`). ``fifo``: the test's processes run
    under SCHED_FIFO (realtime nodes); otherwise the probe is normally scheduled too."""
    JUDGED.add(os.environ.get("PYTEST_CURRENT_TEST", "").rsplit(" ", 1)[0])
    judge = Judge(LatencyProbe(period, fifo))
    try:
        yield judge
    except Exception as exc:
        reason = judge.probe.stop().reason()
        if reason is None:
            raise
        judge.held(exc)
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        pytest.skip(f"{MACHINE_SKIP}{reason}; the test then failed: {type(exc).__name__}: "
                    f"{first}")
    finally:
        print(f"latency probe: {judge.probe.stop()}")
