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
Topic names, message layouts and QoS of the distributed system (ROS-free: plain data).

Every topic carries a standard message (the wheels have no rosidl toolchain): named, stamped
vectors travel as ``sensor_msgs/JointState`` whose ``name`` field labels each entry, so that
``ros2 topic echo`` shows what every number is. The header stamp is the sim time ``t_k = k dt``
of the control period the message belongs to; `step_of`/`stamp_of` convert exactly.

======================================  ==========================================================
topic                                   layout
======================================  ==========================================================
``/<robot>/state``                      names ``STATE_NAMES``; position ``[x, y, tilt_x, tilt_y]``
                                        [m, rad], velocity ``[v_x, v_y, omega_x, omega_y]``;
                                        the measured state (true state plus sensor noise)
``/<robot>/ground_truth``               same layout, the true state (only with sensor noise)
``/<robot>/uncertainty``                names ``UNCERTAINTY_NAMES``; position: the lumped
                                        uncertainty xi_true per plane in the slot of the
                                        controller's law, and the nominal model's residuals
                                        d_theta, d_x it is made of (analysis only: no
                                        controller subscribes)
``/<robot>/cmd``                        names ``CMD_NAMES``; effort: planar torques and the three
                                        motor torques [N m]
``/<robot>/controller_state``           names ``diag_names()``; position: the controller's
                                        internals per plane and the Lyapunov term V
``/<robot>/field_correction``           names ``XY_NAMES``; position, velocity, effort: the
                                        potential-field shift c, c', c'' [m, m/s, m/s^2]
``/leader/reference``                   names ``XY_NAMES``; position, velocity, effort:
                                        x_d, v_d, a_d of the virtual leader
``/leader/field_shift``                 as field_correction, the shift of the whole formation
``/clock``                              rosgraph_msgs/Clock, sim time
``/scene``                              visualization_msgs/MarkerArray: robots, formation,
                                        obstacles and their safe radii
``/_recorder/progress``                 rosgraph_msgs/Clock (hidden): the newest period the
                                        recorder holds on every lockstep topic
======================================  ==========================================================
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["STATE_NAMES", "STATE_SIZES", "STATE_READ_SIZES", "XY_SIZES", "CMD_NAMES",
           "UNCERTAINTY_NAMES", "uncertainty_topic", "XY_NAMES",
           "LEADER", "diag_names", "state_topic",
           "ground_truth_topic", "cmd_topic", "diag_topic", "correction_topic",
           "REFERENCE_TOPIC", "LEADER_SHIFT_TOPIC", "CLOCK_TOPIC", "SCENE_TOPIC", "QosSpec",
           "STEP_QOS", "LATEST_QOS", "REALTIME_CLOCK_QOS", "PROGRESS_QOS", "RECORDER_WINDOW",
           "PROGRESS_TOPIC", "TAP_TOPIC", "lockstep_topics", "tap_topics", "TF_TOPIC",
           "LEADER_POSE_TOPIC", "odom_topic",
           "VIEW_QOS", "viz_every", "is_hidden", "step_of", "stamp_of", "node_names",
           "node_kind"]

STATE_NAMES = ("x", "y", "tilt_x", "tilt_y")
CMD_NAMES = ("u_x", "u_y", "motor_1", "motor_2", "motor_3")
XY_NAMES = ("x", "y")
UNCERTAINTY_NAMES = ("x.xi", "y.xi", "x.d_theta", "y.d_theta", "x.d_x", "y.d_x")
STATE_SIZES = (4, 4, 0)         # lengths of a state message's position, velocity, effort
STATE_READ_SIZES = (4, 4, -1)   # what a state's reader asks (`kernels.decode`: -1, any effort)
XY_SIZES = (2, 2, 2)            # of a reference, shift or field correction
LEADER = "leader"

REFERENCE_TOPIC = "/leader/reference"
LEADER_SHIFT_TOPIC = "/leader/field_shift"
CLOCK_TOPIC = "/clock"
SCENE_TOPIC = "/scene"
PROGRESS_TOPIC = "/_recorder/progress"
TAP_TOPIC = "/_recorder/tap"
TF_TOPIC = "/tf"
LEADER_POSE_TOPIC = "/leader/pose"


def diag_names(per_plane: tuple[str, ...]) -> tuple[str, ...]:
    """Labels of ``/<robot>/controller_state``: ``x.S3``, ``y.xi_hat``, ..., then ``V``."""
    return tuple(f"{plane}.{name}" for plane in XY_NAMES for name in per_plane) + ("V",)


def state_topic(robot: str) -> str:
    return f"/{robot}/state"


def ground_truth_topic(robot: str) -> str:
    return f"/{robot}/ground_truth"


def uncertainty_topic(robot: str) -> str:
    return f"/{robot}/uncertainty"


def cmd_topic(robot: str) -> str:
    return f"/{robot}/cmd"


def diag_topic(robot: str) -> str:
    return f"/{robot}/controller_state"


def correction_topic(robot: str) -> str:
    return f"/{robot}/field_correction"


