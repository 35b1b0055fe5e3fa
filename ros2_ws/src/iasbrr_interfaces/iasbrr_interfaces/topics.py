"""Topic names, message layouts and QoS of the distributed system (ROS-free: plain data).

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
======================================  ==========================================================
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["STATE_NAMES", "CMD_NAMES", "UNCERTAINTY_NAMES", "uncertainty_topic", "XY_NAMES", "LEADER", "diag_names", "state_topic",
           "ground_truth_topic", "cmd_topic", "diag_topic", "correction_topic",
           "REFERENCE_TOPIC", "LEADER_SHIFT_TOPIC", "CLOCK_TOPIC", "SCENE_TOPIC", "QosSpec",
           "STEP_QOS", "LATEST_QOS", "REALTIME_CLOCK_QOS", "step_of", "stamp_of", "node_names"]

STATE_NAMES = ("x", "y", "tilt_x", "tilt_y")
CMD_NAMES = ("u_x", "u_y", "motor_1", "motor_2", "motor_3")
XY_NAMES = ("x", "y")
UNCERTAINTY_NAMES = ("x.xi", "y.xi", "x.d_theta", "y.d_theta", "x.d_x", "y.d_x")
LEADER = "leader"

REFERENCE_TOPIC = "/leader/reference"
LEADER_SHIFT_TOPIC = "/leader/field_shift"
CLOCK_TOPIC = "/clock"
SCENE_TOPIC = "/scene"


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


def node_names(robots: tuple[str, ...]) -> dict[str, str]:
    """Fully qualified node name of every node of a run, keyed by a short id."""
    names = {"leader": "/leader", "obstacle_field": "/obstacle_field"}
    for robot in robots:
        names[f"{robot}/plant"] = f"/{robot}/plant"
        names[f"{robot}/controller"] = f"/{robot}/controller"
    return names


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile as plain data (the ROS adapter turns it into ``rclpy.qos.QoSProfile``)."""

    reliability: str        # "reliable" | "best_effort"
    durability: str         # "transient_local" | "volatile"
    depth: int


# Per-step data in lockstep: reliable, and kept for late joiners so that a message published
# before discovery completes is still delivered (the start handshake); deep enough that the
# recorder never loses a sample while it catches up.
STEP_QOS = QosSpec("reliable", "transient_local", 1000)
# Realtime mode: only the latest value matters (zero-order hold).
LATEST_QOS = QosSpec("best_effort", "volatile", 1)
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
