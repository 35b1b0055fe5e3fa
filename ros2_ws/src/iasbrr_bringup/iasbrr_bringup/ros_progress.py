"""The launcher's view of a run: a small node that follows ``/clock`` and prints progress."""

from __future__ import annotations

import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from iasbrr_interfaces.ros_io import qos_profile
from iasbrr_interfaces.topics import CLOCK_TOPIC, LATEST_QOS

__all__ = ["ProgressNode"]


class ProgressNode:
    """Call it regularly: it spins without blocking and prints sim time and real-time factor."""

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

    def _clock(self, msg: Clock) -> None:
        self.sim_time = msg.clock.sec + 1e-9 * msg.clock.nanosec

    def __call__(self) -> None:
        self.executor.spin_once(timeout_sec=0.0)
        now = time.perf_counter()
        if self.quiet or now - self._last_print < 0.5:
            return
        self._last_print = now
        wall = now - self.start
        rtf = self.sim_time / wall if wall > 0 else 0.0
        end = "\r" if sys.stderr.isatty() else "\n"
        print(f"t = {self.sim_time:7.2f} / {self.duration:.2f} s   real-time factor "
              f"{rtf:6.2f}x", end=end, file=sys.stderr, flush=True)

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.try_shutdown()
