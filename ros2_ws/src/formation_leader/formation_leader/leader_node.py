"""Virtual-leader node: publishes the reference (x_d, v_d, a_d) and the sim clock.

    ros2 run formation_leader leader_node --ros-args --params-file run.yaml

Lockstep: the reference of period k+1 and ``/clock = t_k`` go out once every robot's state of
period k has arrived, so the reference is always one period ahead of the robots that need it
and ``/clock`` says how far the whole team is. Realtime: both on a wall-clock timer.
"""

from __future__ import annotations

import numpy as np
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from iasbrr_interfaces.lockstep import StepInputs
from iasbrr_interfaces.params import from_json
from iasbrr_interfaces.ros_io import IasbrrNode, Param, joint_state, run_node, step_of_msg
from iasbrr_interfaces.topics import CLOCK_TOPIC, REFERENCE_TOPIC, XY_NAMES, state_topic, stamp_of

from .trajectory import trajectory_from_dict

PARAMS = {
    "robots": Param("strings", None, "names of the robots whose states mark the team's step"),
    "trajectory": Param(str, None, "JSON of the trajectory (type p2p|line|circle|stationary "
                                   "and its fields, as in a scenario file)"),
}


class LeaderNode(IasbrrNode):
    def __init__(self) -> None:
        super().__init__("leader", PARAMS)
        self.trajectory = trajectory_from_dict(from_json(self.params["trajectory"], "trajectory"))
        robots = self.params["robots"]
        self.pub_ref = self.create_publisher(JointState, REFERENCE_TOPIC, self.qos)
        self.pub_clock = self.create_publisher(Clock, CLOCK_TOPIC, 10)
        self.inputs = StepInputs(robots)
        for robot in robots:
            self.create_subscription(JointState, state_topic(robot),
                                     lambda msg, r=robot: self.state_callback(r, msg), self.qos)
        self.log_ref = np.zeros((self.steps, 3, 2))
        self.k = 0                      # the step whose states the leader waits for
        self.publish_reference(0)
        self.waiting_for(self._describe_missing)

    def _describe_missing(self) -> str:
        return f"step {self.k}: " + ", ".join(state_topic(r) for r in self.inputs.missing(self.k))

    def publish_reference(self, k: int) -> None:
        x, v, a = self.trajectory.sample(k * self.dt)
        self.log_ref[k] = (x, v, a)
        self.pub_ref.publish(joint_state(k, self.dt_ns, XY_NAMES, x, v, a))

    def state_callback(self, robot: str, msg: JointState) -> None:
        k = step_of_msg(msg, self.dt_ns)
        if k < self.k or self.finished:
            return
        self.inputs.put(robot, k, None)
        while not self.finished and self.inputs.complete(self.k):
            self.inputs.pop(self.k)
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = stamp_of(self.k, self.dt_ns)
            self.pub_clock.publish(clock)
            if self.k + 1 < self.steps:
                self.publish_reference(self.k + 1)
            self.k += 1
            self.waiting_for(self._describe_missing)
            if self.k > self.steps:
                self.save_log(reference=self.log_ref)
                self.finish([self.pub_ref])


def main(args=None) -> None:
    run_node(LeaderNode, args)


if __name__ == "__main__":
    main()
