<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>iasbrr_studies</name>
  <version>0.1.0</version>
  <description>Studies across many runs of the IASBRR system: bag analysis and reports, controller comparison (Table I), tuning, robustness and learning studies, and the tuned gains.</description>
  <maintainer email="dev@iasbrr.invalid">IASBRR developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>iasbrr_common</exec_depend>
  <exec_depend>iasbrr_sim</exec_depend>
  <exec_depend>iasbrr_control</exec_depend>
  <exec_depend>formation_leader</exec_depend>
  <exec_depend>iasbrr_recording</exec_depend>
  <exec_depend>iasbrr_bringup</exec_depend>
  <exec_depend>python3-av</exec_depend>
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-mujoco</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-rosbags</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
