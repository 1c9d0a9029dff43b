<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hiro_bc</name>
  <version>0.1.0</version>
  <description>Behaviour cloning for the HIRO Hand: datasets from recorded bags, the paper's CNN, training, offline evaluation, and the policy node that publishes joint steps from camera images.</description>
  <maintainer email="hiro-hand@example.org">HIRO Hand developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>hiro_interfaces</exec_depend>
  <exec_depend>hiro_msgs_py</exec_depend>
  <exec_depend>hiro_kinematics</exec_depend>  <!-- the joint limits the reader checks readings against -->
  <exec_depend>hiro_teach</exec_depend>  <!-- hiro_teach.bag_io reads the episodes -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- pure-Python rosbag2 reader/writer (pip: rosbags), as hiro_teach names it -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- export_lerobot: parquet tables and the AV1 video (pip: pyarrow, av) -->
  <exec_depend>python3-pyarrow-pip</exec_depend>
  <exec_depend>python3-av</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
