"""Judge a realtime test by the machine it ran on: a scheduling-latency probe runs beside the
test (a cyclictest in miniature: its own process, at the nodes' SCHED_FIFO priority where
permitted, waking every control period), and a failure while the probe measured that this
machine could not keep time is a skip that names the measured figures, not a pass and not a
silent dependence on an idle machine. On a machine that kept time the failure stands."""

import json
import os
import signal
import subprocess
import sys
from contextlib import contextmanager
from dataclasses import dataclass

import pytest

from iasbrr_interfaces.sched import DEFAULT_PRIORITY, fifo_unavailable

# A period woken this late [periods] (max) or this often late by a full period (p99) means the
# nodes, which wake the same way, could not run the loop on time either.
MAX_LATE_PERIODS = 4.0
P99_LATE_PERIODS = 1.0

_PROBE = r"""
import json, os, signal, sys, time
period, priority = float(sys.argv[1]), int(sys.argv[2])
if priority:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
late = []
stop = False
def on_term(signum, frame):
    global stop
    stop = True
signal.signal(signal.SIGTERM, on_term)
target = time.monotonic() + period
while not stop:
    delay = target - time.monotonic()
    if delay > 0:
        time.sleep(delay)
    now = time.monotonic()
    late.append(now - target)
    target = max(target + period, now)       # a missed period is counted once, not caught up
late.sort()
n = len(late)
print(json.dumps({"n": n, "p50": late[n // 2] if n else 0.0,
                  "p99": late[min(n - 1, int(0.99 * n))] if n else 0.0,
                  "max": late[-1] if n else 0.0}), flush=True)
"""


@dataclass(frozen=True)
class Lateness:
    """How late the probe woke [s], over ``n`` periods of ``period`` s."""

    period: float
    n: int
    p50: float
    p99: float
    max: float

    def reason(self) -> str | None:
        """Why this machine could not keep time at ``period`` (None: it could)."""
        if self.max > MAX_LATE_PERIODS * self.period or self.p99 > P99_LATE_PERIODS * self.period:
            return (f"this machine could not keep time at {1 / self.period:g} Hz during the "
                    f"test: a probe woken every period beside it was late by "
                    f"p50 {self.p50 * 1e3:.2f} ms, p99 {self.p99 * 1e3:.2f} ms, max "
                    f"{self.max * 1e3:.1f} ms over {self.n} periods (limits: p99 "
                    f"{P99_LATE_PERIODS:g}, max {MAX_LATE_PERIODS:g} periods)")
        return None


class LatencyProbe:
    """The probe process, at the nodes' SCHED_FIFO priority (``fifo``, where permitted) or
    normally scheduled, like the processes of a test that runs without a priority."""

    def __init__(self, period: float, fifo: bool = True) -> None:
        self.period = period
        priority = (DEFAULT_PRIORITY if fifo and fifo_unavailable(DEFAULT_PRIORITY) is None
                    else 0)
        self.proc = subprocess.Popen([sys.executable, "-c", _PROBE, repr(period), str(priority)],
                                     stdout=subprocess.PIPE, text=True)
        self.result: Lateness | None = None

    def stop(self) -> Lateness:
        if self.result is None:
            os.kill(self.proc.pid, signal.SIGTERM)
            out, _ = self.proc.communicate(timeout=30)
            self.result = Lateness(self.period, **json.loads(out))
        return self.result


@contextmanager
def judged_by_the_machine(period: float, fifo: bool = True):
    """Run a realtime test's body (its run and its assertions) beside a `LatencyProbe`; a
    failure (an assertion, or a node that stopped, e.g. a robot that fell) is a skip when the
    probe says the machine could not keep time, with the figures. ``fifo``: the test's
    processes run under SCHED_FIFO (realtime nodes); otherwise the probe is normally
    scheduled too."""
    probe = LatencyProbe(period, fifo)
    try:
        yield probe
    except Exception as exc:
        reason = probe.stop().reason()
        if reason is None:
            raise
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        pytest.skip(f"{reason}; the test then failed: {type(exc).__name__}: {first}")
    finally:
        probe.stop()
        print(f"latency probe: {probe.stop()}")
