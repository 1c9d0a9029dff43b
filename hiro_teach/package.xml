<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hiro_teach</name>
  <version>0.1.0</version>
  <description>Record hand-over-hand demonstrations of the HIRO Hand to rosbag2 bags (crash-safe, one bag per episode), inspect, recover, export and replay them.</description>
  <maintainer email="hiro-hand@example.org">HIRO Hand developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>hiro_interfaces</exec_depend>
  <exec_depend>hiro_msgs_py</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- pure-Python rosbag2 writer/reader and the independent MCAP reader (pip: rosbags, mcap) -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
