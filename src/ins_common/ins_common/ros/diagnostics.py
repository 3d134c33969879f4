"""Building ``/diagnostics`` messages (diagnostic_msgs/DiagnosticArray).

Naming (one scheme for every node, as ``diagnostic_updater`` does): ``<node name>: <part>``,
where the node name is the node's fully qualified name without the leading ``/`` — it follows
``__node:=`` renames and namespaces, so two renamed or namespaced instances never share a
status name (``robot1/daq_node: acquisition``) — and ``hardware_id`` names the device (the board,
the serial port, the bag file).
"""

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
    """Publishes one DiagnosticStatus per call on ``/diagnostics`` for a node, named
    ``<node name>: <part>`` (module docstring)."""

    def __init__(self, node: Node, hardware_id: str, part: str = "status") -> None:
        if not hardware_id:
            raise ValueError("a diagnostic status needs a hardware_id")
        self._node = node
        self._hardware_id = hardware_id
        self.part = part
        self._pub: Publisher = node.create_publisher(DiagnosticArray, "/diagnostics", reliable(10))

    @property
    def name(self) -> str:
        return f"{self._node.get_fully_qualified_name().lstrip('/')}: {self.part}"

    def publish(
        self, level: int, message: str, values: Mapping[str, object], part: str | None = None
    ) -> DiagnosticStatus:
        """One status; ``part`` (default: the publisher's) names what it is about."""
        node = self._node.get_fully_qualified_name().lstrip("/")
        status = DiagnosticStatus(
            level=bytes([level]) if isinstance(level, int) else level,
            name=f"{node}: {part or self.part}",
            message=message,
            hardware_id=self._hardware_id,
            values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()],
        )
        arr = DiagnosticArray()
        arr.header.stamp = self._node.get_clock().now().to_msg()
        arr.status = [status]
        self._pub.publish(arr)
        return status
