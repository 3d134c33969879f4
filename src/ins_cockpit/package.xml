<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ins_cockpit</name>
  <version>0.1.0</version>
  <description>The paper's 'Cockpit' as a live web page (artificial horizon, compass, track, GPS, diagnostics, the strapdown node's service buttons) served by `ins cockpit` (aiohttp, WebSocket), and Foxglove live (`ins foxglove`, Foxglove SDK WebSocket server).</description>
  <maintainer email="ins-maintainers@example.org">INS maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>
  <exec_depend>ins_common</exec_depend>
  <exec_depend>ins_sim</exec_depend>
  <exec_depend>ins_bag</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-aiohttp</exec_depend>
  <!-- pip only (no rosdep key; README, full-ROS section): foxglove-sdk -->

  <test_depend>python3-pytest</test_depend>
  <!-- pip only (no rosdep key; README, full-ROS section): playwright (browser tests) -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
