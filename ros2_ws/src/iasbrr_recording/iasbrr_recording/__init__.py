"""MCAP recording of the IASBRR system: the ROS-free bag format (`bag`), ROS 2 message
definitions for the bag (`ros_msgdefs`), the recorder node and the replay of a bag.

Depends only on the wire contract (`iasbrr_common`).
"""
