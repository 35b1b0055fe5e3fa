<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>iasbrr_sim</name>
  <version>0.1.0</version>
  <description>Plant simulator for the ball-riding robots (IASBRR); later also a plant node.</description>
  <maintainer email="dev@iasbrr.invalid">IASBRR developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>iasbrr_common</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-mujoco</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
