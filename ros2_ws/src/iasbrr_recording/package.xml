<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>iasbrr_recording</name>
  <version>0.1.0</version>
  <description>MCAP recording of the IASBRR system: the ROS-free bag writer and reader, ROS 2 message definitions, the recorder node and bag replay.</description>
  <maintainer email="dev@iasbrr.invalid">IASBRR developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>iasbrr_common</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-mcap</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
