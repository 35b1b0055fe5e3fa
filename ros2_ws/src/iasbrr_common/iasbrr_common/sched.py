# Copyright 2026 IASBRR developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Realtime scheduling of the control loop's processes: Linux ``SCHED_FIFO`` (ROS-free).

In realtime mode every node acts on each ``/clock`` tick. Under the fair scheduler a woken
node waits behind whatever else is runnable: with the eight loop nodes and the recorder on two
cores a node starts its period tens of milliseconds late now and then, and hundreds of
milliseconds late when the cores are saturated (a team split over network namespaces, UDP
only), long enough for a robot to fall. Under ``SCHED_FIFO`` a woken node preempts every
normally scheduled process at once. The priority applies to every thread of the process,
the DDS receive threads included (threads started later inherit it from their creator).

The recorder stays normally scheduled: it is not part of the loop and its queues absorb the
wait.
"""

from __future__ import annotations

import os
import resource
from pathlib import Path

__all__ = ["DEFAULT_PRIORITY", "check_priority", "fifo_unavailable", "use_fifo", "use_normal"]

DEFAULT_PRIORITY = 50           # the usual middle for control threads (ros2_control uses 50)
_CAP_SYS_NICE = 23              # bit of CAP_SYS_NICE in /proc/<pid>/status CapEff


def check_priority(priority: int) -> None:
    """Raise ``ValueError`` unless ``priority`` is a ``SCHED_FIFO`` priority of this system."""
    if not hasattr(os, "SCHED_FIFO"):
        raise ValueError("SCHED_FIFO needs Linux")
    lo, hi = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
    if not lo <= priority <= hi:
        raise ValueError(f"SCHED_FIFO priority {priority} is outside {lo}..{hi}")


def _has_cap_sys_nice() -> bool:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("CapEff:"):
            return bool(int(line.split()[1], 16) >> _CAP_SYS_NICE & 1)
    return False


def fifo_unavailable(priority: int) -> str | None:
    """
    Tell why this process may not run threads under ``SCHED_FIFO`` at ``priority``, or None.

    ``priority`` is a valid one (see `check_priority`). None if the process may: CAP_SYS_NICE
    (e.g. root) or an RLIMIT_RTPRIO of at least ``priority``.
    """
    if _has_cap_sys_nice():
        return None
    soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
    if soft == resource.RLIM_INFINITY or soft >= priority:
        return None
    return (f"SCHED_FIFO {priority} needs CAP_SYS_NICE or an RLIMIT_RTPRIO of at least "
            f"{priority} (this process has {soft}; e.g. '@realtime - rtprio 99' in "
            f"/etc/security/limits.conf)")


def _set_all_threads(policy: int, priority: int) -> None:
    param = os.sched_param(priority)
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setscheduler(int(tid), policy, param)
        except ProcessLookupError:
            continue                    # a thread that ended meanwhile


def use_fifo(priority: int) -> None:
    """
    Put every thread of this process under ``SCHED_FIFO`` at ``priority``.

    Raises ``ValueError`` (bad priority) or ``PermissionError`` (why, from `fifo_unavailable`).
    """
    check_priority(priority)
    reason = fifo_unavailable(priority)
    if reason is not None:
        raise PermissionError(reason)
    _set_all_threads(os.SCHED_FIFO, priority)


def use_normal() -> None:
    """
    Put every thread of this process back under the normal scheduler (always permitted).

    Nodes do this once their run is over: DDS shutdown can busy-wait (see
    docs/design-distributed.md), and at a realtime priority that would take a core from
    everything else.
    """
    _set_all_threads(os.SCHED_OTHER, 0)
