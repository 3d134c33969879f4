<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ins_calib</name>
  <version>0.1.0</version>
  <description>Calibration and sensor characterisation of the INS sensor board from recorded bags: accelerometer tumble, gyro rate table, temperature compensation fit, Allan deviation (ins calibrate, ins allan).</description>
  <maintainer email="ins-maintainers@example.org">INS maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>
  <exec_depend>ins_common</exec_depend>
  <exec_depend>ins_bag</exec_depend>
  <exec_depend>ins_daq_driver</exec_depend>
  <exec_depend>ins_nav_core</exec_depend>
  <exec_depend>ins_sim</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- pip only (no rosdep key; README, full-ROS section): allantools -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
