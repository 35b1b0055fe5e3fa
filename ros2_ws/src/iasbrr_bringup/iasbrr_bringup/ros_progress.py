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

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from iasbrr_common.console import LIVE_PERIOD_S, LOG_PERIOD_S
from iasbrr_common.ros_io import qos_profile
from iasbrr_common.topics import CLOCK_TOPIC, LATEST_QOS

__all__ = ["ProgressNode"]


class ProgressNode:
    """
    The launcher's progress display; call it regularly.

    It spins without blocking and prints sim time and real-time factor (on a terminal one live
    line; otherwise a line every `LOG_PERIOD_S` wall seconds).
    """

    def __init__(self, duration: float, quiet: bool = False) -> None:
        # No rclpy signal handlers: Ctrl-C must reach the launcher as KeyboardInterrupt.
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("launcher")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        # Best effort matches the leader's /clock in either mode (reliable or best effort).
        self.node.create_subscription(Clock, CLOCK_TOPIC, self._clock, qos_profile(LATEST_QOS))
        self.duration, self.quiet = duration, quiet
        self.sim_time = 0.0
        self.start = time.perf_counter()
        self._last_print = 0.0
        self.live = sys.stderr.isatty()
        self.period = LIVE_PERIOD_S if self.live else LOG_PERIOD_S

    def _clock(self, msg: Clock) -> None:
        self.sim_time = msg.clock.sec + 1e-9 * msg.clock.nanosec

    def __call__(self) -> None:
        self.executor.spin_once(timeout_sec=0.0)
        now = time.perf_counter()
        if self.quiet or now - self._last_print < self.period:
            return
        self._last_print = now
        wall = now - self.start
        rtf = self.sim_time / wall if wall > 0 else 0.0
        end = "\r" if self.live else "\n"
        print(f"t = {self.sim_time:7.2f} / {self.duration:.2f} s   real-time factor "
              f"{rtf:6.2f}x", end=end, file=sys.stderr, flush=True)

    def others(self, wait_s: float = 2.0) -> list[str]:
        """
        Return the nodes already in this domain, after discovering for ``wait_s`` wall seconds.

        Hidden nodes, such as the ros2 CLI daemon, are left out. Discovery of a participant
        takes a few of its announcements; on a loaded 2-core machine 1 s was seen to miss one.
        """
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
        names = [(name, ns) for name, ns in self.node.get_node_names_and_namespaces()
                 if not name.startswith("_")]
        names.remove((self.node.get_name(), self.node.get_namespace()))     # this one
        return sorted(f"{ns.rstrip('/')}/{name}" for name, ns in names)

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.try_shutdown()
