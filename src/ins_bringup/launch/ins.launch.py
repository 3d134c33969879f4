"""Launch the INS graph on a machine with a full ROS 2 Jazzy install.

    ros2 launch ins_bringup ins.launch.py                       # simulated board, no GPS
    ros2 launch ins_bringup ins.launch.py backend:=nidaqmx gps:=true port:=/dev/ttyACM0
    ros2 launch ins_bringup ins.launch.py record:=true bag:=run.mcap namespace:=robot1

The same graph as ``ins bringup`` (which is what runs where no ``launch`` package exists):
``daq_node``, ``gps_node``, ``strapdown_node`` with their parameter files from
``share/<package>/config`` and the recorder (``ins record``).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.descriptions import ParameterValue
from launch_ros.substitutions import FindPackagePrefix, FindPackageShare


def _config(package: str, filename: str) -> PathJoinSubstitution:
    return PathJoinSubstitution([FindPackageShare(package), "config", filename])


def generate_launch_description() -> LaunchDescription:
    ns = LaunchConfiguration("namespace")
    arguments = [
        DeclareLaunchArgument("namespace", default_value="", description="namespace of all nodes"),
        DeclareLaunchArgument("backend", default_value="sim", description="sim or nidaqmx"),
        DeclareLaunchArgument("sim_scenario", default_value="static_level",
                              description="scenario of the simulated board"),
        DeclareLaunchArgument("gps", default_value="false", description="start gps_node"),
        DeclareLaunchArgument("port", default_value="/dev/ttyACM0", description="GPS serial port"),
        DeclareLaunchArgument("baud", default_value="9600", description="GPS serial speed"),
        DeclareLaunchArgument("mechanisation", default_value="euler",
                              description="euler (the paper's) or quaternion"),
        DeclareLaunchArgument("record", default_value="false", description="record to a bag"),
        DeclareLaunchArgument("bag", default_value="ins_run.mcap", description="bag path"),
    ]
    daq = Node(
        package="ins_daq_driver", executable="daq_node", name="daq_node", namespace=ns,
        parameters=[_config("ins_daq_driver", "daq_node.yaml"),
                    {"backend": LaunchConfiguration("backend"),
                     "sim_scenario": LaunchConfiguration("sim_scenario")}],
        output="screen",
    )
    gps = Node(
        package="ins_gps_bridge", executable="gps_node", name="gps_node", namespace=ns,
        parameters=[_config("ins_gps_bridge", "gps_node.yaml"),
                    {"port": LaunchConfiguration("port"),
                     "baud": ParameterValue(LaunchConfiguration("baud"), value_type=int)}],
        condition=IfCondition(LaunchConfiguration("gps")),
        output="screen",
    )
    nav = Node(
        package="ins_nav_core", executable="strapdown_node", name="strapdown_node", namespace=ns,
        parameters=[_config("ins_nav_core", "strapdown_node.yaml"),
                    {"mechanisation": LaunchConfiguration("mechanisation")}],
        output="screen",
    )
    recorder = ExecuteProcess(
        cmd=[PathJoinSubstitution([FindPackagePrefix("ins_bringup"), "lib", "ins_bringup", "ins"]),
             "record", "-o", LaunchConfiguration("bag")],
        condition=IfCondition(LaunchConfiguration("record")),
        output="screen",
    )
    return LaunchDescription([*arguments, recorder, daq, gps, nav])
