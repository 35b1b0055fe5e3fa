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
Virtual-leader node: publishes the reference (x_d, v_d, a_d) and the sim clock.

    ros2 run formation_leader leader_node --ros-args --params-file run.yaml

Lockstep: the reference of period k+1 and ``/clock = t_k`` go out once every robot's state of
period k has arrived, so the reference is always one period ahead of the robots that need it
and ``/clock`` says how far the whole team is; with a recorder (``recorder_window`` > 0) also
not before the recorder holds period k - recorder_window on every lockstep topic, so that a
slow recorder slows the run instead of losing messages. Realtime: both on a wall-clock timer.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import deque

import numpy as np
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from iasbrr_common.cdr import JointCdr, clock_cdr
from iasbrr_common.frames import WORLD_FRAME, yaw_quaternion
from iasbrr_common.kernels import template_views
from iasbrr_common.params import describe
from iasbrr_common.ros_io import IasbrrNode, Param, qos_profile, run_node
from iasbrr_common.topics import (CLOCK_TOPIC, LEADER_POSE_TOPIC, PROGRESS_QOS,
                                  PROGRESS_TOPIC, REALTIME_CLOCK_QOS, REFERENCE_TOPIC, VIEW_QOS,
                                  XY_NAMES, XY_SIZES, stamp_of, step_of, viz_every)
from iasbrr_common.wiring import leader_inputs

from .trajectory import TRAJECTORY_TYPES, trajectory_from_dict

PARAMS = {
    "robots": Param("strings", None, "names of the robots whose states mark the team's step"),
    "trajectory.type": Param(str, None, "trajectory: p2p, line, circle or stationary; its "
                                        "fields are the trajectory.* parameters"),
    "viz_rate": Param(float, 50.0, "rate of /leader/pose (x_d, heading along v_d, for RViz "
                                   "and Foxglove) [Hz of sim time]; 0: off"),
    "start_after": Param(int, 0, "realtime: start once this many nodes listen to /clock, "
                                 "plus 1 s for the rest of discovery (lockstep starts on "
                                 "the start barrier of every node)"),
    "recorder_window": Param(int, 0, "lockstep: periods the team may run ahead of what the "
                                     "recorder holds (its /_recorder/progress); 0: no "
                                     "recorder to wait for"),
}
SETTLE_S = 1.0
MAX_LAG = 10        # realtime: periods sim time may fall behind wall time (< TickClock.RESYNC)