def is_hidden(topic: str) -> bool:
    """
    Tell whether ``topic`` is hidden: one of its name tokens starts with ``_``.

    `ros2 topic list` and the recorder leave hidden topics out unless asked.
    """
    return any(tok.startswith("_") for tok in topic.split("/") if tok)


def lockstep_topics(robots: tuple[str, ...], ground_truth: bool) -> tuple[str, ...]:
    """
    Return the topics that carry one stamped message per control period in lockstep.

    They are the ones the recorder's progress (`PROGRESS_TOPIC`) is measured on.
    ``ground_truth``: the plants publish the true state too (they do when the measurement is
    noisy).
    """
    per_robot = ("state", "cmd", "controller_state", "field_correction") + (
        ("ground_truth",) if ground_truth else ())
    return tuple(f"/{r}/{kind}" for r in robots for kind in per_robot) + (
        REFERENCE_TOPIC, LEADER_SHIFT_TOPIC, CLOCK_TOPIC)


def tap_topics(robots: tuple[str, ...], ground_truth: bool) -> tuple[str, ...]:
    """
    Return the topics a lockstep recorder receives through the tap (`iasbrr_common.tap`).

    Every per-period topic: the `lockstep_topics` and the plants' uncertainty.
    """
    return lockstep_topics(robots, ground_truth) + tuple(uncertainty_topic(r) for r in robots)


def odom_topic(robot: str) -> str:
    return f"/{robot}/odom"


def viz_every(control_rate: float, viz_rate: float) -> int:
    """
    Return the viewer topics' period in control periods; 0 (never) for ``viz_rate <= 0``.

    The viewer topics are published every this many control periods: at ``viz_rate`` [Hz], at
    most the control rate.
    """
    return max(1, int(round(control_rate / viz_rate))) if viz_rate > 0 else 0


def node_names(robots: tuple[str, ...]) -> dict[str, str]:
    """Fully qualified node name of every node of a run, keyed by a short id."""
    names = {"leader": "/leader", "obstacle_field": "/obstacle_field"}
    for robot in robots:
        names[f"{robot}/plant"] = f"/{robot}/plant"
        names[f"{robot}/controller"] = f"/{robot}/controller"
    return names


def node_kind(name: str) -> str:
    """
    Return the kind of a node from its id or name (``robot_1/plant``, ``/obstacle_field``).

    One of plant, controller, leader, obstacle, recorder: how per-kind figures are labelled.
    """
    last = name.rstrip("/").rsplit("/", 1)[-1]
    return "obstacle" if last == "obstacle_field" else last


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile as plain data (the ROS adapter turns it into ``rclpy.qos.QoSProfile``)."""

    reliability: str        # "reliable" | "best_effort"
    durability: str         # "transient_local" | "volatile"
    depth: int


# Per-step data in lockstep: reliable, so that every subscriber gets every period, and
# volatile, so that a late `ros2 topic echo` (which adopts the publishers' durability) starts at
# the present instead of replaying old periods and reporting the trimmed history as lost. No
# node publishes before its subscribers are matched (the start barrier, `ros_io`), so nothing
# relies on late-joiner history; the depth bounds how far behind a reader may fall
# (RECORDER_WINDOW keeps the recorder well inside it).
STEP_QOS = QosSpec("reliable", "volatile", 1000)
# Loss-free recording in lockstep (docs/design-distributed.md, "Recording"): the leader lets
# the team run at most RECORDER_WINDOW periods ahead of what the recorder holds, so no
# publisher is ever more than RECORDER_WINDOW + 2 samples ahead of the recorder on any
# lockstep topic, well inside the writers' and the recorder's history depth: no sample is
# overwritten before the recorder has taken it, however slow the recorder is.
RECORDER_WINDOW = 64
# The recorder's progress: only the newest value matters, and a leader that subscribes late
# must still get it (latched).
PROGRESS_QOS = QosSpec("reliable", "transient_local", 1)
# Realtime mode: only the latest value matters (zero-order hold).
LATEST_QOS = QosSpec("best_effort", "volatile", 1)
# Viewer topics (/tf, odometry, the leader's pose), in either mode: reliable and volatile, as
# tf2 broadcasters offer and RViz asks (a late viewer starts at the present); the start barrier
# makes sure the recorder gets the first ones in lockstep. 100 samples are 2 s at 50 Hz.
VIEW_QOS = QosSpec("reliable", "volatile", 100)
# Realtime /clock: the latest tick, but delivered for sure, so that every node sees the end.
REALTIME_CLOCK_QOS = QosSpec("reliable", "volatile", 1)


def stamp_of(step: int, dt_ns: int) -> tuple[int, int]:
    """``(sec, nanosec)`` of period ``step`` with a period of ``dt_ns`` nanoseconds."""
    t = step * dt_ns
    return t // 1_000_000_000, t % 1_000_000_000


def step_of(sec: int, nanosec: int, dt_ns: int) -> int:
    """Inverse of `stamp_of` (exact for stamps it produced)."""
    t = sec * 1_000_000_000 + nanosec
    return (t + dt_ns // 2) // dt_ns
