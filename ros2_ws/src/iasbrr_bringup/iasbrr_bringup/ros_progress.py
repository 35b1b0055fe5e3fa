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

"""The launcher's view of a run: a small node that follows ``/clock`` and prints progress."""

from __future__ import annotations

import sys
import time
from collections import Counter
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from iasbrr_common.console import LIVE_PERIOD_S, LOG_PERIOD_S
from iasbrr_common.live_missed import missed_fraction
from iasbrr_common.ros_io import qos_profile
from iasbrr_common.topics import CLOCK_TOPIC, LATEST_QOS

__all__ = ["ProgressNode"]


class ProgressNode:
    """
    The launcher's progress display; call it regularly.

    It spins without blocking and prints sim time and real-time factor (on a terminal one live
    line; otherwise a line every `LOG_PERIOD_S` wall seconds); with ``missed_in`` (realtime:
    the run's node log folder) also the missed share of node-periods so far, from the nodes'
    live counts (`iasbrr_common.live_missed`). It keeps the first and the last
    ``/clock`` it took with their publisher's wall time (the DDS source timestamp), for the
    stepping window's real-time factor and the time of the first step.
    """

    def __init__(self, duration: float, quiet: bool = False,
                 missed_in: Path | None = None) -> None:
        # No rclpy signal handlers: Ctrl-C must reach the launcher as KeyboardInterrupt.
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("launcher")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        # Best effort matches the leader's /clock in either mode (reliable or best effort).
        self.node.create_subscription(Clock, CLOCK_TOPIC, self._clock, qos_profile(LATEST_QOS))
        self.duration, self.quiet, self.missed_in = duration, quiet, missed_in
        self.sim_time = 0.0
        self.first: tuple[float, float] | None = None     # (sim time, source wall time) [s]
        self.last: tuple[float, float] | None = None
        self.created = time.monotonic()
        self.first_taken: float | None = None             # when the first /clock came [s]
        self.start = time.perf_counter()
        self._last_print = 0.0
        self.live = sys.stderr.isatty()
        self.period = LIVE_PERIOD_S if self.live else LOG_PERIOD_S

    def _clock(self, msg: Clock, info) -> None:
        self.sim_time = msg.clock.sec + 1e-9 * msg.clock.nanosec
        self.last = (self.sim_time, 1e-9 * info["source_timestamp"])
        if self.first is None:
            self.first = self.last
            self.first_taken = time.monotonic()

    def drain(self) -> None:
        """Take the last ``/clock`` still queued (call once the nodes have finished)."""
        self.executor.spin_once(timeout_sec=0.0)

    @property
    def real_time_factor(self) -> float | None:
        """Return sim time over wall time from the first ``/clock`` taken to the last."""
        if self.first is None or self.last[1] <= self.first[1]:
            return None
        return (self.last[0] - self.first[0]) / (self.last[1] - self.first[1])

    @property
    def first_step_wall(self) -> float | None:
        """
        Return the wall time (``time.time()``) at which the run computed its first period.

        The first ``/clock`` taken, traced back to t = 0 at the window's pace: the progress
        takes only the newest ``/clock`` (best effort, depth 1) when it polls, so it may have
        missed the first ones.
        """
        if self.first is None:
            return None
        rtf = self.real_time_factor
        return self.first[1] - (self.first[0] / rtf if rtf else 0.0)

    def __call__(self) -> None:
        self.executor.spin_once(timeout_sec=0.0)
        now = time.perf_counter()
        if self.quiet or now - self._last_print < self.period:
            return
        self._last_print = now
        wall = now - self.start
        rtf = self.sim_time / wall if wall > 0 else 0.0
        end = "\r" if self.live else "\n"
        line = f"t = {self.sim_time:7.2f} / {self.duration:.2f} s   real-time factor {rtf:6.2f}x"
        missed = None if self.missed_in is None else missed_fraction(self.missed_in)
        if missed is not None:
            line += f"   missed {100 * missed:5.2f} % of node-periods"
        print(line, end=end, file=sys.stderr, flush=True)

    def others(self, ours: list[str], wait_s: float = 2.0, ours_s: float = 10.0,
               settle_s: float = 1.0) -> list[str] | None:
        """
        Return the nodes in this domain that are not this run's ``ours``; None until it can tell.

        Called while the run's nodes start (they do not wait for the check). It tells once this
        node has discovered for ``wait_s`` wall seconds, the run has stepped for ``settle_s``
        (its first ``/clock`` comes once every one of its nodes exists) and every one of
        ``ours`` is seen, or after ``ours_s`` more at the latest: a node of another run with
        the same name as one of ours then shows as a second one of that name, not as ours.
        Hidden nodes, such as the ros2 CLI daemon, are left out. Discovery of a participant
        takes a few of its announcements; on a loaded 2-core machine 1 s was seen to miss one.
        """
        now = time.monotonic()
        waited = now - self.created
        if waited < wait_s:
            return None
        seen = Counter(f"{ns.rstrip('/')}/{name}"
                       for name, ns in self.node.get_node_names_and_namespaces()
                       if not name.startswith("_"))
        seen[self.node.get_fully_qualified_name()] -= 1                  # this one
        mine = Counter(ours)
        stepping = self.first_taken is not None and now - self.first_taken >= settle_s
        if (not stepping or any(seen[fqn] < 1 for fqn in mine)) and waited < wait_s + ours_s:
            return None
        return sorted((seen - mine).elements())

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.try_shutdown()