class LeaderNode(IasbrrNode):
    def __init__(self, **options) -> None:
        super().__init__("leader", PARAMS, **options)
        self.trajectory = self._trajectory()
        robots = self.params["robots"]
        self.pub_ref = self.create_publisher(JointState, REFERENCE_TOPIC, self.qos)
        self.pub_clock = self.create_publisher(
            Clock, CLOCK_TOPIC, self.qos if self.params["mode"] == "lockstep"
            else qos_profile(REALTIME_CLOCK_QOS))
        self.pub_pose = self.create_publisher(PoseStamped, LEADER_POSE_TOPIC,
                                              qos_profile(VIEW_QOS))
        self.viz_every = viz_every(self.params["control_rate"], self.params["viz_rate"])
        self.heading = 0.0              # of the pose: along v_d, kept while v_d = 0
        # The whole run's reference at once, as the in-process run samples it; each period
        # writes its row into one preallocated message.
        x, v, a = self.trajectory.sample(np.arange(self.steps) * self.dt)
        self.log_ref = np.ascontiguousarray(np.stack([x, v, a], axis=1))
        self.msg_ref, at = JointCdr(XY_NAMES).template(XY_SIZES)
        self.ref_stamp, items = template_views(self.msg_ref)
        self.ref_rows = [items[start:start + 2] for start in at]
        self.log_clock_wall = np.full(self.steps, np.nan)   # realtime: wall time of each /clock
        if self.params["mode"] == "realtime":
            self.tick_k = 0
            self.ready_since: float | None = None
            self.listeners = 0          # /clock subscribers last counted (logged on change)
            self.listen_every = max(1, int(round(0.5 / self.dt)))
            self.started = 0.0          # wall time of period 0
            self.create_timer(self.dt, self.wall_tick, clock=self.wall_clock)
            return
        required = leader_inputs(robots)
        self.subscribe_inputs(required, raw=True)       # only their stamps count
        self.reached: deque[int] = deque()      # periods the team reached, not yet released
        self.recorded = -1                      # newest period the recorder holds everywhere
        if self.params["recorder_window"] > 0:
            self.create_subscription(Clock, PROGRESS_TOPIC, self.progress_callback,
                                     qos_profile(PROGRESS_QOS))
        # The first reference goes out once every listener is matched (the start barrier);
        # everything else follows from it.
        self.step_inputs(required, self.team_reached, first=lambda: self.publish_reference(0))

    def _trajectory(self):
        """
        Return the trajectory of ``trajectory.type``, from its ``trajectory.<field>`` parameters.

        Those parameters are declared here, once the type is known.
        """
        kind = self.params["trajectory.type"]
        if kind not in TRAJECTORY_TYPES:
            raise ValueError(f"trajectory.type: unknown {kind!r} (allowed: "
                             f"{', '.join(TRAJECTORY_TYPES)})")
        spec = {}
        for f in dataclasses.fields(TRAJECTORY_TYPES[kind]):
            vector = "tuple" in str(f.type)
            default = None if f.default is dataclasses.MISSING else (
                list(f.default) if vector else float(f.default))
            spec[f"trajectory.{f.name}"] = Param("floats" if vector else float, default,
                                                 f"{kind} trajectory: {describe(f)}")
        values = self._declare(spec)
        self.params.update(values)
        return trajectory_from_dict({"type": kind, **{k.split(".", 1)[1]: v
                                                      for k, v in values.items()}})

    def clock_listeners(self) -> int:
        """
        Realtime: count the nodes listening to /clock.

        Launchers' progress displays do not count (a team split over several launchers has one
        per launcher); each node counts once (the recorder has two subscriptions: its recording
        and its sim-time subscription).
        """
        return len({(e.node_namespace, e.node_name)
                    for e in self.get_subscriptions_info_by_topic(CLOCK_TOPIC)
                    if e.node_name != "launcher"})

    def listeners_now(self) -> int:
        """
        Realtime: count the /clock subscribers, logging a change.

        A change is a host lost after its DDS lease ran out, or rediscovered.
        """
        count = self.clock_listeners()
        if count != self.listeners and self.tick_k > 0:
            self.get_logger().info(f"/clock listeners {self.listeners} -> {count} at "
                                   f"t = {self.tick_k * self.dt:.3f} s")
        self.listeners = count
        return count

    def publish_reference(self, k: int) -> None:
        row = self.log_ref[k]
        self.ref_stamp[:] = stamp_of(k, self.dt_ns)
        for slot, values in zip(self.ref_rows, row):
            slot[:] = values
        self.pub_ref.publish(self.msg_ref.tobytes())
        if self.viz_every and k % self.viz_every == 0:
            x, v = row[0], row[1]
            if math.hypot(v[0], v[1]) > 1e-9:
                self.heading = math.atan2(v[1], v[0])
            pose = PoseStamped()
            pose.header.stamp.sec, pose.header.stamp.nanosec = stamp_of(k, self.dt_ns)
            pose.header.frame_id = WORLD_FRAME
            pose.pose.position.x, pose.pose.position.y = float(x[0]), float(x[1])
            (pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z,
             pose.pose.orientation.w) = yaw_quaternion(self.heading)
            self.pub_pose.publish(pose)

    def publish_clock(self, k: int) -> None:
        self.pub_clock.publish(clock_cdr(*stamp_of(k, self.dt_ns)))

    def team_reached(self, k: int, msgs: dict) -> None:
        """Lockstep: every robot has published its state of period k."""
        self.reached.append(k)
        self.release()

    def progress_callback(self, msg: Clock) -> None:
        self.recorded = step_of(msg.clock.sec, msg.clock.nanosec, self.dt_ns)
        self.release()

    def release(self) -> None:
        """Lockstep: advance the team past every reached period the recorder allows."""
        window = self.params["recorder_window"]
        while self.reached and (window <= 0 or self.recorded >= self.reached[0] - window):
            self.advance(self.reached.popleft())

    def _describe_missing(self) -> str:
        if self.reached:
            k = self.reached[0]
            return (f"the recorder: it holds period {self.recorded} on every lockstep topic, "
                    f"period {k} needs {k - self.params['recorder_window']}")
        return super()._describe_missing()

    def advance(self, k: int) -> None:
        """Lockstep: /clock = t_k and the reference of period k+1."""
        self.publish_clock(k)
        if k + 1 < self.steps:
            self.publish_reference(k + 1)
        if k == self.steps:
            self.save_log(reference=self.log_ref)
            self.finish([self.pub_ref, self.pub_clock, self.pub_pose])

    def wall_tick(self) -> None:
        """
        Realtime: one period per timer tick, never more than `MAX_LAG` periods behind wall time.

        Wall time counts from the start. A briefly late timer stretches sim time (the whole team
        waits, which keeps the loop intact under load), a timer late for longer skips periods.
        Every host's own clock, which a node falls back on when /clock stops
        (`holdover.TickClock`), therefore agrees with /clock to within MAX_LAG periods.
        """
        now = time.monotonic()
        if self.ready_since is None or now - self.ready_since < SETTLE_S:
            if (self.ready_since is None
                    and self.clock_listeners() >= self.params["start_after"]):
                self.ready_since = now
            return
        if self.tick_k == 0:
            self.started = now
            self.get_logger().info(f"realtime run started, {self.listeners_now()} listeners")
        k = max(self.tick_k, int((now - self.started) / self.dt + 1e-9) - MAX_LAG)
        if k // self.listen_every != (self.tick_k - 1) // self.listen_every:
            self.listeners_now()            # twice a second: log lost / rediscovered nodes
        self.cpu.mark(min(k, self.steps))
        if k < self.steps:
            self.log_clock_wall[k] = now
            self.publish_reference(k)
            self.publish_clock(k)
            self.tick_k = k + 1
        else:
            self.publish_clock(k)
            self.save_log(reference=self.log_ref, clock_wall=self.log_clock_wall)
            self.finish([self.pub_ref, self.pub_clock, self.pub_pose])


def main(args=None) -> None:
    run_node(LeaderNode, args)


if __name__ == "__main__":
    main()
