"""The graph's known topics (INTERFACE.md), as ``ins record`` pre-declaration flags (pure).

The bring-up starts the recorder before the nodes; pre-declaring these topics
(``--type TOPIC=MSGTYPE``, ``--latched TOPIC``) makes the recorder subscribe at once, so nothing
is lost while the nodes start, in particular the first seconds of ``imu/data_raw`` that the
navigation initialises on. ``/diagnostics`` is absolute; the others are relative to the graph's
namespace.
"""

from __future__ import annotations

__all__ = ["GRAPH_TOPICS", "LATCHED_TOPICS", "record_type_args"]

GRAPH_TOPICS: dict[str, str] = {
    "imu/data_raw": "sensor_msgs/msg/Imu",
    "imu/temperature": "sensor_msgs/msg/Temperature",
    "imu/board_calibration": "std_msgs/msg/String",
    "gps/fix": "sensor_msgs/msg/NavSatFix",
    "gps/vel": "geometry_msgs/msg/TwistWithCovarianceStamped",
    "gps/time_reference": "sensor_msgs/msg/TimeReference",
    "ins/odom": "nav_msgs/msg/Odometry",
    "imu/data": "sensor_msgs/msg/Imu",
    "ins/attitude": "geometry_msgs/msg/Vector3Stamped",
    "sim/truth": "nav_msgs/msg/Odometry",  # simulated runs only (daq_node backend sim)
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}
LATCHED_TOPICS = ("imu/board_calibration",)


def _absolute(topic: str, namespace: str) -> str:
    if topic.startswith("/"):
        return topic
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{ns}/{topic}"


def record_type_args(namespace: str = "") -> list[str]:
    """``--type``/``--latched`` arguments for the graph's topics in ``namespace``."""
    args: list[str] = []
    for topic, msgtype in GRAPH_TOPICS.items():
        args += ["--type", f"{_absolute(topic, namespace)}={msgtype}"]
    for topic in LATCHED_TOPICS:
        args += ["--latched", _absolute(topic, namespace)]
    return args
