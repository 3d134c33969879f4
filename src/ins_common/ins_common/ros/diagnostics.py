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

from ins_common.ros.qos import no_publisher_events, reliable

__all__ = ["ERROR", "OK", "STALE", "WARN", "DiagnosticsPublisher", "status_array"]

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
        self._pub: Publisher = node.create_publisher(DiagnosticArray, "/diagnostics", reliable(10),
                                                   event_callbacks=no_publisher_events())

    @property
    def name(self) -> str:
        return f"{self._node.get_fully_qualified_name().lstrip('/')}: {self.part}"

    def publish(
        self, level: int, message: str, values: Mapping[str, object], part: str | None = None
    ) -> DiagnosticStatus:
        """One status; ``part`` (default: the publisher's) names what it is about."""
        node = self._node.get_fully_qualified_name().lstrip("/")
        arr = status_array(self._node.get_clock().now().nanoseconds, level,
                           f"{node}: {part or self.part}", message, self._hardware_id, values)
        self._pub.publish(arr)
        return arr.status[0]


def status_array(stamp_ns: int, level: int | bytes, name: str, message: str, hardware_id: str,
                 values: Mapping[str, object]) -> DiagnosticArray:
    """A DiagnosticArray of one status stamped ``stamp_ns`` (the values as strings), as the
    nodes publish it and ``ins replay`` writes it."""
    arr = DiagnosticArray()
    arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    arr.status = [DiagnosticStatus(
        level=bytes([level]) if isinstance(level, int) else level,
        name=name, message=message, hardware_id=hardware_id,
        values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()],
    )]
    return arr
