<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hiro_driver</name>
  <version>0.1.0</version>
  <description>HIRO Hand hardware driver: the board's serial protocol, an MCU emulator on a pseudo-terminal, the per-joint PID and hand controller shared with hiro_sim, calibration, and the driver node.</description>
  <maintainer email="hiro-hand@example.org">HIRO Hand developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>hiro_interfaces</exec_depend>
  <exec_depend>hiro_msgs_py</exec_depend>
  <exec_depend>hiro_kinematics</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-serial</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
