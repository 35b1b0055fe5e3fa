"""The ROS interface of the IASBRR system: topic names, message layouts, QoS, lockstep."""
