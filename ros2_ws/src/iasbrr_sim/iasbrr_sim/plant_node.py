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
Plant simulator node of one robot: integrates the true (uncertain) robot, publishes its state.

    ros2 run iasbrr_sim plant_node --ros-args -r __ns:=/robot_1 --params-file run.yaml

Lockstep: publishes the state of period 0, then for every ``/<robot>/cmd`` of period k
integrates ``[t_k, t_k+1)`` and publishes the state of period k+1, until period ``steps``.
Realtime: a sim-time timer integrates with the latest command held (zero-order hold).
Same plant backend (`iasbrr_sim.backend`, parameter ``plant_model``), kernels and order of
operations as `iasbrr_bringup.inprocess`; a period is one compiled call from the command's
bytes to the outgoing messages' (`plant_period`), and the state's message is written in place.

With each command the node also publishes, stamped with period k, the ground truth of the
learner on ``/<robot>/uncertainty``: what the nominal model misses at the applied command
(`backend`'s residual) and the lumped uncertainty ``xi = d_theta + xi_weight d_x``
(`iasbrr_control.uncertainty`) in the slot of the controller's law. For analysis only.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from iasbrr_common.cdr import JointCdr
from iasbrr_common.kernels import compiled, decoder, template_views
from iasbrr_common.params import build, from_json
from iasbrr_common.frames import WORLD_FRAME, base_frame, body_frame, body_quaternion
from iasbrr_common.ros_io import IasbrrNode, Param, dataclass_params, qos_profile, run_node
from iasbrr_common.ros_tf import TFMessage, tf_cdr
from iasbrr_common.topics import (STATE_NAMES, STATE_SIZES, TF_TOPIC, UNCERTAINTY_NAMES,
                                  VIEW_QOS, ground_truth_topic, odom_topic, stamp_of,
                                  state_topic, uncertainty_topic, viz_every)
from iasbrr_common.validate import at_most, count
from iasbrr_common.wiring import plant_inputs

from .model import STATE_THETA, preset, state_from_message, state_to_message
from .omniwheel import Omniwheels
from .backend import make_backend
from .plant import (UNCERTAINTY_JSON, Disturbance, PlantSpec, Uncertainty, disturbance_array,
                    measurement_noise, noise_generator, true_params)
from .plant_period import PlantIo, plant_period, write_state

PARAMS = {
    "robot": Param(str, None, "robot name (also the namespace)"),
    "robot_index": Param(int, None, "index of the robot in the scenario (seeds its noise)"),
    "seed": Param(int, 0, "scenario seed"),
    "preset": Param(str, "kugle", "nominal robot parameters (kugle or cmu)"),
    "plant_model": Param(str, "planar", "plant backend: planar (the Lagrangian model) or "
                                        "mujoco (the 3D rigid-body robot)"),
    "plant_substeps": Param(int, 2, "RK4 sub-steps per control period"),
    "fall_limit": Param(float, 0.5, "|tilt| that counts as a fall and stops the robot [rad]"),
    "viz_rate": Param(float, 50.0, "rate of /tf and <robot>/odom (the true state, for RViz "
                                   "and Foxglove) [Hz of sim time]; 0: off"),
    "initial_state": Param("floats", None, "initial [x, y, tilt_x, tilt_y, v_x, v_y, "
                                           "omega_x, omega_y] [m, rad, m/s, rad/s]"),
    "sensor_noise": Param("floats", [0.0, 0.0, 0.0, 0.0],
                          "measurement noise std of [x, theta, v, omega], each plane "
                          "[m, rad, m/s, rad/s]"),
    "disturbances": Param(str, "[]", "JSON list of torque pulses {plane (0: x, 1: y), target "
                                     "(0: ball, 1: body), start [s], duration [s], torque "
                                     "[N m]} on this robot"),
    "xi_weight": Param(float, 0.0, "weight w of the x row in the published lumped "
                                   "uncertainty xi = d_theta + w d_x (k3 s_ii for the IHSMC, "
                                   "0 for the BSMC) [rad/m]"),
    **dataclass_params(Uncertainty, "uncertainty", "true plant", skip=UNCERTAINTY_JSON),
}


class PlantNode(IasbrrNode):
    def __init__(self, **options) -> None:
        super().__init__("plant", PARAMS, **options)
        p = self.params
        count(p["plant_substeps"], "plant_substeps", "substeps")
        disturbances = from_json(p["disturbances"], "disturbances")
        at_most(len(disturbances), "disturbances", "disturbances",
                f"{len(disturbances)} disturbances")
        unc = replace(build(Uncertainty, p, "uncertainty"),
                      disturbances=tuple(Disturbance(robot=0, **d) for d in disturbances))
        nominal = preset(p["preset"])
        init = np.asarray(p["initial_state"], dtype=float)
        if init.shape != (8,) or not np.all(np.abs(init[2:4]) < p["fall_limit"]):
            raise ValueError(f"initial_state: expected 8 numbers with |tilt| below fall_limit "
                             f"({p['fall_limit']:g} rad), got {p['initial_state']}")
        spec = PlantSpec(true_params(nominal, unc), nominal, unc.gyro_momentum, self.dt,
                         p["plant_substeps"], state_from_message(init[:4], init[4:])[None])
        self.plant = make_backend(p["plant_model"], spec)
        self.state = self.plant.state
        self.noise_std = np.asarray(p["sensor_noise"], dtype=float)
        self.rng = noise_generator(p["seed"], p["robot_index"])
        self.cdr_state = JointCdr(STATE_NAMES)
        self.msg_state, state_at = self.cdr_state.template(STATE_SIZES)
        self.msg_xi, xi_at = JointCdr(UNCERTAINTY_NAMES).template((len(UNCERTAINTY_NAMES), 0, 0))
        # Every array the period's kernels read or write is made here, filled in place.
        self.io = PlantIo(decoder(self.dt_ns), np.zeros((1, 2)), np.zeros(3),
                          Omniwheels.from_params(nominal).planar_to_motor, nominal.tau_max,
                          disturbance_array(unc.disturbances), np.zeros((1, 2, 2)),
                          np.zeros((1, 2, 2)), self.dt, p["xi_weight"], p["fall_limit"],
                          np.zeros((self.steps, 2)), np.zeros((self.steps, 2, 2)),
                          np.zeros((self.steps + 1, 2, 4)), *template_views(self.msg_state),
                          *template_views(self.msg_xi),
                          np.array([state_at[0], state_at[1], xi_at[0]]))
        # Compile (or load) the kernels now, not in the first control period.
        self.period = compiled(plant_period, self.io, self.plant.team, b"", 0)
        self.write_state = compiled(write_state, self.io, self.state[0], 0)
        robot = p["robot"]
        self.pub_state = self.create_publisher(JointState, state_topic(robot), self.qos)
        self.pub_truth = (self.create_publisher(JointState, ground_truth_topic(robot), self.qos)
                          if np.any(self.noise_std > 0) else None)
        self.pub_xi = self.create_publisher(JointState, uncertainty_topic(robot), self.qos)
        inputs = plant_inputs(robot)
        self.subscribe_inputs(inputs, raw=True)
        # Viewer topics (REP-105 frames, `iasbrr_common.frames`), every `viz_every` periods.
        self.viz_every = viz_every(self.params["control_rate"], self.params["viz_rate"])
        self.ball_radius = nominal.planes[0].r_k
        self.frames = (base_frame(robot), body_frame(robot))
        self.pub_tf = self.create_publisher(TFMessage, TF_TOPIC, qos_profile(VIEW_QOS))
        self.pub_odom = self.create_publisher(Odometry, odom_topic(robot), qos_profile(VIEW_QOS))
        self.fell = False
        self.next_period = 0            # realtime: the next period to integrate
        self.step_inputs(inputs, self.apply, first=lambda: self.publish_state(0))

    def publish_state(self, k: int) -> None:
        """Publish the (measured) state of period k."""
        self.write_state(self.io, self.state[0], k)
        stamp = stamp_of(k, self.dt_ns)
        if self.pub_truth is None:          # no sensor noise (+ 0.0 as in the in-process run)
            self.pub_state.publish(self.msg_state.tobytes())
        else:
            measured = self.state[0] + measurement_noise(self.rng, self.noise_std, 1)[0]
            self.pub_state.publish(self.cdr_state.encode(*stamp, *state_to_message(measured)))
            self.pub_truth.publish(self.cdr_state.encode(*stamp,
                                                         *state_to_message(self.state[0])))
        if self.viz_every and k % self.viz_every == 0:
            self.publish_viz(k)

    def publish_viz(self, k: int) -> None:
        """/tf (world -> base_link -> body) and odometry of the true state of period k."""
        (x, y, tilt_x, tilt_y), (v_x, v_y, _, _) = state_to_message(self.state[0])
        sec, nanosec = stamp_of(k, self.dt_ns)
        base, body = self.frames
        self.pub_tf.publish(tf_cdr(sec, nanosec, [
            (WORLD_FRAME, base, (x, y, self.ball_radius), (0.0, 0.0, 0.0, 1.0)),
            (base, body, (0.0, 0.0, 0.0), body_quaternion(tilt_x, tilt_y))]))
        odom = Odometry()
        odom.header.stamp.sec, odom.header.stamp.nanosec = sec, nanosec
        odom.header.frame_id, odom.child_frame_id = WORLD_FRAME, base
        odom.pose.pose.position.x, odom.pose.pose.position.y = float(x), float(y)
        odom.pose.pose.position.z = float(self.ball_radius)
        odom.pose.pose.orientation.w = 1.0
        odom.twist.twist.linear.x, odom.twist.twist.linear.y = float(v_x), float(v_y)
        self.pub_odom.publish(odom)

    def on_tick(self, k: int) -> None:
        """
        Integrate in realtime: the robot moves whether or not a command came.

        The command is zero until the first; the node catches up on periods whose ticks it
        missed, holding the latest command.
        """
        latest = self.latest.get("cmd")
        if latest is not None and latest[0] < k - 1:
            self.stale_inputs += 1
        while self.next_period <= k and not self.finished:
            self.apply(self.next_period, {"cmd": latest[1] if latest else None})
            self.next_period += 1

    def apply(self, k: int, msgs: dict) -> None:
        """
        Integrate period k, ``[t_k, t_k+1)``, with its command held; publish state k+1.

        With the ground truth of period k (state k, applied command u_k, torques of t_k).
        """
        (data,) = self.raw_inputs(msgs, ("cmd",))
        result = self.period(self.io, self.plant.team, data, k)
        if result < 0:
            raise ValueError("input cmd: not a JointState with two efforts or more")
        self.pub_xi.publish(self.msg_xi.tobytes())
        if result:
            self.fell = True
            self.get_logger().error(f"fell at t = {(k + 1) * self.dt:.3f} s: tilt "
                                    f"{self.state[0, :, STATE_THETA]} rad")
        self.publish_state(k + 1)
        if k + 1 == self.steps or self.fell:
            self.end(k + 1)

    def end(self, k: int) -> None:
        io = self.io
        self.save_log(state=io.log_state[:k + 1], u=io.log_u[:k],
                      model_residual=io.log_residual[:k], fell=np.array(self.fell),
                      **self.timing_report())
        pubs = [self.pub_state, self.pub_xi, self.pub_tf, self.pub_odom] + (
            [self.pub_truth] if self.pub_truth else [])
        self.plant.shutdown()
        self.finish(pubs, code=3 if self.fell else 0)


def main(args=None) -> None:
    run_node(PlantNode, args)


if __name__ == "__main__":
    main()
