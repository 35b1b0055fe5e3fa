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
Obstacle node: the potential field (eqs. 38-42) for the whole team, and the scene markers.

    ros2 run obstacle_field obstacle_node --ros-args --params-file run.yaml

Subscribes to every robot's state and to the leader's reference; from period k it computes the
filtered shifts of period k+1 (`potential.field_step`, one period behind, as in the reference
run) and publishes each robot's ``/<robot>/field_correction`` and the formation's
``/leader/field_shift`` (zero without obstacles). Publishes ``/scene`` markers: robots, their
formation targets, obstacles and safe radii, for RViz or Foxglove. A period is two compiled
calls (`node_period`: the inputs' bytes into the positions; the field, the run logs and the
messages' bytes); the scene markers are Python, every ``marker_period``.
"""

from __future__ import annotations

import numpy as np
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from iasbrr_common.cdr import JointCdr
from iasbrr_common.kernels import compiled, decoder, template_views
from iasbrr_common.params import build, from_json
from iasbrr_common.ros_io import IasbrrNode, Param, dataclass_params, run_node
from iasbrr_common.topics import (LEADER_SHIFT_TOPIC, SCENE_TOPIC, STATE_SIZES, XY_NAMES,
                                  XY_SIZES, correction_topic, stamp_of)
from iasbrr_common.wiring import obstacle_inputs

from .node_period import FieldInputs, FieldOutputs, advance, read_inputs, write_period
from .potential import FieldConfig, FieldState, centres, obstacles_from_list

PARAMS = {
    "robots": Param("strings", None, "robot names, in scenario order"),
    "offsets": Param("floats", None, "formation offsets f_i, flattened [x1, y1, x2, ...] [m]"),
    "field_enabled": Param(bool, False, "run the potential field (false: publish zero shifts)"),
    "obstacles": Param(str, "[]", "JSON list of obstacles (fields of potential.Obstacle)"),
    "body_radius": Param(float, 0.25, "robot body radius drawn in the scene [m]"),
    "marker_period": Param(float, 0.05, "sim time between scene marker updates [s]"),
    **dataclass_params(FieldConfig, "field", "potential field"),
}


class ObstacleNode(IasbrrNode):
    def __init__(self, **options) -> None:
        super().__init__("obstacle_field", PARAMS, **options)
        p = self.params
        self.robots = p["robots"]
        n = len(self.robots)
        self.offsets = np.asarray(p["offsets"], dtype=float).reshape(n, 2)
        self.obstacles = obstacles_from_list(from_json(p["obstacles"], "obstacles"))
        self.field = build(FieldConfig, p, "field")
        # Every array the period's kernels read or write is made here, filled in place.
        t = np.arange(self.steps) * self.dt
        self.io = FieldInputs(
            np.zeros((n, 2)), np.zeros(2), centres(self.obstacles, t),
            np.array([o.radius for o in self.obstacles], dtype=float), self.field.as_array(),
            self.field.strategy_code if p["field_enabled"] else -1, self.dt, decoder(self.dt_ns))
        msg, at = JointCdr(XY_NAMES).template(XY_SIZES)
        self.msgs = np.stack([msg] * (n + 1))          # the corrections, then the shift
        self.out = FieldOutputs(FieldState.zeros(n), np.zeros((self.steps, n, 3, 2)),
                                np.zeros((self.steps, 3, 2)), *template_views(self.msgs),
                                np.array(at, dtype=np.int64), self.dt_ns)
        self.robot_filters = self.out.state.robot_filters
        self.leader_filter = self.out.state.leader_filter
        self.pub_corr = [self.create_publisher(JointState, correction_topic(r), self.qos)
                         for r in self.robots]
        self.pub_shift = self.create_publisher(JointState, LEADER_SHIFT_TOPIC, self.qos)
        self.pub_scene = self.create_publisher(MarkerArray, SCENE_TOPIC, self.qos)
        required = obstacle_inputs(self.robots)
        self.input_names = list(required)
        # Compile (or load) the kernels now, not in the first control period.
        self.read_inputs = compiled(read_inputs, self.io, tuple(
            JointCdr(()).encode(0, 0, *(np.zeros(m) for m in sizes))
            for sizes in [STATE_SIZES] * n + [XY_SIZES]))
        self.advance_field = compiled(advance, self.io, self.out, 0)
        self.write_period = compiled(write_period, self.out, 0)
        self.subscribe_inputs(required, raw=True)
        self.marker_every = max(1, int(round(p["marker_period"] / self.dt)))
        self.scene = self._scene()
        self.step_inputs(required, self.advance, first=lambda: self.publish(0))

    def publish(self, k: int) -> None:
        """Publish the shifts of period k (the filters' current state)."""
        if k == 0:
            self.write_period(self.out, 0)
        for pub, msg in zip(self.pub_corr + [self.pub_shift], self.msgs):
            pub.publish(msg.tobytes())

    def advance(self, k: int, msgs: dict) -> None:
        """From period k's states and reference: the shifts of period k+1."""
        bad = self.read_inputs(self.io, self.raw_inputs(msgs, self.input_names))
        if bad >= 0:
            raise ValueError(f"input {self.input_names[bad]}: not a JointState of the "
                             f"expected sizes")
        if k % self.marker_every == 0:
            self.publish_scene(k, self.io.reference)
        if k + 1 < self.steps:
            self.advance_field(self.io, self.out, k)
            self.publish(k + 1)
        else:
            self.save_log(corrections=self.out.log_corr, leader_shift=self.out.log_shift,
                          obstacles=self.io.centres, **self.timing_report())
            self.finish(self.pub_corr + [self.pub_shift])

    def _scene(self) -> MarkerArray:
        """
        Return the ``/scene`` markers with everything set but their stamps and positions.

        Robots and their formation targets, the leader, obstacles and their safe radii, in
        that order; `publish_scene` moves them.
        """
        def marker(ns, mid, kind, scale, rgba, z=0.0):
            m = Marker()
            m.header.frame_id = "world"
            m.ns, m.id, m.type, m.action = ns, mid, kind, Marker.ADD
            m.pose.position.z = z
            m.pose.orientation.w = 1.0
            m.scale.x, m.scale.y, m.scale.z = scale
            m.color.r, m.color.g, m.color.b, m.color.a = rgba
            return m

        r = self.params["body_radius"]
        markers = []
        for i in range(len(self.robots)):
            markers += [marker("robots", i, Marker.CYLINDER, (2 * r, 2 * r, 0.8),
                               (0.2, 0.4, 0.9, 1.0), 0.4),
                        marker("targets", i, Marker.SPHERE, (0.08, 0.08, 0.08),
                               (0.1, 0.1, 0.1, 0.8))]
        markers.append(marker("leader", 0, Marker.SPHERE, (0.12, 0.12, 0.12),
                              (0.9, 0.6, 0.1, 1.0)))
        for j, o in enumerate(self.obstacles):
            safe = 2 * self.field.obstacle_safe_radius(o.radius)
            markers += [marker("obstacles", j, Marker.CYLINDER, (2 * o.radius,) * 2 + (1.0,),
                               (0.8, 0.2, 0.2, 1.0), 0.5),
                        marker("safe_radius", j, Marker.CYLINDER, (safe, safe, 0.01),
                               (0.8, 0.2, 0.2, 0.15))]
        return MarkerArray(markers=markers)

    def publish_scene(self, k: int, leader_x: np.ndarray) -> None:
        leader = leader_x + self.leader_filter[0]
        places = []
        for i, xy in enumerate(self.io.positions):
            places += [xy, leader + self.offsets[i] + self.robot_filters[i, 0]]
        places.append(leader)
        for c in self.io.centres[k]:
            places += [c, c]
        sec, nanosec = stamp_of(k, self.dt_ns)
        for m, xy in zip(self.scene.markers, places):
            m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
            m.pose.position.x, m.pose.position.y = float(xy[0]), float(xy[1])
        self.pub_scene.publish(self.scene)


def main(args=None) -> None:
    run_node(ObstacleNode, args)


if __name__ == "__main__":
    main()
