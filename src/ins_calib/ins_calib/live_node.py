"""ROS side of the guided tumble (``ins calibrate accel --live``): a node that subscribes to
``imu/data_raw`` and feeds :class:`ins_calib.guide.TumbleGuide`; no maths here."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import Imu

from ins_calib.guide import TumbleGuide
from ins_common.ros.qos import reliable

__all__ = ["TumbleNode", "run_live"]


class TumbleNode(Node):
    """Collects ``imu/data_raw`` and runs the guide every ``period_s``; ``say`` gets its lines."""

    def __init__(self, guide: TumbleGuide, topic: str = "imu/data_raw",
                 say: Callable[[str], None] | None = None, period_s: float = 0.1,
                 **kwargs: Any) -> None:
        super().__init__("ins_calibrate_tumble", **kwargs)
        self.guide = guide
        self.say: Callable[[str], None] = say or (lambda line: print(line, flush=True))
        self._lock = threading.Lock()
        self._buf: list[tuple[float, float, float, float, float, float, float]] = []
        self.samples = 0
        self.create_subscription(Imu, topic, self._on_imu, reliable(3000))
        self.create_timer(period_s, self._tick)
        self.say(f"  listening on {self.resolve_topic_name(topic)}; {guide.prompt()}")

    def _on_imu(self, m: Imu) -> None:
        a, w = m.linear_acceleration, m.angular_velocity
        t = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
        with self._lock:
            self._buf.append((t, a.x, a.y, a.z, w.x, w.y, w.z))

    def _tick(self) -> None:
        with self._lock:
            buf, self._buf = self._buf, []
        if not buf or self.guide.done:
            return
        x = np.array(buf)
        self.samples += len(x)
        for line in self.guide.feed(x[:, 0], x[:, 1:4], x[:, 4:7]):
            self.say(line)


def run_live(guide: TumbleGuide, topic: str, timeout_s: float) -> int:
    """Spin the node until the guide has its orientations, Ctrl-C or ``timeout_s``; returns
    the number of IMU samples received (the caller checks ``guide.done``)."""
    import time

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    # Ctrl-C stops the collection (KeyboardInterrupt here), not the process with a traceback.
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = TumbleNode(guide, topic)
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        deadline = time.monotonic() + timeout_s
        try:
            while not guide.done and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.1)
        except (KeyboardInterrupt, ExternalShutdownException):
            node.say(f"  stopped; {guide.prompt()}")
        finally:
            ex.remove_node(node)
            node.destroy_node()
        return node.samples
    finally:
        rclpy.try_shutdown()
