<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ins_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up of the INS graph (process launcher, launch file) and the `ins` command line (demo, record, play, replay, info, recover, report).</description>
  <maintainer email="ins-maintainers@example.org">INS maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>
  <exec_depend>ins_common</exec_depend>
  <exec_depend>ins_sim</exec_depend>
  <exec_depend>ins_daq_driver</exec_depend>
  <exec_depend>ins_gps_bridge</exec_depend>
  <exec_depend>ins_nav_core</exec_depend>
  <exec_depend>ins_bag</exec_depend>
  <exec_depend>ins_calib</exec_depend>
  <exec_depend>ins_cockpit</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- pip only (no rosdep key; README, full-ROS section): mcap, mcap-ros2-support -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
