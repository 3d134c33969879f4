<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ins_nav_core</name>
  <version>0.1.0</version>
  <description>Strapdown inertial navigation core (temperature compensation, Euler and quaternion mechanisation, gravity-vector righting, initialisation) and its ROS 2 node.</description>
  <maintainer email="ins-maintainers@example.org">INS maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>
  <exec_depend>ins_common</exec_depend>
  <exec_depend>ins_sim</exec_depend>
  <exec_depend>ins_bag</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- pip only (no rosdep key; README, full-ROS section): numba (python3-numba resolves on Debian only, not on Ubuntu noble) -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
