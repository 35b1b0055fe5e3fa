"""Definitions vulture reports over ros2_ws/src and scripts that stay, each with its reason.

Read by `tests/test_lint.py` (``vulture ros2_ws/src scripts tests/vulture_whitelist.py``); never
imported. Review an entry before adding one: a definition nothing in the product uses either
becomes the one place the product uses, moves to tests/, or goes.
"""
# ruff: noqa
# flake8: noqa

# The graph families of the held-out validation (several topologies beyond the shipped tree).
tree  # formation_leader.graph
chain  # formation_leader.graph
ring_with_pin  # formation_leader.graph

# The paper's Lyapunov weight Lambda and certificate Q of the graph (Sec. II-B), by its names;
# tests/test_graph.py checks the stability conditions with them.
_.Lambda  # formation_leader.graph.CommunicationGraph
_.Q  # formation_leader.graph.CommunicationGraph

# Fields of ROS messages, set for the subscribers (rclpy reads them in C).
_.frame_id  # std_msgs/Header, in the leader, plant and obstacle nodes and the bench barrier
_.child_frame_id  # geometry_msgs/TransformStamped, nav_msgs/Odometry

# ctypes structures and rosidl typesupport attributes, read by the C libraries.
_._fields_  # iasbrr_common.ros_tf, iasbrr_recording.ros_msgdefs
_.message_name_  # iasbrr_common.ros_tf
_.message_namespace_  # iasbrr_common.ros_tf

# Config fields read by name (`getattr` over `dataclasses.fields`).
W_f  # iasbrr_control.bls.BlsRates
b_f  # iasbrr_control.bls.BlsRates
tls_libraries  # iasbrr_bringup.security.SecuritySupport: the TLS libraries the docs name
robot_raw  # obstacle_field.potential.FieldState, written in place by the field kernel
leader_raw  # obstacle_field.potential.FieldState, written in place by the field kernel

# Enumerations from range(n): every slot of a layout has its name, also the unused ones.
B_NB_TAU  # iasbrr_control.bsmc gains layout
G_NB_TAU  # iasbrr_control.ihsmc gains layout
LAW_BSMC  # iasbrr_control.laws law codes
NB_DIFFERENCE  # iasbrr_control.lean neighbour-acceleration codes
N_PARAM  # iasbrr_sim.model: the length of a plane's parameter array
_.W_o_def  # iasbrr_control.orfbls.OrfblsLayout: the slices of W_o's two parts
_.W_o_enh  # iasbrr_control.orfbls.OrfblsLayout

# The units of /<robot>/controller_state's entries, the source of docs/topics.md's row
# (tests/test_units.py checks them against the law's equations).
DIAG_UNITS  # iasbrr_control.ihsmc

# Attributes of MuJoCo and PyAV objects, written for the library to read.
_.category  # mujoco.MjvGeom: a trail segment is decoration (iasbrr_studies.video)
_.pix_fmt  # av.VideoStream: the encoder's pixel format (iasbrr_studies.video)

# Numba registers these by decorator and calls them while compiling.
_team_step_of  # iasbrr_sim.plant.register_team_step: plant.team_step of a backend's bundle
