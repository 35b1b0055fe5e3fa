<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>iasbrr_bringup</name>
  <version>0.1.0</version>
  <description>One run of the IASBRR formation system: scenario loader, in-process reference run, metrics, launcher and node parameters, DDS environment, shipped scenarios and the Fast DDS profile.</description>
  <maintainer email="dev@iasbrr.invalid">IASBRR developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>iasbrr_common</exec_depend>
  <exec_depend>iasbrr_sim</exec_depend>
  <exec_depend>iasbrr_control</exec_depend>
  <exec_depend>formation_leader</exec_depend>
  <exec_depend>obstacle_field</exec_depend>
  <exec_depend>iasbrr_recording</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
