"""Building ``/diagnostics`` messages (diagnostic_msgs/DiagnosticArray)."""

from __future__ import annotations

from collections.abc import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.publisher import Publisher

from ins_common.ros.qos import reliable

__all__ = ["ERROR", "OK", "STALE", "WARN", "DiagnosticsPublisher"]

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE


class DiagnosticsPublisher:
    """Publishes one DiagnosticStatus per call on ``/diagnostics`` for a node."""

    def __init__(self, node: Node, hardware_id: str) -> None:
        self._node = node
        self._hardware_id = hardware_id
        self._pub: Publisher = node.create_publisher(DiagnosticArray, "/diagnostics", reliable(10))

    def publish(
        self, level: int, message: str, values: Mapping[str, object], name: str | None = None
    ) -> DiagnosticStatus:
        status = DiagnosticStatus(
            level=bytes([level]) if isinstance(level, int) else level,
            name=name or f"{self._node.get_fully_qualified_name().lstrip('/')}",
            message=message,
            hardware_id=self._hardware_id,
            values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()],
        )
        arr = DiagnosticArray()
        arr.header.stamp = self._node.get_clock().now().to_msg()
        arr.status = [status]
        self._pub.publish(arr)
        return status
