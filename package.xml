<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wt_drivetrain</name>
  <version>0.1.0</version>
  <description>Torsional oscillations of a wind-turbine drive train (10 bodies / 8 DOF, BEM aerodynamics,
    d-q induction generator) as ROS 2 nodes on a simulation clock, with a ROS-free numpy/scipy core,
    MCAP recording, replay and analysis.</description>
  <maintainer email="wt-drivetrain@example.org">wt_drivetrain developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <!-- also from PyPI (no rosdep keys): mcap, mcap-ros2-support, rosbags, rainflow -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
