<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hiro_sim</name>
  <version>0.1.0</version>
  <description>MuJoCo model of the HIRO Hand on its linear rail, with the hand camera and the paper's objects, behind the driver's own ROS interface (node `sim`).</description>
  <maintainer email="hiro-hand@example.org">HIRO Hand developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>hiro_msgs_py</exec_depend>
  <exec_depend>hiro_interfaces</exec_depend>
  <exec_depend>hiro_kinematics</exec_depend>
  <exec_depend>hiro_driver</exec_depend>
  <exec_depend>hiro_bc</exec_depend>  <!-- closed_loop: hiro_bc.closed_loop (the evaluation spec) and its policy node -->
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- MuJoCo 3.x/4.x Python bindings (pip: mujoco) -->
  <!-- and the mujoco Python package (pip install mujoco), not packaged by rosdep -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
